"""DistributedDataParallel plumbing of a run under ``torchrun``: rank and world size, each rank's
device, rank 0's decisions broadcast to all, and the check that the replicas stayed identical."""
from __future__ import annotations

import os

import torch

from ..simulate.device import resolve_device


def distributed(device: torch.device) -> tuple[int, int]:
    """(rank, world size) under ``torchrun``; nccl for GPUs, gloo for CPUs."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return dist.get_rank(), world


def run_device(spec: str | None) -> torch.device:
    """The device of this process: under ``torchrun`` on GPUs, the local rank's GPU."""
    device = resolve_device(spec)
    if device.type == "cuda" and int(os.environ.get("WORLD_SIZE", "1")) > 1:
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
    if device.type == "cuda":
        torch.cuda.set_device(device)
    return device


def agreed(flag: bool, world: int, device: torch.device) -> bool:
    """Rank 0's ``flag`` on every rank (a time budget must end all replicas at the same step)."""
    if world == 1:
        return flag
    import torch.distributed as dist

    t = torch.tensor([float(flag)], device=device)
    dist.broadcast(t, 0)
    return bool(t.item())


def replicas_identical(module: torch.nn.Module) -> bool:
    """Whether every rank holds bit-identical parameters (all-gathered and compared)."""
    import torch.distributed as dist

    flat = torch.cat([p.detach().reshape(-1) for p in module.parameters()])
    gathered = [torch.empty_like(flat) for _ in range(dist.get_world_size())]
    dist.all_gather(gathered, flat)
    return all(torch.equal(gathered[0], g) for g in gathered[1:])
