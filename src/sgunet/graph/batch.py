"""Batching of heterogeneous graph samples into one disconnected graph (like PyG's ``Batch``).

Indices are offset per node set; pooled levels are offset per stage, so a batch of several graphs
runs through the models exactly like one graph.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

EDGE_SETS = {"mm": ("mesh", "mesh"), "ee": ("elem", "elem"), "contact": ("elem", "elem"),
             "me": ("mesh", "elem"), "em": ("elem", "mesh")}


@dataclass
class GraphBatch:
    """Tensors of a batch. Shapes: N mesh nodes, C element nodes, E_s edges of set s.

    x_mesh [N, F_M], x_elem [C, F_E]; edges[s] [2, E_s] (row 0 source, row 1 target);
    edge_attr[s] [E_s, F_s]; levels[i] = {clusters [n_i], num_coarse, edge_map [E_i],
    coarse_edge_index [2, E_{i+1}]}; targets [N, d] / [C, d]; masks [N] / [C] bool.
    """

    x_mesh: torch.Tensor
    x_elem: torch.Tensor
    edges: dict
    edge_attr: dict
    levels: list
    target_mesh: torch.Tensor
    target_elem: torch.Tensor
    mask_mesh: torch.Tensor
    mask_elem: torch.Tensor
    num_graphs: int

    @property
    def elem_edge_index(self) -> torch.Tensor:
        """Level-0 element graph: static E-E edges followed by contact edges."""
        return torch.cat([self.edges["ee"], self.edges["contact"]], dim=1)

    def apply(self, fn) -> "GraphBatch":
        """A new batch with ``fn`` applied to every tensor (nested in dicts and lists too)."""
        def mv(v):
            if torch.is_tensor(v):
                return fn(v)
            if isinstance(v, dict):
                return {k: mv(x) for k, x in v.items()}
            if isinstance(v, list):
                return [mv(x) for x in v]
            return v
        return GraphBatch(**{k: mv(getattr(self, k)) for k in self.__dataclass_fields__})

    def to(self, device, non_blocking: bool = False) -> "GraphBatch":
        """The batch on ``device`` (itself if it is there already)."""
        device = torch.device(device)
        if self.x_mesh.device == device:
            return self
        return self.apply(lambda t: t.to(device, non_blocking=non_blocking))

    def pin_memory(self) -> "GraphBatch":
        """Page-locked host copies, for asynchronous copies to a GPU."""
        return self.apply(lambda t: t.pin_memory())


def collate(samples: list[dict]) -> GraphBatch:
    """Concatenate samples from :func:`sgunet.graph.hetero.build_sample`."""
    counts = {"mesh": np.array([s["num_mesh"] for s in samples]), "elem": np.array([s["num_elem"] for s in samples])}
    offsets = {k: np.concatenate([[0], np.cumsum(v)[:-1]]) for k, v in counts.items()}
    edges, edge_attr = {}, {}
    for name, (src, tgt) in EDGE_SETS.items():
        parts = [s["edges"][name] + np.array([[offsets[src][i]], [offsets[tgt][i]]]) for i, s in enumerate(samples)]
        edges[name] = torch.from_numpy(np.concatenate(parts, axis=1).astype(np.int64))
        edge_attr[name] = torch.from_numpy(np.concatenate([s["edge_attr"][name] for s in samples]))
    levels = []
    num_levels = len(samples[0]["levels"])
    for lv in range(num_levels):
        per = [s["levels"][lv] for s in samples]
        coarse_counts = np.array([p["num_coarse"] for p in per])
        coarse_off = np.concatenate([[0], np.cumsum(coarse_counts)[:-1]])
        coarse_edge_counts = np.array([p["coarse_edge_index"].shape[1] for p in per])
        coarse_edge_off = np.concatenate([[0], np.cumsum(coarse_edge_counts)[:-1]])
        maps = [np.where(p["edge_map"] >= 0, p["edge_map"] + coarse_edge_off[i], -1) for i, p in enumerate(per)]
        if lv == 0:
            # a sample's level-0 edges are its E-E edges then its contact edges, but the batch's
            # element edges are all E-E edges then all contact edges (``elem_edge_index``): reorder
            n_ee = [s["edges"]["ee"].shape[1] for s in samples]
            maps = [m[:n] for m, n in zip(maps, n_ee)] + [m[n:] for m, n in zip(maps, n_ee)]
        levels.append({
            "clusters": torch.from_numpy(np.concatenate([p["clusters"] + coarse_off[i] for i, p in enumerate(per)])),
            "num_coarse": int(coarse_counts.sum()),
            "edge_map": torch.from_numpy(np.concatenate(maps)),
            "coarse_edge_index": torch.from_numpy(np.concatenate(
                [p["coarse_edge_index"] + coarse_off[i] for i, p in enumerate(per)], axis=1)),
        })

    def cat(key, dtype=None):
        t = torch.from_numpy(np.concatenate([s[key] for s in samples]))
        return t if dtype is None else t.to(dtype)

    return GraphBatch(
        x_mesh=cat("x_mesh"), x_elem=cat("x_elem"), edges=edges, edge_attr=edge_attr, levels=levels,
        target_mesh=cat("target_mesh"), target_elem=cat("target_elem"),
        mask_mesh=cat("mask_mesh", torch.bool), mask_elem=cat("mask_elem", torch.bool),
        num_graphs=len(samples),
    )
