"""The 3D study's generated lines that compute something (experiments/plate3d_report.py)."""
import importlib.util
import sys
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).parents[1] / "experiments"


@pytest.fixture
def report(monkeypatch):
    monkeypatch.syspath_prepend(str(EXPERIMENTS))  # plate3d_report.py imports its sibling docblock
    spec = importlib.util.spec_from_file_location("plate3d_report", EXPERIMENTS / "plate3d_report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("plate3d_report", None)


def candidate(name: str, hours: float, strain: float | None) -> dict:
    record = {"name": name, "summary": {"wall_time_s": hours * 3600}}
    if strain is not None:
        record["valid"] = {"summary": {"strain_vs_true": {"mean": strain}, "rmse_vs_follow": {"mean": 0.3}}}
    return record


def test_training_trend_extrapolates_the_strain_error_along_the_chain(report):
    chain = report.CONTINUED
    # the strain error halves with each doubling of the core-hours (1, 2, 4): slope -1, so 0.5 at 8 core-hours
    records = [candidate(chain[0], 1, 4.0), candidate(chain[1], 1, 2.0), candidate(chain[2], 2, 1.0),
               candidate("plate3d_history", 5, 0.1)]  # not in the chain: ignored
    line = report.training_trend_line(records)[0]
    assert "1.0 core-hours: 0.3× rigid follow, strain error 4× the true strains" in line
    assert "4.0 core-hours" in line and "slope -1.00" in line and "at about 8 core-hours" in line
    assert "an extrapolation" in line
    # a chain whose later training is not yet scored on validation counts its hours but gives no point
    assert report.training_trend_line(records[:2] + [candidate(chain[2], 2, None)]) == []
    # an error that does not fall is said so, with no core-hours to reach the target
    rising = [candidate(chain[0], 1, 1.0), candidate(chain[1], 1, 2.0), candidate(chain[2], 2, 4.0)]
    assert "does not fall towards the strain target" in report.training_trend_line(rising)[0]


def test_a_shipped_checkpoint_is_named_without_the_machine_folder(report):
    assert report.repo_path("/home/user/sgunet/src/sgunet/pretrained/plate3d.pt") == "src/sgunet/pretrained/plate3d.pt"
    assert report.repo_path("runs/plate3d/best.pt") == "runs/plate3d/best.pt"
