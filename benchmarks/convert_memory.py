"""Peak memory of ``sgunet convert`` on a DeepMind-format deforming-plate set written here
(default 200 trajectories x 400 steps x ~1,300 nodes, ~1.2 GB of TFRecords), and the time of every
HDF5 append against its position (is the append cost flat?). The conversion runs in a child
process so that its peak RSS is its own. Prints JSON.

Usage: python benchmarks/convert_memory.py [--trajectories 200] [--steps 400] [--nodes 1300]"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import encode_example, write_tfrecord  # noqa: E402  (the test-side DeepMind writer)

CHILD = """
import json, resource, sys, time
from sgunet.data import storage
from sgunet.data.formats import convert
times = []
append = storage.TrajectoryStore.append
def timed(self, *a, **k):
    t0 = time.perf_counter(); append(self, *a, **k); times.append(time.perf_counter() - t0)
storage.TrajectoryStore.append = timed
t0 = time.perf_counter()
counts = convert(sys.argv[1], sys.argv[2], "deepmind")
print(json.dumps({"counts": counts, "seconds": time.perf_counter() - t0, "append_s": times,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def write_set(root: Path, trajectories: int, steps: int, nodes: int) -> int:
    rng = np.random.default_rng(0)
    cells_per = 3 * nodes
    meta = {"trajectory_length": steps, "features": {
        "cells": {"type": "static", "shape": [1, -1, 4], "dtype": "int32"},
        "mesh_pos": {"type": "static", "shape": [1, -1, 3], "dtype": "float32"},
        "node_type": {"type": "static", "shape": [1, -1, 1], "dtype": "int32"},
        "world_pos": {"type": "dynamic", "shape": [steps, -1, 3], "dtype": "float32"},
        "stress": {"type": "dynamic", "shape": [steps, -1, 1], "dtype": "float32"}}}
    root.mkdir(parents=True)
    (root / "meta.json").write_text(json.dumps(meta))
    pos = rng.random((nodes, 3)).astype(np.float32)
    # small non-degenerate tetrahedra (the converter validates every cell), reused to ~3 cells per node
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32) * 0.05
    pos[: 4 * (nodes // 4)] = (np.repeat(rng.random((nodes // 4, 1, 3)), 4, axis=1) + base).reshape(-1, 3)
    cells = np.arange(4 * (nodes // 4), dtype=np.int32).reshape(-1, 4)
    cells = np.tile(cells, (cells_per // len(cells) + 1, 1))[:cells_per]
    node_type = np.zeros((1, nodes, 1), np.int32)
    def records():
        for _ in range(trajectories):
            world = pos[None] + 0.001 * np.cumsum(rng.standard_normal((steps, nodes, 3)).astype(np.float32), axis=0)
            yield encode_example({"cells": cells[None].tobytes(), "mesh_pos": pos[None].tobytes(),
                                  "node_type": node_type.tobytes(), "world_pos": world.tobytes(),
                                  "stress": rng.random((steps, nodes, 1)).astype(np.float32).tobytes()})
    write_tfrecord(root / "train.tfrecord", records())
    return (root / "train.tfrecord").stat().st_size


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--trajectories", type=int, default=200)
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--nodes", type=int, default=1300)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "deepmind"
        size = write_set(src, args.trajectories, args.steps, args.nodes)
        r = subprocess.run([sys.executable, "-c", CHILD, str(src), str(Path(tmp) / "h5")], capture_output=True,
                           text=True, check=True)
        res = json.loads(r.stdout.strip().splitlines()[-1])
    a = np.array(res.pop("append_s"))
    tenth = max(1, len(a) // 10)
    print(json.dumps({"benchmark": "convert_memory", "trajectories": args.trajectories, "steps": args.steps,
                      "nodes": args.nodes, "tfrecord_mb": size / 2 ** 20, **res,
                      "append_s_first_tenth": float(a[:tenth].mean()), "append_s_last_tenth": float(a[-tenth:].mean()),
                      "append_s_max": float(a.max())}, indent=2))


if __name__ == "__main__":
    main()
