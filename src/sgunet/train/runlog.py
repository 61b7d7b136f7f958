"""A run's log: ``log.csv`` (step, loss, lr, steps/s, validation RMSE), the progress bar's postfix
and, without a progress bar, a readable log line per interval (demo workers, experiment grids)."""
from __future__ import annotations

import csv
import logging
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .optim import TrainingClock

if TYPE_CHECKING:
    from tqdm import tqdm

log = logging.getLogger(__name__)


class RunLog:
    """``log.csv`` of the run folder ``out`` and its log lines (``lines``: without a progress bar)."""

    def __init__(self, out: Path, steps: int, lines: bool):
        self.path, self.name, self.steps, self.lines = out / "log.csv", out.name, steps, lines
        self.losses, self.t_last = [], time.perf_counter()

    def resume_at(self, start: int) -> None:
        """Drop the rows after step ``start``: the interrupted run wrote them after its last
        checkpoint, and the resumed run writes them again."""
        if self.path.exists():
            with open(self.path, newline="") as f:
                rows = list(csv.reader(f))
            kept = rows[:1] + [r for r in rows[1:] if r and int(r[0]) <= start]
            if len(kept) < len(rows):
                with open(self.path, "w", newline="") as f:
                    csv.writer(f).writerows(kept)

    def exclude(self, seconds: float) -> None:
        """Leave ``seconds`` (a validation, a checkpoint) out of the current interval's steps/s."""
        self.t_last += seconds

    def _row(self, row) -> None:
        new = not self.path.exists()
        with open(self.path, "a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["step", "loss", "lr", "steps_per_s", "valid_rmse"])
            w.writerow(row)

    def interval(self, step: int, lr: float, bar: "tqdm", clock: TrainingClock) -> None:
        """Close a logging interval at ``step``: its mean loss and rate to ``log.csv``, the bar and the log."""
        rate = len(self.losses) / (time.perf_counter() - self.t_last)
        loss = float(np.mean(self.losses))
        left = (self.steps - step) / max(rate, 1e-9)
        if clock.budget_s is not None:  # the bar counts steps; a time budget may end the run sooner
            left = min(left, clock.budget_s - clock.elapsed())
        bar.set_postfix(loss=f"{loss:.4g}", steps_per_s=f"{rate:.2f}", min_left=f"{left / 60:.1f}")
        self._row([step, loss, lr, rate, ""])
        if self.lines:
            log.info("%s step %d/%d loss %.4g, %.2f steps/s, about %.0f s left", self.name, step, self.steps, loss,
                     rate, left)
        self.losses, self.t_last = [], time.perf_counter()

    def validation(self, step: int, rmse: float) -> None:
        """Record a validation's rollout RMSE."""
        log.info("%s step %d: validation rollout RMSE %.4g", self.name, step, rmse)
        self._row([step, "", "", "", rmse])


def logged_losses(log_csv: str | Path) -> list[list[float]]:
    """[[step, mean training loss of the interval ending there], ...] from a run's ``log.csv``."""
    with open(log_csv, newline="") as f:
        return [[int(r["step"]), float(r["loss"])] for r in csv.DictReader(f) if r["loss"]]
