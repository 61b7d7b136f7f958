"""The first version's Graph-Net block (commit feddb18) and rollout loop, for benchmarks that
measure the first version's path against today's in one run. The block gathered node
projections to edges by advanced indexing, ``x[index]``, whose backward is ``index_put_``; today's
block uses ``index_select``, whose backward is ``index_add_`` (same numbers, see
``tests/test_models.py``). The loop built every step's whole graph on the host in NumPy
(``advance``: ``build_sample`` + ``collate``, then a copy to the device); today's rollout builds
the static part once and each step's batch on the device (``graph/rollout_graph.py``; same
numbers, see ``tests/test_accuracy.py``)."""
import contextlib

import numpy as np
import torch
from torch import nn

from sgunet.models.layers import GraphNetBlock, scatter_sum
from sgunet.train.rollout import advance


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


def first_version_rollout(sim, traj: dict, topo, radius: float, steps: int) -> np.ndarray:
    """The first ``steps`` steps of a rollout the first version's way: the whole graph of every
    step built on the host (positions [steps + 1, N, d])."""
    world, mesh_pos = traj["world_pos"].astype(np.float64), traj["mesh_pos"].astype(np.float64)
    frames = [world[0]]
    for t in range(steps):
        (x,) = advance(sim, [topo], [mesh_pos], [frames[-1]], [world[t + 1]], radius)
        frames.append(x)
    return np.stack(frames)
