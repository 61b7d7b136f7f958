"""A batch of heterogeneous graphs as one disconnected graph (like PyG's ``Batch``), built by
:class:`sgunet.graph.builder.GraphBuilder`: indices offset per node set, pooled levels per stage,
so a batch of several graphs runs through the models exactly like one graph.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch


@dataclass
class GraphBatch:
    """Tensors of one time step of one or more graphs (one disconnected graph). Shapes: N mesh
    nodes, C element nodes, E_s edges of set s (``records.EDGE_SETS``), d dimensions.

    x_mesh [N, F_M], x_elem [C, F_E] raw features (layout: :mod:`sgunet.graph.hetero`);
    edge_sets {s: EdgeSet(index [2, E_s], features [E_s, F])}; levels: one
    :class:`~sgunet.graph.records.PooledLevel` per GUnet stage; target_mesh [N, d], target_elem
    [C, d]: Delta x = x^{t+1} - x^t; mask_mesh [N], mask_elem [C] bool: nodes that count in the
    loss; num_graphs: graphs in the batch.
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
    def num_mesh(self) -> int:
        """Number of mesh nodes N."""
        return self.x_mesh.shape[0]

    @property
    def num_elem(self) -> int:
        """Number of element nodes C."""
        return self.x_elem.shape[0]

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
