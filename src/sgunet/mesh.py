"""Simplicial mesh checks and topology, pure NumPy (shared by ``fem`` and ``graph``).

Cells are linear simplices: triangles (3 vertices) in 2D, tetrahedra (4 vertices) in 3D.
"""
from __future__ import annotations

import numpy as np


NORMAL, OBSTACLE, CLAMPED = 0, 1, 3  # MeshGraphNets node-type codes (obstacle: prescribed motion)
NUM_NODE_TYPES = 4  # width of the one-hot node type (codes 0..3; code 2 is not used here)


class MeshError(ValueError):
    """A mesh that cannot be used; the message names the source, the field and the problem."""


def _where(source: str | None) -> str:
    return f"{source}: " if source else ""


def signed_volumes(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed simplex measures, shape [C]. Positive for counter-clockwise / right-handed cells."""
    d = points.shape[1]
    edges = points[cells[:, 1:]] - points[cells[:, :1]]  # [C, d, d], rows are edge vectors
    return np.linalg.det(edges) / (2.0 if d == 2 else 6.0)


def validate_mesh(points: np.ndarray, cells: np.ndarray, source: str | None = None, field_points: str = "mesh_pos",
                  field_cells: str = "cells", rel_tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Check a mesh and return ``(points [N,d] float64, cells [C,d+1] int64)``.

    Raises :class:`MeshError` naming the field for: an empty mesh, wrong shapes, NaN/inf positions,
    cells that index past the vertex array, repeated vertices in a cell, and degenerate cells.
    """
    where = _where(source)
    points = np.asarray(points)
    cells = np.asarray(cells)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise MeshError(f"{where}field '{field_points}' must have shape [N, 2] or [N, 3], got {points.shape}")
    if points.shape[0] == 0 or cells.size == 0:
        raise MeshError(f"{where}empty mesh: {points.shape[0]} vertices, {cells.shape[0] if cells.ndim else 0} cells")
    d = points.shape[1]
    if cells.ndim != 2 or cells.shape[1] != d + 1:
        raise MeshError(f"{where}field '{field_cells}' must have shape [C, {d + 1}] for a {d}D mesh, got {cells.shape}")
    if not np.issubdtype(cells.dtype, np.integer):
        raise MeshError(f"{where}field '{field_cells}' must be integer, got {cells.dtype}")
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise MeshError(f"{where}field '{field_points}' has {int(bad.sum())} vertices with NaN/inf coordinates "
                        f"(first: vertex {int(np.flatnonzero(bad)[0])})")
    lo, hi = int(cells.min()), int(cells.max())
    if lo < 0 or hi >= points.shape[0]:
        raise MeshError(f"{where}field '{field_cells}' indexes vertex {hi if hi >= points.shape[0] else lo}, "
                        f"but '{field_points}' has only {points.shape[0]} vertices")
    srt = np.sort(cells, axis=1)
    rep = (srt[:, 1:] == srt[:, :-1]).any(axis=1)
    if rep.any():
        raise MeshError(f"{where}field '{field_cells}': cell {int(np.flatnonzero(rep)[0])} repeats a vertex")
    points = points.astype(np.float64)
    cells = cells.astype(np.int64)
    vol = np.abs(signed_volumes(points, cells))
    scale = np.ptp(points, axis=0).max() ** d
    degenerate = vol <= rel_tol * scale
    if degenerate.any():
        raise MeshError(f"{where}field '{field_cells}': {int(degenerate.sum())} degenerate (zero-volume) cells "
                        f"(first: cell {int(np.flatnonzero(degenerate)[0])})")
    return points, cells


def orient_cells(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Return a copy of ``cells`` with every cell reordered to positive signed volume."""
    cells = np.array(cells, dtype=np.int64, copy=True)
    neg = signed_volumes(points, cells) < 0
    cells[neg, 0], cells[neg, 1] = cells[neg, 1].copy(), cells[neg, 0].copy()
    return cells


def cell_facets(cells: np.ndarray) -> np.ndarray:
    """All facets of all cells, shape [C, d+1, d] (edges of triangles, faces of tets), outward for
    positively oriented cells."""
    if cells.shape[1] == 3:
        local = np.array([[0, 1], [1, 2], [2, 0]])
    else:
        local = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return cells[:, local]


def boundary_facets(cells: np.ndarray) -> np.ndarray:
    """Facets that belong to exactly one cell, shape [F, d], with their cell's orientation."""
    facets = cell_facets(cells).reshape(-1, cells.shape[1] - 1)
    _, inverse, counts = np.unique(np.sort(facets, axis=1), axis=0, return_inverse=True, return_counts=True)
    return facets[counts[inverse.ravel()] == 1]


def cell_edges(cells: np.ndarray) -> np.ndarray:
    """Unique undirected vertex pairs (i < j) of all cells, shape [E, 2]."""
    k = cells.shape[1]
    pairs = np.array([(a, b) for a in range(k) for b in range(a + 1, k)])
    e = np.sort(cells[:, pairs].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0)


def cell_adjacency(cells: np.ndarray) -> np.ndarray:
    """Unique pairs (i < j) of cells that share a facet, shape [A, 2]."""
    c, k = cells.shape
    facets = np.sort(cell_facets(cells), axis=2).reshape(c * k, k - 1)
    owner = np.repeat(np.arange(c), k)
    order = np.lexsort(facets.T[::-1])
    facets, owner = facets[order], owner[order]
    same = (facets[1:] == facets[:-1]).all(axis=1)
    pairs = np.stack([owner[:-1][same], owner[1:][same]], axis=1)
    return np.unique(np.sort(pairs, axis=1), axis=0).reshape(-1, 2)


def mean_edge_length(points: np.ndarray, cells: np.ndarray) -> float:
    """Mean length of the unique cell edges of a mesh (points [N, d], cells [C, d+1])."""
    e = cell_edges(cells)
    return float(np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1).mean())


def both_directions(pairs: np.ndarray) -> np.ndarray:
    """Pairs [P, 2] as edges in both directions [2, 2P] int64: all (i, j), then all (j, i)."""
    return np.concatenate([pairs.T, pairs[:, ::-1].T], axis=1).astype(np.int64)
