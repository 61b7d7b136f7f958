"""Training steps/s (forward + backward + Adam, fp32) of configs on a stored data set at several CPU
thread counts, measured in the same run and interleaved (each round times every count once, the
median over rounds is kept), so that a shared machine's noise falls on all counts alike; reports
each count's speed-up over one thread. It says how many threads a CPU run of ``sgunet experiment``
(a grid row's ``threads``) should get. Prints JSON.

Usage: python benchmarks/threads.py --data data/abcd_v2 [--split valid] [--configs mgn_abcd sgunet_abcd] [--threads 1 2]
       [--repeats 5]"""
import argparse
import json
import sys
import time
from pathlib import Path

from sgunet.host_memory import keep_freed_host_memory

KEPT = keep_freed_host_memory()  # before torch's first allocation, as the sgunet command does

import torch

from sgunet.config import load_config
from sgunet.simulate.dataset import dataset_for
from sgunet.simulate.simulator import LearnedSimulator
from sgunet.train.optim import adam


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--data", type=Path, required=True, help="a stored data set")
    p.add_argument("--split", default="valid", help="the split whose samples make the batch (a small one loads fast)")
    p.add_argument("--configs", nargs="+", default=["mgn_abcd", "sgunet_abcd"])
    p.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    out = {"benchmark": "threads", "data": str(args.data), "split": args.split, "cpus": torch.get_num_threads(),
           "keep_freed_host_memory": KEPT, "rows": []}
    for name in args.configs:
        cfg = load_config(name)
        ds = dataset_for(cfg, args.data, args.split)
        batch = ds[[(i * 7) % len(ds) for i in range(cfg.train.batch_size)]]
        torch.manual_seed(0)
        sim = LearnedSimulator(cfg.model, precision="fp32")
        opt = adam(sim.parameters(), 1e-4, torch.device("cpu"))

        def step():
            loss = sim(batch, accumulate=True)
            opt.zero_grad()
            loss.backward()
            opt.step()

        for _ in range(2):  # warm-up: the normaliser's first statistics and the allocator
            step()
        times = {n: [] for n in args.threads}
        for _ in range(args.repeats):
            for n in args.threads:
                torch.set_num_threads(n)
                t0 = time.perf_counter()
                step()
                times[n].append(time.perf_counter() - t0)
        median = {n: sorted(ts)[len(ts) // 2] for n, ts in times.items()}
        row = {"config": name, "batch_size": cfg.train.batch_size, "mesh_nodes": int(batch.x_mesh.shape[0]),
               "s_per_step": {str(n): s for n, s in median.items()},
               "speedup_over_1_thread": {str(n): median[args.threads[0]] / s for n, s in median.items()}}
        print(json.dumps(row), file=sys.stderr, flush=True)  # progress; stdout is one JSON document
        out["rows"].append(row)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
