"""Learnable data (the continuity rule), the trivial predictors, and the pushforward and unrolled recipes."""
import dataclasses

import numpy as np
import pytest
import torch

from sgunet.data import generate as generate_mod
from sgunet.simulate.dataset import TrajectoryDataset
from sgunet.fem import scenarios
from sgunet.data.storage import DataError, TrajectoryStore, check_continuity, largest_step_jump
from sgunet.graph.builder import GraphBuilder
from sgunet.graph.features import KINEMATIC_TYPES
from sgunet.config import TrainConfig, load_config
from sgunet.graph.hetero import StaticGraph
from sgunet.train.optim import lr_factor
from sgunet.train.samples import pushforward_batch, unrolled_loss
from sgunet.simulate.metrics import baseline_rmse, trivial_predictions
from sgunet.simulate.rollout import learned_step, rollout, rollout_many
from sgunet.simulate.simulator import LearnedSimulator

from helpers import small_cfg


def strip(t_steps=4, jump_at=None, jump=0.0):
    """Two triangles (edge lengths 1, 1, 1, 1, sqrt 2; mean (4 + sqrt 2) / 5) moving right by 0.01
    per step, plus a rigid one-triangle obstacle; node 2 jumps by ``jump`` at step ``jump_at``."""
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [3.0, 0.0], [4.0, 0.0], [3.0, 1.0]])
    cells = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    node_type = np.array([3, 0, 0, 0, 1, 1, 1])
    world = np.stack([pos + [0.01 * t, 0.0] * (node_type != 3)[:, None] for t in range(t_steps + 1)])
    if jump_at is not None:
        world[jump_at + 1:, 2, 1] += jump
    return {"mesh_pos": pos.astype(np.float32), "world_pos": world.astype(np.float32),
            "cells": cells.astype(np.int32), "node_type": node_type.astype(np.int32),
            "body": np.array([0, 0, 1], np.int32), "lame": np.ones((3, 2), np.float32)}


def test_largest_step_jump_in_edge_lengths():
    h = (4 + np.sqrt(2)) / 5
    jump, step, node = largest_step_jump(strip(jump_at=2, jump=0.6))
    assert step == 2 and node == 2 and jump == pytest.approx(np.hypot(0.01, 0.6) / h, rel=1e-5)
    check_continuity(strip(jump_at=2, jump=0.3), "ok")  # 0.3 / 1.08 < 0.5
    with pytest.raises(DataError, match=r"src: field 'world_pos' jumps at step 2 -> 3: node 2 moves 0\.55"):
        check_continuity(strip(jump_at=2, jump=0.6), "src")


def test_generator_replaces_discontinuous_trajectories(tmp_path, monkeypatch):
    calls = []

    def scenario(seed, steps, **_):
        calls.append(seed)
        traj = strip(steps, jump_at=1 if len(calls) == 1 else None, jump=2.0)
        traj["attrs"] = {"seed": seed}
        return traj

    monkeypatch.setitem(scenarios.SCENARIOS, "deformable_plate", {"fn": scenario, "steps": 4, "splits": {"train": 1}})
    summary = generate_mod.generate("deformable_plate", tmp_path / "d", {"train": 2}, steps=4, progress=False)
    assert summary["written"] == 2 and summary["rejected_discontinuous"] == 1 and len(calls) == 3
    store = TrajectoryStore(tmp_path / "d")
    assert store.meta["rejected_discontinuous"] == 1 and store.meta["max_step_jump"] == 0.5
    for p in range(2):
        check_continuity(store.load("train", p), "stored")


def test_loader_refuses_a_jump_unless_allowed(tmp_path):
    store = TrajectoryStore(tmp_path / "d", create=True)
    store.append("train", 0, strip(jump_at=1, jump=2.0))
    with pytest.raises(DataError, match=r"train_seg_000000\.h5:traj_000000: field 'world_pos' jumps at step 1 -> 2"):
        TrajectoryDataset(tmp_path / "d", "train", [], 0.5).trajectory(0)
    ds = TrajectoryDataset(tmp_path / "d", "train", [], 0.5, allow_discontinuous=True)
    assert ds.trajectory(0)["world_pos"].shape == (5, 7, 2)


