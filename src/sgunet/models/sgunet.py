"""SguNet: heterogeneous encoder, GUnet of L stages with DFS pooling, decoder (section 3.3).

GUnet stage i: Pr^E_i on level i-1, Down_i (mean of node and edge latents per cluster), ...,
bottom Processor, then Up_i (copy each cluster's latent back to its members), Pr^D_i.
Skip connection: the latent entering Up_i is added to the latent that left Pr^E_i, and the
level's edge latents are restored from Pr^E_i. An additive skip has no weights, so stages of
models with different numbers of stages stay shape-compatible for transfer.
"""
from __future__ import annotations

import torch
from torch import nn

from ..graph.batch import GraphBatch
from ..graph.records import PooledLevel

from .heterogeneous import MeshSimulator
from .layers import Processor, scatter_mean


class GUnet(nn.Module):
    """Graph U-Net on the element graph: one down and one up Processor of ``steps`` blocks per
    pooling ratio, and a bottom Processor; clusters come from the batch's DFS levels."""

    def __init__(self, ratios, steps: int, latent: int, hidden_layers: int = 2):
        super().__init__()
        self.ratios = list(ratios)
        self.down_processors = nn.ModuleList(Processor(steps, latent, hidden_layers) for _ in self.ratios)
        self.up_processors = nn.ModuleList(Processor(steps, latent, hidden_layers) for _ in self.ratios)
        self.bottom = Processor(steps, latent, hidden_layers)

    def forward(self, levels: list[PooledLevel], h: torch.Tensor, edge_index: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        """h [C, L] element latents, edge_index [2, E], e [E, L]; ``levels`` from the batch."""
        if len(levels) != len(self.ratios):
            raise ValueError(f"the batch has {len(levels)} pooled levels, the model expects {len(self.ratios)} "
                             f"(pooling ratios {self.ratios}); rebuild the data with the model's ratios")
        skips = []
        for down, level in zip(self.down_processors, levels):
            h, e = down(h, edge_index, e)
            skips.append((h, e, edge_index))
            h = scatter_mean(h, level.clusters, level.num_coarse)
            num_coarse_edges = level.coarse_edge_index.shape[1]
            # edges inside one cluster (edge_map -1) are summed into a discarded extra row
            slot = torch.where(level.edge_map >= 0, level.edge_map, num_coarse_edges)
            e = scatter_mean(e, slot, num_coarse_edges + 1)[:num_coarse_edges]
            edge_index = level.coarse_edge_index
        h, _ = self.bottom(h, edge_index, e)
        for up, level, (h_skip, e_skip, ei) in reversed(list(zip(self.up_processors, levels, skips))):
            h = h_skip + torch.index_select(h, 0, level.clusters)
            h, _ = up(h, ei, e_skip)
        return h


class SguNet(MeshSimulator):
    """Heterogeneous encoder -> GUnet (``ratios``: pooling ratio per stage) -> decoder.

    Forward: ``(batch, inputs)`` -> normalised Delta x of mesh nodes [N, d] and element nodes [C, d]."""

    def __init__(self, dim: int, latent: int, encoder_steps: int, gunet_steps: int, ratios, hidden_layers: int = 2,
                 sizes: dict | None = None, output_smoothing: int = 0):
        super().__init__(dim, latent, encoder_steps, hidden_layers, sizes, output_smoothing)
        self.gunet = GUnet(ratios, gunet_steps, latent, hidden_layers)

    def process(self, batch: GraphBatch, h_elem: torch.Tensor, e_elem: torch.Tensor) -> torch.Tensor:
        """GUnet on G^E with the batch's DFS levels: h_elem [C, L], e_elem [E, L] -> [C, L]."""
        return self.gunet(batch.levels, h_elem, batch.elem_edge_index, e_elem)
