"""Readers for the public formats, and conversion to the sgunet HDF5 store.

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
import os
import pickle
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path

import google_crc32c
import numpy as np

from ..mesh import OBSTACLE, orient_cells
from .storage import DataError, TrajectoryStore

# ------------------------------------------------------------------ CRC32C (Castagnoli)
def crc32c(data: bytes) -> int:
    """CRC32C of ``data`` at C speed (google-crc32c: GB/s, where a Python loop manages MB/s)."""
    return int(google_crc32c.value(bytes(data)))


def masked_crc32c(data: bytes) -> int:
    """TFRecord's masked CRC-32C of ``data``."""
    crc = crc32c(data)
    return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


# ------------------------------------------------------------------ TFRecord framing
def iter_tfrecord(path: str | Path) -> Iterator[bytes]:
    """Records of a TFRecord file one at a time (memory: one record); raises :class:`DataError`
    on truncation or a bad CRC, naming the file, the record and the byte offset."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such TFRecord file")
    with open(path, "rb") as f:
        k, pos = 0, 0
        while True:
            header = f.read(12)
            if not header:
                return
            if len(header) < 12:
                raise DataError(f"{path}: record {k}: truncated header at byte {pos}")
            (length,) = struct.unpack_from("<Q", header, 0)
            (len_crc,) = struct.unpack_from("<I", header, 8)
            if masked_crc32c(header[:8]) != len_crc:
                raise DataError(f"{path}: record {k}: bad length CRC at byte {pos}")
            payload, tail = f.read(length), f.read(4)
            if len(payload) < length or len(tail) < 4:
                raise DataError(f"{path}: record {k}: truncated (needs {length} bytes at byte {pos})")
            if masked_crc32c(payload) != struct.unpack("<I", tail)[0]:
                raise DataError(f"{path}: record {k}: bad data CRC at byte {pos}")
            yield payload
            k, pos = k + 1, pos + 16 + length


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


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from exc


def deepmind_features(root: str | Path) -> dict:
    """The ``features`` of a DeepMind ``meta.json``, checked: every feature needs ``shape`` and ``dtype``."""
    meta_path = Path(root) / "meta.json"
    if not meta_path.is_file():
        raise DataError(f"{root}: no meta.json (the DeepMind format needs meta.json + <split>.tfrecord)")
    meta = _read_json(meta_path)
    features = meta.get("features") if isinstance(meta, dict) else None
    if not isinstance(features, dict) or not features:
        raise DataError(f"{meta_path}: field 'features' is missing or empty")
    for name, spec in features.items():
        for key in ("shape", "dtype"):
            if not isinstance(spec, dict) or key not in spec:
                raise DataError(f"{meta_path}: feature '{name}' lacks '{key}'")
        try:
            np.dtype(spec["dtype"])
        except TypeError as exc:
            raise DataError(f"{meta_path}: feature '{name}' has an unknown dtype '{spec['dtype']}'") from exc
    for name in ("mesh_pos", "world_pos", "cells", "node_type"):
        if name not in features:
            raise DataError(f"{meta_path}: field 'features' lacks '{name}'")
    return features


def read_deepmind(root: str | Path, split: str) -> Iterator[dict]:
    """Yield trajectories (dicts of arrays per ``meta.json``) of ``{root}/{split}.tfrecord``, one
    record at a time."""
    root = Path(root)
    features = deepmind_features(root)
    path = root / f"{split}.tfrecord"
    for k, record in enumerate(iter_tfrecord(path)):
        raw = parse_example(record)
        traj = {}
        for name, spec in features.items():
            if name not in raw:
                raise DataError(f"{path}: record {k}: missing feature '{name}'")
            flat = np.frombuffer(raw[name], dtype=spec["dtype"])
            try:
                traj[name] = flat.reshape(spec["shape"])
            except ValueError as exc:
                raise DataError(f"{path}: record {k}: feature '{name}' has {flat.size} values, which do not fit "
                                f"shape {spec['shape']} of meta.json") from exc
        yield traj


def deepmind_to_trajectory(raw: dict) -> dict:
    """DeepMind deforming-plate arrays -> sgunet fields (static fields lose their leading 1; cells
    re-ordered to positive orientation)."""
    mesh_pos = raw["mesh_pos"][0]
    n = mesh_pos.shape[0]
    cells = orient_cells(mesh_pos.astype(np.float64), raw["cells"][0])
    traj = {"mesh_pos": mesh_pos.astype(np.float32), "world_pos": raw["world_pos"].astype(np.float32),
            "cells": cells.astype(np.int32), "node_type": raw["node_type"][0].reshape(n).astype(np.int32)}
    if "stress" in raw:
        # DeepMind stores stress per node: kept as is, plus the per-cell mean of sgunet's field
        node_stress = raw["stress"].reshape(len(traj["world_pos"]), n).astype(np.float32)
        traj["stress_node"] = node_stress
        traj["stress"] = node_stress[:, traj["cells"]].mean(axis=2)
    # bodies: cells whose vertices are all obstacle nodes form body 1 (the actuator)
    obstacle = (traj["node_type"] == OBSTACLE)[traj["cells"]].all(axis=1)
    traj["body"] = obstacle.astype(np.int32)
    traj["lame"] = np.zeros((len(traj["cells"]), 2), np.float32)  # not in the data (paper: set to zero)
    traj["attrs"] = {"source": "deepmind"}
    return traj


GGNS_SPLITS = {"train": "train", "eval": "valid", "valid": "valid", "test": "test"}


def _ggns_pickles(source: Path) -> list[tuple[str, Path]]:
    """(split or None, pickle) of a GGNS pickle, or of a folder of ``*_{train,eval,test}.pkl``."""
    if source.is_file():
        return [(None, source)]
    if not source.is_dir():
        raise DataError(f"{source}: no such file or folder")
    found = []
    for path in sorted(source.glob("*.pkl")):
        suffix = path.stem.rsplit("_", 1)[-1]
        if suffix in GGNS_SPLITS:
            found.append((GGNS_SPLITS[suffix], path))
    if not found:
        raise DataError(f"{source}: no GGNS pickles (*_train.pkl, *_eval.pkl, *_test.pkl) in this folder")
    return found


def read_ggns(source: str | Path) -> Iterator[tuple[str, dict]]:
    """Yield (split, trajectory dict) of a GGNS pickle (a list -> split train, or a dict split ->
    list) or of a folder of ``*_{train,eval,test}.pkl`` (eval -> valid)."""
    for forced, path in _ggns_pickles(Path(source)):
        with open(path, "rb") as f:
            try:
                data = pickle.load(f)
            except Exception as exc:  # noqa: BLE001 - any unpickling failure means an unusable file
                raise DataError(f"{path}: not a readable pickle ({exc})") from exc
        if isinstance(data, dict) and "nodes_grid" not in data:
            splits = {GGNS_SPLITS.get(k, k): v for k, v in data.items()}
        else:
            splits = {forced or "train": data if isinstance(data, list) else [data]}
        for split, trajs in splits.items():
            if not isinstance(trajs, (list, tuple)) or len(trajs) == 0:
                raise DataError(f"{path}: split '{split}' holds no trajectories")
            for k, t in enumerate(trajs):
                _check_ggns(t, f"{path}: trajectory {split}[{k}]")
                yield split, t


def _check_ggns(t, where: str) -> None:
    if not isinstance(t, dict):
        raise DataError(f"{where}: not a dict of arrays")
    for key in ("nodes_grid", "triangles_grid", "nodes_collider", "triangles_collider"):
        if key not in t:
            raise DataError(f"{where} lacks field '{key}'")
    for key in ("nodes_grid", "nodes_collider"):
        a = np.asarray(t[key])
        if a.ndim != 3 or a.shape[2] != 2:
            raise DataError(f"{where}: field '{key}' must be [T, N, 2], got {list(a.shape)}")
    for key in ("triangles_grid", "triangles_collider"):
        a = np.asarray(t[key])
        if a.ndim != 2 or a.shape[1] != 3 or not np.issubdtype(a.dtype, np.integer):
            raise DataError(f"{where}: field '{key}' must be integer [F, 3], got {list(a.shape)} {a.dtype}")
    if len(t["nodes_grid"]) != len(t["nodes_collider"]):
        raise DataError(f"{where}: fields 'nodes_grid' and 'nodes_collider' have different numbers of steps")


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


def convert(source: str | Path, out: str | Path, fmt: str, splits: Sequence[str] = ("train", "valid", "test"),
            overwrite: bool = False) -> dict:
    """Convert a DeepMind folder, a GGNS pickle or a folder of GGNS pickles into an sgunet HDF5 data
    set at ``out``; returns {split: count}.

    Atomic: everything is written into a temporary folder beside ``out`` that is renamed into place
    only when every record converted; on any error nothing is left behind. A non-empty ``out`` is
    refused unless ``overwrite``. A split file with zero records, or nothing converted, is an error."""
    import shutil
    import tempfile

    source, out = Path(source), Path(out)
    if fmt not in ("deepmind", "ggns"):
        raise DataError(f"unknown format '{fmt}' (choose deepmind or ggns)")
    if not source.exists():
        raise DataError(f"{source}: no such file or folder")
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not overwrite:
        raise DataError(f"{out}: exists and is not empty; choose a new --out or pass --overwrite")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.converting-"))
    try:
        store = TrajectoryStore(tmp, create=True)
        counts = {}
        if fmt == "deepmind":
            files = [s for s in splits if (source / f"{s}.tfrecord").exists()]
            if not files:
                raise DataError(f"{source}: no {', '.join(f'{s}.tfrecord' for s in splits)} to convert")
            for split in files:
                for k, raw in enumerate(read_deepmind(source, split)):
                    store.append(split, k, deepmind_to_trajectory(raw))
                    counts[split] = k + 1
                if split not in counts:
                    raise DataError(f"{source / f'{split}.tfrecord'}: holds zero records")
        else:
            for split, t in read_ggns(source):
                k = counts.get(split, 0)
                store.append(split, k, ggns_to_trajectory(t))
                counts[split] = k + 1
        store.pack()
        first = next(iter(store.meta["splits"].values()))["trajectories"][0]
        store.update_meta(scenario=f"converted-{fmt}", source=str(source), trajectory_length=first["num_steps"])
        os.chmod(tmp, 0o755)  # mkdtemp makes it private; a data set is meant to be shared
        if out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return counts
