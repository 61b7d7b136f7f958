"""What glibc's default malloc costs a learned rollout, and what ``keep_freed_host_memory`` (set by
the ``sgunet`` command, ``sgunet/host_memory.py``) saves: SguNet rollout steps (untrained weights,
bf16 eager, the rollout engine) on the large 3D plate, first in its process and after a rollout of
the small plate in the same process (as ``sgunet evaluate`` on a split of mixed sizes, or
validation after training), each with the defaults (``SGUNET_HOST_MEMORY=default``) and with the
setting. Per case: s/step (median of the timed steps), minor page faults per step and peak
resident memory. Every case is a fresh child process of this script. Prints JSON.

Usage: python benchmarks/host_memory.py [--small 4800] [--large 31000] [--steps 3] [--cache DIR]"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

CASES = [(after_small, kept) for after_small in (False, True) for kept in (False, True)]


def child(args) -> dict:
    """One case in this process: (optionally) the small plate's rollout, then the large plate's."""
    from sgunet.host_memory import keep_freed_host_memory
    kept = keep_freed_host_memory()  # before torch allocates anything (the parent chose by the environment)
    import numpy as np
    import torch

    from rollout_vs_fea import fea_trajectory, plate_edge_length

    from sgunet.config import load_config
    from sgunet.graph.builder import build_batch
    from sgunet.graph.hetero import StaticGraph, build_topology
    from sgunet.simulate.rollout import SimulationCase, rollout
    from sgunet.simulate.simulator import LearnedSimulator

    torch.set_num_threads(1)
    cfg = load_config("sgunet_deforming_plate")
    out = {"after_small": args.after_small, "keep_freed_host_memory": kept}
    plates = {n: fea_trajectory(n, args.steps + 2, args.cache) for n in (args.small, args.large)}
    h = {n: plate_edge_length(t) for n, t in plates.items()}
    # as rollout_vs_fea.py: the contact radius in edge lengths that gives the small plate the config's radius
    radius_h = cfg.data.contact_radius / h[args.small]
    order = ([args.small] if args.after_small else []) + [args.large]
    topos = {n: build_topology(t["mesh_pos"], t["cells"], t["node_type"], t["body"], t["lame"], cfg.model.pooling_ratios)
             for n, t in plates.items()}
    torch.manual_seed(0)
    sim = LearnedSimulator(cfg.model, precision="bf16")
    # sane normalisers from the first plate rolled out (the values do not change a step's work)
    x = plates[order[0]]["world_pos"].astype(np.float64)
    sim(build_batch([StaticGraph(topos[order[0]], x[0], cfg.data.contact_radius)], [x[1]], [x[2]]), accumulate=True)
    sim.eval()
    for n in order:
        traj = plates[n]
        case = SimulationCase(traj, StaticGraph(topos[n], traj["mesh_pos"].astype(np.float64), radius_h * h[n]))
        rollout(sim, case, 1)  # warm-up
        seconds, faults = [], []
        for _ in range(args.steps):
            f0, t0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt, time.perf_counter()
            rollout(sim, case, 1)
            seconds.append(time.perf_counter() - t0)
            faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
        out[f"plate_{n}"] = {"vertices": int(len(traj["mesh_pos"])), "s_per_step": float(np.median(seconds)),
                             "minor_faults_per_step": int(np.median(faults))}
    out["peak_rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20  # KiB on Linux
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--small", type=int, default=4800, help="target vertices of the plate rolled out first")
    p.add_argument("--large", type=int, default=31000, help="target vertices of the timed plate")
    p.add_argument("--steps", type=int, default=3)
    p.add_argument("--cache", type=Path, help="folder of solved trajectories (as rollout_vs_fea.py)")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--after-small", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        print(json.dumps(child(args)))
        return
    cmd = [sys.executable, __file__, "--child", "--small", str(args.small), "--large", str(args.large),
           "--steps", str(args.steps)] + (["--cache", str(args.cache)] if args.cache else [])
    rows = []
    clean = {k: v for k, v in os.environ.items() if k not in ("THP_MEM_ALLOC_ENABLE", "SGUNET_HOST_MEMORY")}
    for after_small, kept in CASES:
        env = clean if kept else clean | {"SGUNET_HOST_MEMORY": "default"}
        rows.append(json.loads(subprocess.run(cmd + (["--after-small"] if after_small else []), check=True,
                                              stdout=subprocess.PIPE, text=True, env=env).stdout))
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    large = f"plate_{args.large}"
    time_of = {(r["after_small"], r["keep_freed_host_memory"]): r[large]["s_per_step"] for r in rows}
    print(json.dumps({"benchmark": "host_memory", "threads": 1, "model": "sgunet_deforming_plate", "precision": "bf16",
                      "rows": rows,
                      "after_small_over_fresh_default": time_of[True, False] / time_of[False, False],
                      "after_small_over_fresh_kept": time_of[True, True] / time_of[False, True],
                      "default_over_kept_fresh": time_of[False, False] / time_of[False, True],
                      "default_over_kept_after_small": time_of[True, False] / time_of[True, True]}, indent=2))


if __name__ == "__main__":
    main()
