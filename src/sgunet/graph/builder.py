"""The graph of a time step, built in torch on any device: the static part of K meshes once, each
step's batch from positions that stay on that device. The one writer of the feature layout of
:mod:`sgunet.graph.hetero` (training batches, validation, rollouts and benchmarks all use it).

Per step only what depends on the positions is computed: element positions, node and edge
features, contact edges and the pooled levels' coarse edges. On a GPU a rollout so never leaves
the card between steps. Contact search: :func:`~sgunet.graph.hetero.contact_edges` (KD-trees) on a
CPU, :func:`contact_edges_torch` (the same candidates, blocked exact distances) elsewhere.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from .batch import GraphBatch
from .hetero import KINEMATIC_TYPES, NUM_NODE_TYPES, MeshTopology, candidate_sets, contact_edges, motion_columns
from .records import EDGE_SETS, EdgeSet, PooledLevel

# candidate pairs per distance block of the contact search (float64: 128 MiB of distances)
CONTACT_BLOCK = 1 << 24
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


def _sorted_both_directions(pairs: torch.Tensor, num: int) -> torch.Tensor:
    """Pairs [P, 2] (i < j) sorted by (i, j), then both directions: [2, 2P] (as ``hetero``)."""
    pairs = pairs[torch.argsort(pairs[:, 0] * num + pairs[:, 1])]
    return torch.cat([pairs.T, pairs.flip(1).T], dim=1)


def _near_box(points: torch.Tensor, other: torch.Tensor, radius: float) -> torch.Tensor:
    """:func:`~sgunet.graph.hetero.near_box` in torch (tensors have ``amin``, not NumPy's ``min(0)``)."""
    return ((points >= other.amin(0) - radius) & (points <= other.amax(0) + radius)).all(1)


def contact_edges_torch(elem_pos: torch.Tensor, body: torch.Tensor, radius: float) -> torch.Tensor:
    """:func:`~sgunet.graph.hetero.contact_edges` on ``elem_pos``'s device [2, E]: the same
    candidate sets, then their exact distances (no matrix-product shortcut) in blocks."""
    bodies = torch.unique(body)
    empty = torch.zeros((2, 0), dtype=torch.int64, device=elem_pos.device)
    if radius <= 0 or len(bodies) < 2:
        return empty
    found = []
    for ia, ib in candidate_sets(elem_pos, [torch.nonzero(body == b).flatten() for b in bodies], radius, _near_box):
        pa, pb = elem_pos[ia], elem_pos[ib]
        rows = max(CONTACT_BLOCK // max(len(ib), 1), 1)
        for start in range(0, len(ia), rows):
            dist = torch.cdist(pa[start:start + rows], pb, compute_mode="donot_use_mm_for_euclid_dist")
            near = torch.nonzero(dist <= radius)
            found.append(torch.stack([ia[start + near[:, 0]], ib[near[:, 1]]], dim=1))
    if not found:
        return empty
    pairs = torch.sort(torch.cat(found), dim=1).values
    return _sorted_both_directions(pairs, len(elem_pos)) if len(pairs) else empty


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
        topos: each mesh's static part; mesh_positions [N_g, d]: their rest positions;
        contact_radii: each mesh's element-node contact radius; device: where batches are built.
    Node order: graph 0's nodes, then graph 1's, ...; edge sets, pooled clusters and coarse nodes
    are offset likewise (PyG's ``Batch``), so a batch runs through the models like one graph.
    """

    def __init__(self, topos: Sequence[MeshTopology], mesh_positions: Sequence[np.ndarray],
                 contact_radii: Sequence[float], device: str | torch.device = "cpu"):
        self.device = torch.device(device)
        self.num_graphs = len(topos)
        self.num_mesh = [t.num_mesh for t in topos]
        self.num_elem = [t.num_elem for t in topos]
        mesh_off = np.concatenate([[0], np.cumsum(self.num_mesh)[:-1]])
        elem_off = np.concatenate([[0], np.cumsum(self.num_elem)[:-1]])
        self.elem_ranges = [(int(o), int(o + c)) for o, c in zip(elem_off, self.num_elem)]
        self.radii = [float(r) for r in contact_radii]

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
        self.mesh_pos = on(np.concatenate(mesh_positions), torch.float64)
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
        """The step's batch (features laid out as in :mod:`sgunet.graph.hetero`): positions x^t,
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


def edge_lookahead(batch: GraphBatch, dim: int) -> dict[str, torch.Tensor]:
    """Per edge set, x~_ij | |x~_ij| [E_s, d+1] (float32): the edge vector once the kinematic nodes
    have made their prescribed step and the others have not moved yet, read from a batch's features
    (x_ij^t and the mesh nodes' motion columns; an element node moves with the mean of its
    vertices). On a contact edge it is how close the obstacle comes to a plate element if the plate
    does not give way, the load of the step, which x_ij^t and the motion at the obstacle's mesh
    nodes show only some hops apart (beyond the paper)."""
    motion = {"mesh": batch.x_mesh[:, motion_columns(dim)]}
    me = batch.edge_sets["me"].index
    moved = torch.zeros((batch.num_elem, dim), dtype=motion["mesh"].dtype, device=motion["mesh"].device)
    motion["elem"] = moved.index_add_(0, me[1], motion["mesh"].index_select(0, me[0])) / (dim + 1)  # d+1 vertices a cell
    out = {}
    for name, (src, tgt) in EDGE_SETS.items():
        es = batch.edge_sets[name]
        rel = (es.features[:, dim + 1:2 * dim + 1] + motion[src].index_select(0, es.index[0])
               - motion[tgt].index_select(0, es.index[1]))
        out[name] = torch.cat([rel, torch.linalg.vector_norm(rel, dim=1, keepdim=True)], dim=1)
    return out


def stacked(arrays: Sequence[np.ndarray], device: str | torch.device = "cpu") -> torch.Tensor:
    """Per-graph positions [N_g, d] (NumPy) as the batch's [N, d] float64 tensor on ``device``."""
    return torch.from_numpy(np.concatenate(arrays).astype(np.float64)).to(device)


def build_batch(topos: Sequence[MeshTopology], mesh_positions: Sequence[np.ndarray], states: Sequence[np.ndarray],
                next_states: Sequence[np.ndarray], contact_radii: Sequence[float],
                previous: Sequence[np.ndarray] | None = None, device: str | torch.device = "cpu") -> GraphBatch:
    """One step's batch of K graphs from NumPy positions (training batches; a rollout keeps its
    :class:`GraphBuilder` instead): states x^t, next_states x^{t+1} and, for models with history,
    previous x^{t-1}, each [N_g, d] per graph."""
    builder = GraphBuilder(topos, mesh_positions, contact_radii, device)
    return builder.batch(stacked(states, device), stacked(next_states, device),
                         None if previous is None else stacked(previous, device))
