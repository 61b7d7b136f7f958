"""Loading trained runs and scoring them on a split (rollout RMSE per trajectory, mean ± std)."""
from __future__ import annotations

from pathlib import Path

from ..data.dataset import TrajectoryDataset
from .checkpoint import check_compatible, load_checkpoint
from .loop import ratios_of
from .metrics import mean_std
from .rollout import evaluate_trajectory
from .simulator import LearnedSimulator


def load_run(run: Path, which: str = "best"):
    path = run / f"{which}.pt" if run.is_dir() else run
    state = load_checkpoint(path)
    cfg = state["config"]
    sim = LearnedSimulator(cfg["model"], cfg["train"].get("loss_on_elements", True))
    check_compatible(sim, state["model"], str(path))
    sim.load_state_dict(state["model"])
    sim.eval()
    return sim, cfg


def evaluate_run(run, data, split="test", which="best", num_steps=None, limit=None, items=None) -> dict:
    """Rollout metrics of ``run``'s checkpoint on ``split`` (or on explicit ``items``)."""
    sim, cfg = load_run(Path(run), which)
    ds = TrajectoryDataset(data, split, ratios_of(cfg["model"]), cfg["data"]["contact_radius"], items=items)
    per = []
    for k in range(len(ds.items) if limit is None else min(limit, len(ds.items))):
        r = evaluate_trajectory(sim, ds.trajectory(k), ds.topology(k), cfg["data"]["contact_radius"], num_steps)
        r["trajectory"] = list(ds.items[k])
        per.append(r)
    keys = [k for k in per[0] if k != "trajectory"]
    return {"run": str(run), "split": split, "checkpoint": which, "num_trajectories": len(per),
            "summary": {k: mean_std(p[k] for p in per) for k in keys}, "per_trajectory": per}