def test_trivial_predictors_by_hand():
    traj = strip(t_steps=2)
    pred = trivial_predictions(traj)
    # rest: the three normal nodes lag 0.01 * t behind; follow: they move with the obstacle (exact here)
    np.testing.assert_allclose(pred["rest"][2], traj["world_pos"][0])
    np.testing.assert_allclose(pred["follow"][:, :4], traj["world_pos"][:, :4], atol=1e-7)
    mask = traj["node_type"] != 1  # 4 scored nodes, 3 of them move, one coordinate each
    # per-step mean squared error of rest: 3 * (0.01 t)^2 / (4 nodes * 2 coords); steps 1, 2
    expected = np.sqrt(np.mean([3 * (0.01 * t) ** 2 / 8 for t in (1, 2)]))
    scores = baseline_rmse(traj, mask, 3)
    assert scores["rest_rmse_all"] == pytest.approx(expected, rel=1e-5)
    assert scores["rest_rmse_1"] == pytest.approx(np.sqrt(3 * 0.01 ** 2 / 8), rel=1e-5)
    assert scores["follow_rmse_all"] == pytest.approx(0.0, abs=1e-7)


def test_lr_warmup_then_cosine():
    f = lr_factor(TrainConfig(lr=1.0, lr_final=0.1, lr_warmup=10, lr_schedule="cosine", steps=110))
    assert f(0) == pytest.approx(0.1) and f(9) == pytest.approx(1.0)
    assert f(10) == pytest.approx(1.0) and f(60) == pytest.approx(0.55) and f(110) == pytest.approx(0.1)
    g = lr_factor(TrainConfig(lr=1.0, lr_final=0.01, steps=100))
    assert g(0) == 1.0 and g(50) == pytest.approx(0.1) and g(100) == pytest.approx(0.01)


def test_unrolled_loss_scores_the_models_own_steps_with_gradient_through_them(plate_data):
    torch.manual_seed(0)
    sim = LearnedSimulator(small_cfg())
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12, noise_std=0.001)
    last = int(ds.offsets[1]) - 1  # trajectory 0's last step: its window is moved back to fit
    items = [(3, 7), (last, 8)]
    torch.testing.assert_close(unrolled_loss(sim, ds, items, 1), sim(ds[items]))
    loss = unrolled_loss(sim, ds, items, 2)
    # by hand: step 1 from the noisy true states at t0 = 3 and steps - 2; step 2 from the model's x^{t0+1}
    traj = ds.trajectory(0)
    world = torch.from_numpy(traj["world_pos"].astype(np.float64))
    t0s = [3, ds.steps[0] - 2]
    builder = GraphBuilder([ds.static_graph(0)] * 2)
    x = torch.cat([torch.from_numpy(ds.noisy_state(0, t0, seed)) for t0, seed in zip(t0s, (7, 8))])
    at = lambda offset: torch.cat([world[t0 + offset] for t0 in t0s])  # noqa: E731
    first = sim(builder.batch(x, at(1)))
    with torch.no_grad():
        x1 = learned_step(sim, builder, x, at(1))
    second = sim(builder.batch(x1, at(2)))
    torch.testing.assert_close(loss, (first + second) / 2)
    # the gradient reaches the first step through the state it handed on: unlike a detached x^{t0+1}
    params = [p for p in sim.model.parameters() if p.requires_grad]
    through = torch.autograd.grad(loss, params)
    cut = torch.autograd.grad((first + second) / 2, params)
    assert any(not torch.allclose(a, b) for a, b in zip(through, cut))
    with pytest.raises(ValueError, match="train.unroll=60 needs trajectories"):
        unrolled_loss(sim, ds, items, 60)


def test_edge_loss_scores_differences_along_mesh_edges(plate_data):
    torch.manual_seed(0)
    sim = LearnedSimulator(small_cfg())
    weighted = LearnedSimulator(small_cfg(), edge_loss=0.5)
    weighted.load_state_dict(sim.state_dict())
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12, noise_std=0.001)
    batch = ds[[(3, 0), (int(ds.offsets[1]) + 5, 0)]]
    # by hand, edge by edge: a kinematic end takes its target, edges between two kinematic ends do not count
    with torch.no_grad():
        pred, _ = sim._model(batch, sim._inputs(batch))
        target = sim.normalizers.target_mesh(batch.target_mesh)
        mask = batch.mask_mesh.tolist()
        value = lambda i: pred[i] if mask[i] else target[i]  # noqa: E731
        errors = [float(((value(i) - value(j)) - (target[i] - target[j])).pow(2).sum())
                  for i, j in batch.edge_sets["mm"].index.t().tolist() if mask[i] or mask[j]]
        torch.testing.assert_close(weighted(batch), sim(batch) + 0.5 * sum(errors) / len(errors))
        # the whole plate off by one shift: only the edges to kinematic nodes see it
        src, dst = batch.edge_sets["mm"].index
        one_kinematic = (batch.mask_mesh[src] ^ batch.mask_mesh[dst]).sum() / (batch.mask_mesh[src] | batch.mask_mesh[dst]).sum()
        shift = torch.tensor([0.3, -0.4])
        raw = batch.target_mesh  # data units: the untrained normaliser's units are too large for float32 here
        torch.testing.assert_close(sim._edge_error(batch, raw + shift, raw), 0.25 * one_kinematic)
    assert 0 < one_kinematic < 1


