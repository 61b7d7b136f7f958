"""Device and precision paths: everything that can run on a CPU runs here; CUDA tests skip cleanly."""
import contextlib
import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from sgunet.config import load_config
from sgunet.simulate.dataset import TrajectoryDataset
from sgunet.simulate import device as device_module
from sgunet.simulate.device import autocast, effective_precision, native_bf16, resolve_device
from sgunet.simulate.evaluate import evaluate_run, load_run
from sgunet.train.loop import train

FAST = ["model.latent=16", "train.batch_size=4", "train.valid_every=20", "train.valid_trajectories=1",
        "train.log_every=5", "train.checkpoint_every=20", "train.lr=1e-3", "train.lr_final=1e-4"]
cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")


def test_resolve_device():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="not a device"):
        resolve_device("gpu7")


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_cuda_without_cuda_is_a_one_line_error(plate_data, tmp_path):
    with pytest.raises(ValueError, match="CUDA is not available on this machine"):
        resolve_device("cuda:0")
    r = subprocess.run([sys.executable, "-m", "sgunet", "train", "sgunet_deformable_plate", "--data", str(plate_data),
                        "--out", str(tmp_path / "r"), "--steps", "2", "--device", "cuda"], capture_output=True, text=True)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and "--device cuda: CUDA is not available" in lines[0] and "Traceback" not in r.stderr


@pytest.mark.parametrize("native", [True, False])
def test_auto_precision_is_bf16_only_where_native(native, monkeypatch, caplog):
    cpu = torch.device("cpu")
    monkeypatch.setattr(device_module, "native_bf16", lambda device: native)
    device_module._warn_emulated_bf16.cache_clear()
    assert effective_precision(cpu, "auto") == ("bf16" if native else "fp32")
    assert isinstance(autocast(cpu, "auto"), torch.autocast if native else contextlib.nullcontext)
    assert effective_precision(cpu, "fp32") == "fp32"
    with caplog.at_level(logging.WARNING, logger="sgunet.simulate.device"):
        assert effective_precision(cpu, "bf16") == effective_precision(cpu, "bf16") == "bf16"  # as asked
    warnings = [r.getMessage() for r in caplog.records if "no native bf16" in r.getMessage()]
    assert len(warnings) == (0 if native else 1), warnings  # once per device
    device_module._warn_emulated_bf16.cache_clear()


@pytest.mark.skipif(not Path("/proc/cpuinfo").exists(), reason="reads the CPU's flags from /proc/cpuinfo (Linux)")
def test_native_bf16_agrees_with_the_cpu_flags():
    flags = set(next(ln for ln in Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("flags")).split())
    assert native_bf16(torch.device("cpu")) == bool(flags & {"avx512_bf16", "amx_bf16", "amx_tile"})


def test_training_records_the_precision_that_ran(plate_data, tmp_path):
    c = load_config("sgunet_deformable_plate", FAST)
    summary = train(c, plate_data, tmp_path / "r", steps=2, progress=False, device="cpu", precision="auto")
    assert summary["config"]["train"]["precision"] == "auto"
    assert summary["precision_ran"] == ("bf16" if native_bf16(torch.device("cpu")) else "fp32")
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["precision_ran"] == summary["precision_ran"]


def _fixed_loss(sim, data, c):
    ds = TrajectoryDataset(data, "valid", c.model.pooling_ratios, c.data.contact_radius)
    batch = ds[list(range(0, len(ds), 3))]
    sim.precision = "fp32"
    with torch.no_grad():
        return float(sim(batch.to(sim.device)))


def test_bf16_training_loss_within_a_few_percent_of_fp32(plate_data, tmp_path):
    c = load_config("sgunet_deformable_plate", FAST)
    losses = {}
    for precision in ("fp32", "bf16"):
        train(c, plate_data, tmp_path / precision, steps=40, seed=1, progress=False, device="cpu", precision=precision)
        sim, cfg = load_run(tmp_path / precision, "last", device="cpu")
        assert cfg.train.precision == precision and sim.precision == precision
        losses[precision] = _fixed_loss(sim, plate_data, c)
    assert abs(losses["bf16"] - losses["fp32"]) <= 0.05 * losses["fp32"], losses


def test_checkpoint_loads_on_the_cpu_with_weights_only(plate_data, tmp_path):
    c = load_config("sgunet_deformable_plate", FAST)
    train(c, plate_data, tmp_path / "r", steps=2, progress=False, device="cpu")
    state = torch.load(tmp_path / "r" / "last.pt", map_location="cpu", weights_only=True)
    assert "model" in state
    sim, _ = load_run(tmp_path / "r", "last", device="cpu")
    assert all(p.device.type == "cpu" for p in sim.parameters())
    assert all(b.device.type == "cpu" for b in sim.buffers())


