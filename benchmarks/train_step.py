"""Training-step time (forward + backward + Adam) of the Deformable Plate configs at batch 16,
against a straightforward MGN (edge MLP on the concatenation, PyG-style) measured in the same run.

Usage: python benchmarks/train_step.py [--data DIR]  (without --data it generates 16 plates)"""
import argparse
import json
import tempfile
import time

import torch

from sgunet.config import load_config
from sgunet.data.dataset import TrajectoryDataset
from sgunet.graph.batch import collate
from sgunet.models import layers
from sgunet.train.loop import ratios_of
from sgunet.train.simulator import LearnedSimulator


def concat_forward(self, x_src, x_tgt, edge_index, e):
    """The PyG-standard Graph-Net block: MLP on cat(x_i, x_j, e_ij)."""
    e = e + self.edge_mlp(torch.cat([x_src[edge_index[0]], x_tgt[edge_index[1]], e], dim=1))
    agg = layers.scatter_sum(e, edge_index[1], x_tgt.shape[0])
    return x_tgt + self.node_mlp(torch.cat([x_tgt, agg], dim=1)), e


def time_steps(cfg, batch, repeats):
    torch.manual_seed(0)
    sim = LearnedSimulator(cfg["model"])
    opt = torch.optim.Adam(sim.parameters(), 1e-4)
    times = []
    for i in range(repeats + 2):
        t0 = time.perf_counter()
        loss = sim(batch, accumulate=True)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i >= 2:
            times.append(time.perf_counter() - t0)
    times.sort()
    return times[len(times) // 2]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--data")
    p.add_argument("--repeats", type=int, default=10)
    args = p.parse_args()
    torch.set_num_threads(1)
    data = args.data
    if data is None:
        from sgunet.data.generate import generate
        data = tempfile.mkdtemp()
        generate("deformable_plate", data, {"train": 16}, seed=0, steps=2, progress=False)
    out = {"benchmark": "train_step", "batch_size": 16, "threads": 1, "rows": {}}
    for name in ("sgunet_deformable_plate", "mgn_deformable_plate"):
        cfg = load_config(name)
        ds = TrajectoryDataset(data, "train", ratios_of(cfg["model"]), cfg["data"]["contact_radius"])
        batch = collate([ds[(i * 2) % len(ds)] for i in range(16)])
        out["rows"][name] = time_steps(cfg, batch, args.repeats)
        if name.startswith("mgn"):
            original = layers.GraphNetBlock.forward
            layers.GraphNetBlock.forward = concat_forward
            try:
                out["rows"]["mgn_reference_concat"] = time_steps(cfg, batch, args.repeats)
            finally:
                layers.GraphNetBlock.forward = original
    ref = out["rows"]["mgn_reference_concat"]
    out["ratio_to_reference"] = {k: v / ref for k, v in out["rows"].items()}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
