"""Autoregressive rollout: kinematic (obstacle and clamped) nodes are set from the data each step."""
from __future__ import annotations

import time

import numpy as np
import torch

from ..graph.batch import collate
from ..graph.hetero import KINEMATIC_TYPES, OBSTACLE, MeshTopology, build_sample
from .metrics import baseline_rmse, rollout_rmse, step_errors


@torch.no_grad()
def advance(simulator, topos: list[MeshTopology], mesh_positions: list[np.ndarray], states: list[np.ndarray],
            next_worlds: list[np.ndarray], contact_radius, predict_delta=None) -> list[np.ndarray]:
    """One learned step of several graphs at once (one batch).

    Args:
        topos, mesh_positions [N_g, d]: the graphs; states [N_g, d]: positions x^t;
        next_worlds [N_g, d]: the data's x^{t+1}, read only at kinematic nodes (prescribed motion).
        contact_radius: one radius for all graphs or one per graph.
        predict_delta: ``f(batch) -> Delta x [sum N_g, d]`` instead of the simulator (tests).
    Returns:
        x^{t+1} per graph [N_g, d], with kinematic nodes set from ``next_worlds``.
    """
    radii = contact_radius if np.ndim(contact_radius) else [contact_radius] * len(topos)
    batch = collate([build_sample(tp, mp, x, xn, r)
                     for tp, mp, x, xn, r in zip(topos, mesh_positions, states, next_worlds, radii)])
    if predict_delta is not None:
        delta = predict_delta(batch)
    else:
        delta = simulator.predict_delta(batch.to(simulator.device))
    out = []
    for tp, x, xn, d in zip(topos, states, next_worlds, torch.split(delta, [t.num_mesh for t in topos])):
        y = x + d.detach().cpu().numpy().astype(np.float64)
        kinematic = np.isin(tp.node_type, KINEMATIC_TYPES)
        y[kinematic] = xn[kinematic]
        out.append(y)
    return out


@torch.no_grad()
def rollout(simulator, traj: dict, topo, contact_radius: float, num_steps: int | None = None,
            predict_delta=None) -> tuple[np.ndarray, float]:
    """Returns predicted positions [T, N, d] and wall time per step (s).

    ``predict_delta(batch)`` overrides the simulator (used to check the evaluator with the true
    Delta x)."""
    simulator.eval()
    world = traj["world_pos"].astype(np.float64)
    mesh_pos = traj["mesh_pos"].astype(np.float64)
    steps = len(world) - 1 if num_steps is None else min(num_steps, len(world) - 1)
    x = world[0].copy()
    frames = [x.copy()]
    t0 = time.perf_counter()
    for t in range(steps):
        (x,) = advance(simulator, [topo], [mesh_pos], [x], [world[t + 1]], contact_radius, predict_delta)
        frames.append(x.copy())
    wall = (time.perf_counter() - t0) / max(steps, 1)
    return np.stack(frames), wall


def scored_nodes(topo) -> np.ndarray:
    """Mesh nodes that count in the RMSE: all but rigid-obstacle nodes (whose motion is given)."""
    return topo.node_type != OBSTACLE


def evaluate_trajectory(simulator, traj, topo, contact_radius, num_steps=None, keep_prediction: bool = False) -> dict:
    """Rollout scores of one trajectory: ``rmse_all``, ``rmse_<h>``, the same RMSE of the trivial
    predictors (``rest_rmse_all``, ``follow_rmse_all``) and the learned/rest ratio, the RMSE per
    step (``rmse_per_step`` [T-1]), timings; ``prediction`` [T, N, d] if ``keep_prediction``."""
    pred, wall = rollout(simulator, traj, topo, contact_radius, num_steps)
    truth = traj["world_pos"][: len(pred)].astype(np.float64)
    mask = scored_nodes(topo)
    out = rollout_rmse(pred, truth, mask)
    out.update(baseline_rmse(traj, mask, len(pred)))
    out["rmse_vs_rest"] = out["rmse_all"] / max(out["rest_rmse_all"], 1e-30)
    out["rmse_vs_follow"] = out["rmse_all"] / max(out["follow_rmse_all"], 1e-30)
    out["rollout_s_per_step"] = wall
    fea = traj.get("attrs", {}).get("wall_time")
    if fea:
        out["fea_s_per_step"] = float(fea) / (len(traj["world_pos"]) - 1)
        out["speedup_vs_fea"] = out["fea_s_per_step"] / wall
    out["rmse_per_step"] = np.sqrt(step_errors(pred, truth, mask)).tolist()
    if keep_prediction:
        out["prediction"] = pred
    return out
