import dataclasses
import numpy as np
import pytest
import torch

from helpers import small_cfg
from sgunet.config import load_config
from sgunet.graph.builder import build_batch
from sgunet.graph.hetero import StaticGraph, build_topology
from sgunet.graph.records import ModelInputs
from sgunet.models import build_model, parameter_count, receptive_field
from sgunet.graph.features import feature_sizes
from sgunet.models.layers import GraphNetBlock, neighbour_smoothing


def grid_mesh(nx, ny, seed=0):
    xs, ys = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, ny))
    pos = np.stack([xs.ravel(), ys.ravel()], 1)
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    cells = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    rng = np.random.default_rng(seed)
    x_t = pos + 0.01 * rng.standard_normal(pos.shape)
    return pos, cells, x_t, x_t + 0.01 * rng.standard_normal(pos.shape)


def graph_for(pos, cells, x_t, x_next, ratios, node_type=None, hierarchy=None):
    nt = np.zeros(len(pos), int) if node_type is None else node_type
    topo = build_topology(pos, cells, nt, ratios=ratios)
    if hierarchy is not None:
        topo.hierarchy = hierarchy
    return topo, (topo, pos, x_t, x_next)


def batch_of(*graphs):
    """One batch of ``(topology, rest, x^t, x^{t+1})`` graphs, without contact edges."""
    return build_batch([StaticGraph(g[0], g[1], 0.0) for g in graphs], [g[2] for g in graphs], [g[3] for g in graphs])


def normalized_inputs(batch):
    return ModelInputs(batch.x_mesh, batch.x_elem, {k: es.features for k, es in batch.edge_sets.items()})


def test_graph_net_block_is_the_edge_mlp_on_the_concatenation():
    """The split first layer (per-node projections gathered to edges) gives the textbook block,
    e_ij <- e_ij + f_e(x_src_i | x_tgt_j | e_ij), x_j <- x_j + f_n(x_j | sum_i e_ij), in values and gradients."""
    torch.manual_seed(0)
    block = GraphNetBlock(latent=8, hidden_layers=2).double()
    x_src, x_tgt, e = (torch.randn(n, 8, dtype=torch.float64, requires_grad=True) for n in (5, 4, 12))
    index = torch.stack([torch.randint(0, 5, (12,)), torch.randint(0, 4, (12,))])
    got = block(x_src, x_tgt, index, e)
    e_ref = e + block.edge_mlp(torch.cat([x_src[index[0]], x_tgt[index[1]], e], dim=1))
    agg = torch.zeros(4, 8, dtype=torch.float64).index_add(0, index[1], e_ref)
    ref = (x_tgt + block.node_mlp(torch.cat([x_tgt, agg], dim=1)), e_ref)
    for a, b in zip(got, ref):
        torch.testing.assert_close(a, b)
    grads = [torch.autograd.grad(sum(t.square().sum() for t in out), (x_src, x_tgt, e) + tuple(block.parameters()))
             for out in (got, ref)]
    for a, b in zip(*grads):
        torch.testing.assert_close(a, b)


