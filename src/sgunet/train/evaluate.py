"""Loading trained runs and scoring them on a split (rollout RMSE per trajectory, mean ± std)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .device import resolve_device
from .checkpoint import check_compatible, load_checkpoint
from .loop import dataset_for
from .metrics import mean_std
from .rollout import rollout_many, score_rollout
from .simulator import LearnedSimulator


def load_run(run: Path, which: str = "best", device: str | None = "auto", precision: str | None = None,
             compile: bool = False) -> tuple[LearnedSimulator, dict]:
    """The simulator of a run folder's ``best``/``last`` checkpoint (or a checkpoint file) on
    ``device``, in ``precision`` (default: the one it was trained in), compiled if asked
    (:meth:`LearnedSimulator.compile`), and its config."""
    path = run / f"{which}.pt" if run.is_dir() else run
    state = load_checkpoint(path)
    cfg = state["config"]
    sim = LearnedSimulator(cfg["model"], cfg["train"].get("loss_on_elements", True),
                           precision or cfg["train"].get("precision", "fp32"))
    check_compatible(sim, state["model"], str(path))
    sim.load_state_dict(state["model"])
    sim.to(resolve_device(device))
    sim.eval()
    return (sim.compile() if compile else sim), cfg


SERIES_KEYS = ("trajectory", "rmse_per_step", "prediction")


def evaluate_run(run: str | Path, data: str | Path, split: str = "test", which: str = "best",
                 num_steps: int | None = None, limit: int | None = None, items: list | None = None,
                 keep_predictions: bool = False, device: str | None = "auto", precision: str | None = None,
                 batch: int = 1, compile: bool = False) -> dict:
    """Rollout metrics of ``run``'s checkpoint on ``split`` (or on explicit ``items``): per trajectory,
    mean ± std of every scalar, and the mean RMSE per step (``rmse_per_step`` [T-1], root of the
    mean squared error over trajectories). With ``keep_predictions`` each per-trajectory record keeps
    its rollout [T, N, d] (for pictures, without rolling out again). ``batch`` trajectories are
    rolled out together, one batched forward per step (``rollout_s_per_step`` is then the batch's
    time per step divided by the number of trajectories in it). ``compile``: see :func:`load_run`."""
    sim, cfg = load_run(Path(run), which, device, precision, compile)
    ds = dataset_for(cfg, data, split, items=items, allow_discontinuous=True)
    per = []
    count = len(ds.items) if limit is None else min(limit, len(ds.items))
    for start in range(0, count, max(batch, 1)):
        ks = list(range(start, min(start + max(batch, 1), count)))
        preds, wall = rollout_many(sim, [ds.trajectory(k) for k in ks], [ds.topology(k) for k in ks],
                                   [ds.radius(k) for k in ks], num_steps)
        for k, pred in zip(ks, preds):
            r = score_rollout(ds.trajectory(k), ds.topology(k), pred, wall / len(ks), keep_predictions)
            r["trajectory"] = list(ds.items[k])
            per.append(r)
    keys = [k for k in per[0] if k not in SERIES_KEYS]
    length = min(len(p["rmse_per_step"]) for p in per)
    curve = np.sqrt(np.mean([np.square(p["rmse_per_step"][:length]) for p in per], axis=0))
    return {"run": str(run), "split": split, "checkpoint": which, "num_trajectories": len(per),
            "summary": {k: mean_std(p[k] for p in per) for k in keys}, "rmse_per_step": curve.tolist(),
            "per_trajectory": per}
