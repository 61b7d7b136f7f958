import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sgunet.graph.pooling import build_hierarchy, coarsen_edges, dfs_clusters

sys.setrecursionlimit(10000)  # the literal Algorithm 1 below recurses


def algorithm1(edge_index, n, p, m=None):
    """Appendix B.1's Algorithm 1, literally (recursive, O(n^2)), with the adjacency test."""
    adj = [set() for _ in range(n)]
    for a, b in np.asarray(edge_index).T:
        if a != b:
            adj[a].add(b)
            adj[b].add(a)
    m = np.zeros(n, int) if m is None else m
    state = {"cid": -1, "cnt": 0}
    left, c = set(range(n)), [-1] * n

    def dfs(nid, mat):
        c[nid] = state["cid"]
        state["cnt"] += 1
        if state["cnt"] >= p:
            state["cid"] += 1
            state["cnt"] = 0
        for nn in range(n):
            if nn in left and m[nn] == mat and nn in adj[nid]:
                left.remove(nn)
                dfs(nn, mat)


    while left:
        nid = min(left)
        left.remove(nid)
        if c.count(state["cid"]) > 0:
            state["cid"] += 1
            state["cnt"] = 0
        dfs(nid, m[nid])
    return np.array(c)


def path(n):
    return np.stack([np.arange(n - 1), np.arange(1, n)])


def test_path_graph():
    assert dfs_clusters(path(5), 5, 2).tolist() == [0, 0, 1, 1, 2]
    assert dfs_clusters(path(6), 6, 3).tolist() == [0, 0, 0, 1, 1, 1]
    assert dfs_clusters(path(4), 4, 1).tolist() == [0, 1, 2, 3]


def test_two_materials_never_mix():
    # path 0-1-2-3-4-5, materials a a b b a a: DFS from 0 stops at 2, 4-5 is a new walk
    c = dfs_clusters(path(6), 6, 3, material=np.array([0, 0, 1, 1, 0, 0]))
    assert c.tolist() == [0, 0, 1, 1, 2, 2]


def test_disconnected_parts_start_new_clusters():
    edges = np.array([[0, 2], [1, 3]])  # components {0, 1} and {2, 3}, interleaved indices
    assert dfs_clusters(edges, 4, 3).tolist() == [0, 0, 1, 1]


def test_backtracking_order_is_ascending():
    # star: 0 connected to 3, 1, 2 -> visit order 0, 1, 2, 3
    edges = np.array([[0, 0, 0], [3, 1, 2]])
    assert dfs_clusters(edges, 4, 2).tolist() == [0, 0, 1, 1]


def test_bad_ratio_and_empty_graph():
    with pytest.raises(ValueError, match="ratio"):
        dfs_clusters(path(3), 3, 0)
    with pytest.raises(ValueError, match="empty"):
        dfs_clusters(np.zeros((2, 0), int), 0, 2)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.integers(1, 6), st.integers(0, 3), st.integers(0, 2 ** 31 - 1))
def test_properties_and_exact_algorithm1(n, ratio, num_materials, seed):
    rng = np.random.default_rng(seed)
    edges = rng.integers(0, n, (2, int(rng.integers(0, 3 * n + 1))))
    material = rng.integers(0, num_materials, n) if num_materials else None
    c = dfs_clusters(edges, n, ratio, material)
    assert c.shape == (n,) and c.min() == 0
    ids, sizes = np.unique(c, return_counts=True)
    assert ids.tolist() == list(range(len(ids)))  # every node in exactly one of K contiguous clusters
    assert sizes.max() <= ratio
    if material is not None:
        for k in ids:
            assert len(np.unique(material[c == k])) == 1
    assert c.tolist() == algorithm1(edges, n, ratio, material).tolist()


def test_coarse_graph_and_hierarchy():
    c = np.array([0, 0, 1, 1, 2])
    e = np.stack([np.r_[path(5)[0], path(5)[1]], np.r_[path(5)[1], path(5)[0]]])
    coarse, emap = coarsen_edges(e, c)
    assert {tuple(x) for x in coarse.T.tolist()} == {(0, 1), (1, 0), (1, 2), (2, 1)}
    assert (emap[c[e[0]] == c[e[1]]] == -1).all()
    levels = build_hierarchy(e, 5, [2, 2])
    assert levels[0].tolist() == [0, 0, 1, 1, 2] and levels[1].tolist() == [0, 0, 1]
