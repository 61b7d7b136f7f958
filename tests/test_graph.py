import numpy as np
import pytest

from helpers import two_tets, two_triangles
from sgunet.graph.builder import build_batch
from sgunet.graph.contact import contact_edges
from sgunet.graph import contact
from sgunet.graph.hetero import StaticGraph, build_topology
from sgunet.graph.records import EDGE_SETS
from sgunet.mesh import MeshError


def _edge_set(edges):
    return {tuple(e) for e in edges.T.tolist()}


def test_two_triangles_every_edge_set_and_feature():
    pos, cells = two_triangles()
    topo = build_topology(pos, cells, np.array([0, 3, 0, 1]), body=np.array([0, 0]),
                          lame=np.array([[2.0, 3.0], [2.0, 3.0]]))
    assert _edge_set(topo.mm) == {(0, 1), (1, 0), (1, 2), (2, 1), (0, 2), (2, 0), (2, 3), (3, 2), (0, 3), (3, 0)}
    assert _edge_set(topo.ee) == {(0, 1), (1, 0)}
    assert _edge_set(topo.me) == {(0, 0), (1, 0), (2, 0), (0, 1), (2, 1), (3, 1)}
    x_t = pos + np.array([[0.0, 0], [0.1, 0], [0, 0], [0, 0]])
    x_next = x_t + np.array([[0.0, 0], [0.0, 0], [0.0, 0.2], [0.05, 0]])
    s = build_batch([StaticGraph(topo, pos, 0.0)], [x_t], [x_next])
    # mesh node: one-hot(4) | x^t - x^0 | prescribed motion of kinematic nodes (types 1, 3)
    np.testing.assert_allclose(s.x_mesh[1], [0, 0, 0, 1, 0.1, 0, 0, 0])
    np.testing.assert_allclose(s.x_mesh[3], [0, 1, 0, 0, 0, 0, 0.05, 0])
    np.testing.assert_allclose(s.x_mesh[2], [1, 0, 0, 0, 0, 0, 0, 0])  # normal node: no motion input
    # element node: lam | mu | x^t - x^0 of the centroid
    np.testing.assert_allclose(s.x_elem[0], [2, 3, 0.1 / 3, 0], atol=1e-7)
    # edge features x_ij^0 | |x_ij^0| | x_ij^t | |x_ij^t| with x_ij = x_src - x_tgt
    k = [i for i, e in enumerate(topo.mm.T.tolist()) if e == [1, 0]][0]
    np.testing.assert_allclose(s.edge_sets["mm"].features[k], [1, 0, 1, 1.1, 0, 1.1], atol=1e-7)
    k = [i for i, e in enumerate(topo.me.T.tolist()) if e == [3, 1]][0]
    c1 = pos[[0, 2, 3]].mean(0)
    rel = pos[3] - c1
    np.testing.assert_allclose(s.edge_sets["me"].features[k][:3], [*rel, np.linalg.norm(rel)], atol=1e-6)
    # targets and masks: kinematic nodes excluded from the loss
    np.testing.assert_allclose(s.target_mesh, x_next - x_t, atol=1e-7)
    assert s.mask_mesh.tolist() == [True, False, True, False]
    np.testing.assert_allclose(s.target_elem[1], (x_next - x_t)[[0, 2, 3]].mean(0), atol=1e-7)


def test_two_tets_edges_and_features():
    pos, cells = two_tets()
    topo = build_topology(pos, cells, np.zeros(5, int))
    assert len(topo.mm.T) == 2 * 9  # 6 + 6 edges, 3 shared
    assert _edge_set(topo.ee) == {(0, 1), (1, 0)}  # share face (1, 2, 3)
    assert topo.me.shape == (2, 8)
    s = build_batch([StaticGraph(topo, pos, 0.0)], [pos], [pos])
    assert s.x_mesh.shape == (5, 4 + 6) and s.x_elem.shape == (2, 5)
    assert all(es.features.shape[1] == 8 for es in s.edge_sets.values())
    np.testing.assert_allclose(s.edge_sets["ee"].features[0][3], np.linalg.norm(pos[cells[0]].mean(0) - pos[cells[1]].mean(0)),
                               rtol=1e-6)


def test_contact_edges_between_bodies_only():
    pos = np.array([[0.0, 0], [0.05, 0], [0.5, 0], [0.52, 0]])
    body = np.array([0, 1, 1, 1])
    e = contact_edges(pos, body, radius=0.1)
    assert _edge_set(e) == {(0, 1), (1, 0)}


