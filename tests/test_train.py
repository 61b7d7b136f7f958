import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from sgunet.config import load_config
from sgunet.simulate.dataset import TrajectoryDataset
from sgunet.simulate.checkpoint import CheckpointError, check_compatible, load_checkpoint
from sgunet.simulate.evaluate import evaluate_run, load_run
from sgunet.train.loop import WeightAverage, train
from sgunet.train.runlog import RunLog
from sgunet.simulate.rollout import rollout, scored_nodes
from sgunet.simulate.metrics import rollout_rmse
from sgunet.simulate.simulator import LearnedSimulator

FAST = ["model.latent=16", "train.batch_size=4", "train.valid_every=10", "train.valid_trajectories=1",
        "train.log_every=5", "train.checkpoint_every=5", "train.lr=1e-3", "train.lr_final=1e-4"]


def cfg(name="sgunet_deformable_plate", extra=()):
    return load_config(name, FAST + list(extra))


def fixed_batch(data, c):
    ds = TrajectoryDataset(data, "train", c.model.pooling_ratios, c.data.contact_radius)
    return ds[list(range(0, len(ds), 7))]


@pytest.mark.parametrize("name", ["sgunet_deformable_plate", "mgn_deformable_plate"])
def test_training_lowers_the_loss(plate_data, tmp_path, name):
    c = cfg(name)
    summary = train(c, plate_data, tmp_path / "run", steps=40, progress=False)
    sim, _ = load_run(tmp_path / "run", "last")
    torch.manual_seed(0)
    fresh = LearnedSimulator(c.model)
    fresh.normalizers.load_state_dict(sim.normalizers.state_dict())
    batch = fixed_batch(plate_data, c)
    with torch.no_grad():
        assert float(sim(batch)) < 0.9 * float(fresh(batch))
    assert (tmp_path / "run" / "best.pt").exists() and summary["history"]
    # each validation records the error growth too: the RMSE over the first 1, 10 and 50 steps
    assert {"valid_rmse", "valid_rmse_1", "valid_rmse_10", "valid_rmse_50"} <= set(summary["history"][-1])
    log = (tmp_path / "run" / "log.csv").read_text().splitlines()
    assert log[0].startswith("step,loss")


@pytest.mark.parametrize("extra", [(), ("train.ema_decay=0.9",)], ids=["plain", "weight_average"])
def test_resume_continues_identically(plate_data, tmp_path, extra):
    c = cfg(extra=extra)
    train(c, plate_data, tmp_path / "a", steps=20, progress=False)
    full = load_checkpoint(tmp_path / "a" / "last.pt")
    # same run interrupted at step 10: keep only the step-10 checkpoint, then resume
    import sgunet.train.loop as loop

    class Stop(Exception):
        pass

    orig = loop.save_checkpoint

    def save_then_die(path, state):
        orig(path, state)
        if state["step"] == 10 and str(path).endswith("last.pt"):
            raise Stop

    loop.save_checkpoint = save_then_die
    try:
        with pytest.raises(Stop):
            train(c, plate_data, tmp_path / "b", steps=20, progress=False)
    finally:
        loop.save_checkpoint = orig
    train(c, plate_data, tmp_path / "b", steps=20, resume=True, progress=False)
    resumed = load_checkpoint(tmp_path / "b" / "last.pt")
    steps = [[row.split(",")[0] for row in (tmp_path / r / "log.csv").read_text().splitlines()] for r in "ab"]
    assert steps[0] == steps[1]  # each logged step once
    for entry in ("model", "live_model") if extra else ("model",):
        for k, v in full[entry].items():
            assert torch.equal(v, resumed[entry][k]), (entry, k)


@pytest.mark.parametrize("signum", ["SIGINT", "SIGTERM"])
def test_a_signal_writes_last_after_the_step_under_way_and_the_run_resumes_identically(plate_data, tmp_path, signum):
    import signal

    import sgunet.train.loop as loop

    c = cfg(extra=("train.checkpoint_every=100",))  # only the signal writes last.pt before the end
    train(c, plate_data, tmp_path / "a", steps=20, progress=False)
    full = load_checkpoint(tmp_path / "a" / "last.pt")

    class Terminated(Exception):
        pass

    def terminated(*_):
        raise Terminated

    orig, sig = loop._training_step, getattr(signal, signum)

    def step_then_signal(run, model, train_set, items, batch, step, device):
        loss = orig(run, model, train_set, items, batch, step, device)
        if step == 6:  # during the 7th step
            os.kill(os.getpid(), sig)
        return loss

    previous = signal.signal(signal.SIGTERM, terminated)  # SIGTERM's handler of before takes its course
    loop._training_step = step_then_signal
    try:
        with pytest.raises(KeyboardInterrupt if signum == "SIGINT" else Terminated):
            train(c, plate_data, tmp_path / "b", steps=20, progress=False)
    finally:
        loop._training_step = orig
        signal.signal(signal.SIGTERM, previous)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handlers are put back
    assert load_checkpoint(tmp_path / "b" / "last.pt")["step"] == 7
    train(c, plate_data, tmp_path / "b", steps=20, resume=True, progress=False)
    resumed = load_checkpoint(tmp_path / "b" / "last.pt")
    for k, v in full["model"].items():
        assert torch.equal(v, resumed["model"][k]), k


