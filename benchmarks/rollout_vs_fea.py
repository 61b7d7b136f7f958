"""Learned rollout s/step against our FEA s/step on the same 3D deforming-plate trajectories at
~1.4k, 4k, 12k and 20k vertices, for SguNet and MGN (untrained weights: speed only), the first
version's path and the fast path measured in the same run:

- ``first_version``: fp32, the first version's Graph-Net block and rollout loop (every step's
  whole graph built on the host, ``first_version.py``), contact radius an absolute length (the
  config's 0.05);
- ``fast``: ``--precision auto`` (bf16 autocast where the device multiplies bf16 natively, fp32
  elsewhere: ``fast_precision``), the rollout engine (static graph part once, each step's batch built on
  the device), contact radius in mean edge lengths (``contact_radius_h``, chosen so that the 1.4k
  mesh gets the same radius), so contact edges grow linearly with the mesh;
- ``compiled``: ``fast`` plus ``torch.compile`` (``sgunet evaluate --compile``; compiled once per
  model and size, dynamic shapes; the compile time is reported, not counted per step).

Each size runs in a fresh process of this script (``--shared-process``: all in this one): in one
process, after the smaller sizes had run, the eager step at the largest size was far slower than
in a fresh process.

Sizes are the generator's ``target_vertices``; the meshes' actual vertex counts are reported (about
0.65-0.85 of the target for these plates).

Per path: s/step, speed-up over the FEA, µs per vertex and µs per edge (all edge sets of the step's
graph: the work of a message-passing model follows its edges, and the edges per vertex of these
tetrahedral plates grow with refinement), and ``graph_s_per_step``: of the step, building its batch
on the device (host path: ``first_version_batch`` + the copy; engine: ``GraphBuilder.batch``), a
floor under the step that a GPU does not lower on the host path; on the fast path also
``host_graph_s_per_step``, the host builder on the same graph (and a check that both build the
same batch). Per model and size:
the GFLOP of one step (``torch.utils.flop_counter``) and the bound it sets: a step cannot take less
than its FLOPs at the machine's matrix-product rate in the fast path's precision (measured in the same run, ``peak.py``), so
``bound_speedup_vs_fea`` is the most any implementation of this model could reach on this device.

The FEA solves the first 10 steps of the 100-step actuator path (``path_fraction`` 0.1). Prints JSON.

``--cache DIR`` keeps each size's FEA trajectory (and the FEA's wall time, with the machine that
measured it) in ``DIR/plate_<size>.npz``, generated where missing: a GPU machine without gmsh or
our solver's dependencies rolls out the trajectories prepared on a CPU machine
(``scripts/gpu_prepare.sh``); ``--prepare`` only fills the cache.

Like the ``sgunet`` command, every process of it sets ``keep_freed_host_memory`` (malloc reuses
freed blocks, large tensors in huge pages; ``SGUNET_HOST_MEMORY=default`` in the environment leaves
the defaults; see ``host_memory.py``).

Usage: python benchmarks/rollout_vs_fea.py [--sizes 1700 4800 17000 31000] [--device cpu|cuda] [--no-compile]
       [--cache DIR [--prepare]] [--shared-process]"""
import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

from sgunet.host_memory import keep_freed_host_memory

KEPT = keep_freed_host_memory()  # before torch's first allocation, as the sgunet command does

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from first_version import first_version_batch, first_version_blocks, first_version_rollout
from peak import machine_peaks

from sgunet.config import load_config
from sgunet.fem.scenarios import deforming_plate
from sgunet.graph.builder import GraphBuilder, build_batch
from sgunet.graph.hetero import StaticGraph, build_topology
from sgunet.mesh import mean_edge_length
from sgunet.simulate.device import effective_precision, resolve_device
from sgunet.simulate.rollout import SimulationCase, rollout
from sgunet.simulate.simulator import LearnedSimulator

MODELS = ("sgunet_deforming_plate", "mgn_deforming_plate")


def timed_rollout(sim, traj, topo, radius, steps, device, first_version=False):
    if device.type == "cuda":
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    if first_version:
        with first_version_blocks():
            first_version_rollout(sim, traj, topo, radius, steps)
    else:
        rollout(sim, SimulationCase(traj, StaticGraph(topo, traj["mesh_pos"].astype(np.float64), radius)), steps)
    if device.type == "cuda":
        torch.cuda.synchronize()
    return (time.perf_counter() - t0) / steps


