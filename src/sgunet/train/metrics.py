"""Rollout error metrics (MeshGraphNets convention: RMSE over steps, nodes and coordinates)."""
from __future__ import annotations

import numpy as np

HORIZONS = (1, 10, 50)


def rollout_rmse(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray, horizons=HORIZONS) -> dict:
    """pred, truth [T, N, d] (frame 0 = initial state); mask [N] nodes scored.

    Returns {"rmse_all": ..., "rmse_<h>": ...} over steps 1..h (h capped at T-1)."""
    err = ((pred[1:, mask] - truth[1:, mask]) ** 2).mean(axis=(1, 2))  # per step
    out = {"rmse_all": float(np.sqrt(err.mean()))}
    for h in horizons:
        out[f"rmse_{h}"] = float(np.sqrt(err[: min(h, len(err))].mean()))
    return out


def mean_std(values) -> dict:
    v = np.asarray(list(values), float)
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0, "n": int(len(v))}