def test_edge_loss_per_length_divides_each_edge_error_by_its_rest_length(plate_data):
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12)
    batch = ds[[(3, 0)]]
    mm = batch.edge_sets["mm"]
    torch.manual_seed(0)
    target = torch.randn_like(batch.target_mesh)
    pred = target + 0.1 * torch.randn_like(target)
    # by hand, edge by edge: rest lengths from the rest-space edge vectors, over their mean on the scored edges
    mask = batch.mask_mesh.tolist()
    edges = [(i, j, float(v.norm())) for (i, j), v in zip(mm.index.t().tolist(), mm.features[:, :2]) if mask[i] or mask[j]]
    mean = np.mean([length for _, _, length in edges])
    value = lambda i: pred[i] if mask[i] else target[i]  # noqa: E731
    errors = [float(((value(i) - value(j)) - (target[i] - target[j])).pow(2).sum()) * (mean / length) ** 2
              for i, j, length in edges]
    got = LearnedSimulator._edge_error(batch, pred, target, per_length=True)
    torch.testing.assert_close(float(got), sum(errors) / len(errors), rtol=1e-5, atol=0)
    assert not torch.isclose(got, LearnedSimulator._edge_error(batch, pred, target))  # the plate's edges differ in length
    # the same mesh three times larger: the mean length cancels, the loss is unchanged
    larger = dataclasses.replace(batch, edge_sets={**batch.edge_sets, "mm": mm._replace(features=3 * mm.features)})
    torch.testing.assert_close(LearnedSimulator._edge_error(larger, pred, target, per_length=True), got)


def test_contact_weight_weights_the_nodes_where_contact_edges_end(plate_data):
    torch.manual_seed(0)
    sim = LearnedSimulator(small_cfg())
    weighted = LearnedSimulator(small_cfg(), contact_weight=2.0)
    weighted.load_state_dict(sim.state_dict())
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12)
    last = int(ds.offsets[1]) - 1  # late in trajectory 0: the obstacle presses on the plate
    batch = ds[[(last, 0), (int(ds.offsets[1]) + 5, 0)]]
    contact = batch.edge_sets["contact"].index
    assert contact.shape[1] > 0
    with torch.no_grad():
        pred_mesh, pred_elem = sim._model(batch, sim._inputs(batch))
        err_mesh = (pred_mesh - sim.normalizers.target_mesh(batch.target_mesh)).pow(2).sum(1)
        err_elem = (pred_elem - sim.normalizers.target_elem(batch.target_elem)).pow(2).sum(1)
        # by hand: 3 for the elements with a contact edge and for their vertices, 1 elsewhere
        touching = set(contact.flatten().tolist())
        near = {m for m, e in batch.edge_sets["me"].index.t().tolist() if e in touching}
        w_mesh = torch.tensor([3.0 if i in near else 1.0 for i in range(batch.num_mesh)])
        w_elem = torch.tensor([3.0 if i in touching else 1.0 for i in range(batch.num_elem)])
        m, e = batch.mask_mesh, batch.mask_elem
        expected = ((w_mesh * err_mesh)[m].sum() + (w_elem * err_elem)[e].sum()) / (w_mesh[m].sum() + w_elem[e].sum())
        torch.testing.assert_close(weighted(batch), expected)
        assert (w_mesh[m] > 1).any() and not torch.allclose(weighted(batch), sim(batch))


def test_pushforward_inputs_are_the_models_own_step(plate_data):
    torch.manual_seed(0)
    sim = LearnedSimulator(small_cfg())
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12)
    items = [(3, 0), (int(ds.offsets[1]) + 5, 0), (0, 0)]  # (traj 0, t 3), (traj 1, t 5), (traj 0, t 0)
    plain = ds[items]
    assert torch.equal(pushforward_batch(sim, ds, items, 0).x_mesh, plain.x_mesh)
    pushed = pushforward_batch(sim, ds, items, 1)
    traj = ds.trajectory(0)
    world = traj["world_pos"].astype(np.float64)
    x3 = learned_step(sim, GraphBuilder([ds.static_graph(0)]), *map(torch.from_numpy, world[2:4])).numpy()
    n0 = ds.topology(0).num_mesh
    # first sample: x^3 predicted from the true x^2; target corrects it to the true x^4
    np.testing.assert_allclose(pushed.target_mesh[:n0].numpy(), world[4] - x3, atol=1e-6)
    assert not np.allclose(x3, world[3])
    # t = 0 has no earlier state: the sample is the plain one
    n1 = ds.topology(1).num_mesh
    assert torch.equal(pushed.x_mesh[n0 + n1:], plain.x_mesh[n0 + n1:])


