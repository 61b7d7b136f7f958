"""The results summary's claims, computed from records (experiments/summary.py)."""
import importlib.util
import json
import sys
from pathlib import Path

import pytest
from scipy import stats

EXPERIMENTS = Path(__file__).parents[1] / "experiments"


@pytest.fixture
def summary(monkeypatch, tmp_path):
    monkeypatch.syspath_prepend(str(EXPERIMENTS))  # summary.py imports its sibling docblock
    spec = importlib.util.spec_from_file_location("summary", EXPERIMENTS / "summary.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "ROOT", tmp_path)
    yield module
    sys.modules.pop("summary", None)


def scored(root: Path, name: str, rest: list[float], rmse: list[float]):
    """What ``sgunet evaluate NAME --out results/pretrain/fresh/NAME.json`` keeps per trajectory."""
    (root / "pretrain" / "fresh").mkdir(parents=True, exist_ok=True)
    per = [{"rmse_all": r, "rest_rmse_all": q} for r, q in zip(rmse, rest)]
    (root / "pretrain" / "fresh" / f"{name}.json").write_text(json.dumps({"per_trajectory": per}))


def test_pretrained_models_compare_pair_by_pair_on_the_same_fresh_pairs(summary, tmp_path):
    rest = [0.02, 0.03, 0.025, 0.02]
    sgunet, mgn = [0.004, 0.006, 0.010, 0.005], [0.005, 0.008, 0.011, 0.004]
    scored(tmp_path, "abcd-mini", rest, sgunet)
    scored(tmp_path, "abcd-mini-mgn", rest, mgn)
    (line,) = summary.pretrained_claim([])
    assert "4 freshly generated ABCD pairs" in line and "holds in the mean" in line
    assert f"paired t-test p = {stats.ttest_rel(sgunet, mgn).pvalue:.2g}" in line
    assert "SguNet lower on 3 of 4 pairs" in line


@pytest.mark.parametrize("case", ["other pairs", "one model scored"])
def test_pretrained_models_are_not_paired_across_different_pairs(summary, tmp_path, case):
    scored(tmp_path, "abcd-mini", [0.02, 0.03], [0.004, 0.006])
    if case == "other pairs":
        scored(tmp_path, "abcd-mini-mgn", [0.02, 0.031], [0.005, 0.008])
    assert list(summary.pretrained_claim([])) == []


def record(model, method, seed, rmse, fraction=16):
    return {"model": model, "method": method, "fraction": fraction, "seed": seed,
            "scores": {"test": {"rmse_all": {"mean": rmse}}}}


def test_fine_tuning_gain_is_stated_per_model_against_its_threshold(summary):
    # mgn: scratch 0.0100, FT 0.0095 in the mean: a 5% gain, so "better" holds and "at least 10%" does not
    runs = ([record("mgn", "scratch", s, v, 8) for s, v in ((1, 0.0098), (2, 0.0102))]
            + [record("mgn", "uniform", s, v, 8) for s, v in ((1, 0.0094), (2, 0.0096))]
            + [record("sgunet", "scratch", 1, 0.0090, 8)])  # no FT run: no statement
    (better,) = summary.ft_vs_scratch(runs, 8, "better than scratch at 1/8", lambda g: g > 0, paper=2)
    (tenfold,) = summary.ft_vs_scratch(runs, 8, "at least 10% better than scratch at 1/8", lambda g: g >= 10)
    assert better.startswith("- FT-Uniform better than scratch at 1/8 (mgn; paper +12.60%): +5.0%, holds in the mean")
    assert tenfold.startswith("- FT-Uniform at least 10% better than scratch at 1/8 (mgn): +5.0%, does not hold")
    p = stats.ttest_ind([0.0098, 0.0102], [0.0094, 0.0096], equal_var=False).pvalue
    assert f"Welch p = {p:.2g}, 2 scratch / 2 FT-Uniform seeds; paired by seed" in tenfold


def test_methods_are_paired_by_seed_and_only_on_common_seeds(summary):
    scratch = {1: 0.0070, 2: 0.0064, 3: 0.0075, 4: 0.0068}
    uniform = {1: 0.0066, 2: 0.0065, 3: 0.0071, 5: 0.0060}  # seed 4 and seed 5 have no partner
    runs = ([record("sgunet", "scratch", s, v) for s, v in scratch.items()]
            + [record("sgunet", "uniform", s, v) for s, v in uniform.items()])
    p = stats.ttest_rel([scratch[s] for s in (1, 2, 3)], [uniform[s] for s in (1, 2, 3)]).pvalue
    assert summary.paired(runs, 16, ("sgunet", "scratch"), ("sgunet", "uniform")) == (
        f"; paired by seed p = {p:.2g}, sgunet uniform lower in 2 of 3 seeds")
    assert summary.paired(runs[:2] + runs[4:5], 16, ("sgunet", "scratch"), ("sgunet", "uniform")) == ""


@pytest.mark.parametrize("rest, line", [((0.0564, 0.0564), "(one split for every run): rest 0.0564, rigid"),
                                        ((0.0263, 0.0284), "(each seed's split): rest 0.0263–0.0284, rigid")])
def test_trivial_predictors_give_one_score_where_every_run_shares_the_test_split(summary, capsys, rest, line):
    runs = [{"scores": {"test": {"rest_rmse_all": {"mean": r}, "follow_rmse_all": {"mean": 0.0467}}}} for r in rest]
    summary.trivial("none", runs)
    assert line in capsys.readouterr().out
