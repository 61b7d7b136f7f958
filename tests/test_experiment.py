import json
from pathlib import Path

import pytest
import yaml

from sgunet.apps.experiment import load_spec, rollout_pictures, run_experiment, run_list, summarize


def _spec(tmp_path, plate_data, name, grid, pretrained=None):
    spec = {"name": name, "data": str(plate_data), "out": str(tmp_path / "results" / name),
            "runs_dir": str(tmp_path / "runs" / name), "steps": 6, "evaluate": ["test"], "evaluate_limit": 1,
            "overrides": ["model.latent=16", "train.batch_size=2", "train.valid_every=3", "train.valid_trajectories=1",
                          "train.log_every=2"],
            "models": {"sgunet": "sgunet_deformable_plate"}, "grid": grid}
    if pretrained:
        spec["pretrained"] = pretrained
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def test_grid_runs_resumes_and_tabulates(tmp_path, plate_data, caplog):
    pre = _spec(tmp_path, plate_data, "pre", [{"models": ["sgunet"], "methods": ["scratch"], "fractions": [1],
                                                "seeds": [0], "threads": 2, "steps": 4}])
    assert run_experiment(pre, jobs=1) == ["sgunet_scratch_f1_s0"]
    # a row's threads and steps: the run trains on them (not the spec's 6 steps), and its core-hours count the threads
    record = json.loads((tmp_path / "results" / "pre" / "runs" / "sgunet_scratch_f1_s0.json").read_text())
    trained = json.loads((tmp_path / "runs" / "pre" / "sgunet_scratch_f1_s0" / "summary.json").read_text())
    assert record["threads"] == 2 and trained["cpu_threads"] == 2
    assert record["steps"] == record["steps_budget"] == trained["steps"] == 4
    assert record["core_hours"] == pytest.approx(2 * record["wall_time_s"] / 3600)
    ckpt = str(tmp_path / "runs" / "pre" / "sgunet_scratch_f1_s0" / "best.pt")
    grid = [{"models": ["sgunet"], "methods": ["scratch", "uniform"], "fractions": [1, 2], "seeds": [1]}]
    missing = _spec(tmp_path, plate_data, "missing", grid, {"sgunet": str(tmp_path / "runs" / "none")})
    with pytest.raises(ValueError, match=r"missing.yaml: pretrained.sgunet: .*none: neither a run folder.*pre-train first"):
        run_experiment(missing, jobs=1)  # before any run: nothing trained, nothing written
    assert not (tmp_path / "runs" / "missing").exists() and not (tmp_path / "results" / "missing").exists()
    unnamed = _spec(tmp_path, plate_data, "unnamed", grid)
    with pytest.raises(ValueError, match=r"unnamed.yaml: pretrained.sgunet: missing"):
        run_experiment(unnamed, jobs=1)
    assert run_experiment(missing, jobs=1, only="scratch_f2") == ["sgunet_scratch_f2_s1"]
    ft = _spec(tmp_path, plate_data, "ft", grid, {"sgunet": ckpt})
    ft.write_text(yaml.safe_dump({**yaml.safe_load(ft.read_text()), "pictures": {"model": "sgunet", "seed": 1}}))
    ids = sorted(r["id"] for r in run_list(yaml.safe_load(ft.read_text())))
    assert ids == ["sgunet_scratch_f1_s1", "sgunet_scratch_f2_s1", "sgunet_uniform_f1_s1", "sgunet_uniform_f2_s1"]
    assert sorted(run_experiment(ft, jobs=1, only="f2")) == ["sgunet_scratch_f2_s1", "sgunet_uniform_f2_s1"]
    assert sorted(run_experiment(ft, jobs=1)) == ["sgunet_scratch_f1_s1", "sgunet_uniform_f1_s1"]  # the rest is kept
    result = json.loads((tmp_path / "results" / "ft" / "runs" / "sgunet_uniform_f2_s1.json").read_text())
    assert result["train_trajectories"] == 3 and result["scores"]["test"]["rmse_all"]["n"] == 1
    # the record keeps the logged training loss, so reports need no run folder (runs/ is not committed)
    log_csv = (tmp_path / "runs" / "ft" / "sgunet_uniform_f2_s1" / "log.csv").read_text().splitlines()[1:]
    logged = [[int(r.split(",")[0]), float(r.split(",")[1])] for r in log_csv if r.split(",")[1]]
    assert [s for s, _ in result["loss_curve"]] == [2, 4, 6] and result["loss_curve"] == logged
    table = (tmp_path / "results" / "ft" / "table.md").read_text()
    assert "| sgunet | Fine-tuned (uni) |" in table and "1/2 data" in table
    # each run's ratios to the trivial predictors and its strain error; a rollout picture per fraction
    assert "test: rest | rigid follow | × rest | × rigid follow | strain error × true" in table
    assert result["steps"] == 6 and result["stopped_by"] == "steps" and result["wall_time_s"] > 0
    assert "6 training steps per run." in table and "| sgunet_uniform_f2_s1 | 3 | 6 |" in table
    # the error over the first h rollout steps, learned beside both trivial predictors (one seed: its own scores)
    test = result["scores"]["test"]
    row = next(line for line in table.splitlines() if line.startswith("| sgunet | Fine-tuned (uni) | 1/2 |"))
    cells = [c.strip() for c in row.strip("|").split("|")][3:]
    assert cells[0] == f"{test['rmse_1']['mean']:.4g}" and f"{test['follow_rmse_all']['mean']:.4g}" == cells[-1]
    assert "| learned @1 |" in table and "| rest whole | rigid follow @1 |" in table
    for f in (1, 2):
        assert (tmp_path / "results" / "ft" / f"rollout_sgunet_f{f}_s1.png").stat().st_size > 1000
        assert f"rollout_sgunet_f{f}_s1.png" in table
        assert f"(curves_f{f}_wall.png)" in table and (tmp_path / "results" / "ft" / f"curves_f{f}_wall.png").exists()
        assert f"(step_error_f{f}.png)" in table and (tmp_path / "results" / "ft" / f"step_error_f{f}.png").exists()
    # a finished run whose checkpoint is not on this machine is named; the picture drawn with it stays
    (tmp_path / "runs" / "ft" / "sgunet_scratch_f2_s1" / "best.pt").unlink()
    picture = tmp_path / "results" / "ft" / "rollout_sgunet_f2_s1.png"
    drawn = picture.read_bytes()
    assert "rollout_sgunet_f2_s1.png" not in [p.name for p in rollout_pictures(load_spec(ft))]
    assert picture.read_bytes() == drawn
    assert "1/2: sgunet_scratch_f2_s1 finished, but no best.pt" in caplog.text and "kept as it is" in caplog.text
    picture.unlink()
    assert "rollout_sgunet_f2_s1.png" in [p.name for p in rollout_pictures(load_spec(ft))]
    assert "the picture leaves them out" in caplog.text
    # a list of entries, each drawing only its fractions (another seed where one seed's runs are gone)
    spec = load_spec(ft)
    spec["pictures"] = [{"model": "sgunet", "seed": 1, "fractions": [1]}, {"model": "sgunet", "seed": 2, "fractions": [2]}]
    assert {p.name for p in rollout_pictures(spec)} == {f"rollout_sgunet_f1_s1{s}.png" for s in ("", "_error", "_strain")}
    assert not (tmp_path / "results" / "ft" / "rollout_sgunet_f2_s2.png").exists()  # seed 2 has no runs

    # an ablation grid tabulates its own runs beside the included reference runs of another grid
    ab = _spec(tmp_path, plate_data, "ab", [{"models": ["sgunet"], "methods": ["uniform"], "fractions": [2],
                                             "seeds": [1], "l2sp": 0.01, "tag": "l2sp"}], {"sgunet": ckpt})
    spec = yaml.safe_load(ab.read_text())
    spec["include"] = [{"out": str(tmp_path / "results" / "ft"), "fractions": [2]}]
    spec["pictures"] = {"model": "sgunet", "seed": 1, "tags": ["l2sp"]}  # one row per tagged run
    ab.write_text(yaml.safe_dump(spec))
    assert run_experiment(ab, jobs=1) == ["sgunet_uniform_f2_s1_l2sp"]
    assert (tmp_path / "results" / "ab" / "rollout_sgunet_f2_s1.png").stat().st_size > 1000
    table = summarize(ab).read_text()
    assert "| sgunet | Fine-tuned (uni) [l2sp] |" in table and "| sgunet | From scratch |" in table
    assert "all data" not in table  # only the included fraction


