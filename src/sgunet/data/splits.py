"""Which trajectories a run uses: seeded re-dealing of the stored splits and 1/K fractions."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .storage import TrajectoryStore


def reshuffled_splits(store: TrajectoryStore, seed: int) -> dict[str, list]:
    """All trajectories of the store re-dealt into splits of the same sizes (appendix A: the
    splits are reshuffled for every repetition); seed 0 keeps the stored splits."""
    names = list(store.meta["splits"])
    pool = [(sp, p) for sp in names for p in range(len(store.split_entries(sp)))]
    if seed != 0:
        pool = [pool[i] for i in np.random.default_rng([seed, 104729]).permutation(len(pool))]
    out, start = {}, 0
    for sp in names:
        n = len(store.split_entries(sp))
        out[sp] = pool[start:start + n]
        start += n
    return out


def select_fraction(num: int, fraction: int, seed: int) -> np.ndarray:
    """Positions of the ceil(num / fraction) trajectories kept for a 1/fraction run (seeded)."""
    if fraction < 1:
        raise ValueError(f"--fraction must be >= 1 (keep 1/K of the training set), got {fraction}")
    keep = max(1, math.ceil(num / fraction))
    return np.sort(np.random.default_rng([seed, 7919]).permutation(num)[:keep])


def stored_position(data: str | Path, split: str, traj: int, reshuffle: int = 0) -> tuple[str, int]:
    """(stored split, position) of trajectory ``traj`` of ``split`` in the data set ``data``, as
    reshuffled for experiment seed ``reshuffle`` (0: the stored splits); one-line errors otherwise."""
    splits = reshuffled_splits(TrajectoryStore(data), reshuffle)
    if split not in splits:
        raise ValueError(f"{data}: no split '{split}' (it has {', '.join(splits)})")
    if not 0 <= traj < len(splits[split]):
        raise ValueError(f"{data}: --traj {traj} is outside split '{split}' ({len(splits[split])} trajectories)")
    return splits[split][traj]
