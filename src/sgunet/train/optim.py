"""The optimiser side of a run: Adam, the learning-rate schedule, the run's clock against its time
budget and the moving average of the weights."""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

import torch

from ..config import TrainConfig


def adam(params: Iterable[torch.nn.Parameter], lr: float, device: torch.device) -> torch.optim.Adam:
    """The training runs' optimiser: Adam, fused into one kernel over all parameters where PyTorch
    has one (CPU, CUDA): the same update as the per-tensor loop, about 5x faster on a CPU."""
    return torch.optim.Adam(params, lr=lr, fused=device.type in ("cpu", "cuda"))


class TrainingClock:
    """Wall time of a run, validation included and counted across resumes, against an optional
    budget of ``minutes`` (``train.minutes``): a run ends at its last step or when the budget is
    spent, whichever comes first, and its LR schedule follows whichever is further along."""

    def __init__(self, minutes: float | None = None):
        if minutes is not None and minutes <= 0:
            raise ValueError(f"train.minutes must be positive, got {minutes}")
        self.budget_s = None if minutes is None else 60.0 * float(minutes)
        # the longest validation + checkpoint so far: the run's last step needs one, inside the budget
        self.closing_s = 0.0
        self.resume_at(0.0)

    def resume_at(self, elapsed_s: float) -> None:
        """Continue counting from ``elapsed_s`` seconds already spent."""
        self._start = time.perf_counter() - elapsed_s

    def elapsed(self) -> float:
        """Seconds spent so far."""
        return time.perf_counter() - self._start

    def fraction(self) -> float:
        """Share of the budget spent, counting the closing validation ahead, in [0, 1] (0 without a budget)."""
        return 0.0 if self.budget_s is None else min((self.elapsed() + self.closing_s) / self.budget_s, 1.0)

    def spent(self) -> bool:
        """Whether the budget is used up once the closing validation is done (never without one)."""
        return self.budget_s is not None and self.elapsed() + self.closing_s >= self.budget_s


def lr_factor(tc: TrainConfig, clock: TrainingClock | None = None) -> Callable[[int], float]:
    """LR factor per step: linear warm-up over ``lr_warmup`` steps, then ``lr_schedule``
    (``exponential`` or ``cosine``) from ``lr`` to ``lr_final`` at ``tc.steps`` or, with a
    time budget, at the end of the budget if that comes first."""
    ratio = tc.final_lr / tc.lr
    warmup, total_steps = tc.lr_warmup, tc.steps

    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        progress = min((step - warmup) / max(total_steps - warmup, 1), 1.0)
        if clock is not None:
            progress = max(progress, clock.fraction())
        if tc.lr_schedule == "cosine":  # Python floats: numpy scalars would break weights_only checkpoint loading
            return ratio + (1 - ratio) * 0.5 * (1 + math.cos(math.pi * progress))
        return ratio ** progress

    return factor


class WeightAverage:
    """Exponential moving average of a module's parameters (Polyak averaging, as
    ``tf.train.ExponentialMovingAverage`` with ``num_updates``): the decay after n updates is
    min(decay, (1 + n) / (10 + n)), so the first, random weights are forgotten within a short run.
    Buffers (the normalisers' running statistics) are not averaged: they stay the live ones."""

    def __init__(self, module: torch.nn.Module, decay: float):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"train.ema_decay must lie in (0, 1), got {decay}")
        self.decay, self.updates = float(decay), 0
        self.shadow = [p.detach().clone() for p in module.parameters()]

    @torch.no_grad()
    def update(self, module: torch.nn.Module) -> None:
        """Move the average towards ``module``'s parameters after one optimiser step."""
        self.updates += 1
        decay = min(self.decay, (1 + self.updates) / (10 + self.updates))
        torch._foreach_lerp_(self.shadow, [p.detach() for p in module.parameters()], 1.0 - decay)

    @contextmanager
    def applied(self, module: torch.nn.Module) -> Iterator[torch.nn.Module]:
        """``module`` carries the averaged parameters inside the block, its own ones again after."""
        params = list(module.parameters())
        live = [p.detach().clone() for p in params]
        with torch.no_grad():
            torch._foreach_copy_([p.data for p in params], self.shadow)
        try:
            yield module
        finally:
            with torch.no_grad():
                torch._foreach_copy_([p.data for p in params], live)

    def averaged_state_dict(self, module: torch.nn.Module) -> dict:
        """``module``'s state dict with the averaged parameters in place of its own (buffers live)."""
        state = module.state_dict()
        state.update(zip((name for name, _ in module.named_parameters()), self.shadow))
        return state

    def state_dict(self) -> dict:
        """Decay, number of updates and the averaged parameters (for checkpoints)."""
        return {"decay": self.decay, "updates": self.updates, "shadow": self.shadow}

    def load_state_dict(self, state: dict) -> None:
        """Continue from a :meth:`state_dict`."""
        self.decay, self.updates = float(state["decay"]), int(state["updates"])
        for mine, saved in zip(self.shadow, state["shadow"]):
            mine.copy_(saved)