@pytest.mark.parametrize("kind", ["sgunet", "mgn"])
def test_forward_backward_on_batch_of_two_sizes(kind):
    torch.manual_seed(0)
    cfg = small_cfg(kind, ratios=[2, 2]) if kind == "sgunet" else small_cfg(kind)
    model = build_model(cfg)
    ratios = cfg.get("ratios", [])
    samples = [graph_for(*grid_mesh(4, 3), ratios)[1], graph_for(*grid_mesh(6, 5, 1), ratios)[1]]
    batch = batch_of(*samples)
    out_mesh, out_elem = model(batch, normalized_inputs(batch))
    assert out_mesh.shape == (12 + 30, 2) and out_elem.shape == (12 + 40, 2)
    (out_mesh.square().mean() + out_elem.square().mean()).backward()
    no_grad = [n for n, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert all(n.startswith("encoder.edge_mlps.contact.") for n in no_grad)  # these graphs have no contact
    # a batch gives the same result as the graphs one by one
    single, _ = model(batch_of(samples[0]), normalized_inputs(batch_of(samples[0])))
    torch.testing.assert_close(out_mesh[:12], single, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("kind", ["sgunet", "mgn"])
def test_permutation_equivariance(kind):
    torch.manual_seed(0)
    cfg = small_cfg(kind)
    model = build_model(cfg).eval()
    pos, cells, x_t, x_next = grid_mesh(5, 4)
    ratios = cfg.get("ratios", [])
    topo, s = graph_for(pos, cells, x_t, x_next, ratios)
    rng = np.random.default_rng(1)
    pn, pc = rng.permutation(len(pos)), rng.permutation(len(cells))  # new index k holds old node p[k]
    inv_n = np.argsort(pn)
    cells_p = inv_n[cells[pc]]
    # DFS clusters depend on the numbering; relabel the original ones consistently
    hierarchy = [topo.hierarchy[0][pc]] + topo.hierarchy[1:] if ratios else None
    _, sp = graph_for(pos[pn], cells_p, x_t[pn], x_next[pn], ratios, hierarchy=hierarchy)
    with torch.no_grad():
        b, bp = batch_of(s), batch_of(sp)
        m, e = model(b, normalized_inputs(b))
        mp, ep = model(bp, normalized_inputs(bp))
    torch.testing.assert_close(mp, m[pn], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(ep, e[pc], atol=1e-5, rtol=1e-4)


TABLE1 = {"mgn_abcd": 18, "mgn_deforming_plate": 17, "mgn_deformable_plate": 8,
          "sgunet_abcd": 35, "sgunet_deforming_plate": 29, "sgunet_deformable_plate": 9}


@pytest.mark.parametrize("name", sorted(TABLE1))
def test_configs_reproduce_table1_receptive_fields(name):
    cfg = load_config(name)
    assert receptive_field(cfg.model) == TABLE1[name] == cfg.paper.table1_receptive_field
    count = parameter_count(build_model(cfg.model))
    assert abs(count - cfg.paper.table1_parameters) / cfg.paper.table1_parameters < 0.12


def test_feature_sizes_match_graph():
    pos, cells, x_t, x_next = grid_mesh(3, 3)
    s = batch_of(graph_for(pos, cells, x_t, x_next, [])[1])
    sizes = feature_sizes(2)
    assert s.x_mesh.shape[1] == sizes["mesh"] and s.x_elem.shape[1] == sizes["elem"]


def test_bad_model_config():
    with pytest.raises(ValueError, match="model.type"):
        build_model({"type": "gcn"})
    with pytest.raises(ValueError, match="ratios"):
        build_model(small_cfg("sgunet", ratios=[0]))
    with pytest.raises(ValueError, match="model.output_smoothing must be >= 0"):
        build_model(small_cfg("sgunet", output_smoothing=-1))


def test_neighbour_smoothing_by_hand():
    """On a ring of 4 nodes (edges both ways) a checkerboard shrinks by 1 - 2 * weight per pass and
    a constant passes unchanged; a node left out is neither smoothed nor averaged in, and a kept
    node whose only neighbour is left out stays as it is."""
    ring = [(0, 1), (1, 2), (2, 3), (3, 0)]
    both = ring + [(j, i) for i, j in ring] + [(4, 5), (5, 4)]  # nodes 4 and 5: a pair, 5 left out
    index = torch.tensor(both).T
    keep = torch.tensor([True, True, True, True, True, False])
    checker = torch.tensor([[1.0], [-1.0], [1.0], [-1.0], [7.0], [3.0]])
    once = neighbour_smoothing(checker, index, keep, passes=1, weight=0.25)
    torch.testing.assert_close(once, torch.tensor([[0.5], [-0.5], [0.5], [-0.5], [7.0], [3.0]]))
    twice = neighbour_smoothing(checker, index, keep, passes=2, weight=0.25)
    torch.testing.assert_close(twice[:4], 0.25 * checker[:4])
    assert torch.equal(neighbour_smoothing(checker, index, keep, passes=1, weight=0.5)[:4], torch.zeros(4, 1))
    constant = torch.full((6, 2), 2.5)
    torch.testing.assert_close(neighbour_smoothing(constant, index, keep, passes=3), constant)
    # a spike at node 0 spreads to its two neighbours: 0.5 * 1 stays, 0.5 * (1/2) goes to each
    spike = torch.zeros(6, 1)
    spike[0] = 1.0
    torch.testing.assert_close(neighbour_smoothing(spike, index, keep, passes=1)[:4, 0], torch.tensor([0.5, 0.25, 0.0, 0.25]))
    assert neighbour_smoothing(checker, index, keep, passes=0) is checker


@pytest.mark.parametrize("kind", ["sgunet", "mgn"])
def test_output_smoothing_smooths_the_decoded_field_of_the_nodes_that_move(kind):
    """``model.output_smoothing``: the same weights give the unsmoothed decoded field passed once
    through :func:`neighbour_smoothing` over the mesh edges among non-kinematic nodes; kinematic
    nodes and element nodes keep their values; no weights are added."""
    torch.manual_seed(0)
    pos, cells, x_t, x_next = grid_mesh(5, 4)
    node_type = np.zeros(len(pos), int)
    node_type[:5] = 3  # a clamped row: kinematic, left out of the loss and of the smoothing
    cfg = small_cfg(kind)
    batch = batch_of(graph_for(pos, cells, x_t, x_next, cfg.get("ratios", []), node_type=node_type)[1])
    plain = build_model(cfg).eval()
    smooth = build_model({**cfg, "output_smoothing": 1}).eval()
    smooth.load_state_dict(plain.state_dict())
    assert parameter_count(smooth) == parameter_count(plain)
    with torch.no_grad():
        m, e = plain(batch, normalized_inputs(batch))
        ms, es = smooth(batch, normalized_inputs(batch))
    assert not batch.mask_mesh[:5].any() and batch.mask_mesh[5:].all()
    torch.testing.assert_close(ms, neighbour_smoothing(m, batch.edge_sets["mm"].index, batch.mask_mesh, 1))
    torch.testing.assert_close(ms[:5], m[:5])
    torch.testing.assert_close(es, e)
    assert (ms[5:] - m[5:]).abs().max() > 1e-4


def test_table1_2d_rows_train_with_one_recipe():
    """SguNet and MGN of the 2D plate get the same data and training recipe (input noise 0.001
    chosen on each model's own validation: results/accuracy, rows n1e3 and mgnn1e3), so Table 1
    compares the models, not their recipes."""
    sgunet, mgn = load_config("sgunet_deformable_plate"), load_config("mgn_deformable_plate")
    assert sgunet.data == mgn.data and sgunet.data.noise_std == 0.001
    assert sgunet.train == mgn.train
    assert sgunet.model.node_displacement == mgn.model.node_displacement is False


def test_pool8_config_differs_from_its_table1_row_only_in_pooling_ratio():
    """``sgunet_deformable_plate_pool8`` is the Table 1 2D row with ratio 8 (same weights); the
    recipe, input noise 0.001 included (results/accuracy, rows r8n1e3 and n1e3), is the same."""
    row, pool8 = load_config("sgunet_deformable_plate"), load_config("sgunet_deformable_plate_pool8")
    assert dataclasses.replace(pool8.model, ratios=()) == dataclasses.replace(row.model, ratios=())
    assert pool8.model.ratios == (8,) and row.model.ratios == (2,)
    assert pool8.data == row.data and row.data.noise_std == 0.001
    assert pool8.train == row.train and pool8.transfer == row.transfer
    assert parameter_count(build_model(pool8.model)) == parameter_count(build_model(row.model))
    assert receptive_field(pool8.model) == 27
