"""Where and in which precision a model runs: ``--device auto|cpu|cuda[:k]``, ``--precision fp32|bf16``."""
from __future__ import annotations

import contextlib

import torch

PRECISIONS = ("fp32", "bf16")


def resolve_device(spec: str | None = "auto") -> torch.device:
    """``auto`` -> the first CUDA device if there is one, else the CPU; ``cpu``; ``cuda`` / ``cuda:k``.

    Raises ``ValueError`` (one line) for CUDA on a machine without it or a device index it lacks."""
    spec = (spec or "auto").strip().lower()
    if spec == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(spec)
    except RuntimeError as exc:
        raise ValueError(f"--device '{spec}': not a device (use auto, cpu, cuda or cuda:K)") from exc
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"--device {spec}: CUDA is not available on this machine "
                             f"(torch {torch.__version__}, no usable GPU); use --device cpu or auto")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise ValueError(f"--device {spec}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    elif device.type != "cpu":
        raise ValueError(f"--device '{spec}': only cpu and cuda devices are supported")
    return device


def check_precision(precision: str) -> str:
    """``precision`` if it is one of fp32 / bf16, else a ValueError naming the choices."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got '{precision}'")
    return precision


def autocast(device: torch.device, precision: str) -> contextlib.AbstractContextManager:
    """bf16 autocast for the MLPs (matrix products) on CPU and GPU; a no-op context for fp32."""
    if check_precision(precision) == "fp32":
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16)
