"""The graph of a time step, built in torch on any device: the static part of K meshes once, each
step's batch from positions that stay on that device. The one writer of the feature layout of
:mod:`sgunet.graph.features` (training batches, validation, rollouts and benchmarks all use it).

Per step only what depends on the positions is computed: element positions, node and edge
features, contact edges and the pooled levels' coarse edges. On a GPU a rollout so never leaves
the card between steps. Contact search: :mod:`sgunet.graph.contact` (KD-trees on a CPU, blocked exact
distances elsewhere).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from .batch import GraphBatch
from .contact import contact_edges, contact_edges_torch
from .features import KINEMATIC_TYPES, NUM_NODE_TYPES
from .hetero import StaticGraph
from .records import EDGE_SETS, EdgeSet, PooledLevel

# the static edge sets' (source, target) node sets; contact edges are found every step
STATIC_EDGE_SETS = {"mm": ("mesh", "mesh"), "ee": ("elem", "elem"), "me": ("mesh", "elem"), "em": ("elem", "mesh")}


def relative(index: torch.Tensor, src: torch.Tensor, tgt: torch.Tensor) -> torch.Tensor:
    """x_ij | |x_ij| with x_ij = x_src - x_tgt [E, d+1] float32, for edges ``index`` [2, E]."""
    rel = src.index_select(0, index[0]) - tgt.index_select(0, index[1])
    squares = rel[:, 0] * rel[:, 0]
    for i in range(1, rel.shape[1]):  # column by column: a reduction over 2-3 columns is slow on a CPU
        squares = squares + rel[:, i] * rel[:, i]
    return torch.cat([rel, squares.sqrt()[:, None]], dim=1).float()


def element_positions(x: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
    """Element-node positions [C, d]: the mean of each cell's vertices x [N, d], one vertex column
    at a time (a gather of all columns at once is slower on a CPU)."""
    total = x.index_select(0, cells[:, 0])
    for i in range(1, cells.shape[1]):
        total = total + x.index_select(0, cells[:, i])
    return total / cells.shape[1]


def coarsen_edges_torch(edge_index: torch.Tensor, clusters: torch.Tensor, num_coarse: int) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`~sgunet.graph.pooling.coarsen_edges` in torch: (coarse edges [2, E'] sorted by
    (source, target), edge_map [E] with -1 for an edge inside one cluster)."""
    cs, ct = clusters[edge_index[0]], clusters[edge_index[1]]
    inter = cs != ct
    unique, inverse = torch.unique(cs[inter] * num_coarse + ct[inter], sorted=True, return_inverse=True)
    edge_map = torch.full((edge_index.shape[1],), -1, dtype=torch.int64, device=edge_index.device)
    edge_map[inter] = inverse
    return torch.stack([unique // num_coarse, unique % num_coarse]), edge_map


class GraphBuilder:
    """K meshes as one disconnected graph on ``device``, ready for :meth:`batch` at every step.

    Args:
        graphs: each mesh's static part, rest positions and contact radius; device: where batches are built.
    Node order: graph 0's nodes, then graph 1's, ...; edge sets, pooled clusters and coarse nodes
    are offset likewise (PyG's ``Batch``), so a batch runs through the models like one graph.
    """

    def __init__(self, graphs: Sequence[StaticGraph], device: str | torch.device = "cpu"):
        topos = [g.topology for g in graphs]
        self.device = torch.device(device)
        self.num_graphs = len(topos)
        self.num_mesh = [t.num_mesh for t in topos]
        self.num_elem = [t.num_elem for t in topos]
        mesh_off = np.concatenate([[0], np.cumsum(self.num_mesh)[:-1]])
        elem_off = np.concatenate([[0], np.cumsum(self.num_elem)[:-1]])
        self.elem_ranges = [(int(o), int(o + c)) for o, c in zip(elem_off, self.num_elem)]
        self.radii = [float(g.contact_radius) for g in graphs]

        def on(array, dtype=None):
            return torch.as_tensor(np.ascontiguousarray(array), dtype=dtype, device=self.device)

        node_type = np.concatenate([t.node_type for t in topos])
        kinematic = np.isin(node_type, KINEMATIC_TYPES)
        cells = np.concatenate([t.cells + o for t, o in zip(topos, mesh_off)])
        self.cells, self.kinematic = on(cells, torch.int64), on(kinematic)
        self.mask_mesh, self.mask_elem = on(~kinematic), on(~kinematic[cells].all(axis=1))
        self.onehot = on(np.eye(NUM_NODE_TYPES, dtype=np.float32)[node_type])
        self.lame = on(np.concatenate([t.lame for t in topos]), torch.float32)
        # contact search per graph: the KD-trees on a CPU, the torch search where the model runs otherwise
        self.search_on_host = self.device.type == "cpu"
        self.body = [t.body for t in topos]
        self.body_t = [on(t.body, torch.int64) for t in topos]
        self.mesh_pos = on(np.concatenate([g.rest for g in graphs]), torch.float64)
        self.elem_pos0 = element_positions(self.mesh_pos, self.cells)
        index = {
            "mm": np.concatenate([t.mm + o for t, o in zip(topos, mesh_off)], axis=1),
            "ee": np.concatenate([t.ee + o for t, o in zip(topos, elem_off)], axis=1),
            "me": np.concatenate([t.me + [[m], [e]] for t, m, e in zip(topos, mesh_off, elem_off)], axis=1),
        }
        index["em"] = index["me"][::-1]
        self.index = {k: on(v, torch.int64) for k, v in index.items()}
        rest0 = {"mesh": self.mesh_pos, "elem": self.elem_pos0}
        self.rest = {k: relative(self.index[k], rest0[s], rest0[t]) for k, (s, t) in STATIC_EDGE_SETS.items()}
        self.levels = []  # per stage: (clusters offset per graph, total coarse nodes)
        for stage in range(len(topos[0].hierarchy)):
            per = [t.hierarchy[stage] for t in topos]
            counts = np.array([int(c.max()) + 1 for c in per])
            offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
            self.levels.append((on(np.concatenate([c + o for c, o in zip(per, offsets)]), torch.int64),
                                int(counts.sum())))

    def contact(self, elem_pos: torch.Tensor) -> torch.Tensor:
        """Contact edges of every graph at element positions ``elem_pos`` [C, d], batch-indexed [2, E]."""
        parts = []
        elem_pos = elem_pos.detach()  # which pairs are in contact is a discrete choice: no gradient
        for g, (lo, hi) in enumerate(self.elem_ranges):
            if self.search_on_host:
                local = torch.from_numpy(contact_edges(elem_pos[lo:hi].numpy(), self.body[g], self.radii[g]))
            else:
                local = contact_edges_torch(elem_pos[lo:hi], self.body_t[g], self.radii[g])
            parts.append(local + lo)
        return torch.cat(parts, dim=1)

    def batch(self, x_t: torch.Tensor, x_next: torch.Tensor, x_prev: torch.Tensor | None = None) -> GraphBatch:
        """The step's batch (features laid out as in :mod:`sgunet.graph.features`): positions x^t,
        x^{t+1} (read at kinematic nodes and for the targets) and, for models with history,
        x^{t-1}; all [N, d] float64 on the device."""
        e_t, e_next = element_positions(x_t, self.cells), element_positions(x_next, self.cells)
        motion = torch.where(self.kinematic[:, None], x_next - x_t, 0.0)
        mesh_cols, elem_cols = [self.onehot, (x_t - self.mesh_pos).float(), motion.float()], \
            [self.lame, (e_t - self.elem_pos0).float()]
        if x_prev is not None:
            mesh_cols.append((x_t - x_prev).float())
            elem_cols.append((e_t - element_positions(x_prev, self.cells)).float())
        now = {"mesh": x_t, "elem": e_t}
        edge_sets = {k: EdgeSet(self.index[k], torch.cat([self.rest[k], relative(self.index[k], now[s], now[t])], dim=1))
                     for k, (s, t) in STATIC_EDGE_SETS.items()}
        contact = self.contact(e_t)
        edge_sets["contact"] = EdgeSet(contact, torch.cat([relative(contact, self.elem_pos0, self.elem_pos0),
                                                           relative(contact, e_t, e_t)], dim=1))
        # level 0 pools the element graph as the models see it: all E-E edges, then all contact edges
        levels, edges = [], torch.cat([self.index["ee"], contact], dim=1)
        for clusters, num_coarse in self.levels:
            coarse, edge_map = coarsen_edges_torch(edges, clusters, num_coarse)
            levels.append(PooledLevel(clusters, num_coarse, edge_map, coarse))
            edges = coarse
        return GraphBatch(
            x_mesh=torch.cat(mesh_cols, dim=1), x_elem=torch.cat(elem_cols, dim=1),
            edge_sets={k: edge_sets[k] for k in EDGE_SETS}, levels=levels,
            target_mesh=(x_next - x_t).float(), target_elem=(e_next - e_t).float(),
            mask_mesh=self.mask_mesh, mask_elem=self.mask_elem, num_graphs=self.num_graphs)


def stacked(arrays: Sequence[np.ndarray], device: str | torch.device = "cpu") -> torch.Tensor:
    """Per-graph positions [N_g, d] (NumPy) as the batch's [N, d] float64 tensor on ``device``."""
    return torch.from_numpy(np.concatenate(arrays).astype(np.float64)).to(device)


def build_batch(graphs: Sequence[StaticGraph], states: Sequence[np.ndarray], next_states: Sequence[np.ndarray],
                previous: Sequence[np.ndarray] | None = None, device: str | torch.device = "cpu") -> GraphBatch:
    """One step's batch of K graphs from NumPy positions (training batches; a rollout keeps its
    :class:`GraphBuilder` instead): states x^t, next_states x^{t+1} and, for models with history,
    previous x^{t-1}, each [N_g, d] per graph."""
    builder = GraphBuilder(graphs, device)
    return builder.batch(stacked(states, device), stacked(next_states, device),
                         None if previous is None else stacked(previous, device))