def test_contact_edges_match_all_pairs_search():
    """Per-body trees find exactly the cross-body pairs within the radius that a brute-force
    search over all pairs finds (three bodies, so every pair of bodies is searched)."""
    rng = np.random.default_rng(3)
    pos, body = rng.uniform(size=(300, 3)), rng.integers(0, 3, 300)
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    expected = {(int(i), int(j)) for i, j in zip(*np.nonzero((dist <= 0.1) & (body[:, None] != body[None])))}
    e = contact_edges(pos, body, radius=0.1)
    assert _edge_set(e) == expected and len(expected) > 50
    assert e.shape[1] == len(expected)  # no duplicates


@pytest.mark.parametrize("pos,cells,msg", [
    (np.zeros((3, 2)) + [[0, 0], [1, 0], [0, 1]], np.array([[0, 1, 3]]), "indexes vertex 3"),
    (np.array([[0.0, 0], [1, 0], [2, 0]]), np.array([[0, 1, 2]]), "degenerate"),
    (np.array([[0.0, 0], [1, np.nan], [0, 1]]), np.array([[0, 1, 2]]), "NaN"),
    (np.zeros((0, 2)), np.zeros((0, 3), int), "empty mesh"),
])
def test_bad_meshes_are_named(pos, cells, msg):
    with pytest.raises(MeshError, match=msg):
        build_topology(pos, cells, np.zeros(len(pos), int), source="mesh.h5")


def test_batch_of_graphs_gives_each_graph_its_own_prediction(plate_data):
    """Regression: a batch's level-0 element edges are all E-E edges, then all contact edges; the
    pooled edge maps must follow that order (they once followed each sample's own order, which
    mixed the coarse edge latents of different graphs in every SguNet batch)."""
    import torch

    from sgunet.simulate.dataset import TrajectoryDataset
    from sgunet.simulate.simulator import LearnedSimulator

    from helpers import small_cfg

    ds = TrajectoryDataset(plate_data, "train", [2, 2], 0.12)
    items = [(int(ds.offsets[k]) + 3, 0) for k in range(3)]
    assert all(ds[i].edge_sets["contact"].index.shape[1] > 0 for i in items)
    torch.manual_seed(0)
    sim = LearnedSimulator(small_cfg(ratios=[2, 2]))
    sim(ds[items], accumulate=True)
    with torch.no_grad():
        together = sim.predict_delta(ds[items])
        alone = torch.cat([sim.predict_delta(ds[i]) for i in items])
    torch.testing.assert_close(together, alone, rtol=1e-5, atol=1e-7)


def test_contact_edges_torch_match_the_kd_tree_search():
    """The device search (bounding-box broad phase, blocked distances) finds the KD-trees' edges
    in the same order; with blocks of a few rows too, and with no candidate pair at all."""
    import torch

    rng = np.random.default_rng(5)
    pos, body = rng.uniform(size=(400, 3)), rng.integers(0, 3, 400)
    expected = contact_edges(pos, body, radius=0.1)
    assert expected.shape[1] > 100
    got = contact.contact_edges_torch(torch.from_numpy(pos), torch.from_numpy(body), 0.1)
    np.testing.assert_array_equal(got.numpy(), expected)
    block = contact.CONTACT_BLOCK
    try:
        contact.CONTACT_BLOCK = 50
        got = contact.contact_edges_torch(torch.from_numpy(pos), torch.from_numpy(body), 0.1)
    finally:
        contact.CONTACT_BLOCK = block
    np.testing.assert_array_equal(got.numpy(), expected)
    apart = np.concatenate([pos[:200], pos[200:] + 5.0])
    two = np.repeat([0, 1], 200)
    assert contact.contact_edges_torch(torch.from_numpy(apart), torch.from_numpy(two), 0.1).shape == (2, 0)


