import json
from pathlib import Path

import pytest

from helpers import run_cli as run

FAST = ["model.latent=16", "train.batch_size=2", "train.valid_every=4", "train.valid_trajectories=1"]


def test_info_json(capsys):
    code, out, _ = run(["info", "sgunet_deformable_plate", "--json"], capsys)
    info = json.loads(out)
    assert code == 0 and info["receptive_field"] == 9 and info["parameters"] > 500_000


def test_train_evaluate_render_export_finetune(plate_data, tmp_path, capsys):
    r = tmp_path / "run"
    assert run(["train", "sgunet_deformable_plate", *FAST, "--data", str(plate_data), "--out", str(r),
                "--steps", "4"], capsys)[0] == 0
    code, out, _ = run(["evaluate", str(r), "--data", str(plate_data), "--json"], capsys)
    scores = json.loads(out)
    assert code == 0 and scores["num_trajectories"] == 2
    steps = len(scores["rmse_per_step"])
    assert steps > 1 and len(scores["strain_per_step"]) == len(scores["true_strain_per_step"]) == steps
    assert (r / "eval_test.json").exists()
    code, out, _ = run(["render", str(r), "--data", str(plate_data), "--traj", "1", "--gif", "--vtk",
                        "--out", str(tmp_path / "pic")], capsys)
    assert code == 0 and (tmp_path / "pic.png").stat().st_size > 1000 and (tmp_path / "pic.gif").exists()
    assert (tmp_path / "pic.xdmf").exists() and (tmp_path / "pic_strain.png").stat().st_size > 1000
    assert run(["export", "--data", str(plate_data), "--format", "vtk", "--out", str(tmp_path / "vtk")],
               capsys)[0] == 0
    code, out, _ = run(["render", str(r), "--data", str(plate_data), "--reshuffle", "1", "--split", "test",
                        "--out", str(tmp_path / "shuffled")], capsys)
    assert code == 0 and (tmp_path / "shuffled.png").exists()
    code, _, err = run(["export", "--data", str(plate_data), "--split", "test", "--traj", "7",
                        "--out", str(tmp_path / "x")], capsys)
    assert code == 2 and "--traj 7 is outside split 'test' (2 trajectories)" in err
    code, out, _ = run(["finetune", "sgunet_deformable_plate", *FAST, "--pretrained", str(r / "last.pt"),
                        "--mapping", "first-n", "--data", str(plate_data), "--out", str(tmp_path / "ft"),
                        "--dry-run"], capsys)
    assert code == 0 and "copied" in out.splitlines()[-1]
    code, _, err = run(["finetune", "sgunet_deformable_plate", "model.latent=32", "--pretrained", str(r / "last.pt"),
                        "--data", str(plate_data), "--out", str(tmp_path / "ft2"), "--dry-run"], capsys)
    assert code == 2 and "latent sizes differ" in err


def test_missing_data_folder_is_a_clear_error(tmp_path, capsys):
    code, _, err = run(["train", "mgn_deformable_plate", "--data", str(tmp_path), "--out", str(tmp_path / "r")],
                       capsys)
    assert code == 2 and "no meta.json" in err


def test_unknown_config_key_is_named():
    from sgunet.config import load_config

    with pytest.raises(ValueError, match=r"unknown config key 'train\.pushfoward'"):
        load_config("sgunet_deformable_plate", ["train.pushfoward=1"])
    with pytest.raises(ValueError, match=r"unknown config section 'trian'"):
        load_config("sgunet_deformable_plate", ["trian.steps=1"])
    assert load_config("sgunet_deformable_plate", ["train.pushforward=1"]).train.pushforward == 1


@pytest.mark.parametrize("override,message", [
    ("train.lr=fast", r"config key 'train\.lr' must be a number, got 'fast'"),
    ("train.batch_size=2.5", r"config key 'train\.batch_size' must be an integer, got 2\.5"),
    ("model.ratios=[2, x]", r"config key 'model\.ratios' must be a list of integers"),
    ("model.type=gcn", r"config key 'model\.type' must be 'sgunet' or 'mgn', got 'gcn'"),
    ("train.compile=maybe", r"config key 'train\.compile' must be true or false"),
])
def test_config_values_are_typed(override, message):
    """The config is checked against its schema: a wrong type names the key and the expected type,
    in every shipped config; null is allowed only where the schema says so."""
    import glob

    from sgunet.config import load_config

    with pytest.raises(ValueError, match=message):
        load_config("sgunet_deformable_plate", [override])
    for path in glob.glob(str(Path(__file__).resolve().parents[1] / "configs" / "*.yaml")):
        load_config(path)
    assert load_config("sgunet_deformable_plate", ["data.contact_radius_h=null"]).data.contact_radius_h is None
    with pytest.raises(ValueError, match=r"'train\.lr' must be a number, got None"):
        load_config("sgunet_deformable_plate", ["train.lr=null"])


def test_overrides_may_follow_the_options(plate_data, tmp_path):
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "sgunet", "train", "sgunet_deformable_plate", "--data", str(plate_data),
                        "--out", str(tmp_path / "r"), "--steps", "2", "--device", "cpu", "model.latent=8",
                        "train.valid_every=100"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["config"]["model"]["latent"] == 8 and summary["config"]["train"]["valid_every"] == 100


def test_demo_end_to_end_small(tmp_path, monkeypatch, capsys):
    """The demo on a few plates and steps: generation, fine-tuned and scratch arms, evaluation beside the
    trivial predictors, pictures and report (the real demo's numbers: results/demo/report.md)."""
    from sgunet.apps import demo

    monkeypatch.setattr(demo, "DEMO_SPLITS", {"train": 4, "valid": 1, "test": 2})
    report = demo.run_demo(tmp_path / "demo", steps=6, device="cpu")
    text = report.read_text()
    assert "fine-tuned from abcd-mini (Uniform)" in text and "from scratch" in text and "rigid follow" in text
    for picture in ("rollout_test0.png", "validation_curves.png", "error_vs_step.png"):
        assert (tmp_path / "demo" / picture).stat().st_size > 1000
    results = json.loads((tmp_path / "demo" / "results.json").read_text())
    assert {"fine-tuned", "scratch"} <= set(results["evaluation"]) and results["train"]["scratch"]["steps"] == 6
    assert "Expected: about" in capsys.readouterr().out


def test_every_option_says_what_it_is():
    """``sgunet CMD --help`` explains each argument (ones with a fixed list of choices show the list)."""
    import argparse

    from sgunet.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{cmd} {a.dest}" for cmd, parser in sub.choices.items() for a in parser._actions
               if not isinstance(a, argparse._HelpAction) and not a.help and not a.choices]
    assert not missing, missing
