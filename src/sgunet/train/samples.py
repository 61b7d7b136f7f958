"""How training samples are made: the training split with the config's noise, the batches each step
draws (the same after a resume), batches built ahead by worker processes, and the two kinds of
sample that run the model itself (pushforward and unrolled)."""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch

from ..config import RunConfig
from ..graph.batch import GraphBatch
from ..graph.builder import GraphBuilder, stacked
from ..simulate.dataset import TrajectoryDataset, dataset_for
from ..simulate.rollout import advanced, learned_step
from ..simulate.simulator import LearnedSimulator


def training_set(cfg: RunConfig, data_dir: str | Path, fraction: int = 1, seed: int = 0,
                 items: list | None = None) -> TrajectoryDataset:
    """The training trajectories (``items``, else the stored training split) with the config's
    training noise (``data.noise_*``, time, smooth and history noise); ``1/fraction`` of them,
    chosen by ``seed``."""
    dc = cfg.data
    return dataset_for(cfg, data_dir, "train", noise_std=dc.noise_std, noise_draw=dc.noise_draw,
                       time_noise=dc.time_noise, smooth_noise_std=dc.smooth_noise_std,
                       smooth_noise_hops=dc.smooth_noise_hops, history_noise_std=dc.history_noise_std,
                       noise_correction=dc.noise_correction,
                       fraction=fraction, seed=seed, items=items)


class StepBatchSampler(torch.utils.data.Sampler):
    """Batches of ``(index, noise_seed)`` that depend only on (seed, step, rank): a resumed run
    draws exactly the batches the uninterrupted run would have drawn."""

    def __init__(self, num_samples: int, batch_size: int, seed: int, start_step: int, end_step: int, rank: int = 0):
        self.num_samples, self.batch_size, self.seed = num_samples, batch_size, seed
        self.start_step, self.end_step, self.rank = start_step, end_step, rank

    def __len__(self):
        return max(0, self.end_step - self.start_step)

    def __iter__(self):
        for step in range(self.start_step, self.end_step):
            rng = np.random.default_rng([self.seed, step, self.rank])
            idx = rng.integers(0, self.num_samples, self.batch_size)
            seeds = rng.integers(0, 2 ** 31, self.batch_size)
            yield [(int(i), int(s)) for i, s in zip(idx, seeds)]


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
    return located, ks, GraphBuilder([dataset.static_graph(k) for k in ks], device)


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
