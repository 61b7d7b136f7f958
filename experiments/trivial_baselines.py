"""Test RMSE of two predictors that learn nothing, on exactly the test trajectories an experiment scores
(each seed's reshuffled test split, first ``evaluate_limit``), to tell what a learned model's RMSE means
(``sgunet.simulate.metrics.trivial_predictions``, the same that ``sgunet evaluate`` reports):

- ``rest``: every node stays at its rest position;
- ``follow``: every free node moves rigidly with the obstacle's mean displacement.

Usage: python experiments/trivial_baselines.py SPEC > results/<name>/trivial_baselines.json"""
import json
import sys

from sgunet.data.storage import TrajectoryStore
from sgunet.apps.experiment import experiment_splits, load_spec, run_list
from sgunet.mesh import OBSTACLE
from sgunet.simulate.metrics import baseline_rmse, mean_std


def main(spec_path: str) -> dict:
    spec = load_spec(spec_path)
    store = TrajectoryStore(spec["data"])
    seeds = sorted({r["seed"] for r in run_list(spec)})
    scores = {}
    for seed in seeds:
        items = experiment_splits(spec, seed)["test"]
        per = {"rest": [], "follow": []}
        for split, position in items[: spec.get("evaluate_limit")]:
            traj = store.load(split, position)
            rmse = baseline_rmse(traj, traj["node_type"] != OBSTACLE, len(traj["world_pos"]))
            for name in per:
                per[name].append(rmse[f"{name}_rmse_all"])
        scores[seed] = {name: mean_std(v) for name, v in per.items()}
    over_seeds = {name: mean_std(scores[s][name]["mean"] for s in seeds) for name in ("rest", "follow")}
    return {"spec": spec_path, "data": spec["data"], "per_seed": scores, "mean_over_seeds": over_seeds}


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1]), indent=2))
