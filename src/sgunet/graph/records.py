"""Typed records of the graph data model (DeepMind meshgraphnets' ``EdgeSet`` style).

The same records hold NumPy arrays in a :class:`GraphSample` (one time step, built by
``graph.hetero.build_sample``) and torch tensors in a ``graph.batch.GraphBatch``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

# name -> (source node set, target node set) of the heterogeneous graph's five edge sets
EDGE_SETS = {"mm": ("mesh", "mesh"), "ee": ("elem", "elem"), "contact": ("elem", "elem"),
             "me": ("mesh", "elem"), "em": ("elem", "mesh")}


class EdgeSet(NamedTuple):
    """One typed edge set: ``index`` [2, E] int64 (row 0 sources, row 1 targets; PyG's
    ``edge_index``) and ``features`` [E, F] float32 (PyG's ``edge_attr``)."""

    index: Any
    features: Any


class PooledLevel(NamedTuple):
    """One DFS pooling stage of the element graph (appendix B.1).

    clusters [n_i]: coarse node of each fine node; num_coarse: n_{i+1}; edge_map [E_i]: coarse edge
    of each fine edge (-1 inside a cluster); coarse_edge_index [2, E_{i+1}]: the coarse edges."""

    clusters: Any
    num_coarse: int
    edge_map: Any
    coarse_edge_index: Any


@dataclass
class GraphSample:
    """Graph arrays of one time step of one mesh (NumPy). N mesh nodes, C element nodes, d dims.

    x_mesh [N, F_M], x_elem [C, F_E] raw features; edge_sets {name: EdgeSet} (see ``EDGE_SETS``);
    levels: one :class:`PooledLevel` per GUnet stage; target_mesh [N, d], target_elem [C, d]:
    Delta x = x^{t+1} - x^t; mask_mesh [N], mask_elem [C]: nodes that count in the loss."""

    x_mesh: np.ndarray
    x_elem: np.ndarray
    edge_sets: dict
    levels: list
    target_mesh: np.ndarray
    target_elem: np.ndarray
    mask_mesh: np.ndarray
    mask_elem: np.ndarray

    @property
    def num_mesh(self) -> int:
        """Number of mesh nodes N."""
        return len(self.x_mesh)

    @property
    def num_elem(self) -> int:
        """Number of element nodes C."""
        return len(self.x_elem)
