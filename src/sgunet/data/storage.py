"""HDF5 trajectory store: shards of trajectories (one HDF5 group each) plus a ``meta.json``.

Layout of a data set folder::

    meta.json                 description of fields, splits, sizes (DeepMind-style)
    train_0000.h5 ...         shards; group ``traj_000042`` holds one trajectory
    train_seg_000043.h5       one appended trajectory not yet packed (``TrajectoryStore.pack``)
    meta.journal.jsonl        entries appended since meta.json was written (folded in by ``pack``)

Every write goes to a temporary file that is renamed into place (``os.replace``) when complete, so
a killed run loses at most the trajectory in flight and a finished file is never left half-written.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_write, atomic_write_text
from ..mesh import MeshError, validate_mesh

FIELDS = {  # name: (dtype, kind, shape description)
    "mesh_pos": ("float32", "static", "[N, d]"),
    "world_pos": ("float32", "dynamic", "[T, N, d]"),
    "cells": ("int32", "static", "[C, d+1]"),
    "node_type": ("int32", "static", "[N]"),
    "body": ("int32", "static", "[C]"),
    "lame": ("float32", "static", "[C, 2]"),
    "stress": ("float32", "dynamic", "[T, C]"),
    "stress_node": ("float32", "dynamic", "[T, N]"),
}
REQUIRED = ("mesh_pos", "world_pos", "cells", "node_type")
SEGMENT_TAG = "_seg_"  # a file of one appended trajectory, not yet packed into a shard
JOURNAL = "meta.journal.jsonl"  # entries appended since meta.json was last written, one JSON line each


class DataError(ValueError):
    """Unusable data: the message names the file, the field and the problem."""


def validate_trajectory(traj: dict, source: str) -> None:
    """Everything a trajectory dict must satisfy, checked once (readers and the training side rely
    on it): the mesh (``mesh.validate_mesh``: shapes, NaN, index ranges, repeated vertices,
    degenerate cells), then the shapes and finiteness of the other fields; raises :class:`DataError`."""
    for name in REQUIRED:
        if name not in traj:
            raise DataError(f"{source}: missing field '{name}'")
    mesh_pos, world_pos, cells = traj["mesh_pos"], traj["world_pos"], traj["cells"]
    try:
        validate_mesh(mesh_pos, cells, source)
    except MeshError as exc:
        raise DataError(str(exc)) from exc
    n, d = mesh_pos.shape
    if world_pos.ndim != 3 or world_pos.shape[1:] != (n, d):
        raise DataError(f"{source}: field 'world_pos' must be [T, {n}, {d}], got {world_pos.shape}")
    if traj["node_type"].shape != (n,):
        raise DataError(f"{source}: field 'node_type' must be [{n}], got {traj['node_type'].shape}")
    c = len(cells)
    t = world_pos.shape[0]
    for name, shape in (("body", (c,)), ("lame", (c, 2)), ("stress", (t, c)), ("stress_node", (t, n))):
        if name in traj and traj[name].shape != shape:
            raise DataError(f"{source}: field '{name}' must be {list(shape)}, got {list(traj[name].shape)}")
    for name in ("mesh_pos", "world_pos", "lame", "stress", "stress_node"):
        if name in traj and not np.isfinite(traj[name]).all():
            bad = np.argwhere(~np.isfinite(traj[name]))[0].tolist()
            raise DataError(f"{source}: field '{name}' has NaN/inf values (first at index {bad})")


MAX_STEP_JUMP = 0.5  # largest stored per-step motion of a deformable node, in mean edge lengths


def largest_step_jump(traj: dict) -> tuple[float, int, int]:
    """``(jump, step, node)``: the largest per-step motion of a normal (deformable, free) node in
    units of the mean rest edge length of the cells that hold normal nodes; ``step`` t is the move
    from frame t to t+1."""
    from ..mesh import NORMAL, mean_edge_length

    normal = np.asarray(traj["node_type"]) == NORMAL
    world = np.asarray(traj["world_pos"], np.float64)
    if not normal.any() or len(world) < 2:
        return 0.0, 0, 0
    cells = np.asarray(traj["cells"])
    h = mean_edge_length(np.asarray(traj["mesh_pos"], np.float64), cells[normal[cells].any(axis=1)])
    motion = np.linalg.norm(np.diff(world[:, normal], axis=0), axis=2)  # [T-1, N_normal]
    t, i = np.unravel_index(int(np.argmax(motion)), motion.shape)
    return float(motion[t, i] / h), int(t), int(np.flatnonzero(normal)[i])


def check_continuity(traj: dict, source: str, max_jump: float = MAX_STEP_JUMP) -> None:
    """Refuse a trajectory in which a deformable node moves more than ``max_jump`` mean edge
    lengths in one stored step: the plate snapped between equilibrium branches, and no model that
    sees one state can know which branch comes next."""
    jump, t, node = largest_step_jump(traj)
    if jump > max_jump:
        raise DataError(f"{source}: field 'world_pos' jumps at step {t} -> {t + 1}: node {node} moves "
                        f"{jump:.2f} mean edge lengths (limit {max_jump}); a discontinuous path "
                        f"(set data.allow_discontinuous=true to train on it anyway)")


class TrajectoryStore:
    """Reads and appends trajectories of a data set folder."""

    def __init__(self, root, create: bool = False, shard_bytes: int = 64 << 20):
        self.root = Path(root)
        self.meta_path = self.root / "meta.json"
        self.journal_path = self.root / JOURNAL
        self.shard_bytes = shard_bytes
        if create:
            self.root.mkdir(parents=True, exist_ok=True)
            if not self.meta_path.exists():
                self.meta = {"format": "sgunet-hdf5/1", "fields": {k: {"dtype": v[0], "type": v[1], "shape": v[2]}
                                                                  for k, v in FIELDS.items()}, "splits": {}}
                self._write_meta()
        if not self.meta_path.exists():
            raise DataError(f"{self.root}: no meta.json — not an sgunet data set folder "
                            f"(generate one with 'sgunet generate' or convert with 'sgunet convert')")
        try:
            self.meta = json.loads(self.meta_path.read_text())
        except json.JSONDecodeError as exc:
            raise DataError(f"{self.meta_path}: not valid JSON ({exc})") from exc
        self.meta.setdefault("splits", {})
        self._positions = {split: {e["index"]: i for i, e in enumerate(sm["trajectories"])}
                           for split, sm in self.meta["splits"].items()}
        self._replay_journal()

    # ---------------------------------------------------------------- metadata
    def _write_meta(self) -> None:
        """``meta.json`` with everything known, written atomically; the journal is then redundant."""
        atomic_write_text(self.meta_path, json.dumps(self.meta, indent=2, sort_keys=True))
        self.journal_path.unlink(missing_ok=True)

    def _set_entry(self, split: str, entry: dict) -> None:
        split_meta = self.meta["splits"].setdefault(split, {"trajectories": []})
        positions = self._positions.setdefault(split, {})
        if entry["index"] in positions:
            split_meta["trajectories"][positions[entry["index"]]] = entry
        else:
            positions[entry["index"]] = len(split_meta["trajectories"])
            split_meta["trajectories"].append(entry)
        split_meta["size"] = len(split_meta["trajectories"])

    def _journal(self, split: str, entry: dict) -> None:
        """Record one new entry: a line appended to the journal and fsynced (constant cost, unlike
        rewriting ``meta.json``, whose size grows with the data set)."""
        with open(self.journal_path, "a") as f:
            f.write(json.dumps({"split": split, "entry": entry}) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self._set_entry(split, entry)

    def _replay_journal(self) -> None:
        if not self.journal_path.exists():
            return
        lines = self.journal_path.read_text().splitlines()
        for number, line in enumerate(lines):
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                if number == len(lines) - 1:  # the line being written when a run was killed
                    break
                raise DataError(f"{self.journal_path}: line {number + 1} is not valid JSON ({exc})") from exc
            self._set_entry(record["split"], record["entry"])

    def update_meta(self, **entries) -> None:
        """Set top-level ``meta.json`` entries (written atomically)."""
        self.meta.update(entries)
        self._write_meta()

    def split_entries(self, split: str) -> list[dict]:
        """``[{"shard": file, "group": name, ...}]`` in index order."""
        if split not in self.meta["splits"]:
            raise DataError(f"{self.meta_path}: no split '{split}' (has: {', '.join(self.meta['splits']) or 'none'})")
        return sorted(self.meta["splits"][split]["trajectories"], key=lambda e: e["index"])

    def __len__(self):
        return sum(len(s["trajectories"]) for s in self.meta["splits"].values())

    def existing(self, split: str) -> set[int]:
        """Indices of ``split`` already stored (what a resumed generation skips)."""
        return set(self._positions.get(split, {}))

    # ---------------------------------------------------------------- writing
    def append(self, split: str, index: int, traj: dict) -> None:
        """Add trajectory ``index`` of ``split`` (replacing an earlier one of that index).

        Constant cost: the trajectory goes into a segment file of its own (written to a temporary
        file, fsynced and renamed into place), then one line in the journal beside ``meta.json``
        lists it; a killed run loses at most the trajectory in flight and no earlier file is
        touched. :meth:`pack` later gathers segments into shards of about ``shard_bytes`` and folds
        the journal into ``meta.json``."""
        validate_trajectory(traj, f"trajectory {split}/{index}")
        arrays = {k: np.asarray(v) for k, v in traj.items() if k != "attrs"}
        group = f"traj_{index:06d}"
        segment = self.root / f"{split}{SEGMENT_TAG}{index:06d}.h5"

        def write(f):
            g = f.create_group(group)
            for name, a in arrays.items():
                chunks = (1,) + a.shape[1:] if FIELDS.get(name, ("", ""))[1] == "dynamic" and a.ndim > 1 else None
                g.create_dataset(name, data=a, chunks=chunks)
            for key, value in traj.get("attrs", {}).items():
                g.attrs[key] = value
        self._write_file(segment, write)
        entry = {"index": index, "shard": segment.name, "group": group, "num_nodes": int(arrays["mesh_pos"].shape[0]),
                 "num_cells": int(arrays["cells"].shape[0]), "num_steps": int(arrays["world_pos"].shape[0])}
        self._journal(split, entry)

    def _write_file(self, path: Path, write) -> None:
        """``write(h5py.File)`` into ``path``, atomically; a failed write is a DataError naming the file."""
        import h5py

        def fill(tmp: Path) -> None:
            with h5py.File(tmp, "w") as f:
                write(f)
        try:
            atomic_write(path, fill)
        except OSError as exc:
            raise DataError(f"cannot write {path}: {exc.strerror or exc} — files already written are intact") from exc

    def pack(self) -> int:
        """Gather segment files into shards of about ``shard_bytes`` (index order); returns the number
        of trajectories moved. Each shard is written atomically, ``meta.json`` then points at it and
        only then are the segments removed: an interrupted pack leaves a readable data set (stray
        files that ``meta.json`` does not list are removed by the next pack). Linear in the data."""
        import h5py

        moved = 0
        for split, split_meta in self.meta["splits"].items():
            entries = sorted(split_meta["trajectories"], key=lambda e: e["index"])
            segments = [e for e in entries if SEGMENT_TAG in e["shard"]]
            packed = {e["shard"] for e in entries if SEGMENT_TAG not in e["shard"]}
            chunks, size = [], self.shard_bytes
            for e in segments:
                nbytes = (self.root / e["shard"]).stat().st_size
                if size + nbytes > self.shard_bytes:
                    chunks.append([])
                    size = 0
                chunks[-1].append(e)
                size += nbytes
            number = len(packed)
            for chunk in chunks:
                while f"{split}_{number:04d}.h5" in packed:
                    number += 1
                name = f"{split}_{number:04d}.h5"
                packed.add(name)

                def write(f, chunk=chunk):
                    for e in chunk:
                        with h5py.File(self.root / e["shard"], "r") as src:
                            src.copy(src[e["group"]], f, e["group"])
                self._write_file(self.root / name, write)
                for e in chunk:
                    e["shard"] = name
                moved += len(chunk)
                self._write_meta()
        self._write_meta()
        listed = {e["shard"] for sm in self.meta["splits"].values() for e in sm["trajectories"]}
        for path in self.root.glob("*.h5"):
            if path.name not in listed:
                path.unlink()
        return moved

    # ---------------------------------------------------------------- reading
    def load(self, split: str, position: int, allow_discontinuous: bool = True) -> dict:
        """Trajectory at ``position`` of the split's index order, validated (and checked for
        continuity unless ``allow_discontinuous``)."""
        import h5py

        entries = self.split_entries(split)
        if not 0 <= position < len(entries):
            raise IndexError(f"{self.root}: split '{split}' has {len(entries)} trajectories, asked for {position}")
        entry = entries[position]
        path = self.root / entry["shard"]
        source = f"{path}:{entry['group']}"
        try:
            with h5py.File(path, "r") as f:
                if entry["group"] not in f:
                    raise DataError(f"{path}: missing group '{entry['group']}' listed in meta.json")
                g = f[entry["group"]]
                traj = {name: g[name][()] for name in g.keys()}
                traj["attrs"] = {k: (v.item() if hasattr(v, "item") else v) for k, v in g.attrs.items()}
        except OSError as exc:
            raise DataError(f"{path}: cannot read shard (truncated or corrupt file?): {exc}") from exc
        validate_trajectory(traj, source)
        if not allow_discontinuous:
            check_continuity(traj, source)
        return traj
