"""L2-SP (Gouk et al.): lambda * ||W - W_pt||_F^2 over the transferred parameters."""
from __future__ import annotations

import torch
from torch import nn


class L2SP(nn.Module):
    """Reference weights are buffers (saved with checkpoints, never trained)."""

    def __init__(self, model: nn.Module, names, strength: float):
        super().__init__()
        self.strength = float(strength)
        params = dict(model.named_parameters())
        self.names = [n for n in names if n in params]
        for i, n in enumerate(self.names):
            self.register_buffer(f"ref_{i}", params[n].detach().clone())

    def forward(self, model: nn.Module) -> torch.Tensor:
        """alpha/2 sum ||w - w_pretrained||^2 over the transferred tensors (a scalar)."""
        params = dict(model.named_parameters())
        total = next(model.parameters()).new_zeros(())
        for i, n in enumerate(self.names):
            total = total + ((params[n] - getattr(self, f"ref_{i}")) ** 2).sum()
        return self.strength * total