@cuda
def test_cuda_training_and_rollout_match_the_cpu(plate_data, tmp_path):
    c = load_config("sgunet_deformable_plate", FAST)
    train(c, plate_data, tmp_path / "g", steps=10, seed=2, progress=False, device="cuda")
    cpu = evaluate_run(tmp_path / "g", plate_data, "test", "last", device="cpu")
    gpu = evaluate_run(tmp_path / "g", plate_data, "test", "last", device="cuda")
    a, b = cpu["summary"]["rmse_all"]["mean"], gpu["summary"]["rmse_all"]["mean"]
    assert abs(a - b) <= 1e-3 * a + 1e-7
    sim, _ = load_run(tmp_path / "g", "last", device="cuda")
    assert all(p.is_cuda for p in sim.parameters())


@cuda
def test_cuda_bf16_forward_close_to_fp32(plate_data, tmp_path):
    c = load_config("sgunet_deformable_plate", FAST)
    train(c, plate_data, tmp_path / "g", steps=10, seed=2, progress=False, device="cuda")
    sim, _ = load_run(tmp_path / "g", "last", device="cuda")
    fp32 = _fixed_loss(sim, plate_data, c)
    sim.precision = "bf16"
    ds = TrajectoryDataset(plate_data, "valid", c.model.pooling_ratios, c.data.contact_radius)
    with torch.no_grad():
        bf16 = float(sim(ds[list(range(0, len(ds), 3))].to(sim.device)))
    assert abs(bf16 - fp32) <= 0.05 * fp32


def _trained(plate_data, tmp_path):
    c = load_config("sgunet_deformable_plate", FAST)
    train(c, plate_data, tmp_path / "c", steps=2, seed=3, progress=False, device="cpu")
    return c


def test_compile_failure_falls_back_to_eager(plate_data, tmp_path, monkeypatch, caplog):
    """A compiler that fails at the first call (as Inductor does without a C++ compiler) leaves
    an eager simulator with the same results, a warning, and a state_dict without extra keys."""
    _trained(plate_data, tmp_path)
    eager = evaluate_run(tmp_path / "c", plate_data, "test", "last", device="cpu")

    def broken(model, **kwargs):
        def call(*args, **kw):
            raise RuntimeError("InductorError: no C++ compiler found\nsecond line")
        return call
    monkeypatch.setattr(torch, "compile", broken)
    sim, _ = load_run(tmp_path / "c", "last", device="cpu", compile=True)
    keys = set(sim.state_dict())
    with caplog.at_level("WARNING"):
        fallback = evaluate_run(tmp_path / "c", plate_data, "test", "last", device="cpu", compile=True)
    assert "torch.compile failed, running eager: InductorError: no C++ compiler found" in caplog.text
    assert fallback["summary"]["rmse_all"]["mean"] == eager["summary"]["rmse_all"]["mean"]
    assert keys == set(load_run(tmp_path / "c", "last", device="cpu")[0].state_dict())


@pytest.mark.slow
def test_compiled_rollout_matches_eager(plate_data, tmp_path):
    """torch.compile (Inductor, dynamic shapes) gives the eager rollout to float tolerance."""
    _trained(plate_data, tmp_path)
    eager = evaluate_run(tmp_path / "c", plate_data, "test", "last", device="cpu", limit=2)
    compiled = evaluate_run(tmp_path / "c", plate_data, "test", "last", device="cpu", limit=2, compile=True)
    a, b = eager["summary"]["rmse_all"]["mean"], compiled["summary"]["rmse_all"]["mean"]
    assert abs(a - b) <= 1e-4 * a


@cuda
def test_cuda_graph_builder_equals_the_cpu_one(plate_data):
    """On a GPU the graph builder's batch (contact edges from the device search, pooled levels
    from ``torch.unique`` there) equals the CPU one (KD-tree contact search)."""
    import numpy as np

    from sgunet.graph.builder import GraphBuilder
    from sgunet.graph.hetero import StaticGraph

    ds = TrajectoryDataset(plate_data, "train", [2, 2], 0.12)
    trajs, topos = [ds.trajectory(k) for k in range(2)], [ds.topology(k) for k in range(2)]
    mesh_pos = [t["mesh_pos"].astype(np.float64) for t in trajs]
    x, x_next = (torch.from_numpy(np.concatenate([t["world_pos"][s] for t in trajs]).astype(np.float64)) for s in (5, 6))
    graphs = [StaticGraph(tp, mp, 0.12) for tp, mp in zip(topos, mesh_pos)]
    cpu = GraphBuilder(graphs, "cpu").batch(x, x_next)
    gpu = GraphBuilder(graphs, "cuda").batch(x.cuda(), x_next.cuda()).to("cpu")
    assert cpu.edge_sets["contact"].index.shape[1] > 0
    for name, es in cpu.edge_sets.items():
        assert torch.equal(gpu.edge_sets[name].index, es.index), name
        torch.testing.assert_close(gpu.edge_sets[name].features, es.features, rtol=0, atol=1e-6)
    for a, b in zip(gpu.levels, cpu.levels):
        assert torch.equal(a.edge_map, b.edge_map) and torch.equal(a.coarse_edge_index, b.coarse_edge_index)
