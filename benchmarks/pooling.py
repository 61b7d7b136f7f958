"""DFS pooling (Algorithm 1, ratio 4) against SciPy's ``connected_components`` on the same graph:
triangulated square grids of 10^4 / 10^5 / 10^6 nodes with shuffled numbering; prints JSON.

Usage: python benchmarks/pooling.py"""
import json
import time

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from sgunet.graph.pooling import dfs_clusters


def triangulated_grid(side: int, seed: int = 0) -> np.ndarray:
    """Edges [2, E] of a side x side grid split into triangles, nodes renumbered at random."""
    idx = np.arange(side * side).reshape(side, side)
    pairs = [(idx[:-1, :], idx[1:, :]), (idx[:, :-1], idx[:, 1:]), (idx[:-1, :-1], idx[1:, 1:])]
    edges = np.concatenate([np.stack([a.ravel(), b.ravel()]) for a, b in pairs], axis=1)
    return np.random.default_rng(seed).permutation(side * side)[edges]


def best_of(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


rows = []
for side in (100, 317, 1000):
    n = side * side
    e = triangulated_grid(side)
    graph = csr_matrix((np.ones(e.shape[1]), (e[0], e[1])), shape=(n, n))
    t_dfs = best_of(lambda: dfs_clusters(e, n, 4))
    t_cc = best_of(lambda: connected_components(graph, directed=False))
    rows.append({"nodes": n, "edges": int(e.shape[1]), "dfs_pooling_s": t_dfs, "connected_components_s": t_cc,
                 "ratio_to_connected_components": t_dfs / t_cc, "clusters": int(dfs_clusters(e, n, 4).max() + 1)})
print(json.dumps({"benchmark": "dfs_pooling", "pooling_ratio": 4, "threads": 1, "rows": rows}, indent=2))
