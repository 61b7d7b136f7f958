"""Summary of a generated data set, from the stored trajectories themselves: trajectories per split
(against the spec's target), vertices and cells per trajectory, base geometries used, failed seeds
that were replaced, trajectories rejected by the continuity rule, and the FEA's core-hours.

Usage: python experiments/generation_summary.py SPEC > results/NAME/generation.json"""
import json
import sys

import numpy as np

from sgunet.apps.experiment import load_spec
from sgunet.data.storage import TrajectoryStore


def main(spec_path: str) -> dict:
    spec = load_spec(spec_path)
    store = TrajectoryStore(spec["data"])
    target = spec["generate"]["splits"]
    nodes, cells, seconds, attempts, geometries = [], [], [], [], set()
    for split in store.meta["splits"]:
        for position, entry in enumerate(store.split_entries(split)):
            nodes.append(entry["num_nodes"])
            cells.append(entry["num_cells"])
            attrs = store.load(split, position)["attrs"]
            seconds.append(float(attrs.get("wall_time", 0.0)))
            attempts.append(int(attrs.get("attempt", 0)))
            geometries.update(int(attrs[k]) for k in ("geometry_a", "geometry_b") if k in attrs)
    done = {s: len(store.split_entries(s)) for s in store.meta["splits"]}

    def stats(v):
        return {"mean": float(np.mean(v)), "min": int(np.min(v)), "max": int(np.max(v))} if v else None

    return {"spec": spec_path, "data": spec["data"], "generate": spec["generate"], "target": target,
            "written": done, "complete": all(done.get(s, 0) >= n for s, n in target.items()),
            "vertices_per_trajectory": stats(nodes), "cells_per_trajectory": stats(cells),
            "base_geometries_used": len(geometries) or None,
            "replaced_failed_seeds": int(np.sum(attempts)),
            "rejected_discontinuous": int(store.meta.get("rejected_discontinuous", 0)),
            "fea_core_hours": float(np.sum(seconds) / 3600),
            "fea_s_per_trajectory": float(np.mean(seconds)) if seconds else None,
            "note": "core-hours count the solves that were kept; failed and rejected attempts are not timed"}


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1]), indent=2))
