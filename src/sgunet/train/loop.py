"""Next-step training with noise, online normalisation, Adam with exponential LR decay, gradient
clipping, an optional moving average of the weights, periodic rollout validation, best/last
checkpoints, bit-for-bit resume and DDP."""
from __future__ import annotations

import csv
import json
import math
import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from pathlib import Path

import numpy as np
import torch

from .dataset import StepBatchSampler, TrajectoryDataset
from ..graph.batch import GraphBatch
from ..graph.builder import GraphBuilder, stacked
from .device import effective_precision, resolve_device
from .checkpoint import check_compatible, check_same_model, load_checkpoint, save_checkpoint
from .rollout import advanced, learned_step, rollout_many, score_rollout
from .metrics import HORIZONS
from .simulator import LearnedSimulator

log = logging.getLogger(__name__)


def ratios_of(model_cfg: dict) -> list:
    """Pooling ratio per GUnet stage of a model config ([] for MGN)."""
    return list(model_cfg.get("ratios", [])) if model_cfg["type"] == "sgunet" else []


def dataset_for(cfg: dict, data_dir: str | Path, split: str, **kwargs) -> TrajectoryDataset:
    """The data set of ``split`` as the config's model and data section need it (pooling ratios,
    contact radius, continuity rule); ``kwargs`` go to :class:`TrajectoryDataset`."""
    dc = cfg["data"]
    kwargs.setdefault("allow_discontinuous", bool(dc.get("allow_discontinuous", False)))
    kwargs.setdefault("cache_mb", float(dc.get("cache_mb", 4096)))
    kwargs.setdefault("history", bool(cfg["model"].get("history", False)))
    return TrajectoryDataset(data_dir, split, ratios_of(cfg["model"]), dc["contact_radius"],
                             contact_radius_h=dc.get("contact_radius_h"), **kwargs)


def training_set(cfg: dict, data_dir: str | Path, fraction: int = 1, seed: int = 0,
                 items: list | None = None) -> TrajectoryDataset:
    """The training trajectories (``items``, else the stored training split) with the config's
    training noise (``data.noise_*``, time, smooth and history noise); ``1/fraction`` of them,
    chosen by ``seed``."""
    dc = cfg["data"]
    return dataset_for(cfg, data_dir, "train", noise_std=dc.get("noise_std", 0.0),
                       noise_draw=dc.get("noise_draw", "fixed"),
                       time_noise=dc.get("time_noise", 0), smooth_noise_std=dc.get("smooth_noise_std", 0.0),
                       smooth_noise_hops=dc.get("smooth_noise_hops", 16),
                       history_noise_std=dc.get("history_noise_std", 0.0), fraction=fraction, seed=seed, items=items)


def validate(simulator: LearnedSimulator, dataset: TrajectoryDataset, num_traj: int, num_steps: int | None = None,
             batch: int = 1) -> dict[str, float]:
    """Mean rollout scores over the first ``num_traj`` trajectories of ``dataset``, rolled out
    ``batch`` at a time (one batched forward per step: far fewer, larger calls on a GPU; the same
    RMSE to rounding): ``rmse_all`` (all steps: what picks the best checkpoint) and ``rmse_<h>``
    over the first h steps for h in ``metrics.HORIZONS`` (how the error grows along a rollout)."""
    scores, count = [], min(num_traj, len(dataset.items))
    for start in range(0, count, max(batch, 1)):
        ks = list(range(start, min(start + max(batch, 1), count)))
        preds, wall = rollout_many(simulator, [dataset.trajectory(k) for k in ks], [dataset.topology(k) for k in ks],
                                   [dataset.radius(k) for k in ks], num_steps)
        scores += [score_rollout(dataset.trajectory(k), dataset.topology(k), pred, wall) for k, pred in zip(ks, preds)]
    keys = ["rmse_all"] + [f"rmse_{h}" for h in HORIZONS]
    return {key: float(np.mean([s[key] for s in scores])) for key in keys}


