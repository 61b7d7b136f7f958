"""Every bad input is refused before any work with one line naming the file, field and problem; a
refused command creates nothing, and a folder that existed before keeps everything it had. Shipped
models are usable by name, and ratios against an exact trivial predictor read "n/a"."""
import json
from pathlib import Path

import numpy as np
import pytest

from helpers import deepmind_folder, deepmind_traj, run_cli as run

FAST = ["model.latent=16", "train.batch_size=2", "train.valid_every=2", "train.valid_trajectories=1"]


def listing(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.stat().st_size for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def plates3d(tmp_path_factory):
    """A tiny converted 3D data set whose plates never move (every trivial predictor is exact)."""
    from sgunet.data.formats import convert

    root = tmp_path_factory.mktemp("d3")
    still = [deepmind_traj(still=True), deepmind_traj(still=True)]
    convert(deepmind_folder(root / "src", trajs=still), root / "data", "deepmind")
    return root / "data"


@pytest.mark.parametrize("argv,message", [
    (["generate", "deformable_plate", "--num", "0"], "--num must be at least 1, got 0"),
    (["generate", "deformable_plate", "--num", "-1"], "--num must be at least 1, got -1"),
    (["generate", "deformable_plate", "--num", "2", "--steps", "0"], "--steps must be at least 1"),
    (["generate", "deformable_plate", "--num", "2", "--options", "{bad"], "--options: not valid JSON"),
    (["generate", "deformable_plate", "--num", "2", "--options", '{"pool": 3}'],
     "--options: deformable_plate has no option pool"),
    (["train", "sgunet_deformable_plate", "--steps", "-5"], "train.steps must be at least 1, got -5"),
    (["train", "sgunet_deformable_plate", "--steps", "0"], "train.steps must be at least 1, got 0"),
    (["train", "sgunet_deformable_plate", "--fraction", "0"], "train.fraction must be at least 1, got 0"),
    (["train", "sgunet_deformable_plate", "--minutes", "-1"], "train.minutes must be positive, got -1"),
    (["train", "sgunet_deformable_plate", "train.batch_size=0"], "train.batch_size must be at least 1"),
    (["train", "sgunet_deformable_plate", "train.edge_loss=-0.5"], "train.edge_loss must be zero or positive, got -0.5"),
    (["train", "sgunet_deformable_plate", "train.edge_loss_per_length=true"], "train.edge_loss_per_length weighs the edge loss: it needs train.edge_loss > 0"),
    (["train", "sgunet_deformable_plate", "train.contact_weight=-1"], "train.contact_weight must be zero or positive, got -1"),
    (["train", "sgunet_deformable_plate", "train.grad_clip=-1"], "train.grad_clip must be zero or positive, got -1"),
    (["train", "sgunet_deformable_plate", "model.latent=wide"], "config key 'model.latent' must be an integer"),
    (["finetune", "sgunet_deformable_plate", "--pretrained", "no-such-model"],
     "no-such-model: neither a run folder, a .pt file nor a shipped model (shipped: abcd-mini"),
    (["finetune", "sgunet_deformable_plate", "--pretrained", "abcd-mini", "--l2sp", "-1"], "--l2sp must not be negative"),
])
def test_bad_numbers_and_options_are_refused_before_any_work(plate_data, tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    data = [] if argv[0] == "generate" else ["--data", str(plate_data)]
    code, _, err = run([*argv, *data, "--out", str(out)], capsys)
    assert code == 2 and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("command", ["train", "finetune"])
def test_a_2d_config_on_3d_data_is_one_line_and_leaves_nothing(plates3d, tmp_path, capsys, command):
    extra = ["--pretrained", "abcd-mini"] if command == "finetune" else []
    code, _, err = run([command, "sgunet_deformable_plate", *FAST, *extra, "--data", str(plates3d),
                        "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "model.dim is 2 but" in err and "holds 3D trajectories" in err
    assert "Traceback" not in err and not (tmp_path / "r").exists()


def test_a_2d_run_evaluated_on_3d_data_is_one_line(plate_data, plates3d, tmp_path, capsys):
    run(["train", "sgunet_deformable_plate", *FAST, "--data", str(plate_data), "--out", str(tmp_path / "r"),
         "--steps", "2"], capsys)
    before = listing(tmp_path / "r")
    code, _, err = run(["evaluate", str(tmp_path / "r"), "--data", str(plates3d)], capsys)
    assert code == 2 and "model.dim is 2 but" in err and "Traceback" not in err
    code, _, err = run(["evaluate", str(tmp_path / "r"), "--data", str(plate_data), "--batch", "0"], capsys)
    assert code == 2 and "--batch must be at least 1" in err
    assert listing(tmp_path / "r") == before


def test_a_refused_resume_or_extension_keeps_everything(plate_data, tmp_path, capsys):
    run_dir = tmp_path / "r"
    assert run(["train", "sgunet_deformable_plate", *FAST, "--data", str(plate_data), "--out", str(run_dir),
                "--steps", "2"], capsys)[0] == 0
    before = listing(run_dir)
    code, _, err = run(["train", "sgunet_deformable_plate", *FAST, "--data", str(plate_data), "--out", str(run_dir),
                        "--steps", "-1", "--resume"], capsys)
    assert code == 2 and listing(run_dir) == before
    code, _, err = run(["train", "sgunet_deformable_plate", *FAST, "model.latent=8", "--data", str(plate_data),
                        "--out", str(run_dir), "--steps", "4", "--resume"], capsys)
    assert code == 2 and "model.latent 16 in the checkpoint, 8 here" in err and listing(run_dir) == before
    data_before = listing(plate_data)
    code, _, err = run(["generate", "deforming_plate", "--num", "1", "--out", str(plate_data)], capsys)
    assert code == 2 and "holds 'deformable_plate'" in err and listing(plate_data) == data_before


def test_ratios_against_an_exact_trivial_predictor_read_na(plates3d, tmp_path, capsys):
    from sgunet.simulate.metrics import mean_std, ratio, shown

    assert ratio(1.0, 0.0) is None and ratio(1.0, 2.0) == 0.5
    assert mean_std([None, None]) == {"mean": None, "std": None, "n": 0}
    assert mean_std([None, 2.0, 4.0])["mean"] == 3.0 and shown(None) == "n/a"
    cfg = ["model.latent=8", "train.valid_every=1", "train.valid_trajectories=1", "train.batch_size=1"]
    assert run(["train", "sgunet_deforming_plate", *cfg, "model.ratios=[2]", "--data", str(plates3d),
                "--out", str(tmp_path / "r3"), "--steps", "1"], capsys)[0] == 0
    code, out, err = run(["evaluate", str(tmp_path / "r3"), "--data", str(plates3d)], capsys)
    assert code == 0, err
    rows = {line.split()[0]: line for line in out.splitlines()}
    assert "n/a" in rows["rmse_vs_rest"] and "n/a" in rows["rmse_vs_follow"]
    assert "e+" not in rows["rmse_vs_rest"]


def test_shipped_models_are_listed_and_usable_by_name(plates3d, tmp_path, capsys):
    code, out, _ = run(["models", "--json"], capsys)
    models = {m["name"]: m for m in json.loads(out)}
    assert code == 0 and "abcd-mini" in models and models["abcd-mini"]["summary"]
    assert not models["abcd-mini"]["summary"].startswith("#")
    code, out, _ = run(["models"], capsys)
    assert code == 0 and out.startswith("abcd-mini") or "abcd-mini" in out
    code, out, err = run(["evaluate", "abcd-mini", "--data", str(plates3d), "--json"], capsys)
    assert code == 0, err
    result = json.loads(out)
    assert result["num_trajectories"] == 2 and np.isfinite(result["summary"]["rmse_all"]["mean"])
    checkpoint = models["abcd-mini"]["path"]
    code, _, err = run(["evaluate", checkpoint, "--data", str(plates3d), "--out", str(tmp_path / "scores" / "e.json")], capsys)
    assert code == 0 and json.loads((tmp_path / "scores" / "e.json").read_text())["num_trajectories"] == 2
    code, _, err = run(["render", "abcd-mini", "--data", str(plates3d), "--out", str(tmp_path / "pic")], capsys)
    assert code == 0 and (tmp_path / "pic.png").exists(), err


def test_a_misspelt_experiment_spec_key_is_one_line(tmp_path, capsys):
    import yaml

    spec = {"name": "x", "data": str(tmp_path / "d"), "out": str(tmp_path / "r"), "runs_dir": str(tmp_path / "runs"),
            "models": {"sgunet": "sgunet_deformable_plate"}, "steps": 2, "evalute": ["test"],
            "grid": [{"models": ["sgunet"], "methods": ["scratch"], "fractions": [1], "seeds": [0]}]}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    code, _, err = run(["experiment", str(path)], capsys)
    assert code == 2 and f"{path}: unknown experiment spec key 'evalute'" in err and len(err.strip().splitlines()) == 1
    spec["grid"][0]["seed"] = [1]
    del spec["evalute"]
    path.write_text(yaml.safe_dump(spec))
    code, _, err = run(["experiment", str(path)], capsys)
    assert code == 2 and "unknown experiment spec key 'grid[0].seed'" in err
    del spec["grid"][0]["seed"]
    spec["pictures"] = [{"model": "sgunet", "seed": 0}, {"model": "sgunet", "fraction": [1]}]
    path.write_text(yaml.safe_dump(spec))
    code, _, err = run(["experiment", str(path)], capsys)
    assert code == 2 and "unknown experiment spec key 'pictures.fraction'" in err
    spec["pictures"][1] = {"model": "sgunet", "fractions": [1]}
    path.write_text(yaml.safe_dump(spec))
    code, _, err = run(["experiment", str(path)], capsys)
    assert code == 2 and f"{path}: pictures: an entry lacks 'seed'" in err
    del spec["pictures"]
    spec["grid"][0].update(seeds=[0], overrides=["train.contact_wieght=10"])
    path.write_text(yaml.safe_dump(spec))
    code, _, err = run(["experiment", str(path)], capsys)  # before generating data or training anything
    assert code == 2 and f"{path}: run sgunet_scratch_f1_s0: " in err and "unknown config key 'train.contact_wieght'" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists() and not (tmp_path / "runs").exists() and not (tmp_path / "d").exists()


SHIPPING_SCRIPT = Path(__file__).parents[1] / "experiments" / "ship_pretrained.py"
SHIPPING_REFUSALS = {"no run": "summary.json: missing", "no split": "no split 'nosuch'",
                     "not warm-started": "has no warm_start (was it trained with --init?)",
                     "earlier run without command": "a run folder needs --continues-command",
                     "earlier run unfinished": "earlier/summary.json: missing",
                     "command without earlier run": "--continues-command: only with --continues RUN_DIR",
                     "another earlier run": "was warm-started from",
                     "record with command": "only with a run folder"}


@pytest.mark.parametrize("case", SHIPPING_REFUSALS)
def test_shipping_refuses_before_writing_anything(tmp_path, plates3d, case):
    import json
    import subprocess
    import sys

    from sgunet.simulate.shipped import PRETRAINED_DIR

    run_dir, earlier = tmp_path / "run", tmp_path / "earlier"
    if case != "no run":  # only the files' presence is checked before the data
        run_dir.mkdir()
        start = tmp_path / ("elsewhere" if case == "another earlier run" else "earlier") / "best.pt"
        warm = {} if case == "not warm-started" else {"warm_start": {"checkpoint": str(start), "step": 5}}
        (run_dir / "summary.json").write_text(json.dumps(warm))
        (run_dir / "best.pt").write_bytes(b"")
    earlier.mkdir()
    if case != "earlier run unfinished":
        (earlier / "summary.json").write_text(json.dumps({"steps": 6, "wall_time_s": 1.0}))
    extra = {"not warm-started": ["--continues", str(earlier), "--continues-command", "t"],
             "earlier run without command": ["--continues", str(earlier)],
             "earlier run unfinished": ["--continues", str(earlier), "--continues-command", "t"],
             "command without earlier run": ["--continues-command", "t"],
             "another earlier run": ["--continues", str(earlier), "--continues-command", "t"],
             "record with command": ["--continues", str(earlier / "summary.json"), "--continues-command", "t"]}.get(case, [])
    before = sorted(p.name for p in PRETRAINED_DIR.iterdir())
    r = subprocess.run([sys.executable, str(SHIPPING_SCRIPT), "refused", str(run_dir), "--data-command", "x",
                        "--train-command", "y", "--fresh", str(plates3d), "--split", "nosuch",
                        "--fresh-command", "z", *extra], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode != 0
    message = r.stderr.strip().splitlines()
    assert len(message) == 1, r.stderr
    assert SHIPPING_REFUSALS[case] in message[0]
    assert sorted(p.name for p in PRETRAINED_DIR.iterdir()) == before
    assert not (tmp_path / "results").exists()


def _shipping_script():
    """``experiments/ship_pretrained.py`` as a module (it is a script, not part of the package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("ship_pretrained", SHIPPING_SCRIPT)
    ship = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ship)
    return ship


def test_shipping_counts_an_earlier_run_folder_like_its_record(tmp_path):
    import json

    ship = _shipping_script()
    run_summary = {"steps": 6001, "wall_time_s": 7200.0}
    (tmp_path / "summary.json").write_text(json.dumps(run_summary))
    record = tmp_path / "record.json"
    record.write_text(json.dumps({"train_command": "sgunet train a", "run_summary": run_summary}))
    warm = {"warm_start": {"checkpoint": str(tmp_path / "best.pt"), "step": 6000}}
    from_folder = ship.earlier_training(ship.earlier_record(tmp_path, "sgunet train a"), warm)
    assert from_folder == ship.earlier_training(ship.earlier_record(record, None), warm)
    earlier, line = from_folder
    assert earlier == [{"train_command": "sgunet train a", "checkpoint_step": 6000, "steps": 6001, "wall_time_s": 7200.0}]
    assert "the step-6,000 checkpoint of `sgunet train a` (6,001 steps, 2.0 core-hours), then" in line


def test_shipping_a_model_continued_twice_names_both_earlier_trainings(tmp_path):
    ship = _shipping_script()
    first = {"train_command": "sgunet train a", "checkpoint_step": 6000, "steps": 6001, "wall_time_s": 7200.0}
    second_record = {"train_command": "sgunet train b --init a", "run_summary": {"steps": 3501, "wall_time_s": 5400.0}}
    warm = {"warm_start": {"checkpoint": "b/best.pt", "step": 3500}}
    for kept in (first, [first]):  # a record of one earlier training keeps it as a dict
        earlier, line = ship.earlier_training({**second_record, "continued_from": kept}, warm)
        assert earlier == [first, {"train_command": "sgunet train b --init a", "checkpoint_step": 3500, "steps": 3501,
                                   "wall_time_s": 5400.0}]
        assert line.startswith("- started from: the step-6,000 checkpoint of `sgunet train a` (6,001 steps, 2.0 core-hours), "
                               "continued to the step-3,500 checkpoint of `sgunet train b --init a` (3,501 steps, 1.5 core-hours), then")
