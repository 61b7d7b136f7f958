"""Behaviour pinned against stored references: the losses of fixed-seed 50-step runs, and a
checkpoint written by an earlier version that must still load and predict the same.

``SGUNET_WRITE_REFERENCE=1 pytest tests/test_reference.py`` rewrites the references; do that only
for a change that is meant to alter training."""
import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from sgunet.config import load_config

REFERENCE = Path(__file__).parent / "data" / "reference_losses.json"
CHECKPOINT = Path(__file__).parent / "data" / "reference_checkpoint.pt"
PREDICTION = Path(__file__).parent / "data" / "reference_prediction.npy"
WRITE = os.environ.get("SGUNET_WRITE_REFERENCE") == "1"
RECIPE = ["model.latent=16", "train.batch_size=4", "train.valid_every=25", "train.valid_trajectories=2",
          "train.log_every=1", "train.checkpoint_every=50", "train.lr=1e-3", "train.lr_final=1e-4"]


def _losses(plate_data, out, name):
    from sgunet.train.loop import train
    from sgunet.train.runlog import logged_losses

    summary = train(load_config(name, RECIPE), plate_data, out, steps=50, seed=7, progress=False, device="cpu")
    return {"losses": [loss for _, loss in logged_losses(out / "log.csv")],
            "valid_rmse": [h["valid_rmse"] for h in summary["history"]]}


@pytest.mark.parametrize("name", ["sgunet_deformable_plate", "mgn_deformable_plate"])
def test_fixed_seed_run_gives_the_reference_losses(plate_data, tmp_path, name):
    got = _losses(plate_data, tmp_path / "run", name)
    stored = json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {}
    if WRITE:
        stored[name] = got
        REFERENCE.write_text(json.dumps(stored, indent=1))
        if name == "sgunet_deformable_plate":
            state = torch.load(tmp_path / "run" / "last.pt", weights_only=True)
            state.pop("optimizer"), state.pop("scheduler")  # a small file: only what evaluation reads
            torch.save(state, CHECKPOINT)
    want = stored[name]
    assert len(got["losses"]) == len(want["losses"]) == 50
    np.testing.assert_allclose(got["losses"], want["losses"], rtol=2e-4)
    np.testing.assert_allclose(got["valid_rmse"], want["valid_rmse"], rtol=2e-4)


def test_checkpoint_of_an_earlier_version_loads_and_predicts_the_same(plate_data):
    from sgunet.simulate.evaluate import evaluate_run

    result = evaluate_run(CHECKPOINT, plate_data, "test", items=[("test", 0)], keep_predictions=True, device="cpu")
    prediction = result["per_trajectory"][0]["prediction"]
    if WRITE:
        np.save(PREDICTION, prediction.astype(np.float32))
    np.testing.assert_allclose(prediction, np.load(PREDICTION), rtol=0, atol=1e-5)
