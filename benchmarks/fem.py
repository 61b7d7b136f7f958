"""FEA generator timings; prints JSON. Usage: python benchmarks/fem.py [--quick]

One 50-step 2D trajectory; a 3D load step (mean over a 100-step path) on ~1,300 and ~4,000 vertices; generation throughput
with 1 and 2 workers (2D plates)."""
import argparse
import json
import tempfile
import time

import numpy as np

from sgunet.data.generate import generate
from sgunet.fem import scenarios


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()
    out = {"benchmark": "fem"}
    t = []
    for seed in range(1, 4):
        t0 = time.perf_counter()
        tr = scenarios.deformable_plate(seed)
        t.append(time.perf_counter() - t0)
    out["plate2d_50_steps_s"] = {"median": float(np.median(t)), "runs": t, "linear_solver": tr["attrs"]["linear_solver"]}
    for label, target in (("1300", 1300), ("4000", 5600)):  # the mesher undershoots large targets
        t0 = time.perf_counter()
        tr = scenarios.deforming_plate(0, steps=100, target_vertices=target)
        a = tr["attrs"]
        out[f"plate3d_{label}"] = {"vertices": int((tr["node_type"] != 1).sum()), "s_per_step": a["wall_time"] / 100,
                                   "newton_per_step": a["newton_iterations"] / 100, "total_s": time.perf_counter() - t0}
    n = 8 if args.quick else 16
    for workers in (1, 2):
        t0 = time.perf_counter()
        generate("deformable_plate", tempfile.mkdtemp(), {"train": n}, seed=workers, workers=workers, progress=False)
        out[f"throughput_{workers}_workers_traj_per_s"] = n / (time.perf_counter() - t0)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
