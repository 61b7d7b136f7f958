"""Readers (and test writers) for the public formats, and conversion to the sgunet HDF5 store.

* DeepMind MeshGraphNets: ``meta.json`` + ``{train,valid,test}.tfrecord``; every record is a
  ``tf.train.Example`` whose features are raw bytes reshaped per ``meta.json`` (e.g. deforming
  plate: ``cells [1,-1,4] int32``, ``world_pos [400,-1,3] float32``). Read without TensorFlow:
  record framing with masked CRC32C checks and a minimal protobuf decoder.
* GGNS deformable plate: a pickle holding a list of trajectories (or a dict split -> list); each a
  dict with ``nodes_grid [T,N,2]``, ``triangles_grid [F,3]``, ``nodes_collider [T,M,2]``,
  ``triangles_collider [F',3]``, ``poisson_ratio``.
"""
from __future__ import annotations

import json
import pickle
import struct
from pathlib import Path

import numpy as np

from .storage import DataError, TrajectoryStore

# ------------------------------------------------------------------ CRC32C (Castagnoli)
_POLY = 0x82F63B78
_TABLE = []
for _i in range(256):
    _c = _i
    for _ in range(8):
        _c = (_c >> 1) ^ _POLY if _c & 1 else _c >> 1
    _TABLE.append(_c)