def test_a_stop_request_waits_for_the_step_unless_the_same_signal_comes_again():
    import signal

    from sgunet.train.signals import StopRequest

    with StopRequest() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)  # another kind (a pool terminating its workers): noted only
        assert stop.signal == signal.SIGINT
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C again: at once
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_weight_average_follows_its_formula_and_restores_the_live_weights():
    module = torch.nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        module.weight.fill_(0.0)
    average = WeightAverage(module, decay=0.9)
    expected = 0.0
    for n, value in enumerate([1.0, 2.0, 4.0], start=1):
        with torch.no_grad():
            module.weight.fill_(value)
        average.update(module)
        decay = min(0.9, (1 + n) / (10 + n))
        expected = decay * expected + (1 - decay) * value
    with average.applied(module):
        assert module.weight.item() == pytest.approx(expected)
    assert module.weight.item() == 4.0
    with pytest.raises(ValueError, match="ema_decay"):
        WeightAverage(module, decay=1.0)


def test_checkpoints_hold_the_averaged_weights(plate_data, tmp_path):
    train(cfg(extra=["train.ema_decay=0.9"]), plate_data, tmp_path / "run", steps=10, progress=False)
    state = load_checkpoint(tmp_path / "run" / "last.pt")
    names = [k for k in state["model"] if not k.startswith("normalizers")]
    differ = [k for k in names if not torch.equal(state["model"][k], state["live_model"][k])]
    assert differ and len(state["average"]["shadow"]) == len(names)
    for k in state["model"]:
        if k.startswith("normalizers"):  # running statistics are the live ones, not averaged
            assert torch.equal(state["model"][k], state["live_model"][k])
    sim, _ = load_run(tmp_path / "run", "last")
    for k, v in sim.state_dict().items():
        assert torch.equal(v, state["model"][k])


def test_true_delta_gives_zero_rmse(plate_data):
    ds = TrajectoryDataset(plate_data, "test", [2], 0.12)
    traj, topo = ds.trajectory(0), ds.topology(0)
    world = traj["world_pos"].astype(np.float64)

    steps = iter(range(len(world) - 1))

    def oracle(batch):
        t = next(steps)
        return torch.from_numpy(world[t + 1] - world[t])

    pred, _ = rollout(LearnedSimulator(cfg().model), ds.case(0), predict_delta=oracle)
    scores = rollout_rmse(pred, world, scored_nodes(topo))
    assert scores["rmse_all"] < 1e-12 and scores["rmse_1"] < 1e-12


def test_evaluate_reports_mean_std(plate_data, tmp_path):
    train(cfg(), plate_data, tmp_path / "r", steps=10, progress=False)
    res = evaluate_run(tmp_path / "r", plate_data, "test")
    assert res["num_trajectories"] == 2
    for key in ("rmse_all", "rmse_1", "rmse_10", "rmse_50", "rollout_s_per_step", "speedup_vs_fea"):
        assert res["summary"][key]["n"] == 2 and np.isfinite(res["summary"][key]["mean"])


def test_checkpoint_of_other_architecture_names_tensors(plate_data, tmp_path):
    train(cfg(), plate_data, tmp_path / "r", steps=5, progress=False)
    state = load_checkpoint(tmp_path / "r" / "last.pt")
    other = LearnedSimulator(cfg("mgn_deformable_plate").model)
    with pytest.raises(CheckpointError, match="missing tensors .*processor.blocks"):
        check_compatible(other, state["model"], "last.pt")
    wider = LearnedSimulator(load_config("sgunet_deformable_plate", ["model.latent=32"]).model)
    with pytest.raises(CheckpointError, match=r"checkpoint \(16"):
        check_compatible(wider, state["model"], "last.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")


def test_checkpoints_load_weights_only(plate_data, tmp_path):
    train(cfg(), plate_data, tmp_path / "r", steps=5, progress=False)
    state = torch.load(tmp_path / "r" / "last.pt", weights_only=True)
    assert "model" in state and "optimizer" in state