@pytest.mark.slow
def test_overfits_two_trajectories(tmp_path):
    """Trained on two trajectories, the model rolls one of them out far below the rest predictor."""
    from sgunet.simulate.evaluate import evaluate_run
    from sgunet.train.loop import train

    data = tmp_path / "d"
    generate_mod.generate("deformable_plate", data, {"train": 2, "valid": 1}, seed=5, steps=20, progress=False)
    cfg = load_config("sgunet_deformable_plate", [
        "model.latent=32", "train.batch_size=4", "train.lr=1e-3", "train.lr_final=1e-5", "train.lr_warmup=50",
        "train.lr_schedule=cosine", "train.valid_every=100", "train.valid_trajectories=1", "train.log_every=50",
        "train.checkpoint_every=1000", "data.noise_std=0.0003", "model.node_displacement=false"])
    train(cfg, data, tmp_path / "r", steps=600, seed=0, progress=False, device="cpu")
    res = evaluate_run(tmp_path / "r", data, "train", "last", limit=1, device="cpu")
    assert res["summary"]["rmse_vs_rest"]["mean"] <= 0.2, res["summary"]["rmse_vs_rest"]


def test_cosine_schedule_checkpoint_loads_weights_only(plate_data, tmp_path):
    from sgunet.config import load_config
    from sgunet.simulate.checkpoint import load_checkpoint
    from sgunet.train.loop import train

    cfg = load_config("sgunet_deformable_plate", ["model.latent=16", "train.batch_size=2", "train.lr_warmup=2",
                                                  "train.lr_schedule=cosine", "train.valid_every=100"])
    train(cfg, plate_data, tmp_path / "r", steps=4, progress=False, device="cpu")
    assert load_checkpoint(tmp_path / "r" / "last.pt")["step"] == 4


def test_batched_rollouts_equal_single_ones(plate_data, tmp_path):
    from sgunet.config import load_config
    from sgunet.simulate.evaluate import evaluate_run
    from sgunet.train.loop import train

    cfg = load_config("sgunet_deformable_plate", ["model.latent=16", "train.batch_size=2", "train.valid_every=100"])
    train(cfg, plate_data, tmp_path / "r", steps=5, progress=False, device="cpu")
    one = evaluate_run(tmp_path / "r", plate_data, "train", "last", limit=3, device="cpu")
    many = evaluate_run(tmp_path / "r", plate_data, "train", "last", limit=3, device="cpu", batch=3)
    for a, b in zip(one["per_trajectory"], many["per_trajectory"]):
        assert a["rmse_all"] == pytest.approx(b["rmse_all"], rel=1e-4)
    assert one["summary"]["rest_rmse_all"]["mean"] == many["summary"]["rest_rmse_all"]["mean"]


@pytest.mark.parametrize("config", ["sgunet_deformable_plate", "mgn_deformable_plate"])
def test_both_models_train_on_the_history_inputs_with_time_noise(plate_data, tmp_path, config):
    """The last step's motion as inputs, with time noise moving it, for both model kinds."""
    from sgunet.config import load_config
    from sgunet.simulate.checkpoint import load_checkpoint
    from sgunet.train.loop import train

    cfg = load_config(config, ["model.latent=16", "model.history=true", "data.history_noise_std=0.001",
                               "data.time_noise=2", "train.batch_size=2", "train.valid_every=100"])
    train(cfg, plate_data, tmp_path / "r", steps=2, progress=False, device="cpu")
    assert load_checkpoint(tmp_path / "r" / "last.pt")["step"] == 2


@pytest.mark.parametrize("history", [False, True])
def test_rollout_engine_equals_the_step_by_step_host_path(plate_data, history):
    """``rollout_many`` (static graph part once, positions on the device) gives what building each
    one trajectory alone, step by step (``learned_step``) gives, for a batch of trajectories
    of unequal lengths: a trajectory that has ended stays frozen and does not touch the others."""
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12, history=history)
    torch.manual_seed(1)
    sim = LearnedSimulator(small_cfg(ratios=[2], history=history))
    sim(ds[list(range(0, len(ds), 4))], accumulate=True)
    cases = [ds.case(k) for k in range(3)]
    cases[1] = cases[1]._replace(trajectory={**cases[1].trajectory, "world_pos": cases[1].trajectory["world_pos"][:5]},
                                 graph=StaticGraph(cases[1].graph.topology, cases[1].graph.rest, 0.1))
    preds, _ = rollout_many(sim, cases)
    for (traj, graph), pred in zip(cases, preds):
        world = traj["world_pos"].astype(np.float64)
        builder, w = GraphBuilder([graph]), torch.from_numpy(world)
        frames = [w[0]]
        for t in range(len(world) - 1):
            frames.append(learned_step(sim, builder, frames[-1], w[t + 1], frames[-2 if t else -1] if history else None))
        assert pred.shape == (len(world),) + world[0].shape
        np.testing.assert_allclose(pred, np.stack(frames), rtol=0, atol=1e-9)


