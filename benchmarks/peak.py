"""The machine's matrix-product rate, measured in the benchmark's own run so that achieved GFLOP/s
can be read against it: a model whose every FLOP is a matrix product cannot beat FLOPs / peak."""
import time

import torch

from sgunet.simulate.device import native_bf16


def gemm_gflop_per_s(rows: int, inner: int, cols: int, dtype: torch.dtype, device: torch.device, repeats: int = 10,
                     budget_s: float = 5.0) -> float:
    """GFLOP/s of ``[rows, inner] @ [inner, cols]`` in ``dtype`` on ``device``: the median of up to
    ``repeats`` timed products after two warm-ups, fewer where they would take over ``budget_s``
    (bf16 without native support: a 2048³ product takes about a minute on one thread)."""
    a = torch.randn(rows, inner, device=device).to(dtype)
    b = torch.randn(inner, cols, device=device).to(dtype)
    times, spent = [], 0.0
    for i in range(repeats + 2):
        if device.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        a @ b
        if device.type == "cuda":
            torch.cuda.synchronize()
        dt = time.perf_counter() - t0
        spent += dt
        if i >= 2 or spent > budget_s:  # the first two warm up the kernels, unless they are that slow
            times.append(dt)
        if spent > budget_s:
            break
    return 2 * rows * inner * cols / sorted(times)[len(times) // 2] / 1e9


def machine_peaks(latent: int, device: torch.device) -> dict:
    """GFLOP/s of fp32 and bf16 products at a message-passing layer's shape (100k edges x latent x
    latent) and at a large square (2048^3), the best this device's library reaches; whether the
    device multiplies bf16 natively (``native_bf16``) and, on a CPU, the vector ISA torch uses."""
    rates = {f"{name}_{tag}_gflop_per_s": gemm_gflop_per_s(*shape, dtype, device)
             for name, dtype in (("fp32", torch.float32), ("bf16", torch.bfloat16))
             for tag, shape in (("edge_layer", (100_000, latent, latent)), ("square", (2048, 2048, 2048)))}
    rates["native_bf16"] = native_bf16(device)
    if device.type == "cpu":
        rates["cpu_capability"] = torch.backends.cpu.get_cpu_capability()
    return rates
