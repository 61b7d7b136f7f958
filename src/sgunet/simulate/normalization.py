"""Online feature normalisers (MeshGraphNets' ``Normalizer``): running mean/std accumulated during
the first training steps, an epsilon on the std, stored as buffers so they travel with checkpoints."""
from __future__ import annotations

import torch
from torch import nn

from ..graph.batch import GraphBatch
from ..graph.records import EDGE_SETS, ModelInputs


class Normalizer(nn.Module):
    """Accumulates statistics of ``[*, size]`` inputs up to ``max_accumulations`` calls."""

    def __init__(self, size: int, std_epsilon: float = 1e-8, max_accumulations: int = 10 ** 6):
        super().__init__()
        self.std_epsilon, self.max_accumulations = std_epsilon, max_accumulations
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("num_accumulations", torch.zeros((), dtype=torch.float64))
        self.register_buffer("total", torch.zeros(size, dtype=torch.float64))
        self.register_buffer("total_sq", torch.zeros(size, dtype=torch.float64))

    def accumulate(self, x: torch.Tensor) -> None:
        """Add the rows of x [n, F] to the running statistics (until ``max_accumulations`` batches)."""
        if self.num_accumulations >= self.max_accumulations or x.shape[0] == 0:
            return
        x = x.detach().to(torch.float64)
        self.total += x.sum(0)
        self.total_sq += (x * x).sum(0)
        self.count += x.shape[0]
        self.num_accumulations += 1

    def mean(self) -> torch.Tensor:
        """Running mean [F] (float32)."""
        return (self.total / self.count.clamp(min=1)).to(torch.float32)

    def std(self) -> torch.Tensor:
        """Running standard deviation [F], at least ``std_epsilon`` (float32)."""
        n = self.count.clamp(min=1)
        var = (self.total_sq / n - (self.total / n) ** 2).clamp(min=0)
        return torch.sqrt(var).clamp(min=self.std_epsilon).to(torch.float32)

    def forward(self, x: torch.Tensor, accumulate: bool = False) -> torch.Tensor:
        """(x - mean) / std of x [n, F], after adding x to the statistics if ``accumulate``."""
        if accumulate:
            self.accumulate(x)
        return (x - self.mean()) / self.std()

    def inverse(self, x: torch.Tensor) -> torch.Tensor:
        """Data units from normalised x [n, F]."""
        return x * self.std() + self.mean()


class GraphNormalizers(nn.Module):
    """One normaliser per raw feature set of the heterogeneous graph and per target."""

    def __init__(self, sizes: dict):
        super().__init__()
        self.mesh = Normalizer(sizes["mesh"])
        self.elem = Normalizer(sizes["elem"])
        self.edges = nn.ModuleDict({k: Normalizer(sizes["edge"]) for k in EDGE_SETS})
        self.target_mesh = Normalizer(sizes["out"])
        self.target_elem = Normalizer(sizes["out"])

    def inputs(self, batch: GraphBatch, accumulate: bool = False, edge_attr: dict | None = None) -> ModelInputs:
        """Normalised x_mesh [N, F_M], x_elem [C, F_E] and edge_attr {set: [E, F]} of a batch
        (``edge_attr``: raw edge features to use instead of the batch's, e.g. with derived columns)."""
        edge_attr = edge_attr or {k: es.features for k, es in batch.edge_sets.items()}
        return ModelInputs(self.mesh(batch.x_mesh, accumulate), self.elem(batch.x_elem, accumulate),
                           {k: self.edges[k](f, accumulate) for k, f in edge_attr.items()})
