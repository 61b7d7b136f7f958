"""Where a 3D rollout's shape goes wrong. For the first plates of a split (validation by default):
after the first step from the true state (the plate still at rest), the RMS over normal nodes of
the position error, of its rough part (each node's error minus the mean error of its mesh
neighbours: what changes from node to node), the mesh-edge strain error, and the strain error
that is left with the rough part taken out of the error; over the whole rollout, the strain error
and the true strains on the edges that run mostly along each axis (x: along the plate, z: through
its thickness), their median rest length, and the share of the squared strain error those edges
carry; and one step from the true state at several steps of the load path (before the contact and
after it): the RMS over normal nodes of the true step, of the model's step and of its error, the
strain error of the state it steps to, and how much the true strains change in that step. A
smooth error moves a plate without straining it; a rough one strains every edge it touches.
Prints JSON.

Usage: python experiments/strain_breakdown.py RUN --data data/plate3d_v2 [--split valid] [--plates 10]"""
import argparse
import json

import numpy as np
import torch

from sgunet.graph.builder import GraphBuilder
from sgunet.mesh import NORMAL
from sgunet.simulate.dataset import dataset_for
from sgunet.simulate.evaluate import evaluate_run, load_run
from sgunet.simulate.metrics import edge_strains
from sgunet.simulate.rollout import learned_step, scored_edges

ONE_STEP_AT = (0, 3, 10, 30, 60, 90)  # the contact starts between steps 1 and 4 of these load paths


def rough_part(error: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Each node's error [N, d] minus the mean error of its neighbours over ``edges`` [2, E] (0 where
    a node has none)."""
    total, count = np.zeros_like(error), np.zeros(len(error))
    for a, b in (edges, edges[::-1]):
        np.add.at(total, a, error[b])
        np.add.at(count, a, 1)
    has = count > 0
    out = np.zeros_like(error)
    out[has] = error[has] - total[has] / count[has, None]
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("run")
    p.add_argument("--data", required=True)
    p.add_argument("--split", default="valid")
    p.add_argument("--plates", type=int, default=10)
    args = p.parse_args()
    torch.set_num_threads(1)
    sim, cfg = load_run(args.run, "best", device="cpu")
    ds = dataset_for(cfg, args.data, args.split)
    items = ds.items[: args.plates]
    res = evaluate_run(args.run, args.data, args.split, items=items, keep_predictions=True, device="cpu", batch=4)
    first = {"error_rms": [], "rough_rms": [], "strain_error_rms": [], "strain_error_rms_without_rough_part": []}
    squares = {axis: {"error": 0.0, "true": 0.0, "edges": 0, "lengths": []} for axis in "xyz"}
    one_step = {t: {"true_step_rms": [], "model_step_rms": [], "step_error_rms": [], "strain_error_rms": [],
                    "true_strain_change_rms": []} for t in ONE_STEP_AT}
    for k, record in enumerate(res["per_trajectory"]):
        topo, traj = ds.topology(k), ds.trajectory(k)
        pred, truth = record["prediction"], traj["world_pos"].astype(float)
        rest = traj["mesh_pos"].astype(float)
        edges, normal = scored_edges(topo), topo.node_type == NORMAL
        error = pred[1] - truth[1]
        rough = rough_part(error, edges)
        rms = lambda v: float(np.sqrt((v[normal] ** 2).sum(-1).mean()))  # noqa: E731
        first["error_rms"].append(rms(error))
        first["rough_rms"].append(rms(rough))
        true = edge_strains(truth[1:], rest, edges)
        strain_error = edge_strains(pred[1:], rest, edges) - true
        first["strain_error_rms"].append(float(np.sqrt(np.mean(strain_error[0] ** 2))))
        smooth = truth[1] + error - rough  # the first step with its rough part taken out
        smooth_error = edge_strains(smooth[None], rest, edges) - true[:1]
        first["strain_error_rms_without_rough_part"].append(float(np.sqrt(np.mean(smooth_error ** 2))))
        rest_vectors = rest[edges[0]] - rest[edges[1]]
        along, rest_lengths = np.abs(rest_vectors).argmax(axis=1), np.linalg.norm(rest_vectors, axis=1)
        for i, axis in enumerate("xyz"):
            squares[axis]["error"] += float((strain_error[:, along == i] ** 2).sum())
            squares[axis]["true"] += float((true[:, along == i] ** 2).sum())
            squares[axis]["edges"] += int((along == i).sum()) * len(true)
            squares[axis]["lengths"].append(rest_lengths[along == i])
        builder, strains = GraphBuilder([ds.static_graph(k)]), edge_strains(truth, rest, edges)
        for t in (t for t in ONE_STEP_AT if t + 1 < len(truth)):
            previous = torch.from_numpy(truth[t - 1 if t else 0]) if sim.history else None
            stepped = learned_step(sim, builder, torch.from_numpy(truth[t]), torch.from_numpy(truth[t + 1]), previous).numpy()
            for key, value in (("true_step_rms", rms(truth[t + 1] - truth[t])), ("model_step_rms", rms(stepped - truth[t])),
                               ("step_error_rms", rms(stepped - truth[t + 1])),
                               ("strain_error_rms", float(np.sqrt(np.mean((edge_strains(stepped[None], rest, edges)[0]
                                                                            - strains[t + 1]) ** 2)))),
                               ("true_strain_change_rms", float(np.sqrt(np.mean((strains[t + 1] - strains[t]) ** 2))))):
                one_step[t][key].append(value)
    total = sum(s["error"] for s in squares.values())
    print(json.dumps({
        "run": args.run, "split": args.split, "plates": len(items),
        "after_first_step_mean_over_plates": {k: float(np.mean(v)) for k, v in first.items()},
        "edges_along_axis": {axis: {"strain_error_rms": float(np.sqrt(s["error"] / max(s["edges"], 1))),
                                    "true_strain_rms": float(np.sqrt(s["true"] / max(s["edges"], 1))),
                                    "rest_length_median": float(np.median(np.concatenate(s["lengths"]))),
                                    "share_of_squared_strain_error": s["error"] / total if total else None}
                             for axis, s in squares.items()},
        "one_step_from_true_state_mean_over_plates": {str(t): {k: float(np.mean(v)) for k, v in d.items()}
                                                      for t, d in one_step.items() if d["true_step_rms"]}}, indent=2))


if __name__ == "__main__":
    main()