def test_uniform_noise_draw_spreads_each_samples_noise_level(plate_data):
    """``noise_draw: uniform``: each sample's noise std is drawn from [0, noise_std] (clean inputs
    seen too); ``fixed`` keeps one level. Kinematic nodes get no noise either way."""
    world = TrajectoryStore(plate_data).load("train", 0)["world_pos"][5].astype(np.float64)
    levels = {}
    for draw in ("fixed", "uniform"):
        ds = TrajectoryDataset(plate_data, "train", [], 0.12, noise_std=0.01, noise_draw=draw)
        normal = ds.topology(0).node_type == 0
        noise = [ds.noisy_state(0, 5, seed) - world for seed in range(40)]
        assert all((n[~normal] == 0).all() for n in noise)
        levels[draw] = np.array([n[normal].std() for n in noise])
    assert levels["fixed"].mean() == pytest.approx(0.01, rel=0.1) and levels["fixed"].min() > 0.006
    assert levels["uniform"].mean() == pytest.approx(0.005, rel=0.3)  # the mean of U(0, 0.01)
    assert levels["uniform"].min() < 0.002 and levels["uniform"].max() > 0.007
    with pytest.raises(ValueError, match="noise_draw"):
        TrajectoryDataset(plate_data, "train", [], 0.12, noise_draw="gaussian")


def test_noise_correction_leaves_its_share_of_the_noise_in_the_target(plate_data):
    """The target undoes ``noise_correction`` of the input noise: its target differs from the clean
    sample's by -share x the noise (all of it at the default 1); a share outside [0, 1] is refused."""
    clean = TrajectoryDataset(plate_data, "train", [], 0.12)
    k, t = clean.locate(7)
    for share in (1.0, 0.25):
        ds = TrajectoryDataset(plate_data, "train", [], 0.12, noise_std=0.01, noise_correction=share)
        noise = ds.noisy_state(k, t, 3) - clean.trajectory(k)["world_pos"][t]
        assert np.abs(noise).max() > 0.005
        change = (ds[(7, 3)].target_mesh - clean[(7, 0)].target_mesh).numpy()
        np.testing.assert_allclose(change, -share * noise, atol=1e-6)
    with pytest.raises(ValueError, match="noise_correction"):
        TrajectoryDataset(plate_data, "train", [], 0.12, noise_correction=1.5)
    with pytest.raises(ValueError, match="data.noise_correction"):
        load_config("sgunet_deformable_plate", ["data.noise_correction=2"])


def test_time_noise_takes_normal_nodes_from_a_nearby_step(plate_data):
    ds = TrajectoryDataset(plate_data, "train", [], 0.12, time_noise=2)
    world = ds.trajectory(0)["world_pos"].astype(np.float64)
    normal = ds.topology(0).node_type == 0
    picked = set()
    for seed in range(40):
        x = ds.noisy_state(0, 5, seed)
        np.testing.assert_array_equal(x[~normal], world[5][~normal])  # kinematic nodes stay at t
        match = [t for t in range(len(world)) if np.array_equal(x[normal], world[t][normal])]
        assert len(match) == 1 and abs(match[0] - 5) <= 2
        picked.add(match[0])
    assert picked == {3, 4, 5, 6, 7}


def test_time_noise_moves_the_history_with_the_shifted_state(plate_data):
    """With history, x^{t-1} of a time-shifted sample is step t' - 1 at normal nodes (the plate's
    own last step) and stays at t - 1 at kinematic nodes, like the state it goes with."""
    ds = TrajectoryDataset(plate_data, "train", [], 0.12, time_noise=2, history=True)
    world = ds.trajectory(0)["world_pos"].astype(np.float64)
    normal = ds.topology(0).node_type == 0
    shifts = set()
    for seed in range(20):
        x, prev = ds.noisy_state(0, 5, seed), ds.previous_state(0, 5, seed)
        shifted = next(t for t in range(len(world)) if np.array_equal(x[normal], world[t][normal]))
        np.testing.assert_array_equal(prev[normal], world[shifted - 1][normal])
        np.testing.assert_array_equal(prev[~normal], world[4][~normal])
        shifts.add(shifted - 5)
    assert len(shifts) > 1
    np.testing.assert_array_equal(ds.previous_state(0, 5), world[4])  # no seed: the stored step


