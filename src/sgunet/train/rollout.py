"""Autoregressive rollout: kinematic (obstacle and clamped) nodes are set from the data each step."""
from __future__ import annotations

import time

import numpy as np
import torch

from ..graph.batch import collate
from ..graph.hetero import KINEMATIC_TYPES, build_sample
from .metrics import rollout_rmse


@torch.no_grad()
def rollout(simulator, traj: dict, topo, contact_radius: float, num_steps: int | None = None,
            predict_delta=None) -> tuple[np.ndarray, float]:
    """Returns predicted positions [T, N, d] and wall time per step (s).

    ``predict_delta(batch, t)`` overrides the simulator (used to check the evaluator with the true
    Delta x)."""
    simulator.eval()
    world = traj["world_pos"].astype(np.float64)
    mesh_pos = traj["mesh_pos"].astype(np.float64)
    steps = len(world) - 1 if num_steps is None else min(num_steps, len(world) - 1)
    kinematic = np.isin(topo.node_type, KINEMATIC_TYPES)
    x = world[0].copy()
    frames = [x.copy()]
    t0 = time.perf_counter()
    for t in range(steps):
        batch = collate([build_sample(topo, mesh_pos, x, world[t + 1], contact_radius)])
        delta = (predict_delta(batch, t) if predict_delta is not None else simulator.predict_delta(batch)).numpy()
        x = x + delta
        x[kinematic] = world[t + 1][kinematic]
        frames.append(x.copy())
    wall = (time.perf_counter() - t0) / max(steps, 1)
    return np.stack(frames), wall


def scored_nodes(topo) -> np.ndarray:
    """Mesh nodes that count in the RMSE: all but rigid-obstacle nodes (whose motion is given)."""
    return topo.node_type != 1


def evaluate_trajectory(simulator, traj, topo, contact_radius, num_steps=None) -> dict:
    pred, wall = rollout(simulator, traj, topo, contact_radius, num_steps)
    truth = traj["world_pos"][: len(pred)].astype(np.float64)
    out = rollout_rmse(pred, truth, scored_nodes(topo))
    out["rollout_s_per_step"] = wall
    fea = traj.get("attrs", {}).get("wall_time")
    if fea:
        out["fea_s_per_step"] = float(fea) / (len(traj["world_pos"]) - 1)
        out["speedup_vs_fea"] = out["fea_s_per_step"] / wall
    return out
