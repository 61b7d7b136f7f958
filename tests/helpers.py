"""Small meshes and model configs shared by the tests (import: ``from helpers import ...``)."""
import json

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


# ------------------------------------------------------------------ writers of DeepMind-format files
def write_tfrecord(path, records) -> None:
    """TFRecord framing with masked CRC32C, as TensorFlow writes it."""
    import struct

    from sgunet.data.formats import masked_crc32c

    with open(path, "wb") as f:
        for r in records:
            header = struct.pack("<Q", len(r))
            f.write(header + struct.pack("<I", masked_crc32c(header)) + r + struct.pack("<I", masked_crc32c(r)))


def _len_delim(num: int, payload: bytes) -> bytes:
    n, out = len(payload), bytearray([(num << 3) | 2])
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            break
    return bytes(out) + payload


def encode_example(features: dict[str, bytes]) -> bytes:
    """A ``tf.train.Example`` of bytes features."""
    entries = b"".join(_len_delim(1, _len_delim(1, k.encode()) + _len_delim(2, _len_delim(1, _len_delim(1, v))))
                       for k, v in features.items())
    return _len_delim(1, entries)


DEEPMIND_META = {"trajectory_length": 3, "features": {  # meta.json of a small DeepMind-format plate set
    "cells": {"type": "static", "shape": [1, -1, 4], "dtype": "int32"},
    "mesh_pos": {"type": "static", "shape": [1, -1, 3], "dtype": "float32"},
    "node_type": {"type": "static", "shape": [1, -1, 1], "dtype": "int32"},
    "world_pos": {"type": "dynamic", "shape": [3, -1, 3], "dtype": "float32"},
    "stress": {"type": "dynamic", "shape": [3, -1, 1], "dtype": "float32"}}}


POS = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], np.float32)


def deepmind_traj(steps=3, still=False):
    """A DeepMind-format 3D trajectory of two tets (``still``: nothing moves)."""
    rng = np.random.default_rng(0)
    return {"cells": np.array([[[1, 0, 2, 3], [1, 2, 3, 4]]], np.int32), "mesh_pos": POS[None],  # first cell negative
            "node_type": np.array([[[0], [0], [3], [0], [1]]], np.int32),
            "world_pos": (POS[None] + (0 if still else 0.01) * rng.standard_normal((steps, 5, 3))).astype(np.float32),
            "stress": rng.random((steps, 5, 1)).astype(np.float32)}


def deepmind_folder(root, meta=None, splits=("train", "valid", "test"), trajs=None):
    root.mkdir(parents=True, exist_ok=True)
    meta = DEEPMIND_META if meta is None else meta
    (root / "meta.json").write_text(meta if isinstance(meta, str) else json.dumps(meta))
    for s in splits:
        records = [encode_example({k: np.ascontiguousarray(v).tobytes() for k, v in t.items()})
                   for t in (trajs if trajs is not None else [deepmind_traj(), deepmind_traj()])]
        write_tfrecord(root / f"{s}.tfrecord", records)
    return root




def run_cli(argv, capsys):
    """``sgunet ARGV`` in this process: (exit code, stdout, stderr)."""
    import pytest

    from sgunet.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err