def _distributed(device: torch.device):
    """(rank, world size) under ``torchrun``; nccl for GPUs, gloo for CPUs."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return dist.get_rank(), world


def _run_device(spec: str | None) -> torch.device:
    """The device of this process: under ``torchrun`` on GPUs, the local rank's GPU."""
    device = resolve_device(spec)
    if device.type == "cuda" and int(os.environ.get("WORLD_SIZE", "1")) > 1:
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
    if device.type == "cuda":
        torch.cuda.set_device(device)
    return device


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


def _lr_lambda(cfg_train: dict, total_steps: int, clock: TrainingClock | None = None):
    """LR factor per step: linear warm-up over ``lr_warmup`` steps, then ``lr_schedule``
    (``exponential`` or ``cosine``) from ``lr`` to ``lr_final`` at ``total_steps`` or, with a
    time budget, at the end of the budget if that comes first."""
    ratio = cfg_train.get("lr_final", cfg_train["lr"]) / cfg_train["lr"]
    warmup = int(cfg_train.get("lr_warmup", 0))
    schedule = cfg_train.get("lr_schedule", "exponential")
    if schedule not in ("exponential", "cosine"):
        raise ValueError(f"train.lr_schedule must be 'exponential' or 'cosine', got '{schedule}'")

    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        progress = min((step - warmup) / max(total_steps - warmup, 1), 1.0)
        if clock is not None:
            progress = max(progress, clock.fraction())
        if schedule == "cosine":  # Python floats: numpy scalars would break weights_only checkpoint loading
            return ratio + (1 - ratio) * 0.5 * (1 + math.cos(math.pi * progress))
        return ratio ** progress

    return factor


def _built(batch: GraphBatch) -> GraphBatch:
    """The ``DataLoader``'s collate function: the data set returns whole batches."""
    return batch


def training_batches(dataset: TrajectoryDataset, sampler: StepBatchSampler, workers: int,
                     device: torch.device) -> Iterator[tuple[list | None, GraphBatch | None]]:
    """``(items, None)`` per step for this process to build, or with ``workers`` > 0 ``(None,
    batch)`` built ahead by that many worker processes (a ``DataLoader``; page-locked for a GPU).
    The same batches either way: a sample depends only on its item (index, noise seed)."""
    if workers <= 0:
        yield from ((items, None) for items in sampler)
        return
    # each item of the sampler is a whole batch's list: the data set builds it as one graph
    loader = torch.utils.data.DataLoader(dataset, sampler=sampler, batch_size=None, collate_fn=_built,
                                         num_workers=workers, pin_memory=device.type == "cuda", prefetch_factor=4)
    yield from ((None, batch) for batch in loader)


def _own_rollout_start(dataset: TrajectoryDataset, items: list, device: torch.device) -> tuple[list, list, GraphBuilder]:
    """For a batch rolled by the model: the samples' (trajectory, step), their trajectories and the
    builder of their batch graph on ``device``."""
    located = [dataset.locate(index) for index, _ in items]
    ks = [k for k, _ in located]
    builder = GraphBuilder([dataset.topology(k) for k in ks],
                           [dataset.trajectory(k)["mesh_pos"].astype(np.float64) for k in ks],
                           [dataset.radius(k) for k in ks], device)
    return located, ks, builder


def _stored_states(dataset: TrajectoryDataset, ks: list, steps: list, device: torch.device) -> torch.Tensor:
    """Each sample's stored x at its own step, as one batch [N, d] float64 on ``device``."""
    return stacked([dataset.trajectory(k)["world_pos"][s] for k, s in zip(ks, steps)], device)


