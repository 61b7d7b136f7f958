"""Training steps/s (forward + backward + Adam) of the first version's path (fp32, its Graph-Net
block: ``first_version.py``, per-tensor Adam) against today's block (and fused Adam, as in
``sgunet train``) in fp32, the bf16-autocast path and bf16 + ``torch.compile`` (``train.compile:
true``; compile time reported, not counted per step), measured in the same run, with the achieved
GFLOP/s of each (``torch.utils.flop_counter``, counted on the eager model) next to the machine's matrix-product rate measured in the same run (``peak.py``).
The compiled path runs in ``--precision auto`` (``fast_precision``: bf16 where the device multiplies
bf16 natively, fp32 elsewhere, where bf16 autocast is slower than fp32), under ``compiled_<precision>``:
2D deformable-plate configs at batch 16, 3D deforming-plate configs at batch 2; beside them
``batch_build_s``, building one such batch on the host (``graph/builder.py``). Prints JSON.

``--cache DIR`` keeps the generated training samples in ``DIR/<scenario>`` (generated where
missing), so a GPU machine without gmsh uses samples prepared on a CPU machine
(``scripts/gpu_prepare.sh``); ``--prepare`` only fills the cache.

Like the ``sgunet`` command, it sets ``keep_freed_host_memory`` (``SGUNET_HOST_MEMORY=default`` in
the environment leaves glibc's and torch's defaults; see ``host_memory.py``).

Usage: python benchmarks/train_step.py [--repeats 5] [--device cpu|cuda] [--vertices-3d 640] [--no-compile]
       [--cache DIR [--prepare]]"""
import argparse
import contextlib
import json
import sys
import tempfile
import time
from pathlib import Path

from sgunet.host_memory import keep_freed_host_memory

KEPT = keep_freed_host_memory()  # before torch's first allocation, as the sgunet command does

import torch
from torch.utils.flop_counter import FlopCounterMode

from first_version import first_version_blocks
from peak import machine_peaks

from sgunet.config import load_config
from sgunet.data.generate import generate
from sgunet.simulate.device import effective_precision, resolve_device
from sgunet.simulate.dataset import dataset_for
from sgunet.train.optim import adam
from sgunet.simulate.simulator import LearnedSimulator


def step_fn(sim, opt, batch):
    def step():
        loss = sim(batch, accumulate=True)
        opt.zero_grad()
        loss.backward()
        opt.step()
        return loss
    return step


def measure(cfg, batch, precision, repeats, device, compiled=False, first_version=False):
    torch.manual_seed(0)
    sim = LearnedSimulator(cfg.model, precision=precision).to(device)
    # the first version's Adam looped over the parameters; today's training runs' is fused
    opt = torch.optim.Adam(sim.parameters(), 1e-4) if first_version else adam(sim.parameters(), 1e-4, device)
    step = step_fn(sim, opt, batch)
    with first_version_blocks() if first_version else contextlib.nullcontext():
        return _timed(sim, step, repeats, device, compiled)


def _timed(sim, step, repeats, device, compiled):
    with FlopCounterMode(display=False) as counter:
        step()
    compile_s = None
    if compiled:
        sim.compile()
        t0 = time.perf_counter()
        step()
        compile_s = time.perf_counter() - t0
    for _ in range(2):
        step()
    times = []
    for _ in range(repeats):
        if device.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        step()
        if device.type == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - t0)
    seconds = sorted(times)[len(times) // 2]
    out = {"s_per_step": seconds, "steps_per_s": 1 / seconds, "gflop_per_step": counter.get_total_flops() / 1e9,
           "achieved_gflop_per_s": counter.get_total_flops() / 1e9 / seconds}
    if compiled:
        out["compile_s"] = compile_s
        out["stayed_compiled"] = sim._compiled is not None
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--device", default="cpu")
    p.add_argument("--vertices-3d", type=int, default=640, help="3D plate size (Table 3 runs: ~640)")
    p.add_argument("--no-compile", action="store_true", help="leave out the compiled path")
    p.add_argument("--cache", type=Path, help="folder of the generated samples (read, and filled where missing)")
    p.add_argument("--prepare", action="store_true", help="only generate the samples into --cache")
    args = p.parse_args()
    if args.prepare and args.cache is None:
        p.error("--prepare needs --cache")
    torch.set_num_threads(1)
    device = resolve_device(args.device)
    out = {"benchmark": "train_step", "threads": torch.get_num_threads(), "device": str(device),
           "keep_freed_host_memory": KEPT, "rows": []}
    if device.type == "cuda":
        out["card"] = torch.cuda.get_device_name(device)
    if not args.prepare:
        out["machine"] = machine_peaks(64, device)  # the configs' latent size
    fast = out["fast_precision"] = effective_precision(device, "auto")
    # short paths with the per-step motion of the full ones (the continuity rule refuses big steps)
    cases = [("deformable_plate", 16, 10, {}, ("sgunet_deformable_plate", "mgn_deformable_plate")),
             ("deforming_plate", 2, 2, {"target_vertices": args.vertices_3d, "path_fraction": 0.02},
              ("sgunet_deforming_plate", "mgn_deforming_plate"))]
    for scenario, batch_size, steps, options, names in cases:
        data = args.cache / scenario if args.cache is not None else Path(tempfile.mkdtemp()) / scenario
        if not (data / "meta.json").exists():
            generate(scenario, data, {"train": batch_size}, seed=0, steps=steps, options=options, progress=False)
        if args.prepare:
            continue
        for name in names:
            cfg = load_config(name)
            ds = dataset_for(cfg, data, "train")
            items = [(i * 2) % len(ds) for i in range(batch_size)]
            batch = ds[items].to(device)
            t0 = time.perf_counter()
            for _ in range(args.repeats):  # on the host, as the training process or a loader worker builds it
                ds[items]
            row = {"config": name, "batch_size": batch_size, "mesh_nodes": int(batch.x_mesh.shape[0]),
                   "batch_build_s": (time.perf_counter() - t0) / args.repeats,
                   "first_version": measure(cfg, batch, "fp32", args.repeats, device, first_version=True),
                   "fp32": measure(cfg, batch, "fp32", args.repeats, device),
                   "bf16": measure(cfg, batch, "bf16", args.repeats, device)}
            if not args.no_compile:
                row[f"compiled_{fast}"] = measure(cfg, batch, fast, args.repeats, device, compiled=True)
            for path in ("fp32", "bf16", f"compiled_{fast}"):
                if path in row:
                    row[f"speedup_{path}_over_first_version"] = (row["first_version"]["s_per_step"]
                                                                 / row[path]["s_per_step"])
            print(json.dumps(row), file=sys.stderr, flush=True)  # progress; stdout is one JSON document
            out["rows"].append(row)
    if not args.prepare:
        print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