@pytest.mark.parametrize("budget", [None, 0.05], ids=["steps", "time_budget"])
def test_ddp_two_processes_identical_replicas(plate_data, tmp_path, budget):
    """Both replicas end identical; with a time budget, rank 0's clock ends both at the same step."""
    extra = [] if budget is None else [f"train.minutes={budget}"]
    steps = 6 if budget is None else 100_000
    code = (
        "import sys, json, torch; torch.set_num_threads(1);"
        "from sgunet.config import load_config; from sgunet.train.loop import train;"
        f"c = load_config('sgunet_deformable_plate', {FAST + extra!r});"
        f"s = train(c, {str(plate_data)!r}, {str(tmp_path / 'ddp')!r}, steps={steps}, progress=False);"
        "import os, pathlib; pathlib.Path(" + repr(str(tmp_path)) + ", 'rank' + os.environ['RANK']).write_text("
        "str(s['ddp_replicas_identical']))"
    )
    script = tmp_path / "ddp_job.py"
    script.write_text(code)
    import socket

    with socket.socket() as sock:  # a free local port for the rendezvous
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "GLOO_SOCKET_IFNAME": "lo"}
    out = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2",
                          "--master-addr", "127.0.0.1", "--master-port", str(port), str(script)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stdout[-1000:] + out.stderr[-3000:]
    assert [(tmp_path / f"rank{r}").read_text() for r in range(2)] == ["True", "True"]
    summary = json.loads((tmp_path / "ddp" / "summary.json").read_text())
    assert summary["world_size"] == 2
    assert summary["stopped_by"] == ("steps" if budget is None else "minutes")


class _FakeTime:
    """A clock that advances half a second each time it is read."""

    def __init__(self):
        self.t = 0.0

    def perf_counter(self):
        self.t += 0.5
        return self.t


def test_time_budget_ends_the_run_and_the_lr_schedule_with_it(plate_data, tmp_path, monkeypatch):
    import sgunet.train.optim as optim
    import sgunet.train.runlog as runlog

    clock = _FakeTime()
    monkeypatch.setattr(optim, "time", clock)
    monkeypatch.setattr(runlog, "time", clock)
    c = cfg(extra=["train.minutes=0.5", "train.lr_schedule=cosine", "train.lr_warmup=0"])
    summary = train(c, plate_data, tmp_path / "run", steps=1000, progress=False)
    assert summary["stopped_by"] == "minutes" and 5 < summary["steps"] < 1000
    assert summary["wall_time_s"] >= 30.0
    last = load_checkpoint(tmp_path / "run" / "last.pt")
    assert last["step"] == summary["steps"] and summary["history"][-1]["step"] == summary["steps"]
    # the schedule's progress is the share of the budget spent: at the end, lr_final (cosine)
    assert last["scheduler"]["_last_lr"][0] == pytest.approx(c.train.lr_final, rel=0.05)
    # resuming a run whose budget is spent trains no further
    again = train(c, plate_data, tmp_path / "run", steps=1000, resume=True, progress=False)
    assert again["steps"] == summary["steps"]


def test_lr_schedule_follows_the_budget_when_it_is_further_along():
    from sgunet.config import TrainConfig
    from sgunet.train.optim import lr_factor

    class Half:
        def fraction(self):
            return 0.5

    tc = TrainConfig(lr=1e-3, lr_final=1e-5, lr_schedule="cosine", steps=100)
    by_steps, by_time = lr_factor(tc), lr_factor(tc, Half())
    assert by_time(10) == pytest.approx(by_steps(50)) and by_time(80) == pytest.approx(by_steps(80))


def test_a_time_budget_must_be_positive():
    from sgunet.train.optim import TrainingClock

    with pytest.raises(ValueError, match="train.minutes"):
        TrainingClock(0)


def test_loader_workers_give_the_same_training(plate_data, tmp_path):
    """Batches built ahead by worker processes (``train.loader_workers``) are the batches this
    process builds: the same losses, step for step, and the same weights."""
    c = cfg().with_train(log_every=1)
    train(c, plate_data, tmp_path / "here", steps=6, seed=4, progress=False)
    c = c.with_train(loader_workers=2)
    train(c, plate_data, tmp_path / "workers", steps=6, seed=4, progress=False)
    here, ahead = (torch.load(tmp_path / r / "last.pt", weights_only=True)["model"] for r in ("here", "workers"))
    assert all(torch.equal(here[k], ahead[k]) for k in here)
    losses = [[row.split(",")[1] for row in (tmp_path / r / "log.csv").read_text().splitlines()[1:] if row.split(",")[1]]
              for r in ("here", "workers")]
    assert len(losses[0]) == 6 and losses[0] == losses[1]


