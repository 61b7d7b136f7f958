"""Next-step training with noise, online normalisation, Adam with exponential LR decay, gradient
clipping, periodic rollout validation, best/last checkpoints, bit-for-bit resume and DDP."""
from __future__ import annotations

import csv
import json
import logging
import os
import time
from pathlib import Path

import numpy as np
import torch

from ..data.dataset import TrajectoryDataset, make_loader
from .checkpoint import check_compatible, load_checkpoint, save_checkpoint
from .rollout import evaluate_trajectory
from .simulator import LearnedSimulator

log = logging.getLogger(__name__)


def ratios_of(model_cfg: dict) -> list:
    return list(model_cfg.get("ratios", [])) if model_cfg["type"] == "sgunet" else []


def validate(simulator, dataset: TrajectoryDataset, contact_radius, num_traj: int, num_steps=None) -> float:
    """Mean rollout RMSE (all steps) over the first ``num_traj`` trajectories of ``dataset``."""
    scores = []
    for k in range(min(num_traj, len(dataset.items))):
        scores.append(evaluate_trajectory(simulator, dataset.trajectory(k), dataset.topology(k), contact_radius,
                                          num_steps)["rmse_all"])
    return float(np.mean(scores))


def _distributed():
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), world


def _lr_lambda(cfg_train: dict, total_steps: int):
    ratio = cfg_train.get("lr_final", cfg_train["lr"]) / cfg_train["lr"]
    return lambda step: ratio ** min(step / max(total_steps, 1), 1.0)


def train(cfg: dict, data_dir, out_dir, steps: int | None = None, seed: int | None = None, fraction: int = 1,
          resume: bool = False, prepare=None, progress: bool = True, splits: dict | None = None) -> dict:
    """Train ``cfg`` on ``data_dir``; writes ``last.pt``, ``best.pt``, ``log.csv`` and ``summary.json``.

    ``prepare(simulator) -> (regularizer | None, report | None)`` initialises the model before
    training (fine-tuning: transfer mapping and the L2-SP penalty). ``splits`` = {"train": items,
    "valid": items} replaces the stored splits (see ``data.dataset.reshuffled_splits``).
    """
    splits = splits or {}
    tc = cfg["train"]
    steps = int(steps if steps is not None else tc["steps"])
    seed = int(seed if seed is not None else tc.get("seed", 0))
    cfg = {**cfg, "train": {**tc, "steps": steps, "seed": seed, "fraction": fraction}}
    out = Path(out_dir)
    rank, world = _distributed()
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    simulator = LearnedSimulator(cfg["model"], tc.get("loss_on_elements", True))
    regularizer, report = prepare(simulator) if prepare is not None else (None, None)
    optimizer = torch.optim.Adam(simulator.parameters(), lr=tc["lr"])
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, _lr_lambda(tc, steps))
    dc = cfg["data"]
    ratios = ratios_of(cfg["model"])
    train_set = TrajectoryDataset(data_dir, "train", ratios, dc["contact_radius"], dc.get("noise_std", 0.0),
                                  fraction=fraction, seed=seed, items=splits.get("train"))
    valid_set = TrajectoryDataset(data_dir, "valid", ratios, dc["contact_radius"], items=splits.get("valid"))
    start, best, history = 0, float("inf"), []
    last_path = out / "last.pt"
    if resume and last_path.exists():
        state = load_checkpoint(last_path)
        if state["config"]["model"] != cfg["model"]:
            raise ValueError(f"{last_path}: was trained with model config {state['config']['model']}, not {cfg['model']}")
        check_compatible(simulator, state["model"], str(last_path))
        simulator.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        if regularizer is not None and "regularizer" in state:
            regularizer.load_state_dict(state["regularizer"])
        start, best, history = int(state["step"]), float(state["best_valid"]), json.loads(state["history"])
        log.info("resumed %s at step %d", out, start)
    model = simulator
    if world > 1:
        model = torch.nn.parallel.DistributedDataParallel(simulator)

    def checkpoint(path, step):
        state = {"config": cfg, "model": simulator.state_dict(), "optimizer": optimizer.state_dict(),
                 "scheduler": scheduler.state_dict(), "step": step, "best_valid": best,
                 "history": json.dumps(history)}
        if regularizer is not None:
            state["regularizer"] = regularizer.state_dict()
        save_checkpoint(path, state)

    loader = make_loader(train_set, tc["batch_size"], seed, start, steps, rank, tc.get("num_workers", 0))
    log_path = out / "log.csv"
    t_start, t_last, losses = time.perf_counter(), time.perf_counter(), []
    from tqdm import tqdm

    bar = tqdm(total=steps, initial=start, desc=f"train {cfg.get('name', '')}", disable=not progress or rank != 0)
    step = start
    for batch in loader:
        simulator.train()
        loss = model(batch, accumulate=True)
        total = loss + (regularizer(simulator.model) if regularizer is not None else 0.0)
        optimizer.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(simulator.parameters(), tc.get("grad_clip", 1.0))
        optimizer.step()
        scheduler.step()
        step += 1
        losses.append(loss.item())
        bar.update(1)
        if rank != 0:
            continue
        if step % tc.get("log_every", 50) == 0 or step == steps:
            rate = len(losses) / (time.perf_counter() - t_last)
            bar.set_postfix(loss=f"{np.mean(losses):.4g}", steps_per_s=f"{rate:.2f}")
            new = not log_path.exists()
            with open(log_path, "a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(["step", "loss", "lr", "steps_per_s", "valid_rmse"])
                w.writerow([step, np.mean(losses), scheduler.get_last_lr()[0], rate, ""])
            losses, t_last = [], time.perf_counter()
        if step % tc.get("valid_every", 1000) == 0 or step == steps:
            rmse = validate(simulator, valid_set, dc["contact_radius"], tc.get("valid_trajectories", 10),
                            tc.get("valid_steps"))
            history.append({"step": step, "valid_rmse": rmse})
            with open(log_path, "a", newline="") as f:
                csv.writer(f).writerow([step, "", "", "", rmse])
            if rmse < best:
                best = rmse
                checkpoint(out / "best.pt", step)
        if step % tc.get("checkpoint_every", 500) == 0 or step == steps:
            checkpoint(last_path, step)
    bar.close()
    summary = {"config": cfg, "seed": seed, "fraction": fraction, "steps": steps,
               "train_trajectories": len(train_set.items), "valid_trajectories": len(valid_set.items),
               "train_items": train_set.items, "valid_items": valid_set.items,
               "wall_time_s": time.perf_counter() - t_start, "best_valid_rmse": best, "history": history,
               "world_size": world}
    if world > 1:
        summary["ddp_replicas_identical"] = _replicas_identical(simulator)
    if report is not None:
        summary["transfer"] = report
    if rank == 0:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _replicas_identical(module) -> bool:
    import torch.distributed as dist

    flat = torch.cat([p.detach().reshape(-1) for p in module.parameters()])
    gathered = [torch.empty_like(flat) for _ in range(dist.get_world_size())]
    dist.all_gather(gathered, flat)
    return all(torch.equal(gathered[0], g) for g in gathered[1:])