def pushforward_batch(simulator: LearnedSimulator, dataset: TrajectoryDataset, items: list, unroll: int) -> GraphBatch:
    """A training batch whose inputs are the model's own predictions ("pushforward", Brandstetter
    et al. 2022): each sample (trajectory k, step t) starts from the noisy true state at
    t - unroll, is rolled ``unroll`` steps by the model without gradient, and is trained to reach
    the true x^{t+1} from there. The model so learns to correct the errors it makes itself,
    which i.i.d. input noise alone does not show it. Built on the simulator's device."""
    device = simulator.device
    located, ks, builder = _own_rollout_start(dataset, items, device)
    starts = [max(t - unroll, 0) for _, t in located]

    def world(steps):
        return _stored_states(dataset, ks, steps, device)

    x = stacked([dataset.noisy_state(k, t0, seed) for k, t0, (_, seed) in zip(ks, starts, items)], device)
    previous = stacked([dataset.previous_state(k, t0) for k, t0 in zip(ks, starts)], device) if dataset.history else None
    # each node's steps to unroll: its sample's t - t0 (a sample at t = 0 has none)
    lengths = [t - t0 for (_, t), t0 in zip(located, starts)]
    node_steps = torch.repeat_interleave(torch.tensor(lengths, device=device), torch.tensor(builder.num_mesh, device=device))
    for j in range(max(lengths)):
        active = node_steps > j
        y = learned_step(simulator, builder, x, world([min(t0 + j + 1, t) for (_, t), t0 in zip(located, starts)]),
                         previous, active)
        if previous is not None:
            previous = torch.where(active[:, None], x, previous)
        x = y
    return builder.batch(x, world([t + 1 for _, t in located]), previous)


def unrolled_loss(simulator: LearnedSimulator, dataset: TrajectoryDataset, items: list, unroll: int) -> torch.Tensor:
    """The training loss of ``unroll`` consecutive steps of the model's own rollout, with the
    gradient through all of them (backpropagation through time, "unrolled training": Um et al.
    2020, List et al. 2022). Each sample (trajectory k, step t) starts from the noisy true state at
    t0 = min(t, its last step - unroll + 1) and is rolled ``unroll`` steps; each step is scored
    against the true next state from where the model has got to, so the loss is the position error
    after every step, and its gradient reaches the earlier steps that caused it (pushforward's
    stop-gradient cuts that path). The mean of the steps' losses; the normalisers accumulate the
    first step only (true states). Built on the simulator's device."""
    device = simulator.device
    located, ks, builder = _own_rollout_start(dataset, items, device)
    starts = [min(t, dataset.steps[k] - unroll) for k, t in located]
    if min(starts) < 0:
        raise ValueError(f"train.unroll={unroll} needs trajectories of at least {unroll} steps; "
                         f"{dataset.store.root} has one of {min(dataset.steps[k] for k in ks)}")
    x = stacked([dataset.noisy_state(k, t0, seed) for k, t0, (_, seed) in zip(ks, starts, items)], device)
    total = 0.0
    for j in range(unroll):
        x_next = _stored_states(dataset, ks, [t0 + j + 1 for t0 in starts], device)
        loss, delta = simulator.loss_and_delta(builder.batch(x, x_next), accumulate=j == 0)
        total = total + loss
        x = advanced(builder, x, x_next, delta)
    return total / unroll


def _resolved(cfg: dict, steps, seed, fraction: int, precision) -> dict:
    """The config this run records: steps, seed, fraction and precision filled in."""
    tc = cfg["train"]
    return {**cfg, "train": {**tc, "steps": int(steps if steps is not None else tc["steps"]),
                             "seed": int(seed if seed is not None else tc.get("seed", 0)), "fraction": fraction,
                             "precision": precision or tc.get("precision", "fp32")}}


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


