"""Whether averaging several 3D models' steps makes a single step more precise, and how much of a
step's strain error the models share. For the first plates of a split (validation by default), one
step from the true state at several load steps: the mesh-edge strain error (the root of the mean,
over the plates, of each plate's mean square over its edges) of the state each model steps to
alone, and of the state the mean of all their steps (an ensemble) steps to. If each
model's error is a part all of them share plus a part of its own, independent between models, an
ensemble of K shrinks only the own parts (their mean square by 1/K), so the two measurements give
the RMS of the shared part: what no number of independently trained models averages away.
With one RUN and ``--noisy-copies K``, the members are instead that model's steps from K noisy copies of
the true state (Gaussian noise of ``--noise-std`` on the normal nodes, as in training) and the ensemble
their mean: whether averaging over the input noise the model was trained to undo makes its step more
precise, and what it cannot average away. Prints JSON.

Usage: python experiments/ensemble_step.py RUN RUN [RUN ...] --data data/plate3d_v2 [--split valid] [--plates 10]
       python experiments/ensemble_step.py RUN --noisy-copies 8 --noise-std 0.0015 --data data/plate3d_v2"""
import argparse
import json

import numpy as np
import torch

from sgunet.graph.builder import GraphBuilder
from sgunet.simulate.dataset import dataset_for
from sgunet.simulate.evaluate import load_run
from sgunet.simulate.metrics import edge_strains
from sgunet.simulate.rollout import advanced, scored_edges

LOAD_STEPS = (0, 10, 30, 60, 90)  # before the contact (0) and along the load path


def shared_rms(single_ms: float, ensemble_ms: float, k: int) -> float:
    """RMS of the shared part of the models' errors from the mean square of one model's error
    (``single_ms``, averaged over the models) and of the ``k``-model ensemble's (``ensemble_ms``):
    single = a + b, ensemble = a + b / k, so a = (k * ensemble - single) / (k - 1)."""
    return float(np.sqrt(max((k * ensemble_ms - single_ms) / (k - 1), 0.0)))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("runs", nargs="+")
    p.add_argument("--data", required=True)
    p.add_argument("--split", default="valid")
    p.add_argument("--plates", type=int, default=10)
    p.add_argument("--noisy-copies", type=int, default=0, help="with one run: average its steps from this many noisy inputs")
    p.add_argument("--noise-std", type=float, default=0.0, help="with --noisy-copies: the input noise's std")
    args = p.parse_args()
    if args.noisy_copies and (len(args.runs) != 1 or args.noisy_copies < 2 or args.noise_std <= 0):
        p.error("--noisy-copies K needs one run, K >= 2 and --noise-std > 0")
    if not args.noisy_copies and len(args.runs) < 2:
        p.error("an ensemble needs at least two runs (or one run with --noisy-copies)")
    torch.set_num_threads(1)
    sims = [load_run(run, "best", device="cpu") for run in args.runs]
    members = args.noisy_copies or len(sims)
    noise = torch.Generator().manual_seed(0)
    if any(sim.history for sim, _ in sims):
        p.error("models with model.history need the previous state; compare models without it")
    ds = dataset_for(sims[0][1], args.data, args.split)
    squares = {t: {"single": np.zeros(members), "ensemble": 0.0, "plates": 0} for t in LOAD_STEPS}
    for k in range(min(args.plates, len(ds.items))):
        traj = ds.trajectory(k)
        truth, rest = traj["world_pos"].astype(float), traj["mesh_pos"].astype(float)
        edges = scored_edges(ds.topology(k))
        builder = GraphBuilder([ds.static_graph(k)])
        for t in (t for t in LOAD_STEPS if t + 1 < len(truth)):
            x, x_next = torch.from_numpy(truth[t]), torch.from_numpy(truth[t + 1])
            true_strains = edge_strains(truth[t + 1][None], rest, edges)[0]
            if args.noisy_copies:  # one model from noisy copies of the true state (kinematic nodes exact)
                starts = [torch.where(builder.kinematic[:, None], x,
                                      x + args.noise_std * torch.randn(x.shape, generator=noise, dtype=x.dtype))
                          for _ in range(members)]
                steps = [advanced(builder, x0, x_next, sims[0][0].predict_delta(builder.batch(x0, x_next)))
                         for x0 in starts]
            else:  # each model's step once
                batch = builder.batch(x, x_next)
                steps = [advanced(builder, x, x_next, sim.predict_delta(batch)) for sim, _ in sims]

            def mean_square(stepped):
                return float(np.mean((edge_strains(stepped.numpy()[None], rest, edges)[0] - true_strains) ** 2))

            squares[t]["single"] += [mean_square(x1) for x1 in steps]
            squares[t]["ensemble"] += mean_square(sum(steps) / len(steps))  # the ensemble: the mean next state
            squares[t]["plates"] += 1
    out = {}
    for t, s in squares.items():
        if not s["plates"]:
            continue
        single, both = s["single"] / s["plates"], s["ensemble"] / s["plates"]
        out[str(t)] = {"strain_error_rms_each": np.sqrt(single).tolist(),
                       "strain_error_rms_ensemble": float(np.sqrt(both)),
                       "shared_part_rms": shared_rms(float(single.mean()), both, members)}
    print(json.dumps({"runs": args.runs, "split": args.split, "plates": min(args.plates, len(ds.items)),
                      "noisy_copies": args.noisy_copies, "noise_std": args.noise_std,
                      "one_step_from_true_state": out}, indent=2))


if __name__ == "__main__":
    main()
