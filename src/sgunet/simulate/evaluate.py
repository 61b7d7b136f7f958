"""Loading trained models and scoring them on a data set: the one rollout-and-score loop that
training's validation and ``sgunet evaluate`` share."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..config import RunConfig, known_keys
from .checkpoint import check_compatible, load_checkpoint
from .dataset import TrajectoryDataset, dataset_for
from .device import resolve_device
from .metrics import HORIZONS, mean_std, pooled_ratio
from .rollout import PER_STEP_KEYS, rollout_many, score_rollout
from .shipped import resolve_checkpoint
from .simulator import LearnedSimulator

SERIES_KEYS = ("trajectory", "prediction") + PER_STEP_KEYS


def load_run(run: str | Path, which: str = "best", device: str | None = "auto", precision: str | None = None,
             compile: bool = False) -> tuple[LearnedSimulator, RunConfig]:
    """The simulator of a run folder's ``best``/``last`` checkpoint, a checkpoint file or a shipped
    model's name, on ``device``, in ``precision`` (default: the one it was trained in), compiled if
    asked (:meth:`LearnedSimulator.compile`), and its config."""
    path = resolve_checkpoint(run, which)
    state = load_checkpoint(path)
    cfg = RunConfig.from_dict(known_keys(state["config"]), f"{path}: recorded config")
    sim = LearnedSimulator(cfg.model, cfg.train.loss_on_elements, precision or cfg.train.precision)
    check_compatible(sim, state["model"], str(path))
    sim.load_state_dict(state["model"])
    sim.to(resolve_device(device))
    sim.eval()
    return (sim.compile() if compile else sim), cfg


def score_dataset(simulator: LearnedSimulator, dataset: TrajectoryDataset, count: int | None = None,
                  num_steps: int | None = None, batch: int = 1, keep_predictions: bool = False) -> list[dict]:
    """Roll out the first ``count`` trajectories of ``dataset`` (all by default), ``batch`` at a time
    (one batched forward per step: far fewer, larger calls on a GPU; the same RMSE to rounding), and
    score each (:func:`~sgunet.simulate.rollout.score_rollout`; ``rollout_s_per_step`` is the
    batch's time per step divided by the trajectories in it). Returns one record per trajectory."""
    count = len(dataset.items) if count is None else min(count, len(dataset.items))
    step = max(batch, 1)
    records = []
    for start in range(0, count, step):
        ks = list(range(start, min(start + step, count)))
        cases = [dataset.case(k) for k in ks]
        preds, wall = rollout_many(simulator, cases, num_steps)
        for k, case, pred in zip(ks, cases, preds):
            record = score_rollout(case, pred, wall / len(ks), keep_predictions)
            record["trajectory"] = list(dataset.items[k])
            records.append(record)
    return records


def validation_scores(simulator: LearnedSimulator, dataset: TrajectoryDataset, count: int,
                      num_steps: int | None = None, batch: int = 1) -> dict[str, float]:
    """Mean rollout scores over the first ``count`` trajectories: ``rmse_all`` (all steps: what
    picks the best checkpoint) and ``rmse_<h>`` over the first h steps for h in ``metrics.HORIZONS``
    (how the error grows along a rollout)."""
    records = score_dataset(simulator, dataset, count, num_steps, batch)
    return {key: float(np.mean([r[key] for r in records])) for key in ["rmse_all"] + [f"rmse_{h}" for h in HORIZONS]}


def evaluate_run(run: str | Path, data: str | Path, split: str = "test", which: str = "best",
                 num_steps: int | None = None, limit: int | None = None, items: list | None = None,
                 keep_predictions: bool = False, device: str | None = "auto", precision: str | None = None,
                 batch: int = 1, compile: bool = False) -> dict:
    """Rollout metrics of ``run`` (a run folder, checkpoint file or shipped name) on ``split`` (or on
    explicit ``items``): per trajectory, mean ± std of every scalar, and the mean RMSE per step
    (``rmse_per_step`` [T-1], root of the mean squared error over trajectories; the same for the
    strain error and the true strains, ``strain_per_step``, ``true_strain_per_step``). The summary's
    ``strain_vs_true`` is the pooled ratio (RMS over trajectories of the strain error over that of the
    true strains; no std): each trajectory keeps its own. With
    ``keep_predictions`` each per-trajectory record keeps its rollout [T, N, d] (for pictures,
    without rolling out again). ``compile``: see :func:`load_run`."""
    sim, cfg = load_run(run, which, device, precision, compile)
    ds = dataset_for(cfg, data, split, items=items, allow_discontinuous=True)
    check_dimension(cfg, ds, str(run))
    per = score_dataset(sim, ds, limit, num_steps, batch, keep_predictions)
    keys = [k for k in per[0] if k not in SERIES_KEYS]
    summary = {k: mean_std(p[k] for p in per) for k in keys}
    if "strain_vs_true" in summary:  # pooled: a nearly rigid trajectory's own ratio divides by almost nothing
        pooled = pooled_ratio([p["strain_rmse"] for p in per], [p["true_strain_rms"] for p in per])
        summary["strain_vs_true"] = {"mean": pooled, "std": None, "n": len(per)}
    return {"run": str(run), "split": split, "checkpoint": which, "num_trajectories": len(per),
            "summary": summary, **per_step_curves(per), "per_trajectory": per}


def per_step_curves(per: list[dict]) -> dict[str, list[float]]:
    """Each per-step series of :data:`~.rollout.PER_STEP_KEYS` over trajectories: the root of the
    mean square at each step, up to the shortest rollout (empty where a series is)."""
    length = min(len(p["rmse_per_step"]) for p in per)
    return {key: np.sqrt(np.mean([np.square(p[key][:length]) for p in per], axis=0)).tolist()
            if all(p[key] for p in per) else [] for key in PER_STEP_KEYS}


def check_dimension(cfg: RunConfig, dataset: TrajectoryDataset, source: str) -> None:
    """Raise one line when a model of ``cfg.model.dim`` meets data of another dimension."""
    dim = dataset.dimension()
    if dim != cfg.model.dim:
        raise ValueError(f"{source}: model.dim is {cfg.model.dim} but {dataset.store.root} holds {dim}D "
                         f"trajectories (field 'mesh_pos'); use a {dim}D config")
