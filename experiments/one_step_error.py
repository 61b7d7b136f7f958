"""How well does a run fit the one-step map? On every third step of 10 plates of a split
(validation by default), from the true (clean) state: the relative one-step error |Delta x_pred - Delta x_true| / |Delta x_true|
(root of summed squares over normal nodes), overall, per band of distance to the obstacle and per
band of time; beside it the same error of repeating the true last step (x^t - x^{t-1}, steps t >= 1),
a predictor that learns nothing. A rollout cannot be better than its steps: error that is a large
fraction of every step adds up over the trajectory. Prints JSON.

Usage: python experiments/one_step_error.py RUN [--data data/accuracy2d] [--split valid|train|trained] [--checkpoint best|last]"""
import json
from pathlib import Path

import numpy as np
from rollout_diagnostic import validation_run  # same folder: the run and data set loading

from sgunet.mesh import NORMAL, OBSTACLE

BANDS = ((0, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.8), (0.8, np.inf))


def relative(err: np.ndarray, target: np.ndarray, keep: np.ndarray) -> float:
    return float(np.sqrt((err[keep] ** 2).sum() / max((target[keep] ** 2).sum(), 1e-30)))


def main():
    args, sim, ds = validation_run()
    err, target, dist, step, repeat_err, repeat_target = [], [], [], [], [], []
    for k in range(min(10, len(ds.items))):
        world, node_type = ds.trajectory(k)["world_pos"].astype(np.float64), ds.topology(k).node_type
        normal = node_type == NORMAL
        for t in range(0, len(world) - 1, 3):
            sample = ds.batch_at([(k, t)], [world[t]])
            delta = sim.predict_delta(sample).numpy()
            obstacle = world[t][node_type == OBSTACLE]
            d = np.linalg.norm(world[t][normal][:, None] - obstacle[None], axis=-1).min(axis=1)
            err.append(np.linalg.norm(delta[normal] - sample.target_mesh.numpy()[normal], axis=1))
            target.append(np.linalg.norm(sample.target_mesh.numpy()[normal], axis=1))
            dist.append(d)
            step.append(np.full(len(d), t))
            if t >= 1:
                repeat_err.append(np.linalg.norm((world[t] - world[t - 1] - sample.target_mesh.numpy())[normal], axis=1))
                repeat_target.append(target[-1])
    err, target, dist, step = map(np.concatenate, (err, target, dist, step))
    everything = np.ones(len(err), bool)
    repeat_err, repeat_target = np.concatenate(repeat_err), np.concatenate(repeat_target)
    summary = Path(args.run) / "summary.json"
    out = {"run": args.run, "split": args.split, "trajectories": min(10, len(ds.items)),
           "run_steps": json.loads(summary.read_text())["steps"] if summary.exists() else None,
           "relative_one_step_error": relative(err, target, everything),
           "repeat_last_step_relative_error": relative(repeat_err, repeat_target, np.ones(len(repeat_err), bool)),
           "by_distance_to_obstacle": [{"band": [lo, hi if np.isfinite(hi) else None], "nodes": int(((dist >= lo) & (dist < hi)).sum()),
                                        "relative_error": relative(err, target, (dist >= lo) & (dist < hi))} for lo, hi in BANDS],
           "by_step": [{"steps": [lo, lo + 10], "relative_error": relative(err, target, (step >= lo) & (step < lo + 10))}
                       for lo in range(0, int(step.max()) + 1, 10)]}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
