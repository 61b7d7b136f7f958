import numpy as np
import pytest

from helpers import two_tets, two_triangles
from sgunet.graph.hetero import build_sample, build_topology, contact_edges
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
    s = build_sample(topo, pos, x_t, x_next, contact_radius=0.0)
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
    s = build_sample(topo, pos, pos, pos, 0.0)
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


def test_cached_rest_geometry_equals_recomputed(plate_data):
    """The rest-geometry edge columns cached in the topology are those computed from scratch."""
    from sgunet.data.storage import TrajectoryStore
    traj = TrajectoryStore(plate_data).load("train", 0)
    topo = build_topology(traj["mesh_pos"], traj["cells"], traj["node_type"], traj.get("body"), traj.get("lame"), [2])
    x, mp = traj["world_pos"].astype(np.float64), traj["mesh_pos"].astype(np.float64)
    cached = build_sample(topo, mp, x[3], x[4], 0.1)
    topo.rest_edge_attr = {}
    fresh = build_sample(topo, mp, x[3], x[4], 0.1)
    for name in cached.edge_sets:
        np.testing.assert_array_equal(cached.edge_sets[name].features, fresh.edge_sets[name].features)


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

    from sgunet.graph.batch import collate
    from sgunet.train.dataset import TrajectoryDataset
    from sgunet.train.simulator import LearnedSimulator

    from helpers import small_cfg

    ds = TrajectoryDataset(plate_data, "train", [2, 2], 0.12)
    samples = [ds[(int(ds.offsets[k]) + 3, 0)] for k in range(3)]
    assert all(s.edge_sets["contact"].index.shape[1] > 0 for s in samples)
    torch.manual_seed(0)
    sim = LearnedSimulator(small_cfg(ratios=[2, 2]))
    sim(collate(samples), accumulate=True)
    with torch.no_grad():
        together = sim.predict_delta(collate(samples))
        alone = torch.cat([sim.predict_delta(collate([s])) for s in samples])
    torch.testing.assert_close(together, alone, rtol=1e-5, atol=1e-7)


def test_contact_edges_torch_match_the_kd_tree_search():
    """The device search (bounding-box broad phase, blocked distances) finds the KD-trees' edges
    in the same order; with blocks of a few rows too, and with no candidate pair at all."""
    import torch

    from sgunet.graph import rollout_graph

    rng = np.random.default_rng(5)
    pos, body = rng.uniform(size=(400, 3)), rng.integers(0, 3, 400)
    expected = contact_edges(pos, body, radius=0.1)
    assert expected.shape[1] > 100
    got = rollout_graph.contact_edges_torch(torch.from_numpy(pos), torch.from_numpy(body), 0.1)
    np.testing.assert_array_equal(got.numpy(), expected)
    block = rollout_graph.CONTACT_BLOCK
    try:
        rollout_graph.CONTACT_BLOCK = 50
        got = rollout_graph.contact_edges_torch(torch.from_numpy(pos), torch.from_numpy(body), 0.1)
    finally:
        rollout_graph.CONTACT_BLOCK = block
    np.testing.assert_array_equal(got.numpy(), expected)
    apart = np.concatenate([pos[:200], pos[200:] + 5.0])
    two = np.repeat([0, 1], 200)
    assert rollout_graph.contact_edges_torch(torch.from_numpy(apart), torch.from_numpy(two), 0.1).shape == (2, 0)


@pytest.mark.parametrize("history", [False, True])
def test_rollout_graph_batch_equals_collated_samples(plate_data, history):
    """The rollout engine's per-step batch of three graphs (two pooling stages, contact edges) is
    exactly ``collate`` of ``build_sample`` per graph: every feature, index, map and mask; with
    the KD-tree contact search (as on a CPU) and with the torch search (as on a GPU)."""
    import torch

    from sgunet.graph.batch import collate
    from sgunet.graph.rollout_graph import RolloutGraph
    from sgunet.train.dataset import TrajectoryDataset

    ds = TrajectoryDataset(plate_data, "train", [2, 2], 0.12)
    trajs, topos = [ds.trajectory(k) for k in range(3)], [ds.topology(k) for k in range(3)]
    mesh_pos = [t["mesh_pos"].astype(np.float64) for t in trajs]
    graph = RolloutGraph(topos, mesh_pos, [0.12, 0.1, 0.12], "cpu")
    t = 4
    x, x_next, x_prev = ([tr["world_pos"][s].astype(np.float64) for tr in trajs] for s in (t, t + 1, t - 1))
    expected = collate([build_sample(tp, mp, a, b, r, c if history else None)
                        for tp, mp, a, b, c, r in zip(topos, mesh_pos, x, x_next, x_prev, [0.12, 0.1, 0.12])])
    graph.search_on_host = not history  # the device search (as on a GPU) on one of the two runs
    got = graph.batch(*(torch.from_numpy(np.concatenate(v)) for v in (x, x_next)),
                      torch.from_numpy(np.concatenate(x_prev)) if history else None)
    assert got.num_graphs == 3 and expected.edge_sets["contact"].index.shape[1] > 0
    for field in ("x_mesh", "x_elem", "target_mesh", "target_elem", "mask_mesh", "mask_elem"):
        assert torch.equal(getattr(got, field), getattr(expected, field)), field
    assert list(got.edge_sets) == list(expected.edge_sets)
    for name, es in expected.edge_sets.items():
        assert torch.equal(got.edge_sets[name].index, es.index), name
        assert torch.equal(got.edge_sets[name].features, es.features), name
    assert len(got.levels) == len(expected.levels) == 2
    for a, b in zip(got.levels, expected.levels):
        assert a.num_coarse == b.num_coarse
        for field in ("clusters", "edge_map", "coarse_edge_index"):
            assert torch.equal(getattr(a, field), getattr(b, field)), field