def test_smooth_noise_is_smooth_bounded_and_off_kinematic_nodes(plate_data):
    """Smooth noise: zero on kinematic nodes, RMS within [0, std], and far smoother over the mesh
    edges than white noise of the same RMS (neighbours move together, as a rollout's drift does)."""
    ds = TrajectoryDataset(plate_data, "train", [], 0.12, smooth_noise_std=0.004)
    topo = ds.topology(0)
    normal = topo.node_type == 0
    world = ds.trajectory(0)["world_pos"].astype(np.float64)
    ratios, rms = [], []
    for seed in range(20):
        noise = ds.noisy_state(0, 5, seed) - world[5]
        assert (noise[~normal] == 0).all()
        rms.append(np.sqrt(np.mean(noise[normal] ** 2)))
        jump = noise[topo.mm[0]] - noise[topo.mm[1]]
        ratios.append(np.sqrt(np.mean(jump ** 2)) / rms[-1])
    assert max(rms) <= 0.004 + 1e-12 and min(rms) < 0.002 < max(rms)
    white = np.random.default_rng(0).normal(size=world[5].shape)
    assert np.median(ratios) < 0.35 * np.sqrt(np.mean((white[topo.mm[0]] - white[topo.mm[1]]) ** 2))


def test_node_displacement_features_can_be_left_out(plate_data):
    cfg = small_cfg(node_displacement=False)
    sim = LearnedSimulator(cfg)
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12)
    batch = ds[[5, 30]]
    sim(batch, accumulate=True)
    inputs = sim._inputs(batch)
    assert (inputs.x_mesh[:, 4:6] == 0).all() and (inputs.x_elem[:, 2:4] == 0).all()
    assert (sim.normalizers.inputs(batch).x_mesh[:, 4:6] != 0).any()


def test_edge_strain_inputs_are_the_change_of_each_edge(plate_data):
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12)
    k, t = 1, 6
    traj, topo = ds.trajectory(k), ds.topology(k)
    batch = ds.batch_at([(k, t)], [traj["world_pos"][t].astype(np.float64)])
    sim = LearnedSimulator(small_cfg(edge_strain=True))
    loss = sim(batch, accumulate=True)
    assert torch.isfinite(loss)
    mm = topo.mm
    x, x0 = traj["world_pos"][t].astype(np.float64), traj["mesh_pos"].astype(np.float64)
    rel_t, rel_0 = x[mm[0]] - x[mm[1]], x0[mm[0]] - x0[mm[1]]
    expected = np.concatenate([rel_t - rel_0, (np.linalg.norm(rel_t, axis=1) - np.linalg.norm(rel_0, axis=1))[:, None]], 1)
    raw = sim.normalizers.edges["mm"].inverse(sim._inputs(batch).edge_attr["mm"])
    assert raw.shape[1] == 3 * 2 + 3
    np.testing.assert_allclose(raw[:, 6:].numpy(), expected, atol=2e-6)
    assert np.abs(expected).max() > 1e-3  # the plate is deformed at this step


def test_edge_lookahead_inputs_are_each_edge_after_the_prescribed_step(plate_data):
    """``model.edge_lookahead``: every edge's extra columns are its vector and length at the
    positions where the kinematic nodes have made their step x^{t+1} - x^t and the normal nodes
    are still at x^t (elements at their vertices' mean), hand-computed here for contact and mesh edges."""
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12)
    k, t = 1, 6
    traj, topo = ds.trajectory(k), ds.topology(k)
    x_t, x_next = traj["world_pos"][t].astype(np.float64), traj["world_pos"][t + 1].astype(np.float64)
    batch = ds.batch_at([(k, t)], [x_t])
    sim = LearnedSimulator(small_cfg(edge_lookahead=True))
    assert torch.isfinite(sim(batch, accumulate=True))
    kinematic = np.isin(topo.node_type, KINEMATIC_TYPES)
    ahead = np.where(kinematic[:, None], x_next, x_t)
    ahead_elem = ahead[topo.cells].mean(axis=1)
    contact = batch.edge_sets["contact"].index.numpy()
    assert contact.shape[1] > 0  # the obstacle touches the plate at this step
    for name, pos_src, pos_tgt, index in (("contact", ahead_elem, ahead_elem, contact), ("mm", ahead, ahead, topo.mm)):
        rel = pos_src[index[0]] - pos_tgt[index[1]]
        expected = np.concatenate([rel, np.linalg.norm(rel, axis=1)[:, None]], 1)
        raw = sim.normalizers.edges[name].inverse(sim._inputs(batch).edge_attr[name])
        assert raw.shape[1] == 2 * 3 + 3
        np.testing.assert_allclose(raw[:, 6:].numpy(), expected, atol=2e-6)
    # the contact edges see the obstacle's step: their lookahead differs from x_ij^t
    moved = ahead_elem[contact[0]] - ahead_elem[contact[1]] - batch.edge_sets["contact"].features[:, 3:5].numpy()
    assert np.abs(moved).max() > 1e-4