@pytest.mark.parametrize("history", [False, True])
def test_batch_of_graphs_is_each_graph_offset_and_pooled_as_algorithm_1(plate_data, history):
    """The builder's batch of three graphs (two pooling stages, contact edges) holds each graph's
    own batch, node indices offset, bitwise: features, targets, masks, edges; its pooled levels are
    those of the NumPy ``coarsen_edges`` on the batch's element graph (all E-E edges, then all
    contact edges). With the KD-tree contact search (as on a CPU) and the torch search (as on a GPU)."""
    import torch

    from sgunet.graph.builder import GraphBuilder
    from sgunet.graph.pooling import coarsen_edges
    from sgunet.simulate.dataset import TrajectoryDataset

    ds = TrajectoryDataset(plate_data, "train", [2, 2], 0.12)
    trajs, topos = [ds.trajectory(k) for k in range(3)], [ds.topology(k) for k in range(3)]
    mesh_pos, radii = [t["mesh_pos"].astype(np.float64) for t in trajs], [0.12, 0.1, 0.12]
    t = 4
    x, x_next, x_prev = ([torch.from_numpy(tr["world_pos"][s].astype(np.float64)) for tr in trajs] for s in (t, t + 1, t - 1))
    graphs = [StaticGraph(tp, mp, r) for tp, mp, r in zip(topos, mesh_pos, radii)]
    graph = GraphBuilder(graphs, "cpu")
    graph.search_on_host = not history  # the device search (as on a GPU) on one of the two runs
    got = graph.batch(torch.cat(x), torch.cat(x_next), torch.cat(x_prev) if history else None)
    alone = [GraphBuilder([g], "cpu").batch(a, b, c if history else None)
             for g, a, b, c in zip(graphs, x, x_next, x_prev)]
    assert got.num_graphs == 3 and all(a.edge_sets["contact"].index.shape[1] > 0 for a in alone)
    for field in ("x_mesh", "x_elem", "target_mesh", "target_elem", "mask_mesh", "mask_elem"):
        assert torch.equal(getattr(got, field), torch.cat([getattr(a, field) for a in alone])), field
    offsets = {"mesh": np.cumsum([0] + [a.num_mesh for a in alone]), "elem": np.cumsum([0] + [a.num_elem for a in alone])}
    for name, (src, tgt) in EDGE_SETS.items():
        shifted = torch.cat([a.edge_sets[name].index + torch.tensor([[offsets[src][g]], [offsets[tgt][g]]])
                             for g, a in enumerate(alone)], dim=1)
        assert torch.equal(got.edge_sets[name].index, shifted), name
        assert torch.equal(got.edge_sets[name].features, torch.cat([a.edge_sets[name].features for a in alone])), name
    edges, size = got.elem_edge_index.numpy(), len(got.x_elem)
    assert len(got.levels) == 2
    for level in got.levels:
        clusters = level.clusters.numpy()
        assert len(clusters) == size
        coarse, edge_map = coarsen_edges(edges, clusters)
        assert level.num_coarse == clusters.max() + 1
        np.testing.assert_array_equal(level.edge_map.numpy(), edge_map)
        np.testing.assert_array_equal(level.coarse_edge_index.numpy(), coarse)
        edges, size = coarse, level.num_coarse


def test_clamped_edges_can_be_left_out():
    """``data.clamped_edges: false``: no mesh edge between two clamped nodes and no element edge
    between two cells whose vertices are all clamped; every other edge stays."""
    # a strip of four triangles along x; nodes 0, 1, 4, 5 (x = 0 and x = 1) clamped
    pos = np.array([[0.0, 0], [0, 1], [1, 0], [1, 1], [2, 0], [2, 1]])
    cells = np.array([[0, 2, 3], [0, 3, 1], [2, 4, 5], [2, 5, 3]])
    node_type = np.array([3, 3, 3, 3, 0, 0])
    full = build_topology(pos, cells, node_type)
    lean = build_topology(pos, cells, node_type, clamped_edges=False)
    clamped = node_type == 3
    pairs = lambda e: {tuple(sorted(p)) for p in e.T.tolist()}  # noqa: E731
    assert pairs(lean.mm) == {p for p in pairs(full.mm) if not (clamped[p[0]] and clamped[p[1]])}
    assert pairs(lean.mm) == {(2, 4), (2, 5), (3, 5), (4, 5)}
    # cells 0 and 1 have only clamped vertices: their shared edge goes, the edges to cell 3 stay
    assert (0, 1) in pairs(full.ee) and pairs(lean.ee) == pairs(full.ee) - {(0, 1)}
    assert np.array_equal(lean.me, full.me)
    # the shape score counts the mesh's edges, whichever graph the model sees
    from sgunet.simulate.rollout import scored_edges

    assert pairs(scored_edges(lean)) == pairs(scored_edges(full)) == pairs(full.mm)
