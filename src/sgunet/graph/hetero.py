"""The paper's heterogeneous graph of a mesh (section 3.2, appendix B.4): its static part, built
once per mesh in pure NumPy.

Node sets: mesh nodes V^M (vertices) and element nodes V^E (cells, at the mean of their vertices).
Edge sets (rows: source, target): ``mm`` (cell edges, both directions), ``ee`` (cells sharing a
facet, both directions), ``me`` (vertex -> its cells), ``em`` (cell -> its vertices) and ``contact``
(element nodes of different bodies closer than a radius, both directions; time dependent).

The features of each time step and their layout: :mod:`sgunet.graph.features`; contact edges:
:mod:`sgunet.graph.contact`.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..mesh import CLAMPED, NUM_NODE_TYPES, MeshError, both_directions, cell_adjacency, cell_edges, validate_mesh
from .pooling import build_hierarchy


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


@dataclass(frozen=True)
class StaticGraph:
    """One mesh as a batch builder takes it: its static part, rest positions [N, d] (float64) and
    element-node contact radius (absolute length)."""

    topology: MeshTopology
    rest: np.ndarray
    contact_radius: float


def build_topology(mesh_pos: np.ndarray, cells: np.ndarray, node_type: np.ndarray, body: np.ndarray | None = None,
                   lame: np.ndarray | None = None, ratios: Sequence[int] = (), source: str | None = None,
                   checked: bool = False, clamped_edges: bool = True) -> MeshTopology:
    """Validate a mesh and build its static edge sets and DFS pooling hierarchy.

    Args:
        mesh_pos: rest positions [N, d]; cells [C, d+1]; node_type [N] (MGN codes).
        body: material/body id per cell [C] (default 0); lame: (lam, mu) per cell [C, 2] (default 0).
        ratios: pooling ratio of each GUnet stage; clusters never mix bodies.
        checked: the mesh was validated already (a stored trajectory: ``storage.validate_trajectory``).
        clamped_edges: keep the edges among clamped nodes (the paper's graph); False drops every mesh
            edge between two clamped nodes and every element edge between two cells whose vertices
            are all clamped: they join nodes that never move, so they carry no message about the
            deformation (as BSMS-GNN leaves Dirichlet nodes out of its deforming-plate graph).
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
    ee_pairs, mm_pairs = cell_adjacency(cells), cell_edges(cells)
    if not clamped_edges:
        clamped = node_type == CLAMPED
        fixed_cell = clamped[cells].all(axis=1)
        mm_pairs = mm_pairs[~(clamped[mm_pairs[:, 0]] & clamped[mm_pairs[:, 1]])]
        ee_pairs = ee_pairs[~(fixed_cell[ee_pairs[:, 0]] & fixed_cell[ee_pairs[:, 1]])]
    ee, mm = both_directions(ee_pairs), both_directions(mm_pairs)
    hierarchy = build_hierarchy(ee, c, ratios, body) if len(ratios) else []
    return MeshTopology(cells=cells, node_type=node_type, body=body, lame=lame, mm=mm, ee=ee, me=me,
                        hierarchy=hierarchy)
