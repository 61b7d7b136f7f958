import os
import shutil

import pytest
import torch

os.environ.setdefault("OMP_NUM_THREADS", "1")
torch.set_num_threads(1)


def make_plate_data(root) -> None:
    """Generate the tests' small 2D deformable-plate data set (10 load steps per trajectory) in ``root``."""
    from sgunet.data.generate import generate

    summary = generate("deformable_plate", root, {"train": 6, "valid": 2, "test": 2}, seed=3, workers=1, steps=10,
                       progress=False)
    assert summary["written"] == 10


@pytest.fixture(scope="session")
def plate_data(tmp_path_factory):
    """The tests' 2D plates; ``SGUNET_TEST_PLATES``: a copy of a folder made by :func:`make_plate_data`
    instead (a GPU machine without gmsh, ``scripts/gpu_check.sh``)."""
    root = tmp_path_factory.mktemp("plates") / "d"
    prepared = os.environ.get("SGUNET_TEST_PLATES")
    if prepared:
        shutil.copytree(prepared, root)
    else:
        make_plate_data(root)
    return root
