"""Does a rollout feed its own error? For 10 validation plates of a run and steps 5, 25, 45: the
projection of the model's step error (from its own rolled-out state) on the error accumulated so
far. Negative: the next step points further along the error; 1: it removes the error at once.
Also the final error relative to the true total displacement. Prints JSON.

Usage: python experiments/rollout_diagnostic.py RUN [--data data/accuracy2d]"""
import argparse
import json
from pathlib import Path

import numpy as np
import torch

from sgunet.graph.builder import GraphBuilder
from sgunet.mesh import NORMAL
from sgunet.train.evaluate import load_run
from sgunet.train.loop import dataset_for
from sgunet.train.rollout import learned_step, rollout


def validation_run():
    """(args, simulator of RUN's best checkpoint on the CPU, its ``--split`` data set, validation by
    default) from the command line."""
    p = argparse.ArgumentParser()
    p.add_argument("run")
    p.add_argument("--data", default="data/accuracy2d")
    p.add_argument("--split", default="valid", help="the plates to use (train: is it under- or overfitting?)")
    args = p.parse_args()
    torch.set_num_threads(1)
    sim, cfg = load_run(Path(args.run), "best", device="cpu")
    return args, sim, dataset_for(cfg, args.data, args.split)


def main():
    args, sim, ds = validation_run()
    corrected, final = [], []
    for k in range(min(10, len(ds.items))):
        traj, topo = ds.trajectory(k), ds.topology(k)
        world, mesh_pos = traj["world_pos"].astype(float), traj["mesh_pos"].astype(float)
        pred, _ = rollout(sim, traj, topo, ds.radius(k))
        normal = topo.node_type == NORMAL
        builder = GraphBuilder([topo], [mesh_pos], [ds.radius(k)])
        for t in (5, 25, 45):
            x = learned_step(sim, builder, torch.from_numpy(pred[t]), torch.from_numpy(world[t + 1]),
                             torch.from_numpy(pred[t - 1]) if sim.history else None).numpy()
            error = (pred[t] - world[t])[normal].ravel()
            step_error = ((x - pred[t]) - (world[t + 1] - world[t]))[normal].ravel()
            corrected.append(float(-(step_error @ error) / (error @ error + 1e-30)))
        final.append(float(np.linalg.norm((pred[-1] - world[-1])[normal]) /
                           np.linalg.norm((world[-1] - world[0])[normal])))
    print(json.dumps({"run": args.run, "fraction_of_error_corrected_per_step": {
        "median": float(np.median(corrected)), "mean": float(np.mean(corrected)),
        "p10": float(np.percentile(corrected, 10)), "p90": float(np.percentile(corrected, 90))},
        "final_error_over_total_displacement": float(np.mean(final))}, indent=2))


if __name__ == "__main__":
    main()
