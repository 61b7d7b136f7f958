"""Batching of heterogeneous graph samples into one disconnected graph (like PyG's ``Batch``).

Indices are offset per node set; pooled levels are offset per stage, so a batch of several graphs
runs through the models exactly like one graph.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from .records import EDGE_SETS, EdgeSet, GraphSample, PooledLevel


@dataclass
class GraphBatch:
    """Tensors of a batch of :class:`~sgunet.graph.records.GraphSample` (one disconnected graph).
    Shapes: N mesh nodes, C element nodes, E_s edges of set s, d dimensions.

    x_mesh [N, F_M], x_elem [C, F_E]; edge_sets {s: EdgeSet(index [2, E_s], features [E_s, F])};
    levels: one PooledLevel per GUnet stage; target_mesh [N, d], target_elem [C, d];
    mask_mesh [N], mask_elem [C] bool; num_graphs: graphs in the batch.
    """

    x_mesh: torch.Tensor
    x_elem: torch.Tensor
    edge_sets: dict
    levels: list
    target_mesh: torch.Tensor
    target_elem: torch.Tensor
    mask_mesh: torch.Tensor
    mask_elem: torch.Tensor
    num_graphs: int

    @property
    def elem_edge_index(self) -> torch.Tensor:
        """Level-0 element graph [2, E_ee + E_contact]: static E-E edges followed by contact edges."""
        return torch.cat([self.edge_sets["ee"].index, self.edge_sets["contact"].index], dim=1)

    def apply(self, fn: Callable[[torch.Tensor], torch.Tensor]) -> "GraphBatch":
        """A new batch with ``fn`` applied to every tensor (in edge sets and pooled levels too)."""
        def mv(v):
            if torch.is_tensor(v):
                return fn(v)
            if isinstance(v, dict):
                return {k: mv(x) for k, x in v.items()}
            if isinstance(v, tuple) and hasattr(v, "_fields"):
                return type(v)(*(mv(x) for x in v))
            if isinstance(v, list):
                return [mv(x) for x in v]
            return v
        return GraphBatch(**{k: mv(getattr(self, k)) for k in self.__dataclass_fields__})

    def to(self, device: str | torch.device, non_blocking: bool = False) -> "GraphBatch":
        """The batch on ``device`` (itself if it is there already)."""
        device = torch.device(device)
        if self.x_mesh.device == device:
            return self
        return self.apply(lambda t: t.to(device, non_blocking=non_blocking))

    def pin_memory(self) -> "GraphBatch":
        """Page-locked host copies, for asynchronous copies to a GPU."""
        return self.apply(lambda t: t.pin_memory())


def collate(samples: list[GraphSample]) -> GraphBatch:
    """Concatenate samples from :func:`sgunet.graph.hetero.build_sample` into one batch."""
    counts = {"mesh": np.array([s.num_mesh for s in samples]), "elem": np.array([s.num_elem for s in samples])}
    offsets = {k: np.concatenate([[0], np.cumsum(v)[:-1]]) for k, v in counts.items()}
    edge_sets = {}
    for name, (src, tgt) in EDGE_SETS.items():
        parts = [s.edge_sets[name].index + np.array([[offsets[src][i]], [offsets[tgt][i]]])
                 for i, s in enumerate(samples)]
        edge_sets[name] = EdgeSet(torch.from_numpy(np.concatenate(parts, axis=1).astype(np.int64)),
                                  torch.from_numpy(np.concatenate([s.edge_sets[name].features for s in samples])))
    levels = []
    for lv in range(len(samples[0].levels)):
        per = [s.levels[lv] for s in samples]
        coarse_counts = np.array([p.num_coarse for p in per])
        coarse_off = np.concatenate([[0], np.cumsum(coarse_counts)[:-1]])
        coarse_edge_counts = np.array([p.coarse_edge_index.shape[1] for p in per])
        coarse_edge_off = np.concatenate([[0], np.cumsum(coarse_edge_counts)[:-1]])
        maps = [np.where(p.edge_map >= 0, p.edge_map + coarse_edge_off[i], -1) for i, p in enumerate(per)]
        if lv == 0:
            # a sample's level-0 edges are its E-E edges then its contact edges, but the batch's
            # element edges are all E-E edges then all contact edges (``elem_edge_index``): reorder
            n_ee = [s.edge_sets["ee"].index.shape[1] for s in samples]
            maps = [m[:n] for m, n in zip(maps, n_ee)] + [m[n:] for m, n in zip(maps, n_ee)]
        levels.append(PooledLevel(
            clusters=torch.from_numpy(np.concatenate([p.clusters + coarse_off[i] for i, p in enumerate(per)])),
            num_coarse=int(coarse_counts.sum()),
            edge_map=torch.from_numpy(np.concatenate(maps)),
            coarse_edge_index=torch.from_numpy(np.concatenate(
                [p.coarse_edge_index + coarse_off[i] for i, p in enumerate(per)], axis=1)),
        ))

    def cat(key, dtype=None):
        t = torch.from_numpy(np.concatenate([getattr(s, key) for s in samples]))
        return t if dtype is None else t.to(dtype)

    return GraphBatch(
        x_mesh=cat("x_mesh"), x_elem=cat("x_elem"), edge_sets=edge_sets, levels=levels,
        target_mesh=cat("target_mesh"), target_elem=cat("target_elem"),
        mask_mesh=cat("mask_mesh", torch.bool), mask_elem=cat("mask_elem", torch.bool),
        num_graphs=len(samples),
    )
