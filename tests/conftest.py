import os

import numpy as np
import pytest
import torch

os.environ.setdefault("OMP_NUM_THREADS", "1")
torch.set_num_threads(1)


@pytest.fixture(scope="session")
def plate_data(tmp_path_factory):
    """A small generated 2D deformable-plate data set (10 load steps per trajectory)."""
    from sgunet.data.generate import generate

    root = tmp_path_factory.mktemp("plates")
    summary = generate("deformable_plate", root, {"train": 6, "valid": 2, "test": 2}, seed=3, workers=1, steps=10,
                       progress=False)
    assert summary["written"] == 10
    return root
