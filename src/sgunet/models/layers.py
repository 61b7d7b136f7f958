"""Building blocks: MLP, typed Graph-Net block, Processor, and scatter/pooling helpers."""
from __future__ import annotations

import torch
from torch import nn


def scatter_sum(src: torch.Tensor, index: torch.Tensor, size: int) -> torch.Tensor:
    """Sum rows of ``src`` [E, F] into ``size`` rows by ``index`` [E]."""
    out = src.new_zeros((size, src.shape[1]))
    return out.index_add_(0, index, src)


def scatter_mean(src: torch.Tensor, index: torch.Tensor, size: int) -> torch.Tensor:
    """Mean of rows of ``src`` [E, F] per ``index`` [E] into ``size`` rows (0 where none)."""
    total = scatter_sum(src, index, size)
    count = torch.zeros(size, dtype=src.dtype, device=src.device).index_add_(
        0, index, torch.ones_like(index, dtype=src.dtype))
    return total / count.clamp(min=1).unsqueeze(1)


def neighbour_smoothing(values: torch.Tensor, edge_index: torch.Tensor, keep: torch.Tensor, passes: int,
                        weight: float = 0.5) -> torch.Tensor:
    """``passes`` Jacobi passes of Laplacian smoothing of a node field ``values`` [N, F] over
    ``edge_index`` [2, E] (messages j -> i; both directions for a mesh), among the nodes of ``keep``
    [N] bool: v_i <- (1 - weight) v_i + weight * mean of v_j over the edges j -> i with both ends
    kept. Nodes outside ``keep`` (kinematic ones, whose predictions are replaced) are neither
    smoothed nor averaged in; a kept node without a kept neighbour stays as it is. A field that is
    the same at a node and its neighbours passes unchanged; one that alternates from node to node
    (a checkerboard) shrinks by the factor 1 - 2 * weight per pass."""
    if passes <= 0:
        return values
    src, dst = edge_index
    both = keep[src] & keep[dst]
    src, dst = src[both], dst[both]
    has = torch.zeros(values.shape[0], dtype=torch.bool, device=values.device)
    has[dst] = True
    for _ in range(passes):
        mean = scatter_mean(values[src], dst, values.shape[0])
        values = torch.where(has.unsqueeze(1), (1.0 - weight) * values + weight * mean, values)
    return values


class MLP(nn.Module):
    """``hidden_layers`` ReLU layers of width ``hidden`` then a linear output, optionally LayerNorm
    (MeshGraphNets: LayerNorm everywhere except on decoders)."""

    def __init__(self, in_dim: int, out_dim: int, hidden: int, hidden_layers: int = 2, layer_norm: bool = True):
        super().__init__()
        dims = [in_dim] + [hidden] * hidden_layers + [out_dim]
        self.linears = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.norm = nn.LayerNorm(out_dim) if layer_norm else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x [n, in] -> [n, out]."""
        return self.forward_after_first(self.linears[0](x))

    def forward_after_first(self, h: torch.Tensor) -> torch.Tensor:
        """Continue from the first layer's pre-activation (used by the split edge update)."""
        for lin in self.linears[1:]:
            h = lin(torch.relu(h))
        return self.norm(h) if self.norm is not None else h


class GraphNetBlock(nn.Module):
    """Message passing along one typed edge set src -> tgt (section 3.3).

    e_ij <- e_ij + f_e(x_src_i | x_tgt_j | e_ij);  x_tgt_j <- x_tgt_j + f_n(x_tgt_j | sum_i e_ij).
    The first edge-MLP layer is applied per node and gathered to edges (same result as on the
    concatenation, fewer FLOPs: PhysicsNeMo's "concat trick").
    """

    def __init__(self, latent: int, hidden_layers: int = 2):
        super().__init__()
        self.latent = latent
        self.edge_mlp = MLP(3 * latent, latent, latent, hidden_layers)
        self.node_mlp = MLP(2 * latent, latent, latent, hidden_layers)

    def forward(self, x_src: torch.Tensor, x_tgt: torch.Tensor, edge_index: torch.Tensor, e: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x_src [S, L], x_tgt [T, L], edge_index [2, E], e [E, L] -> (x_tgt [T, L], e [E, L])."""
        lat = self.latent
        first = self.edge_mlp.linears[0]
        w = first.weight
        # index_select, not x[index]: its backward is index_add_, ~10x faster on a CPU than the
        # index_put_ that advanced indexing's backward runs
        h = (torch.index_select(nn.functional.linear(x_src, w[:, :lat]), 0, edge_index[0])
             + torch.index_select(nn.functional.linear(x_tgt, w[:, lat:2 * lat]), 0, edge_index[1])
             + nn.functional.linear(e, w[:, 2 * lat:], first.bias))
        e = e + self.edge_mlp.forward_after_first(h)
        agg = scatter_sum(e, edge_index[1], x_tgt.shape[0])
        x_tgt = x_tgt + self.node_mlp(torch.cat([x_tgt, agg], dim=1))
        return x_tgt, e


class Processor(nn.Module):
    """``steps`` Graph-Net blocks in sequence, no shared weights."""

    def __init__(self, steps: int, latent: int, hidden_layers: int = 2):
        super().__init__()
        self.blocks = nn.ModuleList(GraphNetBlock(latent, hidden_layers) for _ in range(steps))

    def forward(self, x: torch.Tensor | tuple[torch.Tensor, torch.Tensor], edge_index: torch.Tensor, e: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """PyG-style: ``x`` [n, L] for message passing within one node set (sources are the
        updated nodes), or ``(x_src [S, L], x_tgt [T, L])`` for a bipartite flow (sources fixed).
        edge_index [2, E], e [E, L] -> (updated target latents, updated edge latents [E, L])."""
        bipartite = isinstance(x, tuple)
        x_src, x_tgt = x if bipartite else (x, x)
        for block in self.blocks:
            x_tgt, e = block(x_src if bipartite else x_tgt, x_tgt, edge_index, e)
        return x_tgt, e
