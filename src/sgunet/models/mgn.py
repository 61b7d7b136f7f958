"""MeshGraphNets baseline as the paper configures it: the heterogeneous encoder and decoder of
SguNet around a flat Processor of m Graph-Net blocks on the element graph."""
from __future__ import annotations

import torch

from ..graph.batch import GraphBatch
from .heterogeneous import MeshSimulator
from .layers import Processor


class MeshGraphNet(MeshSimulator):
    """Encoder -> ``processor_steps`` Graph-Net blocks on G^E (no pooling) -> decoder.

    Forward: ``(batch, inputs)`` -> normalised Delta x of mesh nodes [N, d] and element nodes [C, d]."""

    def __init__(self, dim: int, latent: int, encoder_steps: int, processor_steps: int, hidden_layers: int = 2,
                 sizes: dict | None = None, output_smoothing: int = 0):
        super().__init__(dim, latent, encoder_steps, hidden_layers, sizes, output_smoothing)
        self.processor = Processor(processor_steps, latent, hidden_layers)

    def process(self, batch: GraphBatch, h_elem: torch.Tensor, e_elem: torch.Tensor) -> torch.Tensor:
        """Flat Processor on G^E: h_elem [C, L], e_elem [E, L] -> [C, L]."""
        h, _ = self.processor(h_elem, batch.elem_edge_index, e_elem)
        return h
