"""The layout of the heterogeneous graph's features: the one place that says which column holds
what (section 3.2, appendix B.4, plus MeshGraphNets' prescribed motion of kinematic nodes).

Written by :class:`sgunet.graph.builder.GraphBuilder` (any device), read by the models' encoder
(widths, :func:`feature_sizes`) and by the simulator (the columns it derives or hides).

  mesh node     one-hot(node type, 4) | x^t - x^0 | (x^{t+1} - x^t if kinematic else 0)
  element node  lam | mu | x^t - x^0
  every edge    x_ij^0 | |x_ij^0| | x_ij^t | |x_ij^t|,  x_ij = x_src - x_tgt
With a previous state x^{t-1} (models with ``history``, beyond the paper) mesh and element nodes
also get the last step's motion x^t - x^{t-1}: in a quasi-static load path the next step is close to
the last one, which a single state cannot show. Derived edge columns (beyond the paper), appended
in this order when a model asks for them: :func:`edge_strain`, :func:`edge_lookahead`.
Targets: Delta x = x^{t+1} - x^t of mesh and element nodes.
"""
from __future__ import annotations

import torch

from ..mesh import CLAMPED, NUM_NODE_TYPES, OBSTACLE
from .batch import GraphBatch
from .records import EDGE_SETS

KINEMATIC_TYPES = (OBSTACLE, CLAMPED)


def feature_sizes(dim: int, history: bool = False, edge_strain: bool = False, edge_lookahead: bool = False) -> dict:
    """Raw feature widths for a d-dimensional mesh: ``mesh``, ``elem``, ``edge`` and ``out`` (the
    target's). ``history`` adds the last step's motion (d columns) to mesh and element nodes,
    ``edge_strain`` and ``edge_lookahead`` d + 1 columns each to every edge set."""
    extra = dim if history else 0
    derived = (dim + 1) * (int(edge_strain) + int(edge_lookahead))
    return {"mesh": NUM_NODE_TYPES + 2 * dim + extra, "elem": 2 + dim + extra, "edge": 2 * dim + 2 + derived, "out": dim}


def displacement_columns(dim: int) -> dict[str, slice]:
    """Columns of x^t - x^0 in the mesh- and element-node features (for models that leave them out)."""
    return {"x_mesh": slice(NUM_NODE_TYPES, NUM_NODE_TYPES + dim), "x_elem": slice(2, 2 + dim)}


def history_columns(dim: int) -> dict[str, slice]:
    """Columns of the last step's motion x^t - x^{t-1} in the mesh- and element-node features of
    models with ``history`` (their last d columns)."""
    return {"x_mesh": slice(NUM_NODE_TYPES + 2 * dim, NUM_NODE_TYPES + 3 * dim), "x_elem": slice(2 + dim, 2 + 2 * dim)}


def motion_columns(dim: int) -> slice:
    """Columns of the prescribed motion x^{t+1} - x^t (0 at normal nodes) in the mesh-node features."""
    return slice(NUM_NODE_TYPES + dim, NUM_NODE_TYPES + 2 * dim)


def edge_strain(features: torch.Tensor, dim: int) -> torch.Tensor:
    """x_ij^t - x_ij^0 | |x_ij^t| - |x_ij^0| [E, d+1] from edge features [E, 2d+2] (NumPy or
    torch): how much each edge has stretched and turned, the local deformation that the two
    positions alone show only as a small difference of large numbers."""
    return features[:, dim + 1:] - features[:, :dim + 1]


def edge_lookahead(batch: GraphBatch, dim: int) -> dict[str, torch.Tensor]:
    """Per edge set, x~_ij | |x~_ij| [E_s, d+1] (float32): the edge vector once the kinematic nodes
    have made their prescribed step and the others have not moved yet, read from a batch's features
    (x_ij^t and the mesh nodes' motion columns; an element node moves with the mean of its
    vertices). On a contact edge it is how close the obstacle comes to a plate element if the plate
    does not give way, the load of the step, which x_ij^t and the motion at the obstacle's mesh
    nodes show only some hops apart."""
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


def edge_inputs(batch: GraphBatch, dim: int, strain: bool, lookahead: bool) -> dict[str, torch.Tensor] | None:
    """Each edge set's model inputs [E_s, F]: its features with the derived columns a model asks
    for appended (in :func:`feature_sizes`' order); None when it asks for none."""
    derived = []
    if strain:
        derived.append({k: edge_strain(es.features, dim) for k, es in batch.edge_sets.items()})
    if lookahead:
        derived.append(edge_lookahead(batch, dim))
    if not derived:
        return None
    return {k: torch.cat([es.features, *(d[k] for d in derived)], dim=1) for k, es in batch.edge_sets.items()}
