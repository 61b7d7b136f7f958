"""Rollout error metrics (MeshGraphNets convention: RMSE over steps, nodes and coordinates) and the
two predictors that learn nothing, against which every learned rollout is reported."""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..mesh import NORMAL, OBSTACLE

HORIZONS = (1, 10, 50)


def step_errors(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean squared error per step [T-1] over the ``mask`` [N] nodes; pred, truth [T, N, d]."""
    return ((pred[1:, mask] - truth[1:, mask]) ** 2).mean(axis=(1, 2))


def rollout_rmse(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray, horizons: tuple[int, ...] = HORIZONS) -> dict:
    """pred, truth [T, N, d] (frame 0 = initial state); mask [N] nodes scored.

    Returns {"rmse_all": ..., "rmse_<h>": ...} over steps 1..h (h capped at T-1)."""
    err = step_errors(pred, truth, mask)
    out = {"rmse_all": float(np.sqrt(err.mean()))}
    for h in horizons:
        out[f"rmse_{h}"] = float(np.sqrt(err[: min(h, len(err))].mean()))
    return out


def trivial_predictions(traj: dict) -> dict[str, np.ndarray]:
    """Rollouts [T, N, d] of the two predictors that learn nothing:

    - ``rest``: every node stays where it is at frame 0;
    - ``follow``: every normal node moves rigidly with the mean displacement of the obstacle
      (actuator / driven) nodes; kinematic nodes follow the data.
    """
    truth = np.asarray(traj["world_pos"], np.float64)
    node_type = np.asarray(traj["node_type"])
    obstacle, normal = node_type == OBSTACLE, node_type == NORMAL
    rest = np.broadcast_to(truth[:1], truth.shape).copy()
    follow = truth.copy()
    shift = (truth[:, obstacle] - truth[:1, obstacle]).mean(axis=1) if obstacle.any() else np.zeros_like(truth[:, 0])
    follow[:, normal] = truth[:1, normal] + shift[:, None]
    return {"rest": rest, "follow": follow}


def baseline_rmse(traj: dict, mask: np.ndarray, num_frames: int) -> dict:
    """``rest_rmse_all``, ``follow_rmse_all`` and the same at each horizon (``rest_rmse_50``, ...)
    over the first ``num_frames`` frames: the growth a model's error is judged against."""
    truth = np.asarray(traj["world_pos"][:num_frames], np.float64)
    return {f"{name}_{key}": value for name, pred in trivial_predictions(traj).items()
            for key, value in rollout_rmse(pred[:num_frames], truth, mask).items()}


def ratio(value: float, baseline: float) -> float | None:
    """value / baseline, or None ("n/a") where the baseline is 0: a predictor that is exact on
    these frames leaves nothing to compare with (never a huge number)."""
    return float(value / baseline) if baseline > 0 else None


def edge_strains(positions: np.ndarray, rest: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Engineering strain of each edge at each frame [T, E]: |x_i - x_j| / |X_i - X_j| - 1 for
    positions [T, N, d], rest positions X [N, d] and edges [2, E] (0 under any rigid motion)."""
    length = np.linalg.norm(positions[:, edges[0]] - positions[:, edges[1]], axis=-1)
    return length / np.linalg.norm(rest[edges[0]] - rest[edges[1]], axis=-1) - 1.0


def strain_scores(pred: np.ndarray, truth: np.ndarray, rest: np.ndarray, edges: np.ndarray) -> dict:
    """The shape of a rollout: ``strain_rmse``, the RMS over steps 1.. and ``edges`` [2, E] of the
    predicted minus the true mesh-edge strain (:func:`edge_strains`); ``true_strain_rms``, the RMS
    of the true strains (what a predictor that keeps the rest shape, as both trivial ones do,
    scores); ``strain_vs_true``, their ratio; the same two RMS over edges at each step,
    ``strain_per_step`` and ``true_strain_per_step`` [T-1] (whether the shape is wrong from the
    first step or drifts). A crumpled rollout has a strain error far above the true strains even
    where its positions are close."""
    if edges.shape[1] == 0 or len(pred) < 2:
        return {"strain_rmse": 0.0, "true_strain_rms": 0.0, "strain_vs_true": None,
                "strain_per_step": [], "true_strain_per_step": []}
    true = edge_strains(truth[1:], rest, edges)
    squared = (edge_strains(pred[1:], rest, edges) - true) ** 2
    error, scale = float(np.sqrt(squared.mean())), float(np.sqrt(np.mean(true ** 2)))
    return {"strain_rmse": error, "true_strain_rms": scale, "strain_vs_true": ratio(error, scale),
            "strain_per_step": np.sqrt(squared.mean(axis=1)).tolist(),
            "true_strain_per_step": np.sqrt((true ** 2).mean(axis=1)).tolist()}


def pooled_ratio(errors: Iterable[float], scales: Iterable[float]) -> float | None:
    """RMS of per-trajectory errors over the RMS of their scales (None when the scales are all 0): a
    ratio over a set of trajectories that one trajectory of a tiny scale cannot blow up, as the mean
    of the per-trajectory ratios can."""
    return ratio(float(np.sqrt(np.mean(np.square(list(errors))))), float(np.sqrt(np.mean(np.square(list(scales))))))


def mean_std(values: Iterable[float | None]) -> dict:
    """{mean, std (ddof 1; 0 for one value), n} of some values; None values (ratios against a zero
    baseline) are left out, and with none left the mean and std are None."""
    v = np.asarray([x for x in values if x is not None], float)
    if not len(v):
        return {"mean": None, "std": None, "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0, "n": int(len(v))}


def shown(value: float | None, digits: str = ".3g") -> str:
    """A score as a table shows it: ``n/a`` for a ratio against a zero baseline."""
    return "n/a" if value is None else format(value, digits)


def mean_std_text(values: Iterable[float | None], digits: str = ".4g") -> str:
    """Scores over seeds as a report writes them: ``mean ± std`` (std to two digits), the value
    alone for one seed, ``n/a`` for none."""
    m = mean_std(values)
    if m["n"] < 2:
        return shown(m["mean"], digits)
    return f"{format(m['mean'], digits)} ± {m['std']:.2g}"
