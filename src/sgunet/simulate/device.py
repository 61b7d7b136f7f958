"""Where and in which precision a model runs: ``--device auto|cpu|cuda[:k]``, ``--precision fp32|bf16|auto``."""
from __future__ import annotations

import contextlib
import functools
import logging

import torch

PRECISIONS = ("fp32", "bf16", "auto")
log = logging.getLogger(__name__)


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
    """``precision`` if it is one of fp32 / bf16 / auto, else a ValueError naming the choices."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got '{precision}'")
    return precision


@functools.cache
def native_bf16(device: torch.device) -> bool:
    """Whether ``device`` multiplies bf16 matrices in hardware: a CUDA card that supports bf16
    without emulation, or a CPU with AVX512-BF16 or AMX. Elsewhere oneDNN converts every element
    and bf16 products run an order of magnitude slower than fp32 (an AVX2-only CPU:
    ``results/bench_train_step_avx2.json``, ``machine``)."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported(including_emulation=False)
    return device.type == "cpu" and (torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def effective_precision(device: torch.device, precision: str) -> str:
    """What runs on ``device``: ``auto`` is bf16 where :func:`native_bf16`, else fp32; an explicit
    bf16 without it stays bf16, with one warning per device."""
    if check_precision(precision) == "auto":
        return "bf16" if native_bf16(device) else "fp32"
    if precision == "bf16" and not native_bf16(device):
        _warn_emulated_bf16(device)
    return precision


@functools.cache
def _warn_emulated_bf16(device: torch.device) -> None:
    log.warning("precision bf16 on %s: no native bf16 matrix products here (%s), so bf16 runs several times "
                "slower than fp32; use --precision fp32 or auto", device,
                f"CPU capability {torch.backends.cpu.get_cpu_capability()}" if device.type == "cpu" else "GPU")


def autocast(device: torch.device, precision: str) -> contextlib.AbstractContextManager:
    """bf16 autocast for the MLPs (matrix products) on CPU and GPU; a no-op context for fp32 (and
    for ``auto`` where the device has no native bf16)."""
    if effective_precision(device, precision) == "fp32":
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16)
