"""The paper's heterogeneous graph of a mesh (section 3.2, appendix B.4): its static part, built
once per mesh in pure NumPy, and the layout of its time-dependent features (written by
:class:`sgunet.graph.builder.GraphBuilder`, on any device).

Node sets: mesh nodes V^M (vertices) and element nodes V^E (cells, at the mean of their vertices).
Edge sets (rows: source, target): ``mm`` (cell edges, both directions), ``ee`` (cells sharing a
facet, both directions), ``me`` (vertex -> its cells), ``em`` (cell -> its vertices) and ``contact``
(element nodes of different bodies closer than a radius, both directions; time dependent).

Features at time t (appendix B.4, plus MeshGraphNets' prescribed motion of kinematic nodes):
  mesh node     one-hot(node type, 4) | x^t - x^0 | (x^{t+1} - x^t if kinematic else 0)
  element node  lam | mu | x^t - x^0
  every edge    x_ij^0 | |x_ij^0| | x_ij^t | |x_ij^t|,  x_ij = x_src - x_tgt
With a previous state x^{t-1} (models with ``history``, beyond the paper) mesh and element nodes
also get the last step's motion x^t - x^{t-1}: in a quasi-static load path the next step is close to
the last one, which a single state cannot show.
Targets: Delta x = x^{t+1} - x^t of mesh and element nodes.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..mesh import CLAMPED, OBSTACLE, MeshError, cell_adjacency, cell_edges, validate_mesh
from .pooling import build_hierarchy

NUM_NODE_TYPES = 4  # MeshGraphNets codes used here: 0 normal, 1 obstacle/actuator, 3 clamped
KINEMATIC_TYPES = (OBSTACLE, CLAMPED)


def displacement_columns(dim: int) -> dict[str, slice]:
    """Columns of x^t - x^0 in the mesh- and element-node features (for models that leave them out)."""
    return {"x_mesh": slice(NUM_NODE_TYPES, NUM_NODE_TYPES + dim), "x_elem": slice(2, 2 + dim)}


def motion_columns(dim: int) -> slice:
    """Columns of the prescribed motion x^{t+1} - x^t (0 at normal nodes) in the mesh-node features."""
    return slice(NUM_NODE_TYPES + dim, NUM_NODE_TYPES + 2 * dim)


def _both_directions(pairs: np.ndarray) -> np.ndarray:
    return np.concatenate([pairs.T, pairs[:, ::-1].T], axis=1).astype(np.int64)


@dataclass
class MeshTopology:
    """Everything about a mesh that does not change in time; built once per trajectory."""

    cells: np.ndarray  # [C, d+1]
    node_type: np.ndarray  # [N]
    body: np.ndarray  # [C]
    lame: np.ndarray  # [C, 2]
    mm: np.ndarray  # [2, E_mm]
    ee: np.ndarray  # [2, E_ee]
    me: np.ndarray  # [2, E_me]
    hierarchy: list = field(default_factory=list)  # DFS cluster vector per pooling stage

    @property
    def num_mesh(self) -> int:
        """Number of mesh nodes N."""
        return len(self.node_type)

    @property
    def num_elem(self) -> int:
        """Number of element nodes C (cells)."""
        return len(self.cells)


def build_topology(mesh_pos: np.ndarray, cells: np.ndarray, node_type: np.ndarray, body: np.ndarray | None = None,
                   lame: np.ndarray | None = None, ratios: Sequence[int] = (), source: str | None = None,
                   checked: bool = False) -> MeshTopology:
    """Validate a mesh and build its static edge sets and DFS pooling hierarchy.

    Args:
        mesh_pos: rest positions [N, d]; cells [C, d+1]; node_type [N] (MGN codes).
        body: material/body id per cell [C] (default 0); lame: (lam, mu) per cell [C, 2] (default 0).
        ratios: pooling ratio of each GUnet stage; clusters never mix bodies.
        checked: the mesh was validated already (a stored trajectory: ``storage.validate_trajectory``).
    """
    if checked:
        points, cells = np.asarray(mesh_pos, np.float64), np.asarray(cells, np.int64)
    else:
        points, cells = validate_mesh(mesh_pos, cells, source)
    n, c = len(points), len(cells)
    node_type = np.asarray(node_type, np.int64)
    if node_type.shape != (n,):
        raise MeshError(f"{source or 'mesh'}: field 'node_type' must have shape [{n}], got {node_type.shape}")
    if node_type.min() < 0 or node_type.max() >= NUM_NODE_TYPES:
        raise MeshError(f"{source or 'mesh'}: field 'node_type' has codes outside 0..{NUM_NODE_TYPES - 1}")
    body = np.zeros(c, np.int64) if body is None else np.asarray(body, np.int64)
    lame = np.zeros((c, 2), np.float32) if lame is None else np.asarray(lame, np.float32)
    if body.shape != (c,) or lame.shape != (c, 2):
        raise MeshError(f"{source or 'mesh'}: fields 'body' [C] / 'lame' [C, 2] do not match {c} cells")
    k = cells.shape[1]
    me = np.stack([cells.ravel(), np.repeat(np.arange(c), k)]).astype(np.int64)
    ee = _both_directions(cell_adjacency(cells))
    mm = _both_directions(cell_edges(cells))
    hierarchy = build_hierarchy(ee, c, ratios, body) if len(ratios) else []
    return MeshTopology(cells=cells, node_type=node_type, body=body, lame=lame, mm=mm, ee=ee, me=me,
                        hierarchy=hierarchy)


def near_box(points: np.ndarray, other: np.ndarray, radius: float) -> np.ndarray:
    """Mask [P] of ``points`` [P, d] inside the bounding box of ``other`` [Q, d] grown by ``radius``:
    the only candidates for a pair closer than the radius."""
    return ((points >= other.min(0) - radius) & (points <= other.max(0) + radius)).all(1)


def candidate_sets(elem_pos: Any, members: list, radius: float, inside: Callable = near_box) -> Iterator[tuple[Any, Any]]:
    """Per pair of bodies a < b (``members``: each body's element indices), the elements of each
    inside the other's bounding box grown by ``radius``, the only ones that can be that close:
    yields ``(ia, ib)``, pairs with no candidate left out. NumPy arrays, or torch tensors with the
    torch ``inside``."""
    for a in range(len(members)):
        for b in range(a + 1, len(members)):
            ia = members[a][inside(elem_pos[members[a]], elem_pos[members[b]], radius)]
            if len(ia):
                yield ia, members[b][inside(elem_pos[members[b]], elem_pos[ia], radius)]


def contact_edges(elem_pos: np.ndarray, body: np.ndarray, radius: float) -> np.ndarray:
    """Element pairs of different bodies at most ``radius`` apart, both directions [2, E] (pairs sorted).

    Only the :func:`candidate_sets` are searched (a plate has few elements near its actuator), with
    two KD-trees per pair of bodies: the cost follows the elements near another body, not the mesh."""
    bodies = np.unique(body)
    if radius <= 0 or len(bodies) < 2:
        return np.zeros((2, 0), np.int64)
    found = []
    for ia, ib in candidate_sets(elem_pos, [np.flatnonzero(body == b) for b in bodies], radius):
        near = cKDTree(elem_pos[ia]).sparse_distance_matrix(cKDTree(elem_pos[ib]), radius, output_type="ndarray")
        found.append(np.stack([ia[near["i"]], ib[near["j"]]], axis=1))
    pairs = np.sort(np.concatenate(found), axis=1) if found else np.zeros((0, 2), np.int64)
    if not len(pairs):
        return np.zeros((2, 0), np.int64)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return _both_directions(pairs)


def edge_strain(features: "np.ndarray | torch.Tensor", dim: int) -> "np.ndarray | torch.Tensor":
    """x_ij^t - x_ij^0 | |x_ij^t| - |x_ij^0| [E, d+1] from edge features laid out as by
    ``GraphBuilder.batch`` (NumPy or torch): how much each edge has stretched and turned, the local
    deformation that the two positions alone show only as a small difference of large numbers."""
    return features[:, dim + 1:] - features[:, :dim + 1]
