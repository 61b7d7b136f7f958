"""Heterogeneous encoder and decoder shared by SguNet and MeshGraphNets (section 3.3).

Encoder: MLPs map raw node/edge features to the latent size; Processors M->M, E->E and M->E
turn the heterogeneous graph into the element-node graph G^E. Decoder: MLP on element nodes,
one E->M Graph-Net block, MLP on mesh nodes (no LayerNorm on the output MLPs).
"""
from __future__ import annotations

import torch
from torch import nn

from ..graph.batch import GraphBatch
from ..graph.features import feature_sizes
from ..graph.records import EDGE_SETS, ModelInputs
from .layers import MLP, GraphNetBlock, Processor, neighbour_smoothing

EDGE_INPUTS = tuple(EDGE_SETS)


class Encoder(nn.Module):
    """Node/edge MLPs to the latent size, then Processors M->M, E->E (with contact) and M->E.
    ``sizes``: raw feature widths (:func:`feature_sizes`)."""

    def __init__(self, sizes: dict, latent: int, steps: int, hidden_layers: int = 2):
        super().__init__()
        self.mesh_mlp = MLP(sizes["mesh"], latent, latent, hidden_layers)
        self.elem_mlp = MLP(sizes["elem"], latent, latent, hidden_layers)
        self.edge_mlps = nn.ModuleDict({k: MLP(sizes["edge"], latent, latent, hidden_layers) for k in EDGE_INPUTS})
        self.mesh_processor = Processor(steps, latent, hidden_layers)
        self.elem_processor = Processor(steps, latent, hidden_layers)
        self.mesh_to_elem = Processor(steps, latent, hidden_layers)

    def forward(self, batch: GraphBatch, inputs: ModelInputs) -> tuple[torch.Tensor, ...]:
        """``inputs``: normalised x_mesh [N, F_M], x_elem [C, F_E], edge_attr {set: [E, F]}.
        Returns latents h_mesh [N, L], h_elem [C, L], e_elem [E_ee + E_contact, L], e_em [E_em, L]."""
        e = {k: self.edge_mlps[k](inputs.edge_attr[k]) for k in EDGE_INPUTS}
        h_mesh = self.mesh_mlp(inputs.x_mesh)
        h_elem = self.elem_mlp(inputs.x_elem)
        h_mesh, _ = self.mesh_processor(h_mesh, batch.edge_sets["mm"].index, e["mm"])
        e_elem = torch.cat([e["ee"], e["contact"]], dim=0)
        h_elem, e_elem = self.elem_processor(h_elem, batch.elem_edge_index, e_elem)
        h_elem, _ = self.mesh_to_elem((h_mesh, h_elem), batch.edge_sets["me"].index, e["me"])
        return h_mesh, h_elem, e_elem, e["em"]


class Decoder(nn.Module):
    """Element MLP (element targets), one E->M Graph-Net block, mesh MLP (mesh targets)."""

    def __init__(self, dim: int, latent: int, hidden_layers: int = 2):
        super().__init__()
        self.elem_mlp = MLP(latent, dim, latent, hidden_layers, layer_norm=False)
        self.elem_to_mesh = GraphNetBlock(latent, hidden_layers)
        self.mesh_mlp = MLP(latent, dim, latent, hidden_layers, layer_norm=False)

    def forward(self, batch: GraphBatch, h_mesh: torch.Tensor, h_elem: torch.Tensor, e_em: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """-> (normalised Delta x of mesh nodes [N, d], of element nodes [C, d])."""
        out_elem = self.elem_mlp(h_elem)
        h_mesh, _ = self.elem_to_mesh(h_elem, h_mesh, batch.edge_sets["em"].index, e_em)
        return self.mesh_mlp(h_mesh), out_elem


class MeshSimulator(nn.Module):
    """Encoder -> ``process`` (GUnet or flat Processor on G^E) -> Decoder. ``sizes``: raw feature
    widths (:func:`feature_sizes`; default: the paper's features of a d-dimensional mesh).
    ``output_smoothing``: passes of :func:`~.layers.neighbour_smoothing` over the mesh edges applied
    to the decoded mesh-node field (0: none), a prior that the motion of an elastic body is smooth
    from node to node; it has no weights, so it leaves transfer and parameter counts as they are."""

    def __init__(self, dim: int, latent: int, encoder_steps: int, hidden_layers: int = 2, sizes: dict | None = None,
                 output_smoothing: int = 0):
        super().__init__()
        self.dim, self.latent, self.output_smoothing = dim, latent, output_smoothing
        self.encoder = Encoder(sizes or feature_sizes(dim), latent, encoder_steps, hidden_layers)
        self.decoder = Decoder(dim, latent, hidden_layers)

    def process(self, batch: GraphBatch, h_elem: torch.Tensor, e_elem: torch.Tensor) -> torch.Tensor:  # pragma: no cover
        """The model's processor on G^E: element latents h_elem [C, L], edge latents e_elem [E, L] -> [C, L]."""
        raise NotImplementedError

    def forward(self, batch: GraphBatch, inputs: ModelInputs) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised inputs -> normalised Delta x of mesh nodes [N, d] and element nodes [C, d]."""
        h_mesh, h_elem, e_elem, e_em = self.encoder(batch, inputs)
        h_elem = self.process(batch, h_elem, e_elem)
        out_mesh, out_elem = self.decoder(batch, h_mesh, h_elem, e_em)
        out_mesh = neighbour_smoothing(out_mesh, batch.edge_sets["mm"].index, batch.mask_mesh, self.output_smoothing)
        return out_mesh, out_elem