def test_batched_validation_equals_one_at_a_time(plate_data):
    """``train.valid_batch``: rolling the validation trajectories out together gives their RMSE."""
    from sgunet.simulate.evaluate import validation_scores as validate

    c = cfg()
    ds = TrajectoryDataset(plate_data, "valid", c.model.pooling_ratios, c.data.contact_radius, allow_discontinuous=True)
    torch.manual_seed(0)
    sim = LearnedSimulator(c.model)
    sim(fixed_batch(plate_data, c), accumulate=True)
    assert len(ds.items) == 2
    together, alone = validate(sim, ds, 2, batch=2), validate(sim, ds, 2)
    assert together.keys() == alone.keys() == {"rmse_all", "rmse_1", "rmse_10", "rmse_50"}
    for key in alone:
        assert together[key] == pytest.approx(alone[key], rel=1e-5)
    # rmse_1 by hand: one learned step of each trajectory against its stored frame 1
    first = []
    for k in range(2):
        traj, topo = ds.trajectory(k), ds.topology(k)
        pred, _ = rollout(sim, ds.case(k), num_steps=1)
        scored = scored_nodes(topo)
        first.append(np.sqrt(((pred[1, scored] - traj["world_pos"][1, scored]) ** 2).mean()))
    assert alone["rmse_1"] == pytest.approx(np.mean(first), rel=1e-6)
    assert len(ds.trajectory(0)["world_pos"]) - 1 < 50  # so the 50-step horizon is the whole rollout
    assert alone["rmse_50"] == pytest.approx(alone["rmse_all"], rel=1e-6)


def test_unrolled_training_runs_and_refuses_pushforward(plate_data, tmp_path):
    summary = train(cfg(extra=["train.unroll=2", "train.unroll_after=3"]), plate_data, tmp_path / "u", steps=6,
                    progress=False)
    assert summary["steps"] == 6 and np.isfinite(summary["best_valid_rmse"])
    with pytest.raises(ValueError, match="train.unroll runs without train.pushforward"):
        train(cfg(extra=["train.unroll=2", "train.pushforward=1"]), plate_data, tmp_path / "p", steps=2, progress=False)
    assert not (tmp_path / "p").exists()


def test_warm_start_and_resume_begin_from_the_checkpoint_and_refuse_another_model(plate_data, tmp_path):
    from sgunet.train.finetune import make_warm_start

    c = cfg()
    train(c, plate_data, tmp_path / "a", steps=5, progress=False)
    ckpt = load_checkpoint(tmp_path / "a" / "last.pt")
    summary = train(c, plate_data, tmp_path / "b", steps=5, progress=False,
                    prepare=make_warm_start(tmp_path / "a" / "last.pt", c.model))
    assert summary["warm_start"] == {"checkpoint": str(tmp_path / "a" / "last.pt"), "step": 5}
    # the normalisers came with the weights and kept accumulating: 5 more batches, not 5 from zero
    after = load_checkpoint(tmp_path / "b" / "last.pt")["model"]
    assert after["normalizers.mesh.num_accumulations"] == ckpt["model"]["normalizers.mesh.num_accumulations"] + 5
    # a warm start's first prediction is the checkpoint's
    warm = LearnedSimulator(c.model)
    make_warm_start(tmp_path / "a" / "last.pt", c.model)(warm)
    trained = LearnedSimulator(c.model)
    trained.load_state_dict(ckpt["model"])
    batch = fixed_batch(plate_data, c)
    with torch.no_grad():
        assert torch.equal(warm(batch), trained(batch))
    other = cfg(extra=["model.latent=8"])
    with pytest.raises(CheckpointError, match="model.latent 16 in the checkpoint, 8 here\\); a warm start"):
        make_warm_start(tmp_path / "a" / "last.pt", other.model)
    with pytest.raises(CheckpointError, match="model.latent 16 in the checkpoint, 8 here\\); resume it"):
        train(other, plate_data, tmp_path / "a", steps=10, resume=True, progress=False)


def test_a_resumed_log_drops_the_rows_written_after_the_checkpoint(tmp_path):
    (tmp_path / "log.csv").write_text("step,loss,lr,steps_per_s,valid_rmse\n"
                                      "50,3.2,0.1,0.7,\n100,3.0,0.1,0.7,\n100,,,,0.03\n150,2.9,0.1,0.7,\n")
    RunLog(tmp_path, 200, lines=False).resume_at(100)
    assert (tmp_path / "log.csv").read_text().splitlines() == [
        "step,loss,lr,steps_per_s,valid_rmse", "50,3.2,0.1,0.7,", "100,3.0,0.1,0.7,", "100,,,,0.03"]