def test_steps_sentence_reports_the_steps_the_runs_reached():
    from sgunet.apps.experiment_tables import _steps_done

    timed = [{"steps": 365, "stopped_by": "minutes"}, {"steps": 367, "stopped_by": "minutes"}]
    assert _steps_done({"steps": 200000}, timed) == "365–367 training steps per run (stopped by: minutes; at most 200000)"
    assert _steps_done({"steps": 6}, [{"steps": 6, "stopped_by": "steps"}]) == "6 training steps per run"
    # a row's own budget is the one its runs are held to, not the spec's
    rows = [{"steps": 3473, "steps_budget": 200000, "stopped_by": "minutes"},
            {"steps": 2879, "steps_budget": 3473, "stopped_by": "minutes"}]
    assert _steps_done({"steps": 200000}, rows) == \
        "2879–3473 training steps per run (stopped by: minutes; at most 3473 or 200000)"
    assert _steps_done({"steps": 6}, [{"steps": 4, "steps_budget": 4, "stopped_by": "steps"}]) == "4 training steps per run"


def test_report_text_and_generated_blocks(tmp_path):
    import sys
    from pathlib import Path

    from sgunet.simulate.metrics import mean_std_text

    assert mean_std_text([1.0, 3.0]) == "2 ± 1.4" and mean_std_text([0.123456]) == "0.1235"
    assert mean_std_text([None]) == "n/a" and mean_std_text([0.5, 0.7], ".3g") == "0.6 ± 0.14"
    sys.path.insert(0, str(Path(__file__).parents[1] / "experiments"))
    try:
        from docblock import replace_block
    finally:
        sys.path.pop(0)
    doc = tmp_path / "doc.md"
    doc.write_text("intro\n<!-- t:start -->\nold\n<!-- t:end -->\nafter\n")
    replace_block(doc, "t", ["a", "b"])
    assert doc.read_text() == "intro\n<!-- t:start -->\na\nb\n<!-- t:end -->\nafter\n"
    with pytest.raises(ValueError, match="doc.md: needs one '<!-- u:start -->'"):
        replace_block(doc, "u", ["x"])
    assert list(tmp_path.iterdir()) == [doc]


@pytest.mark.parametrize("spec_path", sorted((Path(__file__).parents[1] / "experiments").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_every_shipped_spec_and_each_of_its_runs_configs_load(spec_path):
    runs = run_list(load_spec(spec_path, check=True))
    assert runs and len({r["id"] for r in runs}) == len(runs)  # run ids name their records: no two alike
