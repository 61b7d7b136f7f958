"""Small meshes and model configs shared by the tests (import: ``from helpers import ...``)."""
import numpy as np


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