def graph_seconds(topo, traj, radius, device, host: bool, repeats: int = 3) -> float:
    """Wall time (s) of building one step's batch on ``device``, the host path or the engine."""
    x = traj["world_pos"].astype(np.float64)
    mesh_pos = traj["mesh_pos"].astype(np.float64)
    engine = None if host else GraphBuilder([StaticGraph(topo, mesh_pos, radius)], device)
    xt, xn = (torch.from_numpy(x[s]).to(device) for s in (2, 3))
    seconds = []
    for _ in range(repeats + 1):  # the first is a warm-up
        t0 = time.perf_counter()
        if host:
            batch = first_version_batch(topo, mesh_pos, x[2], x[3], radius).to(device)
        else:
            batch = engine.batch(xt, xn)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        seconds.append(time.perf_counter() - t0)
    del batch
    return float(np.mean(seconds[1:]))


def same_batch(topo, x: np.ndarray, radius: float) -> None:
    """Fails unless the first version's host builder and the engine build the same batch."""
    host = first_version_batch(topo, x[0], x[2], x[3], radius)
    engine = build_batch([StaticGraph(topo, x[0], radius)], [x[2]], [x[3]])
    for field in ("x_mesh", "x_elem", "target_mesh", "target_elem", "mask_mesh", "mask_elem"):
        torch.testing.assert_close(getattr(engine, field), getattr(host, field), rtol=0, atol=1e-6, msg=field)
    for name, es in host.edge_sets.items():
        assert torch.equal(engine.edge_sets[name].index, es.index), name
        torch.testing.assert_close(engine.edge_sets[name].features, es.features, rtol=0, atol=1e-6, msg=name)
    for a, b in zip(engine.levels, host.levels, strict=True):
        assert a.num_coarse == b.num_coarse and torch.equal(a.edge_map, b.edge_map)
        assert torch.equal(a.clusters, b.clusters) and torch.equal(a.coarse_edge_index, b.coarse_edge_index)


def fea_trajectory(n: int, steps: int, cache: Path | None) -> dict:
    """The 3D plate of ``n`` target vertices solved for ``steps`` steps (from ``cache`` if there)."""
    path = cache / f"plate_{n}.npz" if cache is not None else None
    if path is not None and path.exists():
        with np.load(path) as f:
            traj = {k: f[k] for k in f.files if k != "attrs"}
            traj["attrs"] = json.loads(str(f["attrs"]))
        return traj
    traj = deforming_plate(0, steps=steps, target_vertices=n, path_fraction=steps / 100)
    traj["attrs"]["fea_machine"] = f"{platform.node()} ({platform.processor() or platform.machine()}), one thread"
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, **{k: v for k, v in traj.items() if k != "attrs"}, attrs=json.dumps(traj["attrs"]))
        tmp.replace(path)
    return traj


def plate_edge_length(traj: dict) -> float:
    """Mean rest edge length of the plate's cells (body 0), the unit of ``--radius-h``."""
    return mean_edge_length(traj["mesh_pos"][traj["node_type"] != 1], traj["cells"][traj["body"] == 0])


