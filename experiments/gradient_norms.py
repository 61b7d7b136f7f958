"""How often does gradient clipping act? The global gradient norm of the training loss of a run's
best checkpoint on random training batches (the run's batch size and training noise, random
noise seeds), beside the run's ``train.grad_clip``. Under Adam, a clip that acts on every batch
scales every gradient to the same norm: each batch then weighs the same whatever its loss. Prints JSON.

Usage: python experiments/gradient_norms.py RUN [--data data/accuracy2d] [--batches 12]"""
import argparse
import json
from pathlib import Path

import numpy as np
import torch

from sgunet.simulate.evaluate import load_run
from sgunet.train.samples import training_set


def main():
    p = argparse.ArgumentParser()
    p.add_argument("run")
    p.add_argument("--data", default="data/accuracy2d")
    p.add_argument("--batches", type=int, default=12)
    args = p.parse_args()
    torch.set_num_threads(1)
    sim, cfg = load_run(Path(args.run), "best", device="cpu")
    tc = cfg.train
    ds = training_set(cfg, args.data)
    rng = np.random.default_rng(0)
    sim.train()
    norms, losses = [], []
    for _ in range(args.batches):
        items = [(int(i), int(rng.integers(1 << 30))) for i in rng.integers(0, len(ds), tc.batch_size)]
        sim.zero_grad(set_to_none=True)
        loss = sim(ds[items])
        loss.backward()
        norms.append(float(torch.nn.utils.get_total_norm([q.grad for q in sim.parameters() if q.grad is not None])))
        losses.append(float(loss.detach()))
    print(json.dumps({"run": args.run, "checkpoint": "best", "batches": args.batches, "batch_size": tc.batch_size,
                      "grad_clip": tc.grad_clip, "gradient_norms": norms, "losses": losses,
                      "median_norm": float(np.median(norms)),
                      "fraction_clipped": float(np.mean(np.array(norms) > tc.grad_clip))}, indent=2))


if __name__ == "__main__":
    main()
