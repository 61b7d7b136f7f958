"""The first version's Graph-Net block (commit feddb18) and rollout loop, for benchmarks that
measure the first version's path against today's in one run. The block gathered node
projections to edges by advanced indexing, ``x[index]``, whose backward is ``index_put_``; today's
block uses ``index_select``, whose backward is ``index_add_`` (same numbers, see
``tests/test_models.py``). The loop built every step's whole graph on the host in NumPy
(``first_version_batch``, kept here as it was, then a copy to the device); today's rollout builds
the static part once and each step's batch on the device (``graph/builder.py``; the same batch,
which ``rollout_vs_fea.py`` checks on every graph it times)."""
import contextlib

import numpy as np
import torch
from torch import nn

from sgunet.graph.batch import GraphBatch
from sgunet.graph.contact import contact_edges
from sgunet.graph.features import KINEMATIC_TYPES, NUM_NODE_TYPES
from sgunet.graph.pooling import coarsen_edges
from sgunet.graph.records import EDGE_SETS, EdgeSet, PooledLevel
from sgunet.models.layers import GraphNetBlock, scatter_sum


def _first_version_forward(self, x_src, x_tgt, edge_index, e):
    lat = self.latent
    first = self.edge_mlp.linears[0]
    w = first.weight
    h = (nn.functional.linear(x_src, w[:, :lat])[edge_index[0]]
         + nn.functional.linear(x_tgt, w[:, lat:2 * lat])[edge_index[1]]
         + nn.functional.linear(e, w[:, 2 * lat:], first.bias))
    e = e + self.edge_mlp.forward_after_first(h)
    agg = scatter_sum(e, edge_index[1], x_tgt.shape[0])
    x_tgt = x_tgt + self.node_mlp(torch.cat([x_tgt, agg], dim=1))
    return x_tgt, e


@contextlib.contextmanager
def first_version_blocks():
    """Within the block, every ``GraphNetBlock`` runs the first version's forward."""
    today = GraphNetBlock.forward
    GraphNetBlock.forward = _first_version_forward
    try:
        yield
    finally:
        GraphNetBlock.forward = today


def _relative(edges, src, tgt):
    rel = src[edges[0]] - tgt[edges[1]]
    return np.concatenate([rel, np.sqrt(np.einsum("ij,ij->i", rel, rel))[:, None]], axis=1).astype(np.float32)


def first_version_batch(topo, mesh_pos: np.ndarray, x_t: np.ndarray, x_next: np.ndarray, radius: float) -> GraphBatch:
    """The first version's graph of one step of one mesh, built whole on the host in NumPy."""
    kinematic = np.isin(topo.node_type, KINEMATIC_TYPES)
    e_t, e_0, e_next = (x[topo.cells].mean(axis=1) for x in (x_t, mesh_pos, x_next))
    contact = contact_edges(e_t, topo.body, radius)
    pos = {"mm": (x_t, x_t, mesh_pos, mesh_pos), "ee": (e_t, e_t, e_0, e_0), "contact": (e_t, e_t, e_0, e_0),
           "me": (x_t, e_t, mesh_pos, e_0), "em": (e_t, x_t, e_0, mesh_pos)}
    index = {"mm": topo.mm, "ee": topo.ee, "contact": contact, "me": topo.me, "em": topo.me[::-1].copy()}
    edge_sets = {k: EdgeSet(torch.from_numpy(index[k]), torch.from_numpy(np.concatenate(
        [_relative(index[k], p[2], p[3]), _relative(index[k], p[0], p[1])], axis=1))) for k, p in pos.items()}
    levels, edges = [], np.concatenate([topo.ee, contact], axis=1)
    for clusters in topo.hierarchy:
        coarse, edge_map = coarsen_edges(edges, clusters)
        levels.append(PooledLevel(torch.from_numpy(clusters), int(clusters.max()) + 1, torch.from_numpy(edge_map),
                                  torch.from_numpy(coarse)))
        edges = coarse
    x_mesh = np.concatenate([np.eye(NUM_NODE_TYPES)[topo.node_type], x_t - mesh_pos,
                             np.where(kinematic[:, None], x_next - x_t, 0.0)], axis=1)
    return GraphBatch(
        x_mesh=torch.from_numpy(x_mesh.astype(np.float32)),
        x_elem=torch.from_numpy(np.concatenate([topo.lame, e_t - e_0], axis=1).astype(np.float32)),
        edge_sets={k: edge_sets[k] for k in EDGE_SETS}, levels=levels,
        target_mesh=torch.from_numpy((x_next - x_t).astype(np.float32)),
        target_elem=torch.from_numpy((e_next - e_t).astype(np.float32)),
        mask_mesh=torch.from_numpy(~kinematic), mask_elem=torch.from_numpy(~kinematic[topo.cells].all(axis=1)),
        num_graphs=1)


@torch.no_grad()
def first_version_rollout(sim, traj: dict, topo, radius: float, steps: int) -> np.ndarray:
    """The first ``steps`` steps of a rollout the first version's way: the whole graph of every
    step built on the host, then copied to the model's device (positions [steps + 1, N, d])."""
    world, mesh_pos = traj["world_pos"].astype(np.float64), traj["mesh_pos"].astype(np.float64)
    kinematic = np.isin(topo.node_type, KINEMATIC_TYPES)
    frames = [world[0]]
    for t in range(steps):
        delta = sim.predict_delta(first_version_batch(topo, mesh_pos, frames[-1], world[t + 1], radius).to(sim.device))
        frames.append(np.where(kinematic[:, None], world[t + 1], frames[-1] + delta.cpu().numpy().astype(np.float64)))
    return np.stack(frames)
