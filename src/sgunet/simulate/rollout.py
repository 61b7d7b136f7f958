"""Autoregressive rollout: kinematic (obstacle and clamped) nodes are set from the data each step."""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch

from ..graph.builder import GraphBuilder
from ..graph.hetero import MeshTopology, StaticGraph
from ..mesh import OBSTACLE, cell_edges
from .metrics import baseline_rmse, ratio, rollout_rmse, step_errors, strain_scores

if TYPE_CHECKING:
    from .simulator import LearnedSimulator


class SimulationCase(NamedTuple):
    """One trajectory to roll out: its stored arrays (``world_pos`` [T, N, d], ``mesh_pos``,
    ``node_type``, ...) and its static graph."""

    trajectory: dict
    graph: StaticGraph


@torch.no_grad()
def learned_step(simulator: LearnedSimulator | None, builder: GraphBuilder, x: torch.Tensor, x_next: torch.Tensor,
                 previous: torch.Tensor | None = None, active: torch.Tensor | None = None,
                 predict_delta: Callable | None = None) -> torch.Tensor:
    """One learned step of every graph of ``builder`` (one batch).

    Args:
        x [N, d]: positions x^t; x_next [N, d]: the data's x^{t+1}, read only at kinematic nodes
        (prescribed motion); previous [N, d]: x^{t-1}, for models with history (float64, on the
        builder's device); active [N] bool: nodes that move (others keep x^t: a trajectory that
        has ended); predict_delta: ``f(batch) -> Delta x [N, d]`` instead of the simulator.
    Returns:
        x^{t+1} [N, d]: x^t + the predicted Delta x, kinematic nodes set from ``x_next``.
    """
    if simulator is not None and simulator.history and previous is None:
        raise ValueError("a simulator with model.history needs the previous states x^{t-1}")
    batch = builder.batch(x, x_next, previous)
    delta = predict_delta(batch) if predict_delta is not None else simulator.predict_delta(batch)
    y = advanced(builder, x, x_next, delta)
    return y if active is None else torch.where(active[:, None], y, x)


def advanced(builder: GraphBuilder, x: torch.Tensor, x_next: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
    """x^{t+1} [N, d] float64: x^t + the predicted ``delta`` [N, d] at normal nodes, ``x_next`` (the
    prescribed motion) at kinematic ones."""
    return torch.where(builder.kinematic[:, None], x_next, x + delta.to(x.device, torch.float64))


@torch.no_grad()
def rollout_many(simulator: LearnedSimulator | None, cases: list[SimulationCase], num_steps: int | None = None,
                 predict_delta: Callable | None = None) -> tuple[list[np.ndarray], float]:
    """Roll several trajectories out together, one batch per step (each until its own end).

    The graphs' static part is built once (:class:`~sgunet.graph.builder.GraphBuilder`) and
    the positions stay on the simulator's device; per step only the features, contact edges and
    pooled levels are rebuilt there. A trajectory that has ended stays frozen in the batch.
    Returns the predicted positions [T_g, N_g, d] of each and the wall time per step of the batch (s;
    the static part's set-up, once per trajectory, not counted).
    ``predict_delta(batch)`` overrides the
    simulator (used to check the evaluator with the true Delta x; without a simulator its batches
    hold the history columns)."""
    if predict_delta is None:
        simulator.eval()
    device = simulator.device if simulator is not None else torch.device("cpu")
    history = simulator.history if simulator is not None else True  # predict_delta alone: give it everything
    trajs = [c.trajectory for c in cases]
    lengths = [len(t["world_pos"]) - 1 if num_steps is None else min(num_steps, len(t["world_pos"]) - 1) for t in trajs]
    graph = GraphBuilder([c.graph for c in cases], device)
    worlds = [torch.from_numpy(t["world_pos"].astype(np.float64)) for t in trajs]
    node_steps = torch.cat([torch.full((n,), length) for n, length in zip(graph.num_mesh, lengths)]).to(device)

    def world_at(t: int) -> torch.Tensor:  # the data's positions at step t, the last ones past an end
        return torch.cat([w[min(t, len(w) - 1)] for w in worlds]).to(device, non_blocking=True)

    x = world_at(0)
    frames, previous = [x], x
    t0 = time.perf_counter()
    for t in range(max(lengths)):
        y = learned_step(simulator, graph, x, world_at(t + 1), previous if history else None,
                         node_steps > t, predict_delta)  # each node's trajectory, until its end
        frames.append(y)
        previous, x = x, y
    stacked = torch.stack(frames).cpu().numpy()  # waits for the device
    wall = (time.perf_counter() - t0) / max(max(lengths), 1)
    bounds = np.concatenate([[0], np.cumsum(graph.num_mesh)])
    return [stacked[: n + 1, lo:hi] for n, lo, hi in zip(lengths, bounds[:-1], bounds[1:])], wall


def rollout(simulator: LearnedSimulator | None, case: SimulationCase, num_steps: int | None = None,
            predict_delta: Callable | None = None) -> tuple[np.ndarray, float]:
    """Predicted positions [T, N, d] of one trajectory and the wall time per step (s)."""
    (pred,), wall = rollout_many(simulator, [case], num_steps, predict_delta)
    return pred, wall


def scored_nodes(topo: MeshTopology) -> np.ndarray:
    """Mesh nodes that count in the RMSE: all but rigid-obstacle nodes (whose motion is given)."""
    return topo.node_type != OBSTACLE


def scored_edges(topo: MeshTopology) -> np.ndarray:
    """Mesh edges [2, E] whose strain counts in the shape score: each cell edge once, both ends
    scored; the mesh's edges, not the graph's (a graph without clamped edges is scored on the same)."""
    edges = cell_edges(topo.cells).T
    keep = scored_nodes(topo)
    return edges[:, keep[edges[0]] & keep[edges[1]]]


PER_STEP_KEYS = ("rmse_per_step", "strain_per_step", "true_strain_per_step")  # series [T-1] of a scored rollout


def score_rollout(case: SimulationCase, pred: np.ndarray, wall: float, keep_prediction: bool = False) -> dict:
    """Scores of a rollout ``pred`` [T, N, d] of ``case``: ``rmse_all``, ``rmse_<h>``, the same RMSE of
    the trivial predictors (``rest_rmse_all``, ``follow_rmse_all``) and the learned/trivial ratios
    (None where the trivial one is exact), the shape scores of :func:`~.metrics.strain_scores`
    (with their series per step), the RMSE per step (``rmse_per_step`` [T-1]), timings; ``prediction`` if ``keep_prediction``."""
    traj = case.trajectory
    truth = traj["world_pos"][: len(pred)].astype(np.float64)
    mask = scored_nodes(case.graph.topology)
    out = rollout_rmse(pred, truth, mask)
    out.update(baseline_rmse(traj, mask, len(pred)))
    out["rmse_vs_rest"] = ratio(out["rmse_all"], out["rest_rmse_all"])
    out["rmse_vs_follow"] = ratio(out["rmse_all"], out["follow_rmse_all"])
    out.update(strain_scores(pred, truth, case.graph.rest, scored_edges(case.graph.topology)))
    out["rollout_s_per_step"] = wall
    fea = traj.get("attrs", {}).get("wall_time")
    if fea:
        out["fea_s_per_step"] = float(fea) / (len(traj["world_pos"]) - 1)
        out["speedup_vs_fea"] = out["fea_s_per_step"] / wall
    out["rmse_per_step"] = np.sqrt(step_errors(pred, truth, mask)).tolist()
    if keep_prediction:
        out["prediction"] = pred
    return out
