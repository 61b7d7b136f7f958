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


def two_triangles():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    cells = np.array([[0, 1, 2], [0, 2, 3]])
    return pos, cells


def two_tets():
    pos = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    cells = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    return pos, cells


def small_cfg(kind="sgunet", dim=2, **over):
    cfg = {"type": kind, "dim": dim, "latent": 16, "hidden_layers": 2, "encoder_steps": 1}
    cfg.update({"gunet_steps": 1, "ratios": [2]} if kind == "sgunet" else {"processor_steps": 2})
    cfg.update(over)
    return cfg