def test_displacement_target_scores_the_state_and_steps_to_it(plate_data):
    """``model.target: displacement``: the loss is the MSE of the normalised x^{t+1} - x^0 (noise on
    x^t leaves it unchanged), and the predicted Delta x steps a noisy x^t to x^0 + that prediction."""
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12, noise_std=0.003)
    k, t = 1, 6
    traj = ds.trajectory(k)
    x0, x_next = traj["mesh_pos"].astype(np.float64), traj["world_pos"][t + 1].astype(np.float64)
    x_t = ds.noisy_state(k, t, 3)
    batch = ds.batch_at([(k, t)], [x_t])
    sim = LearnedSimulator(small_cfg(target="displacement"))
    loss, delta = sim.loss_and_delta(batch, accumulate=True)
    mask = batch.mask_mesh.numpy()
    norm = sim.normalizers.target_mesh
    np.testing.assert_allclose(norm.mean().numpy(), (x_next - x0)[mask].mean(0), rtol=1e-4, atol=1e-7)
    with torch.no_grad():
        pred_mesh, pred_elem = sim._model(batch, sim._inputs(batch))
    u_mesh = torch.from_numpy((x_next - x0).astype(np.float32))
    cells = ds.topology(k).cells
    u_elem = torch.from_numpy((x_next[cells].mean(1) - x0[cells].mean(1)).astype(np.float32))
    err = torch.cat([((pred_mesh - norm(u_mesh)) ** 2)[batch.mask_mesh],
                     ((pred_elem - sim.normalizers.target_elem(u_elem)) ** 2)[batch.mask_elem]])
    assert loss.item() == pytest.approx(err.sum(1).mean().item(), rel=1e-4)  # summed over components
    stepped = x_t[mask] + delta.detach().numpy()[mask]
    np.testing.assert_allclose(stepped, x0[mask] + norm.inverse(pred_mesh).numpy()[mask], atol=1e-6)
    np.testing.assert_allclose(sim.predict_delta(batch).numpy(), delta.detach().numpy(), atol=1e-7)
    with pytest.raises(ValueError, match="model.target"):
        LearnedSimulator(small_cfg(target="velocity"))


def test_step_change_target_is_the_change_of_the_step(plate_data):
    """``model.target: step_change``: the normalised target is Delta x - (x^t - x^{t-1}) (with noise
    on x^{t-1}: less the noisy last step, so the model learns to undo that noise), and the predicted
    Delta x is the last step plus the predicted change."""
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12, history=True, history_noise_std=0.002)
    batch = ds[(5, 7)]
    sim = LearnedSimulator(small_cfg(history=True, target="step_change"))
    loss, delta = sim.loss_and_delta(batch, accumulate=True)
    last_mesh, last_elem = batch.x_mesh[:, -2:], batch.x_elem[:, -2:]
    change_mesh, change_elem = batch.target_mesh - last_mesh, batch.target_elem - last_elem
    norm = sim.normalizers.target_mesh
    np.testing.assert_allclose(norm.mean().numpy(), change_mesh[batch.mask_mesh].mean(0).numpy(), rtol=1e-4, atol=1e-7)
    with torch.no_grad():
        pred_mesh, pred_elem = sim._model(batch, sim._inputs(batch))
    err = torch.cat([((pred_mesh - norm(change_mesh)) ** 2)[batch.mask_mesh],
                     ((pred_elem - sim.normalizers.target_elem(change_elem)) ** 2)[batch.mask_elem]])
    assert loss.item() == pytest.approx(err.sum(1).mean().item(), rel=1e-4)
    np.testing.assert_allclose(delta.detach().numpy(), (norm.inverse(pred_mesh) + last_mesh).numpy(), atol=1e-6)
    np.testing.assert_allclose(sim.predict_delta(batch).numpy(), delta.detach().numpy(), atol=1e-7)
    with pytest.raises(ValueError, match="model config: config key 'model.target' step_change needs model.history"):
        LearnedSimulator(small_cfg(target="step_change"))


