"""Cost of each of 1,000 appends to one split of a data set, against its position: the store's
segment appends (one file per trajectory, packed at the end) and, measured in the same run, the
first version's appends (copy the open shard to a temporary file, add the group, rename), whose
cost grew with the shard up to its 64 MB limit. Prints JSON.

Usage: python benchmarks/append.py [--appends 1000] [--nodes 1300] [--steps 51]"""
import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from sgunet.data.storage import TrajectoryStore


def trajectory(nodes: int, steps: int, rng) -> dict:
    side = int(np.ceil(np.sqrt(nodes)))
    xy = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:nodes].astype(np.float32)
    cells = np.array([[0, 1, side]], np.int32)
    world = xy[None] + rng.normal(0, 1e-3, (steps, nodes, 2)).astype(np.float32)
    return {"mesh_pos": xy, "world_pos": world, "cells": cells, "node_type": np.zeros(nodes, np.int32)}


def first_version_append(root: Path, shard: Path, group: str, traj: dict) -> None:
    """The first version's append: the whole shard copied for every trajectory added."""
    import h5py

    tmp = root / f".{shard.name}.tmp"
    if shard.exists():
        shutil.copyfile(shard, tmp)
    with h5py.File(tmp, "a") as f:
        g = f.create_group(group)
        for name, a in traj.items():
            g.create_dataset(name, data=a, chunks=(1,) + a.shape[1:] if name == "world_pos" else None)
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, shard)


def stats(times: list[float]) -> dict:
    t = np.asarray(times)
    tenth = max(len(t) // 10, 1)
    return {"mean_s": float(t.mean()), "first_tenth_mean_s": float(t[:tenth].mean()),
            "last_tenth_mean_s": float(t[-tenth:].mean()), "max_s": float(t.max()),
            "last_over_first": float(t[-tenth:].mean() / t[:tenth].mean()),
            "per_hundred_mean_s": [float(t[i:i + 100].mean()) for i in range(0, len(t), 100)]}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--appends", type=int, default=1000)
    p.add_argument("--nodes", type=int, default=1300)
    p.add_argument("--steps", type=int, default=51)
    args = p.parse_args()
    rng = np.random.default_rng(0)
    traj = trajectory(args.nodes, args.steps, rng)
    mb = sum(a.nbytes for a in traj.values()) / 2 ** 20
    out = {"benchmark": "append", "appends": args.appends, "trajectory_mb": mb}
    with tempfile.TemporaryDirectory() as tmp:
        store = TrajectoryStore(Path(tmp) / "new", create=True)
        times = []
        for k in range(args.appends):
            t0 = time.perf_counter()
            store.append("train", k, traj)
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        store.pack()
        out["segments"] = {**stats(times), "pack_s": time.perf_counter() - t0,
                           "shards": len(list((Path(tmp) / "new").glob("train_0*.h5")))}
        root = Path(tmp) / "old"
        root.mkdir()
        times, shard, shard_no = [], None, 0
        for k in range(args.appends):
            if shard is None or shard.stat().st_size + mb * 2 ** 20 > 64 << 20:
                shard = root / f"train_{shard_no:04d}.h5"
                shard_no += 1
            t0 = time.perf_counter()
            first_version_append(root, shard, f"traj_{k:06d}", traj)
            times.append(time.perf_counter() - t0)
        out["first_version"] = stats(times)
    out["first_version_max_over_segments_max"] = out["first_version"]["max_s"] / out["segments"]["max_s"]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