class _Optimisation:
    """Simulator, optimiser, LR schedule and optional regulariser of one run, with the best
    validation score and history: one optimiser step, checkpoints and their restoring."""

    def __init__(self, cfg: dict, prepare, device: torch.device):
        tc = cfg["train"]
        self.cfg = cfg
        torch.manual_seed(tc["seed"])
        self.simulator = LearnedSimulator(cfg["model"], tc.get("loss_on_elements", True), tc["precision"])
        self.regularizer, self.report = prepare(self.simulator) if prepare is not None else (None, None)
        self.simulator.to(device)
        if tc.get("compile", False):
            self.simulator.compile()
        if self.regularizer is not None:
            self.regularizer.to(device)
        self.optimizer = adam(self.simulator.parameters(), tc["lr"], device)
        self.clock = TrainingClock(tc.get("minutes"))
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, _lr_lambda(tc, tc["steps"], self.clock))
        self.grad_clip = tc.get("grad_clip", 1.0)
        decay = float(tc.get("ema_decay", 0.0))
        self.average = WeightAverage(self.simulator, decay) if decay > 0 else None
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
        torch.nn.utils.clip_grad_norm_(self.simulator.parameters(), self.grad_clip)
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
        state = {"config": self.cfg, "model": weights, "optimizer": self.optimizer.state_dict(),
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
        check_same_model(state, self.cfg["model"], str(path), "resume it with the config it was trained with")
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


class _RunLog:
    """``log.csv`` (step, loss, lr, steps/s, validation RMSE) and, without a progress bar, a readable
    log line per interval (demo workers, experiment grids)."""

    def __init__(self, out: Path, steps: int, lines: bool):
        self.path, self.name, self.steps, self.lines = out / "log.csv", out.name, steps, lines
        self.losses, self.t_last = [], time.perf_counter()

    def _row(self, row) -> None:
        new = not self.path.exists()
        with open(self.path, "a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["step", "loss", "lr", "steps_per_s", "valid_rmse"])
            w.writerow(row)

    def interval(self, step: int, lr: float, bar, clock: TrainingClock) -> None:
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
        log.info("%s step %d: validation rollout RMSE %.4g", self.name, step, rmse)
        self._row([step, "", "", "", rmse])


def logged_losses(log_csv: str | Path) -> list[list[float]]:
    """[[step, mean training loss of the interval ending there], ...] from a run's ``log.csv``."""
    with open(log_csv, newline="") as f:
        return [[int(r["step"]), float(r["loss"])] for r in csv.DictReader(f) if r["loss"]]


def train(cfg: dict, data_dir: str | Path, out_dir: str | Path, steps: int | None = None, seed: int | None = None,
          fraction: int = 1, resume: bool = False, prepare: Callable | None = None, progress: bool = True, splits: dict | None = None,
          device: str | None = None, precision: str | None = None) -> dict:
    """Train ``cfg`` on ``data_dir``; writes ``last.pt``, ``best.pt``, ``log.csv`` and ``summary.json``.

    ``prepare(simulator) -> (regularizer | None, report | None)`` initialises the model before
    training (fine-tuning: transfer mapping and the L2-SP penalty; a warm start: a checkpoint's
    weights); ``report`` ({key: record}) goes into the summary. ``splits`` = {"train": items,
    "valid": items} replaces the stored splits (see ``data.splits.reshuffled_splits``).
    ``device`` (auto|cpu|cuda[:k]) and ``precision`` (fp32|bf16|auto) override ``train.device`` /
    ``train.precision`` of the config; the summary records the precision that ran (``auto``
    resolved on this device).
    """
    from tqdm import tqdm

    splits = splits or {}
    cfg = _resolved(cfg, steps, seed, fraction, precision)
    tc = cfg["train"]
    steps, seed = tc["steps"], tc["seed"]
    out = Path(out_dir)
    run_device = _run_device(device or tc.get("device", "auto"))
    rank, world = _distributed(run_device)
    pushed, unrolled = int(tc.get("pushforward", 0)), int(tc.get("unroll", 1))
    if unrolled > 1 and (pushed or world > 1 or cfg["model"].get("history")):
        raise ValueError("train.unroll runs without train.pushforward, DDP and model.history")
    ran_in = effective_precision(run_device, tc["precision"])
    log.info("%s: training on %s in %s (precision %s)", out, run_device, ran_in, tc["precision"])
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    run = _Optimisation(cfg, prepare, run_device)
    train_set = training_set(cfg, data_dir, fraction, seed, splits.get("train"))
    valid_set = dataset_for(cfg, data_dir, "valid", items=splits.get("valid"))
    if resume and (out / "last.pt").exists():
        run.restore(out / "last.pt")
        log.info("resumed %s at step %d", out, run.start)
    model = run.simulator
    if world > 1:
        model = torch.nn.parallel.DistributedDataParallel(
            run.simulator, device_ids=[run_device.index] if run_device.type == "cuda" else None)
    runlog = _RunLog(out, steps, lines=not progress)
    bar = tqdm(total=steps, initial=run.start, desc=f"train {cfg.get('name', '')}", disable=not progress or rank != 0)
    step = run.start
    sampler = StepBatchSampler(len(train_set), tc["batch_size"], seed, run.start, steps, rank)
    run.clock.resume_at(run.start_wall_s)  # the budget counts training and validation, not the set-up
    # pushforward and unrolled losses need the model: their batches are built here
    workers = 0 if pushed > 0 or unrolled > 1 else int(tc.get("loader_workers", 0))
    for items, batch in ([] if run.clock.spent() else training_batches(train_set, sampler, workers, run_device)):
        if unrolled > 1 and step >= int(tc.get("unroll_after", 0)):
            runlog.losses.append(run.step(lambda: unrolled_loss(run.simulator, train_set, items, unrolled)))
        else:
            if batch is None and pushed > 0 and step >= int(tc.get("pushforward_after", 0)):
                batch = pushforward_batch(run.simulator, train_set, items, pushed)
            elif batch is None:
                batch = train_set[items]
            if run_device.type == "cuda" and batch.x_mesh.device.type == "cpu":
                batch = (batch if workers else batch.pin_memory()).to(run_device, non_blocking=True)
            runlog.losses.append(run.step(lambda: model(batch, accumulate=True)))
        step += 1
        bar.update(1)
        last = step == steps or (run.clock.budget_s is not None and _agreed(run.clock.spent(), world, run_device))
        if rank == 0:
            if step % tc.get("log_every", 50) == 0 or last:
                runlog.interval(step, run.scheduler.get_last_lr()[0], bar, run.clock)
            closing = run.clock.elapsed()
            if step % tc.get("valid_every", 1000) == 0 or last:
                with run.inference() as simulator:
                    scores = validate(simulator, valid_set, tc.get("valid_trajectories", 10), tc.get("valid_steps"),
                                      tc.get("valid_batch", 1))
                rmse = scores["rmse_all"]
                run.history.append({"step": step, "valid_rmse": rmse, "wall_s": run.clock.elapsed(),
                                    **{f"valid_rmse_{h}": scores[f"rmse_{h}"] for h in HORIZONS}})
                runlog.validation(step, rmse)
                if rmse < run.best:
                    run.best = rmse
                    run.checkpoint(out / "best.pt", step)
            if step % tc.get("checkpoint_every", 500) == 0 or last:
                run.checkpoint(out / "last.pt", step)
            run.clock.closing_s = max(run.clock.closing_s, run.clock.elapsed() - closing)
        if last:
            break
    bar.close()
    if step < steps:
        log.info("%s: the time budget of %g min ended training at step %d of %d", out, tc["minutes"], step, steps)
    summary = {"config": cfg, "seed": seed, "fraction": fraction, "steps": step,
               "stopped_by": "steps" if step >= steps else "minutes",
               "train_trajectories": len(train_set.items), "valid_trajectories": len(valid_set.items),
               "train_items": train_set.items, "valid_items": valid_set.items,
               "wall_time_s": run.clock.elapsed(), "best_valid_rmse": run.best, "history": run.history,
               "world_size": world, "device": str(run_device), "precision_ran": ran_in}
    if world > 1:
        summary["ddp_replicas_identical"] = _replicas_identical(run.simulator)
    if run.report is not None:
        summary.update(run.report)
    if rank == 0:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _agreed(flag: bool, world: int, device: torch.device) -> bool:
    """Rank 0's ``flag`` on every rank (a time budget must end all replicas at the same step)."""
    if world == 1:
        return flag
    import torch.distributed as dist

    t = torch.tensor([float(flag)], device=device)
    dist.broadcast(t, 0)
    return bool(t.item())


def _replicas_identical(module) -> bool:
    import torch.distributed as dist

    flat = torch.cat([p.detach().reshape(-1) for p in module.parameters()])
    gathered = [torch.empty_like(flat) for _ in range(dist.get_world_size())]
    dist.all_gather(gathered, flat)
    return all(torch.equal(gathered[0], g) for g in gathered[1:])
