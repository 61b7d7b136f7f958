"""DFS pooling time on 10^4, 10^5, 10^6-node graphs (3D grid adjacency, 6 neighbours); prints JSON.

Usage: python benchmarks/pooling.py"""
import json
import time

import numpy as np

from sgunet.graph.pooling import dfs_clusters


def grid_edges(side):
    idx = np.arange(side ** 3).reshape(side, side, side)
    return np.concatenate([np.stack([idx[:-1].ravel(), idx[1:].ravel()]),
                           np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()]),
                           np.stack([idx[:, :, :-1].ravel(), idx[:, :, 1:].ravel()])], axis=1)


rows = []
for side in (22, 47, 100):
    e = grid_edges(side)
    n = side ** 3
    t0 = time.perf_counter()
    c = dfs_clusters(e, n, 4)
    dt = time.perf_counter() - t0
    rows.append({"nodes": n, "edges": int(e.shape[1]), "seconds": dt, "us_per_node": 1e6 * dt / n,
                 "clusters": int(c.max() + 1)})
growth = rows[-1]["seconds"] / rows[0]["seconds"] / (rows[-1]["nodes"] / rows[0]["nodes"])
print(json.dumps({"benchmark": "dfs_pooling", "ratio": 4, "rows": rows,
                  "time_growth_over_node_growth": growth}, indent=2))
