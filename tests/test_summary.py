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


def shipped(root: Path, name: str, command: str, rmse: list[float] | None):
    fresh = {"command": command, **({"rmse_per_trajectory": rmse} if rmse is not None else {})}
    (root / "shipped").mkdir(exist_ok=True)
    (root / "shipped" / f"{name}.json").write_text(json.dumps({"fresh": fresh}))


def test_pretrained_models_compare_pair_by_pair_on_the_same_fresh_pairs(summary, tmp_path):
    sgunet, mgn = [0.004, 0.006, 0.010, 0.005], [0.005, 0.008, 0.011, 0.004]
    shipped(tmp_path, "abcd-mini", "sgunet generate abcd --seed 7", sgunet)
    shipped(tmp_path, "abcd-mini-mgn", "sgunet generate abcd --seed 7", mgn)
    (line,) = summary.pretrained_claim([])
    assert "4 freshly generated ABCD pairs" in line and "holds in the mean" in line
    assert f"paired t-test p = {stats.ttest_rel(sgunet, mgn).pvalue:.2g}" in line
    assert "SguNet lower on 3 of 4 pairs" in line


@pytest.mark.parametrize("case", ["other fresh set", "no per-pair RMSE", "one model shipped"])
def test_pretrained_models_are_not_paired_across_different_pairs(summary, tmp_path, case):
    shipped(tmp_path, "abcd-mini", "sgunet generate abcd --seed 7", [0.004, 0.006] if case != "no per-pair RMSE" else None)
    if case != "one model shipped":
        shipped(tmp_path, "abcd-mini-mgn", "sgunet generate abcd --seed 8" if case == "other fresh set" else
                "sgunet generate abcd --seed 7", [0.005, 0.008])
    assert list(summary.pretrained_claim([])) == []
