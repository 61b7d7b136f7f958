"""Next-step training: noise, online normalisation, Adam with a decaying LR, gradient clipping, an
optional moving average of the weights, periodic rollout validation, best/last checkpoints,
bit-for-bit resume and DDP. The pieces live beside this file (``optim``, ``samples``,
``distributed``, ``runlog``); this module runs them."""
from __future__ import annotations

import json
import logging
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path

import torch

from ..config import RunConfig
from ..simulate.checkpoint import check_compatible, check_same_model, load_checkpoint, save_checkpoint
from ..simulate.dataset import TrajectoryDataset, dataset_for
from ..simulate.device import effective_precision
from ..simulate.evaluate import check_dimension, validation_scores
from ..simulate.metrics import HORIZONS
from ..simulate.simulator import LearnedSimulator
from .distributed import agreed, distributed, replicas_identical, run_device
from .optim import TrainingClock, WeightAverage, adam, lr_factor
from .runlog import RunLog
from .samples import StepBatchSampler, pushforward_batch, training_batches, training_set, unrolled_loss
from .signals import StopRequest

log = logging.getLogger(__name__)


class Optimisation:
    """Simulator, optimiser, LR schedule and optional regulariser of one run, with the best
    validation score and history: one optimiser step, checkpoints and their restoring."""

    def __init__(self, cfg: RunConfig, prepare: Callable | None, device: torch.device):
        tc = cfg.train
        self.cfg = cfg
        torch.manual_seed(tc.seed)
        self.simulator = LearnedSimulator(cfg.model, tc.loss_on_elements, tc.precision, tc.edge_loss, tc.contact_weight,
                                          tc.edge_loss_per_length)
        self.regularizer, self.report = prepare(self.simulator) if prepare is not None else (None, None)
        self.simulator.to(device)
        if tc.compile:
            self.simulator.compile()
        if self.regularizer is not None:
            self.regularizer.to(device)
        self.optimizer = adam(self.simulator.parameters(), tc.lr, device)
        self.clock = TrainingClock(tc.minutes)
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, lr_factor(tc, self.clock))
        self.average = WeightAverage(self.simulator, tc.ema_decay) if tc.ema_decay > 0 else None
        self.start, self.best, self.history, self.start_wall_s = 0, float("inf"), [], 0.0

    def inference(self) -> AbstractContextManager[LearnedSimulator]:
        """The simulator with the weights to validate and ship: the averaged ones when there are."""
        return nullcontext(self.simulator) if self.average is None else self.average.applied(self.simulator)

    def step(self, data_loss: Callable[[], torch.Tensor]) -> float:
        """One Adam step on the loss that ``data_loss()`` computes (with the simulator in training
        mode); returns that loss."""
        self.simulator.train()
        loss = data_loss()
        total = loss + (self.regularizer(self.simulator.model) if self.regularizer is not None else 0.0)
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        if self.cfg.train.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.simulator.parameters(), self.cfg.train.grad_clip)
        self.optimizer.step()
        self.scheduler.step()
        if self.average is not None:
            self.average.update(self.simulator)
        return loss.item()

    def checkpoint(self, path: Path, step: int) -> None:
        """``model``: the weights to evaluate (averaged when ``train.ema_decay``); with an average,
        the optimised weights and the average's state as well, for resuming."""
        weights = self.simulator.state_dict() if self.average is None else \
            self.average.averaged_state_dict(self.simulator)
        state = {"config": self.cfg.to_dict(), "model": weights, "optimizer": self.optimizer.state_dict(),
                 "scheduler": self.scheduler.state_dict(), "step": step, "best_valid": self.best,
                 "history": json.dumps(self.history), "wall_s": self.clock.elapsed(),
                 "closing_s": self.clock.closing_s}
        if self.average is not None:
            state["live_model"], state["average"] = self.simulator.state_dict(), self.average.state_dict()
        if self.regularizer is not None:
            state["regularizer"] = self.regularizer.state_dict()
        save_checkpoint(path, state)

    def restore(self, path: Path) -> None:
        """Continue from ``path`` exactly where it stopped (same model config required)."""
        state = load_checkpoint(path)
        check_same_model(state, self.cfg.model, str(path), "resume it with the config it was trained with")
        check_compatible(self.simulator, state["model"], str(path))
        if (self.average is None) != ("average" not in state):
            raise ValueError(f"{path}: was trained {'without' if self.average is not None else 'with'} "
                             f"train.ema_decay; resume it with the config it was trained with")
        self.simulator.load_state_dict(state.get("live_model", state["model"]))
        if self.average is not None:
            self.average.load_state_dict(state["average"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        if self.regularizer is not None and "regularizer" in state:
            self.regularizer.load_state_dict(state["regularizer"])
        self.start, self.best = int(state["step"]), float(state["best_valid"])
        self.history = json.loads(state["history"])
        # checkpoints from before the clock was saved: the last validation's time
        self.start_wall_s = state.get("wall_s", self.history[-1]["wall_s"] if self.history else 0.0)
        self.clock.closing_s = state.get("closing_s", 0.0)

    def validate(self, valid_set: TrajectoryDataset, step: int, out: Path, runlog: RunLog) -> None:
        """Roll the validation trajectories out, record the scores and keep ``best.pt``."""
        tc = self.cfg.train
        with self.inference() as simulator:
            scores = validation_scores(simulator, valid_set, tc.valid_trajectories, tc.valid_steps, tc.valid_batch)
        rmse = scores["rmse_all"]
        self.history.append({"step": step, "valid_rmse": rmse, "wall_s": self.clock.elapsed(),
                             **{f"valid_rmse_{h}": scores[f"rmse_{h}"] for h in HORIZONS}})
        runlog.validation(step, rmse)
        if rmse < self.best:
            self.best = rmse
            self.checkpoint(out / "best.pt", step)


def resolved_config(cfg: RunConfig | dict, steps: int | None = None, seed: int | None = None, fraction: int = 1,
                    precision: str | None = None) -> RunConfig:
    """The config a run records: steps, seed, fraction and precision filled in, the recipe checked."""
    cfg = cfg if isinstance(cfg, RunConfig) else RunConfig.from_dict(cfg)
    tc = cfg.train
    cfg = cfg.with_train(steps=tc.steps if steps is None else int(steps), seed=tc.seed if seed is None else int(seed),
                         fraction=int(fraction), precision=precision or tc.precision)
    tc = cfg.train
    for key in ("steps", "batch_size", "fraction", "valid_every", "log_every", "checkpoint_every", "unroll"):
        if getattr(tc, key) < 1:
            raise ValueError(f"train.{key} must be at least 1, got {getattr(tc, key)}")
    for key in ("lr", "minutes"):
        if getattr(tc, key) is not None and getattr(tc, key) <= 0:
            raise ValueError(f"train.{key} must be positive, got {getattr(tc, key)}")
    for key in ("edge_loss", "contact_weight", "grad_clip"):
        if getattr(tc, key) < 0:
            raise ValueError(f"train.{key} must be zero or positive, got {getattr(tc, key)}")
    if tc.edge_loss_per_length and tc.edge_loss == 0:
        raise ValueError("train.edge_loss_per_length weighs the edge loss: it needs train.edge_loss > 0")
    if tc.unroll > 1 and (tc.pushforward or cfg.model.history):
        raise ValueError("train.unroll runs without train.pushforward and model.history")
    return cfg


def checked_config(name_or_path: str, overrides: list[str], data_dir: str | Path, steps: int | None = None,
                   fraction: int = 1) -> RunConfig:
    """A config (a path or a shipped name, with overrides) checked for a run on ``data_dir`` before
    any work: its recipe (:func:`resolved_config`) and its dimension against the data's."""
    from ..config import load_config

    cfg = load_config(name_or_path, overrides)
    resolved_config(cfg, steps, None, fraction)
    check_dimension(cfg, dataset_for(cfg, data_dir, "train"), name_or_path)
    return cfg


def _training_step(run: Optimisation, model: torch.nn.Module, train_set: TrajectoryDataset, items: list | None,
                   batch, step: int, device: torch.device) -> float:
    """One optimiser step on the sample the recipe asks for at ``step``; returns its loss."""
    tc = run.cfg.train
    if tc.unroll > 1 and step >= tc.unroll_after:
        return run.step(lambda: unrolled_loss(run.simulator, train_set, items, tc.unroll))
    if batch is None and tc.pushforward > 0 and step >= tc.pushforward_after:
        batch = pushforward_batch(run.simulator, train_set, items, tc.pushforward)
    elif batch is None:
        batch = train_set[items]
    if device.type == "cuda" and batch.x_mesh.device.type == "cpu":
        batch = (batch.pin_memory() if items is not None else batch).to(device, non_blocking=True)
    return run.step(lambda: model(batch, accumulate=True))


def _fit(run: Optimisation, train_set: TrajectoryDataset, valid_set: TrajectoryDataset, out: Path,
         device: torch.device, rank: int, world: int, progress: bool) -> int:
    """Train from ``run.start`` to the last step or the end of the time budget; returns the step reached."""
    from tqdm import tqdm

    tc = run.cfg.train
    model = run.simulator if world == 1 else torch.nn.parallel.DistributedDataParallel(
        run.simulator, device_ids=[device.index] if device.type == "cuda" else None)
    runlog = RunLog(out, tc.steps, lines=not progress)
    if rank == 0:  # the one writer of log.csv
        runlog.resume_at(run.start)
    bar = tqdm(total=tc.steps, initial=run.start, desc=f"train {run.cfg.name}", disable=not progress or rank != 0)
    step = run.start
    sampler = StepBatchSampler(len(train_set), tc.batch_size, tc.seed, run.start, tc.steps, rank)
    run.clock.resume_at(run.start_wall_s)  # the budget counts training and validation, not the set-up
    # pushforward and unrolled losses need the model: their batches are built here
    workers = 0 if tc.pushforward > 0 or tc.unroll > 1 else tc.loader_workers
    with StopRequest() as stop:  # SIGTERM / SIGINT: last.pt after the step under way, then the signal's course
        for items, batch in ([] if run.clock.spent() else training_batches(train_set, sampler, workers, device)):
            runlog.losses.append(_training_step(run, model, train_set, items, batch, step, device))
            step += 1
            bar.update(1)
            if agreed(stop.signal is not None, world, device):
                if rank == 0:
                    run.checkpoint(out / "last.pt", step)
                    log.warning("%s: stopped by signal %d at step %d; last.pt written (go on with --resume)",
                                out, stop.signal or 0, step)
                stop.deliver()
            last = step == tc.steps or (run.clock.budget_s is not None and agreed(run.clock.spent(), world, device))
            if rank == 0:
                if step % tc.log_every == 0 or last:
                    runlog.interval(step, run.scheduler.get_last_lr()[0], bar, run.clock)
                t0 = run.clock.elapsed()
                if step % tc.valid_every == 0 or last:
                    run.validate(valid_set, step, out, runlog)
                if step % tc.checkpoint_every == 0 or last:
                    run.checkpoint(out / "last.pt", step)
                closing = run.clock.elapsed() - t0
                run.clock.closing_s = max(run.clock.closing_s, closing)
                runlog.exclude(closing)
            if last:
                break
    bar.close()
    return step


def train(cfg: RunConfig | dict, data_dir: str | Path, out_dir: str | Path, steps: int | None = None,
          seed: int | None = None, fraction: int = 1, resume: bool = False, prepare: Callable | None = None,
          progress: bool = True, splits: dict | None = None, device: str | None = None,
          precision: str | None = None) -> dict:
    """Train ``cfg`` on ``data_dir``; writes ``last.pt``, ``best.pt``, ``log.csv`` and ``summary.json``.

    ``prepare(simulator) -> (regularizer | None, report | None)`` initialises the model before
    training (fine-tuning: transfer mapping and the L2-SP penalty; a warm start: a checkpoint's
    weights); ``report`` ({key: record}) goes into the summary. ``splits`` = {"train": items,
    "valid": items} replaces the stored splits (see ``data.splits.reshuffled_splits``).
    ``device`` (auto|cpu|cuda[:k]) and ``precision`` (fp32|bf16|auto) override ``train.device`` /
    ``train.precision`` of the config; the summary records the precision that ran (``auto``
    resolved on this device). Everything is checked before ``out_dir`` is created.
    """
    splits = splits or {}
    cfg = resolved_config(cfg, steps, seed, fraction, precision)
    tc, out = cfg.train, Path(out_dir)
    device_ = run_device(device or tc.device)
    rank, world = distributed(device_)
    if tc.unroll > 1 and world > 1:
        raise ValueError("train.unroll runs without DDP")
    train_set = training_set(cfg, data_dir, tc.fraction, tc.seed, splits.get("train"))
    valid_set = dataset_for(cfg, data_dir, "valid", items=splits.get("valid"))
    check_dimension(cfg, train_set, "config")
    ran_in = effective_precision(device_, tc.precision)
    run = Optimisation(cfg, prepare, device_)
    if resume and (out / "last.pt").exists():
        run.restore(out / "last.pt")
        log.info("resumed %s at step %d", out, run.start)
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    log.info("%s: training on %s in %s (precision %s)", out, device_, ran_in, tc.precision)
    step = _fit(run, train_set, valid_set, out, device_, rank, world, progress)
    if step < tc.steps:
        log.info("%s: the time budget of %g min ended training at step %d of %d", out, tc.minutes, step, tc.steps)
    summary = {"config": cfg.to_dict(), "seed": tc.seed, "fraction": tc.fraction, "steps": step,
               "stopped_by": "steps" if step >= tc.steps else "minutes",
               "train_trajectories": len(train_set.items), "valid_trajectories": len(valid_set.items),
               "train_items": train_set.items, "valid_items": valid_set.items,
               "wall_time_s": run.clock.elapsed(), "best_valid_rmse": run.best, "history": run.history,
               "world_size": world, "device": str(device_), "precision_ran": ran_in,
               "cpu_threads": torch.get_num_threads()}
    if world > 1:
        summary["ddp_replicas_identical"] = replicas_identical(run.simulator)
    if run.report is not None:
        summary.update(run.report)
    if rank == 0:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