def test_history_features_are_the_last_step_motion(plate_data):
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12, history=True)
    world, cells = ds.trajectory(0)["world_pos"].astype(np.float64), ds.topology(0).cells
    plain = TrajectoryDataset(plate_data, "train", [2], 0.12)[5]
    s = ds[5]
    np.testing.assert_allclose(s.x_mesh[:, :-2], plain.x_mesh)
    np.testing.assert_allclose(s.x_mesh[:, -2:], world[5] - world[4], atol=1e-6)
    np.testing.assert_allclose(s.x_elem[:, -2:], (world[5] - world[4])[cells].mean(axis=1), atol=1e-6)
    assert (ds[0].x_mesh[:, -2:] == 0).all()  # t = 0: no motion before the first step
    noisy = TrajectoryDataset(plate_data, "train", [2], 0.12, history=True, history_noise_std=0.01)[(5, 7)]
    normal = ds.topology(0).node_type == 0
    np.testing.assert_allclose(noisy.x_mesh[:, :-2], s.x_mesh[:, :-2])
    np.testing.assert_allclose(noisy.target_mesh, s.target_mesh)
    moved = (noisy.x_mesh[:, -2:] - s.x_mesh[:, -2:]).numpy()
    assert (moved[~normal] == 0).all() and 0.005 < np.abs(moved[normal]).mean() < 0.02


def test_history_simulator_rolls_out_with_its_own_previous_state(plate_data):
    cfg = small_cfg(history=True)
    sim = LearnedSimulator(cfg)
    ds = TrajectoryDataset(plate_data, "train", [2], 0.12, history=True)
    sim(ds[[5, 30]], accumulate=True)
    traj, topo = ds.trajectory(0), ds.topology(0)
    world = traj["world_pos"].astype(np.float64)
    builder, w = GraphBuilder([ds.static_graph(0)]), torch.from_numpy(world)
    with pytest.raises(ValueError, match="previous states"):
        learned_step(sim, builder, w[3], w[4])
    x4 = learned_step(sim, builder, w[3], w[4], previous=w[2]).numpy()
    expected = sim.predict_delta(ds.batch_at([(0, 3)], [world[3]])).numpy()
    normal = topo.node_type == 0
    np.testing.assert_allclose((x4 - world[3])[normal], expected[normal], atol=1e-5)
    # a rollout feeds its own last two states back: the history columns are its own last step
    seen = []
    pred, _ = rollout(None, ds.case(0), 4, predict_delta=lambda b: seen.append(b) or sim.predict_delta(b))
    assert (seen[0].x_mesh[:, -2:] == 0).all()
    np.testing.assert_allclose(seen[3].x_mesh[:, -2:].numpy(), pred[3] - pred[2], atol=1e-6)


def test_edge_strain_of_a_stretched_bar_and_a_rigid_motion():
    """The shape score: a uniform stretch by 1.1 along x strains x-edges by 0.1, y-edges by 0 and the
    diagonal by sqrt(1.1^2 + 1) / sqrt(2) - 1; a rotation plus a translation strains nothing."""
    from sgunet.simulate.metrics import edge_strains, strain_scores

    rest = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    edges = np.array([[0, 1, 2, 3, 0], [1, 2, 3, 0, 2]])
    stretched = rest * [1.1, 1.0]
    diagonal = np.sqrt(1.1 ** 2 + 1) / np.sqrt(2) - 1
    np.testing.assert_allclose(edge_strains(stretched[None], rest, edges)[0], [0.1, 0, 0.1, 0, diagonal], atol=1e-12)
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = rest @ rotation.T + [3.0, -2.0]
    np.testing.assert_allclose(edge_strains(moved[None], rest, edges), 0.0, atol=1e-12)
    truth = np.stack([rest, stretched, stretched])
    rigid = np.stack([rest, moved, moved])  # keeps the rest shape: its strain error is the true strains' RMS
    scores = strain_scores(rigid, truth, rest, edges)
    expected = np.sqrt(np.mean(np.array([0.1, 0, 0.1, 0, diagonal]) ** 2))
    assert scores["strain_rmse"] == pytest.approx(expected) and scores["true_strain_rms"] == pytest.approx(expected)
    assert scores["strain_vs_true"] == pytest.approx(1.0)
    # per step: the rigid motion misses the stretch at both steps; a rollout that has it at the
    # first step only misses it at the second
    np.testing.assert_allclose(scores["strain_per_step"], [expected, expected])
    np.testing.assert_allclose(scores["true_strain_per_step"], [expected, expected])
    early = strain_scores(np.stack([rest, stretched, moved]), truth, rest, edges)
    np.testing.assert_allclose(early["strain_per_step"], [0.0, expected], atol=1e-12)
    assert strain_scores(truth, truth, rest, edges)["strain_rmse"] == pytest.approx(0.0, abs=1e-12)
    # over trajectories: a nearly rigid one (true strains 1e-9) does not blow the summary's ratio up
    from sgunet.simulate.metrics import pooled_ratio

    assert pooled_ratio([0.02, 0.01], [0.01, 1e-9]) == pytest.approx(np.sqrt(0.00025 / 0.00005))
    assert pooled_ratio([0.1], [0.0]) is None
