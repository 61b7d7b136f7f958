"""Typed records of the graph data model (DeepMind meshgraphnets' ``EdgeSet`` style), held in a
``graph.batch.GraphBatch``."""
from __future__ import annotations

from typing import NamedTuple

import torch

# name -> (source node set, target node set) of the heterogeneous graph's five edge sets
EDGE_SETS = {"mm": ("mesh", "mesh"), "ee": ("elem", "elem"), "contact": ("elem", "elem"),
             "me": ("mesh", "elem"), "em": ("elem", "mesh")}


class EdgeSet(NamedTuple):
    """One typed edge set: ``index`` [2, E] int64 (row 0 sources, row 1 targets; PyG's
    ``edge_index``) and ``features`` [E, F] float32 (PyG's ``edge_attr``)."""

    index: torch.Tensor
    features: torch.Tensor


class PooledLevel(NamedTuple):
    """One DFS pooling stage of the element graph (appendix B.1).

    clusters [n_i]: coarse node of each fine node; num_coarse: n_{i+1}; edge_map [E_i]: coarse edge
    of each fine edge (-1 inside a cluster); coarse_edge_index [2, E_{i+1}]: the coarse edges."""

    clusters: torch.Tensor
    num_coarse: int
    edge_map: torch.Tensor
    coarse_edge_index: torch.Tensor


class ModelInputs(NamedTuple):
    """What a model reads besides the batch's structure: the normalised features.

    x_mesh [N, F_M], x_elem [C, F_E]; edge_attr {edge set: [E_s, F]} (layout: ``graph.features``)."""

    x_mesh: torch.Tensor
    x_elem: torch.Tensor
    edge_attr: dict