def crc32c(data: bytes) -> int:
    try:  # C implementation when installed (pip install google-crc32c): ~1000x faster
        import google_crc32c
        return int(google_crc32c.value(bytes(data)))
    except ImportError:
        pass
    crc = 0xFFFFFFFF
    table = _TABLE
    for b in data:
        crc = table[(crc ^ b) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def masked_crc32c(data: bytes) -> int:
    crc = crc32c(data)
    return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


# ------------------------------------------------------------------ TFRecord framing
def read_tfrecord(path) -> list[bytes]:
    """All records of a TFRecord file; raises :class:`DataError` on truncation or a bad CRC."""
    path = Path(path)
    data = path.read_bytes()
    records, pos = [], 0
    while pos < len(data):
        if pos + 12 > len(data):
            raise DataError(f"{path}: truncated record header at byte {pos}")
        (length,) = struct.unpack_from("<Q", data, pos)
        (len_crc,) = struct.unpack_from("<I", data, pos + 8)
        if masked_crc32c(data[pos:pos + 8]) != len_crc:
            raise DataError(f"{path}: bad length CRC of record {len(records)} at byte {pos}")
        start, end = pos + 12, pos + 12 + length
        if end + 4 > len(data):
            raise DataError(f"{path}: record {len(records)} truncated (needs {length} bytes)")
        payload = data[start:end]
        (data_crc,) = struct.unpack_from("<I", data, end)
        if masked_crc32c(payload) != data_crc:
            raise DataError(f"{path}: bad data CRC of record {len(records)} at byte {pos}")
        records.append(payload)
        pos = end + 4
    return records


def write_tfrecord(path, records) -> None:
    with open(path, "wb") as f:
        for r in records:
            header = struct.pack("<Q", len(r))
            f.write(header + struct.pack("<I", masked_crc32c(header)) + r + struct.pack("<I", masked_crc32c(r)))


# ------------------------------------------------------------------ minimal protobuf (tf.train.Example)
def _varint(buf: bytes, pos: int):
    result, shift = 0, 0
    while True:
        b = buf[pos]
        pos += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, pos
        shift += 7


def _fields(buf: bytes):
    """(field number, wire type, value) of a message; value is bytes for length-delimited fields."""
    pos = 0
    while pos < len(buf):
        key, pos = _varint(buf, pos)
        num, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(buf, pos)
        elif wire == 2:
            n, pos = _varint(buf, pos)
            value, pos = buf[pos:pos + n], pos + n
        elif wire == 5:
            value, pos = buf[pos:pos + 4], pos + 4
        elif wire == 1:
            value, pos = buf[pos:pos + 8], pos + 8
        else:
            raise DataError(f"unsupported protobuf wire type {wire}")
        yield num, wire, value


def parse_example(buf: bytes) -> dict[str, bytes]:
    """tf.train.Example -> {feature name: the single bytes value of its bytes_list}."""
    out = {}
    for num, _, features in _fields(buf):
        if num != 1:
            continue
        for fnum, _, entry in _fields(features):
            if fnum != 1:
                continue
            key, value = None, None
            for enum, _, ev in _fields(entry):
                if enum == 1:
                    key = ev.decode()
                elif enum == 2:
                    for knum, _, kind in _fields(ev):
                        if knum == 1:  # bytes_list
                            value = b"".join(v for vnum, _, v in _fields(kind) if vnum == 1)
            out[key] = value
    return out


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
    entries = b"".join(_len_delim(1, _len_delim(1, k.encode()) + _len_delim(2, _len_delim(1, _len_delim(1, v))))
                       for k, v in features.items())
    return _len_delim(1, entries)


def read_deepmind(root, split: str):
    """Yield trajectories (dicts of arrays per ``meta.json``) of ``{root}/{split}.tfrecord``."""
    root = Path(root)
    meta_path = root / "meta.json"
    if not meta_path.exists():
        raise DataError(f"{root}: no meta.json (DeepMind format needs meta.json + {split}.tfrecord)")
    meta = json.loads(meta_path.read_text())
    for k, record in enumerate(read_tfrecord(root / f"{split}.tfrecord")):
        raw = parse_example(record)
        traj = {}
        for name, spec in meta["features"].items():
            if name not in raw:
                raise DataError(f"{root / f'{split}.tfrecord'} record {k}: missing feature '{name}'")
            traj[name] = np.frombuffer(raw[name], dtype=spec["dtype"]).reshape(spec["shape"])
        yield traj


def deepmind_to_trajectory(raw: dict) -> dict:
    """DeepMind deforming-plate arrays -> sgunet fields (static fields lose their leading 1)."""
    mesh_pos = raw["mesh_pos"][0]
    n = mesh_pos.shape[0]
    traj = {"mesh_pos": mesh_pos.astype(np.float32), "world_pos": raw["world_pos"].astype(np.float32),
            "cells": raw["cells"][0].astype(np.int32), "node_type": raw["node_type"][0].reshape(n).astype(np.int32)}
    if "stress" in raw:
        # DeepMind stores stress per node; sgunet keeps per-cell von Mises: average over the cell
        node_stress = raw["stress"].reshape(len(traj["world_pos"]), n)
        traj["stress"] = node_stress[:, traj["cells"]].mean(axis=2).astype(np.float32)
    # bodies: cells whose vertices are all obstacle nodes form body 1 (the actuator)
    obstacle = (traj["node_type"] == 1)[traj["cells"]].all(axis=1)
    traj["body"] = obstacle.astype(np.int32)
    traj["lame"] = np.zeros((len(traj["cells"]), 2), np.float32)  # not in the data (paper: set to zero)
    traj["attrs"] = {"source": "deepmind"}
    return traj


def read_ggns(path):
    """Yield (split, trajectory dict) of a GGNS pickle."""
    path = Path(path)
    with open(path, "rb") as f:
        try:
            data = pickle.load(f)
        except Exception as exc:  # noqa: BLE001
            raise DataError(f"{path}: not a readable pickle ({exc})") from exc
    splits = data if isinstance(data, dict) and not {"nodes_grid"} <= set(data) else {"train": data}
    for split, trajs in splits.items():
        for k, t in enumerate(trajs):
            for key in ("nodes_grid", "triangles_grid", "nodes_collider", "triangles_collider"):
                if key not in t:
                    raise DataError(f"{path}: trajectory {split}[{k}] lacks field '{key}'")
            yield split, t


def ggns_to_trajectory(t: dict, young: float = 5000.0) -> dict:
    """GGNS plate + collider -> sgunet fields; collider becomes body 1 with node type 1."""
    from ..fem.elasticity import lame_from_young

    grid, coll = np.asarray(t["nodes_grid"], np.float32), np.asarray(t["nodes_collider"], np.float32)
    tri_g, tri_c = np.asarray(t["triangles_grid"], np.int32), np.asarray(t["triangles_collider"], np.int32)
    n_g = grid.shape[1]
    world = np.concatenate([grid, coll], axis=1)
    cells = np.concatenate([tri_g, tri_c + n_g])
    node_type = np.concatenate([np.zeros(n_g, np.int32), np.ones(coll.shape[1], np.int32)])
    nu = float(np.asarray(t.get("poisson_ratio", 0.0)).reshape(-1)[0])
    lam, mu = lame_from_young(young, nu)
    lame = np.zeros((len(cells), 2), np.float32)
    lame[: len(tri_g)] = (lam, mu)
    return {"mesh_pos": world[0], "world_pos": world, "cells": cells, "node_type": node_type,
            "body": np.concatenate([np.zeros(len(tri_g)), np.ones(len(tri_c))]).astype(np.int32),
            "lame": lame, "attrs": {"source": "ggns", "poisson": nu}}


def convert(source, out, fmt: str, splits=("train", "valid", "test")) -> dict:
    """Convert a DeepMind folder or a GGNS pickle into an sgunet HDF5 data set; returns counts."""
    store = TrajectoryStore(out, create=True)
    counts = {}
    if fmt == "deepmind":
        for split in splits:
            if not (Path(source) / f"{split}.tfrecord").exists():
                continue
            for k, raw in enumerate(read_deepmind(source, split)):
                store.append(split, k, deepmind_to_trajectory(raw))
                counts[split] = k + 1
    elif fmt == "ggns":
        index = {}
        for split, t in read_ggns(source):
            k = index.get(split, 0)
            store.append(split, k, ggns_to_trajectory(t))
            index[split] = counts[split] = k + 1
    else:
        raise ValueError(f"unknown format '{fmt}' (choose deepmind or ggns)")
    first = next(iter(store.meta["splits"].values()))["trajectories"][0]
    store.update_meta(scenario=f"converted-{fmt}", source=str(source), trajectory_length=first["num_steps"])
    return counts
