"""Does a rollout feed its own error? For 10 validation plates of a run and steps 5, 25, 45: the
projection of the model's step error (from its own rolled-out state) on the error accumulated so
far. Negative: the next step points further along the error; 1: it removes the error at once.
Also the final error relative to the true total displacement; how alike the error's growth is from
one step to the next (cosine of consecutive error increments over all normal nodes: near 1, a
steady drift; near 0, noise that adds up as a random walk); and the error RMS at steps 1, 10, 25
and the last, by band of (rest) distance to the obstacle's last position, next to the true
displacement's RMS there (the error against the motion it should follow); and per step, the RMS
over normal nodes of the true step x^{t+1} - x^t, of the rollout's own step, of the model's step
from the true state x^t (one step, teacher-forced) and of that step's error: whether a step is
too short, too long or misdirected, before any error has accumulated. Prints JSON.

Usage: python experiments/rollout_diagnostic.py RUN [--data data/accuracy2d] [--checkpoint best|last]"""
import argparse
import json
from pathlib import Path

import numpy as np
import torch

from sgunet.graph.builder import GraphBuilder
from sgunet.mesh import NORMAL, OBSTACLE
from sgunet.simulate.evaluate import load_run
from sgunet.simulate.dataset import dataset_for
from sgunet.simulate.rollout import learned_step, rollout


def validation_run():
    """(args, simulator of RUN's ``--checkpoint`` (best by default) on the CPU, its ``--split`` data
    set, validation by default) from the command line."""
    p = argparse.ArgumentParser()
    p.add_argument("run")
    p.add_argument("--data", default="data/accuracy2d")
    p.add_argument("--split", default="valid", help="the plates to use (train: is it under- or overfitting?; "
                   "trained: the run's own training plates, as its summary lists them)")
    p.add_argument("--checkpoint", default="best", choices=["best", "last"])
    args = p.parse_args()
    torch.set_num_threads(1)
    sim, cfg = load_run(Path(args.run), args.checkpoint, device="cpu")
    if args.split == "trained":
        items = json.loads((Path(args.run) / "summary.json").read_text())["train_items"]
        return args, sim, dataset_for(cfg, args.data, "train", items=items)
    return args, sim, dataset_for(cfg, args.data, args.split)


BANDS = ((0, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.8), (0.8, np.inf))


def main():
    args, sim, ds = validation_run()
    corrected, final, cosines = [], [], []
    per_step = {"true_step_rms": [], "rollout_step_rms": [], "one_step_rms": [], "one_step_error_rms": []}
    squares = {band: {"error": [], "displacement": []} for band in BANDS}  # per plate: [steps] mean squares
    for k in range(min(10, len(ds.items))):
        traj, topo = ds.trajectory(k), ds.topology(k)
        world = traj["world_pos"].astype(float)
        pred, _ = rollout(sim, ds.case(k))
        normal = topo.node_type == NORMAL
        builder = GraphBuilder([ds.static_graph(k)])
        rms = lambda v: float(np.sqrt((v[normal] ** 2).sum(-1).mean()))  # noqa: E731
        for values in per_step.values():
            values.append([])  # this plate's curve
        for t in range(len(pred) - 1):
            true = world[t + 1] - world[t]
            one = learned_step(sim, builder, torch.from_numpy(world[t]), torch.from_numpy(world[t + 1]),
                               torch.from_numpy(world[t - 1 if t else 0]) if sim.history else None).numpy() - world[t]
            for key, v in (("true_step_rms", true), ("rollout_step_rms", pred[t + 1] - pred[t]),
                           ("one_step_rms", one), ("one_step_error_rms", one - true)):
                per_step[key][-1].append(rms(v))
        for t in (5, 25, 45):
            x = learned_step(sim, builder, torch.from_numpy(pred[t]), torch.from_numpy(world[t + 1]),
                             torch.from_numpy(pred[t - 1]) if sim.history else None).numpy()
            error = (pred[t] - world[t])[normal].ravel()
            step_error = ((x - pred[t]) - (world[t + 1] - world[t]))[normal].ravel()
            corrected.append(float(-(step_error @ error) / (error @ error + 1e-30)))
        final.append(float(np.linalg.norm((pred[-1] - world[-1])[normal]) /
                           np.linalg.norm((world[-1] - world[0])[normal])))
        error, moved = (pred - world)[:, normal], (world - world[0])[:, normal]  # [T, n, d]
        growth = np.diff(error, axis=0).reshape(len(error) - 1, -1)
        cosines.append([float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-30))
                        for a, b in zip(growth[1:], growth[:-1])])
        obstacle = world[-1][topo.node_type == OBSTACLE]
        dist = np.linalg.norm(world[0][normal][:, None] - obstacle[None], axis=-1).min(axis=1)
        for lo, hi in BANDS:
            inside = (dist >= lo) & (dist < hi)
            if inside.any():
                squares[lo, hi]["error"].append((error[:, inside] ** 2).sum(-1).mean(1))
                squares[lo, hi]["displacement"].append((moved[:, inside] ** 2).sum(-1).mean(1))
    length = min(len(c) for c in cosines)
    mean_cosine = np.mean([c[:length] for c in cosines], axis=0)  # cosines[i][j]: steps j+1 -> j+2 vs j -> j+1
    by_band = {}
    for (lo, hi), sq in squares.items():
        if not sq["error"]:
            continue
        steps = min(len(e) for e in sq["error"])
        picks = [1, 10, 25, steps - 1]
        rms = {key: np.sqrt(np.mean([v[:steps] for v in values], axis=0)) for key, values in sq.items()}
        by_band[f"{lo}-{hi}"] = {"plates": len(sq["error"]), "steps": picks,
                                 "error_rms": [float(rms["error"][t]) for t in picks],
                                 "displacement_rms": [float(rms["displacement"][t]) for t in picks]}
    print(json.dumps({"run": args.run, "fraction_of_error_corrected_per_step": {
        "median": float(np.median(corrected)), "mean": float(np.mean(corrected)),
        "p10": float(np.percentile(corrected, 10)), "p90": float(np.percentile(corrected, 90))},
        "final_error_over_total_displacement": float(np.mean(final)),
        "error_growth_cosine_of_consecutive_steps": {
            "mean": float(mean_cosine.mean()), "first_10_steps": float(mean_cosine[:10].mean()),
            "last_10_steps": float(mean_cosine[-10:].mean())},
        "error_by_distance_to_obstacle": by_band,
        "per_step_mean_over_plates": {key: np.mean([v[:length + 1] for v in values], axis=0).tolist()
                                      for key, values in per_step.items()}}, indent=2))


if __name__ == "__main__":
    main()