def isolated(args) -> None:
    """Each size measured by a fresh process of this script; prints their rows as one document (the
    first process's machine measurement on top, each row's own in ``machine``)."""
    rows, radius_h, first = [], args.radius_h, None
    for n in args.sizes:
        cmd = [sys.executable, __file__, "--sizes", str(n), "--device", args.device, "--fea-steps", str(args.fea_steps)]
        cmd += (["--no-compile"] if args.no_compile else []) + (["--cache", str(args.cache)] if args.cache else [])
        cmd += ["--radius-h", repr(radius_h)] if radius_h else []
        child = json.loads(subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True).stdout)
        first, radius_h = first or child, child["contact_radius_h"]
        rows += [{**row, "machine": child["machine"]} for row in child["rows"]]
    print(json.dumps({**first, "rows": rows, "process_per_size": True}, indent=2))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[1700, 4800, 17000, 31000])
    p.add_argument("--no-compile", action="store_true", help="leave out the compiled path")
    p.add_argument("--device", default="cpu")
    p.add_argument("--fea-steps", type=int, default=10)
    p.add_argument("--cache", type=Path, help="folder of solved trajectories (read, and filled where missing)")
    p.add_argument("--prepare", action="store_true", help="only solve the trajectories into --cache")
    p.add_argument("--radius-h", type=float,
                   help="contact radius in mean edge lengths (default: the config's absolute radius over the first size's)")
    p.add_argument("--shared-process", action="store_true",
                   help="measure every size in this process (default: each in its own, see the module's docstring)")
    args = p.parse_args()
    if args.prepare:
        if args.cache is None:
            p.error("--prepare needs --cache")
        for n in args.sizes:
            fea_trajectory(n, args.fea_steps, args.cache)
        return
    if len(args.sizes) > 1 and not args.shared_process:
        isolated(args)
        return
    torch.set_num_threads(1)
    device = resolve_device(args.device)
    out = {"benchmark": "rollout_vs_fea", "threads": 1, "device": str(device), "keep_freed_host_memory": KEPT,
           "rows": []}
    if device.type == "cuda":
        out["card"] = torch.cuda.get_device_name(device)
    out["machine"] = machine_peaks(64, device)  # the configs' latent size
    fast = out["fast_precision"] = effective_precision(device, "auto")
    peak = out["machine"][f"{fast}_edge_layer_gflop_per_s"]
    radius_h, sims = args.radius_h, {}
    paths = [("first_version", "fp32", False), ("fast", fast, False)] + ([] if args.no_compile else
                                                                        [("compiled", fast, True)])
    for n in args.sizes:
        traj = fea_trajectory(n, args.fea_steps, args.cache)
        h = plate_edge_length(traj)
        row = {"target_vertices": n, "vertices": int(len(traj["mesh_pos"])), "cells": int(len(traj["cells"])),
               "fea_s_per_step": traj["attrs"]["wall_time"] / (len(traj["world_pos"]) - 1),
               "fea_machine": traj["attrs"]["fea_machine"], "models": {}}
        x = traj["world_pos"].astype(np.float64)
        for name in MODELS:
            cfg = load_config(name)
            absolute = cfg.data.contact_radius
            radius_h = radius_h or absolute / h
            topo = build_topology(traj["mesh_pos"], traj["cells"], traj["node_type"], traj["body"], traj["lame"],
                                  cfg.model.pooling_ratios)
            if name not in sims:
                torch.manual_seed(0)
                sim = LearnedSimulator(cfg.model)
                sim(build_batch([StaticGraph(topo, x[0], absolute)], [x[1]], [x[2]]), accumulate=True)  # sane normalisers
                sims[name] = {"eager": sim.to(device).eval()}
            with torch.no_grad(), FlopCounterMode(display=False) as counter:
                sims[name]["eager"].predict_delta(build_batch([StaticGraph(topo, x[0], radius_h * h)], [x[2]], [x[3]], device=device))
            r = {"gflop_per_step": counter.get_total_flops() / 1e9}
            r["bound_s_per_step"] = r["gflop_per_step"] / peak
            r["bound_speedup_vs_fea"] = row["fea_s_per_step"] / r["bound_s_per_step"]
            for path, precision, compiled in paths:
                if compiled and "compiled" not in sims[name]:
                    twin = LearnedSimulator(cfg.model)
                    twin.load_state_dict(sims[name]["eager"].state_dict())
                    sims[name]["compiled"] = twin.to(device).eval().compile()
                    sims[name]["compiled"].precision = precision
                    t0 = time.perf_counter()
                    timed_rollout(sims[name]["compiled"], traj, topo, radius_h * h, 1, device)
                    r["compile_s"] = time.perf_counter() - t0
                sim = sims[name]["compiled" if compiled else "eager"]
                sim.precision = precision
                radius = absolute if path == "first_version" else radius_h * h
                old = path == "first_version"
                timed_rollout(sim, traj, topo, radius, 1, device, old)  # warm-up (and any recompilation)
                steps = 2 if n >= 10000 else 4
                edge_sets = build_batch([StaticGraph(topo, x[0], radius)], [x[steps]], [x[steps + 1]]).edge_sets
                edges = sum(es.index.shape[1] for es in edge_sets.values())
                r[path] = {"s_per_step": timed_rollout(sim, traj, topo, radius, steps, device, old),
                           "contact_radius": radius, "contact_edges": int(edge_sets["contact"].index.shape[1]),
                           "edges": int(edges)}
                # the compiled path builds the fast path's graph with the same builder: timed once
                r[path]["graph_s_per_step"] = (r["fast"]["graph_s_per_step"] if compiled else
                                               graph_seconds(topo, traj, radius, device, old))
                if path == "fast":  # the first version's builder on the same graph
                    same_batch(topo, x, radius)
                    r[path]["host_graph_s_per_step"] = graph_seconds(topo, traj, radius, device, True)
                r[path]["speedup_vs_fea"] = row["fea_s_per_step"] / r[path]["s_per_step"]
                r[path]["us_per_vertex"] = 1e6 * r[path]["s_per_step"] / row["vertices"]
                # tetrahedra per vertex (and so edges per vertex) grow as a thin plate is refined
                r[path]["us_per_edge"] = 1e6 * r[path]["s_per_step"] / edges
                r[path]["achieved_gflop_per_s"] = r["gflop_per_step"] / r[path]["s_per_step"]
            r["fast_over_first_version"] = r["first_version"]["s_per_step"] / r["fast"]["s_per_step"]
            if "compiled" in r:
                r["compiled_over_first_version"] = r["first_version"]["s_per_step"] / r["compiled"]["s_per_step"]
            row["models"][name] = r
        out["rows"].append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)  # progress; stdout is one JSON document
    out["contact_radius_h"] = radius_h
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
