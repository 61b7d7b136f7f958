"""DFS pooling (appendix B.1, Algorithm 1) and coarse graphs, pure NumPy.

Algorithm 1 read with the adjacency test the text implies ("explore adjacent nodes of the same
material"): a depth-first walk from the smallest unvisited node visits unvisited neighbours of
the same material in ascending index order; nodes are numbered into clusters in visiting order,
a new cluster starting every ``ratio`` nodes and at every new root whose predecessor cluster
is not empty. The walk runs in SciPy's compiled depth-first search (no recursion limit).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np



def _check_ratio(ratio) -> int:
    if int(ratio) != ratio or ratio < 1:
        raise ValueError(f"pooling ratio must be an integer >= 1, got {ratio}")
    return int(ratio)


def symmetric_csr(edge_index: np.ndarray, num_nodes: int, material: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sorted, duplicate-free neighbour lists (both directions) as (indptr, indices); edges between
    nodes of different material are dropped."""
    edge_index = np.asarray(edge_index)
    if edge_index.ndim != 2 or edge_index.shape[0] != 2:
        raise ValueError(f"edge_index must have shape (2, E), got {edge_index.shape}")
    if edge_index.size and (edge_index.min() < 0 or edge_index.max() >= num_nodes):
        raise ValueError(f"edge_index refers to node {int(edge_index.max())} of only {num_nodes}")
    from scipy.sparse import coo_matrix

    src = np.concatenate([edge_index[0], edge_index[1]]).astype(np.int64)
    dst = np.concatenate([edge_index[1], edge_index[0]]).astype(np.int64)
    keep = src != dst
    if material is not None:
        keep &= material[src] == material[dst]
    # COO -> CSR in compiled code: duplicates summed, column indices sorted within each row
    graph = coo_matrix((np.ones(int(keep.sum()), np.int8), (src[keep], dst[keep])), shape=(num_nodes, num_nodes)).tocsr()
    graph.sum_duplicates()
    graph.sort_indices()
    return graph.indptr.astype(np.int64), graph.indices.astype(np.int64)


def dfs_clusters(edge_index: np.ndarray, num_nodes: int, ratio: int, material: np.ndarray | None = None) -> np.ndarray:
    """Cluster id (0..K-1, int64) of every node, exactly as Algorithm 1.

    Args:
        edge_index: (2, E) undirected edges, either direction or both.
        num_nodes: n.
        ratio: pooling ratio p >= 1 (maximum cluster size).
        material: optional [n] material ids; clusters never mix materials.
    """
    ratio = _check_ratio(ratio)
    if num_nodes <= 0:
        raise ValueError("cannot pool an empty graph (num_nodes = 0)")
    if material is not None:
        material = np.asarray(material)
        if material.shape != (num_nodes,):
            raise ValueError(f"material must have shape ({num_nodes},), got {material.shape}")
    indptr, indices = symmetric_csr(edge_index, num_nodes, material)
    order, sizes = _dfs_preorder(indptr, indices, num_nodes)
    # a new cluster every ``ratio`` visited nodes and at every new root: cluster = first cluster
    # of the node's component + (its position within the component) // ratio
    comp_start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    first_cluster = np.concatenate([[0], np.cumsum(-(-sizes // ratio))[:-1]])
    component = np.repeat(np.arange(len(sizes)), sizes)
    clusters = np.empty(num_nodes, np.int64)
    clusters[order] = first_cluster[component] + (np.arange(num_nodes) - comp_start[component]) // ratio
    return clusters


def _dfs_preorder(indptr: np.ndarray, indices: np.ndarray, num_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 1's visiting order at C speed: roots in ascending order (the smallest unvisited
    node), then depth first, always to the smallest unvisited neighbour (sorted CSR rows).

    One SciPy ``depth_first_order`` from a virtual super-root whose neighbours are the smallest
    node of every connected component in ascending order: it finishes each component before it
    returns to the super-root, so its preorder is exactly the root-by-root walk.
    Returns (order [n], component sizes in visiting order [K])."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components, depth_first_order

    graph = csr_matrix((np.ones(len(indices)), indices, indptr), shape=(num_nodes, num_nodes))
    _, labels = connected_components(graph, directed=False)
    roots = np.sort(np.unique(labels, return_index=True)[1])  # smallest node of each component
    big = csr_matrix((np.ones(len(indices) + len(roots)), np.concatenate([indices, roots]),
                      np.concatenate([indptr, [indptr[-1] + len(roots)]])), shape=(num_nodes + 1, num_nodes + 1))
    big.has_sorted_indices = True  # rows are sorted already; the DFS takes neighbours in row order
    order = depth_first_order(big, num_nodes, directed=True, return_predecessors=False)[1:]
    sizes = np.bincount(labels)[labels[roots]]
    return order.astype(np.int64), sizes


def coarsen_edges(edge_index: np.ndarray, clusters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cluster-to-cluster edges of a directed edge list, without self loops.

    Returns ``(coarse_edge_index [2, E'], edge_map [E])`` where ``edge_map`` gives each fine edge's
    coarse edge (or -1 for an edge inside one cluster). Both directions are kept if given.
    """
    cs, ct = clusters[edge_index[0]], clusters[edge_index[1]]
    k = int(clusters.max()) + 1 if clusters.size else 0
    inter = cs != ct
    key = cs * k + ct
    unique, inverse = np.unique(key[inter], return_inverse=True)
    edge_map = np.full(edge_index.shape[1], -1, np.int64)
    edge_map[inter] = inverse
    return np.stack([unique // k, unique % k]).astype(np.int64), edge_map


def cluster_material(clusters: np.ndarray, material: np.ndarray) -> np.ndarray:
    """Material of each cluster [K] (clusters never mix materials, so any member's will do)."""
    out = np.empty(int(clusters.max()) + 1, material.dtype)
    out[clusters] = material
    return out


def build_hierarchy(edge_index: np.ndarray, num_nodes: int, ratios: Sequence[int],
                    material: np.ndarray | None = None) -> list[np.ndarray]:
    """Cluster vectors of every pooling stage (one ratio per stage), computed once per mesh.

    Stage i pools the graph of stage i-1 (its coarse cluster-to-cluster edges) with ``ratios[i]``.
    """
    levels = []
    edges, n, mat = np.asarray(edge_index), num_nodes, None if material is None else np.asarray(material)
    for ratio in ratios:
        c = dfs_clusters(edges, n, ratio, mat)
        levels.append(c)
        edges, _ = coarsen_edges(edges, c)
        n = int(c.max()) + 1
        if mat is not None:
            mat = cluster_material(c, mat)
    return levels
