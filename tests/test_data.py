import json
import os
import pickle

import numpy as np
import pytest

from sgunet.data import formats
from sgunet.simulate.dataset import TrajectoryDataset
from sgunet.data.export import export_trajectory
from sgunet.data.generate import generate
from sgunet.data.storage import DataError, TrajectoryStore

from helpers import DEEPMIND_META, encode_example, write_tfrecord


def test_generated_fields_and_meta(plate_data):
    store = TrajectoryStore(plate_data)
    assert store.meta["scenario"] == "deformable_plate" and store.meta["splits"]["train"]["size"] == 6
    t = store.load("train", 0)
    n, c = t["mesh_pos"].shape[0], t["cells"].shape[0]
    assert t["world_pos"].shape == (11, n, 2) and t["world_pos"].dtype == np.float32
    assert t["cells"].dtype == np.int32 and t["lame"].shape == (c, 2) and t["stress"].shape == (11, c)
    assert set(np.unique(t["node_type"])) <= {0, 1, 3} and (t["node_type"] == 1).any()
    plate = t["node_type"] != 1
    assert 80 <= plate.sum() <= 140
    a = t["attrs"]
    assert a["max_penetration"] < 0.01 * a["element_size"] and a["min_det_f"] > 0 and a["newton_iterations"] > 0


def test_generation_is_reproducible_and_resumes(tmp_path, plate_data):
    out = tmp_path / "d"
    generate("deformable_plate", out, {"train": 2}, seed=3, steps=10, progress=False)
    # a killed run leaves a temporary file behind: it must not matter
    (out / ".train_0000.h5.junk.tmp").write_bytes(b"partial")
    summary = generate("deformable_plate", out, {"train": 4}, seed=3, steps=10, progress=False)
    assert summary["skipped"] == 2 and summary["written"] == 2
    ours, ref = TrajectoryStore(out), TrajectoryStore(plate_data)
    np.testing.assert_array_equal(ours.load("train", 3)["world_pos"], ref.load("train", 3)["world_pos"])


def test_ray_backend(tmp_path):
    import tempfile

    ray = pytest.importorskip("ray")
    short = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # Ray's socket paths must stay under 107 bytes
    ray.init(num_cpus=2, include_dashboard=False, _temp_dir=short)
    try:
        summary = generate("deformable_plate", tmp_path / "r", {"train": 2}, seed=5, steps=5, backend="ray",
                           progress=False)
    finally:
        ray.shutdown()
    assert summary["written"] == 2 and len(TrajectoryStore(tmp_path / "r")) == 2


def test_missing_meta_truncated_shard_nan(tmp_path, plate_data):
    with pytest.raises(DataError, match="no meta.json"):
        TrajectoryStore(tmp_path)
    bad = tmp_path / "bad"
    bad.mkdir()
    for f in plate_data.iterdir():
        data = f.read_bytes()
        (bad / f.name).write_bytes(data[: len(data) // 3] if f.suffix == ".h5" else data)
    with pytest.raises(DataError, match="truncated or corrupt"):
        TrajectoryStore(bad).load("train", 0)
    store = TrajectoryStore(tmp_path / "nan", create=True)
    t = TrajectoryStore(plate_data).load("train", 0)
    t["world_pos"][3, 5, 0] = np.nan
    with pytest.raises(DataError, match="'world_pos' has NaN"):
        store.append("train", 0, t)


def test_mesh_checks_run_once_when_stored(tmp_path, plate_data):
    """The store's validation includes the mesh checks (``validate_mesh``), as DataError naming the
    field; the training side then builds topologies without checking again."""
    store = TrajectoryStore(tmp_path / "m", create=True)
    t = TrajectoryStore(plate_data).load("train", 0)
    t["cells"] = t["cells"].copy()
    t["cells"][2, 1] = t["cells"][2, 0]
    with pytest.raises(DataError, match=r"trajectory train/0: field 'cells': cell 2 repeats a vertex"):
        store.append("train", 0, t)


def test_full_disk_keeps_finished_files(tmp_path, plate_data, monkeypatch):
    import errno

    out = tmp_path / "full"
    store = TrajectoryStore(out, create=True)
    t = TrajectoryStore(plate_data).load("train", 0)
    store.append("train", 0, t)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real_fsync = os.fsync

    def no_space(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_space)
    with pytest.raises(DataError, match="No space left"):
        store.append("train", 1, t)
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no temp file, meta unchanged
    assert len(TrajectoryStore(out).split_entries("train")) == 1


def test_appends_go_to_segments_and_pack_into_shards(tmp_path, plate_data, monkeypatch):
    """Appending never rewrites earlier files; ``pack`` gathers segments into shards of at most
    ``shard_bytes`` in index order, loads give the same arrays before and after, and a pack that
    fails halfway leaves a readable set whose next pack finishes the job."""
    src = TrajectoryStore(plate_data)
    trajs = [src.load("train", k) for k in range(5)]
    store = TrajectoryStore(tmp_path / "s", create=True)
    first = None
    for k, t in enumerate(trajs):
        store.append("train", k, t)
        first = first or (tmp_path / "s" / "train_seg_000000.h5").stat().st_mtime_ns
    assert (tmp_path / "s" / "train_seg_000000.h5").stat().st_mtime_ns == first
    assert sorted(p.name for p in (tmp_path / "s").glob("*.h5")) == [f"train_seg_{k:06d}.h5" for k in range(5)]
    # the entries live in the journal until a pack; a reader replays it, ignoring a line cut by a kill
    assert "train" not in json.loads((tmp_path / "s" / "meta.json").read_text())["splits"]
    with open(tmp_path / "s" / "meta.journal.jsonl", "a") as f:
        f.write('{"split": "train", "ent')
    assert [e["index"] for e in TrajectoryStore(tmp_path / "s").split_entries("train")] == list(range(5))
    seg_bytes = (tmp_path / "s" / "train_seg_000000.h5").stat().st_size
    store.shard_bytes = int(2.5 * seg_bytes)  # two trajectories per shard

    import h5py
    real_copy, calls = h5py.Group.copy, []

    def failing_copy(self, *a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real_copy(self, *a, **k)
    monkeypatch.setattr(h5py.Group, "copy", failing_copy)
    with pytest.raises(DataError, match="No space left"):
        store.pack()
    monkeypatch.setattr(h5py.Group, "copy", real_copy)
    reopened = TrajectoryStore(tmp_path / "s", shard_bytes=store.shard_bytes)
    for k, t in enumerate(trajs):
        np.testing.assert_array_equal(reopened.load("train", k)["world_pos"], t["world_pos"])
    assert reopened.pack() == 3  # the first shard was finished and listed before the failure
    names = sorted(p.name for p in (tmp_path / "s").glob("*.h5"))
    assert names == ["train_0000.h5", "train_0001.h5", "train_0002.h5"] and not list((tmp_path / "s").glob(".*"))
    assert not (tmp_path / "s" / "meta.journal.jsonl").exists()  # folded into meta.json
    entries = TrajectoryStore(tmp_path / "s").split_entries("train")
    assert [e["shard"] for e in entries] == ["train_0000.h5"] * 2 + ["train_0001.h5"] * 2 + ["train_0002.h5"]
    for k, t in enumerate(trajs):
        again = TrajectoryStore(tmp_path / "s").load("train", k)
        for name in t:
            if name != "attrs":
                np.testing.assert_array_equal(again[name], t[name])
        assert again["attrs"] == t["attrs"]


def test_fraction_keeps_one_in_k(plate_data):
    full = TrajectoryDataset(plate_data, "train", [], 0.1)
    half = TrajectoryDataset(plate_data, "train", [], 0.1, fraction=2, seed=1)
    assert len(full.items) == 6 and len(half.items) == 3
    assert len(half) == 3 * 10


def _deepmind_files(root, trajs):
    meta = DEEPMIND_META
    (root / "meta.json").write_text(json.dumps(meta))
    records = [encode_example({k: np.ascontiguousarray(v).tobytes() for k, v in t.items()}) for t in trajs]
    write_tfrecord(root / "train.tfrecord", records)


def test_deepmind_tfrecord_roundtrip_and_crc(tmp_path):
    rng = np.random.default_rng(0)
    pos = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], np.float32)
    traj = {"cells": np.array([[[0, 1, 2, 3], [1, 2, 3, 4]]], np.int32), "mesh_pos": pos[None],
            "node_type": np.array([[[0], [0], [3], [0], [1]]], np.int32),
            "world_pos": (pos[None] + 0.01 * rng.standard_normal((3, 5, 3))).astype(np.float32),
            "stress": rng.random((3, 5, 1)).astype(np.float32)}
    _deepmind_files(tmp_path, [traj, traj])
    read = list(formats.read_deepmind(tmp_path, "train"))
    assert len(read) == 2
    for k, v in traj.items():
        np.testing.assert_array_equal(read[1][k], v)
    counts = formats.convert(tmp_path, tmp_path / "h5", "deepmind")
    assert counts == {"train": 2}
    t = TrajectoryStore(tmp_path / "h5").load("train", 0)
    assert t["cells"].shape == (2, 4) and t["stress"].shape == (3, 2)
    raw = bytearray((tmp_path / "train.tfrecord").read_bytes())
    raw[40] ^= 0xFF
    (tmp_path / "train.tfrecord").write_bytes(bytes(raw))
    with pytest.raises(DataError, match="CRC"):
        list(formats.read_deepmind(tmp_path, "train"))


def test_crc32c_known_value():
    assert formats.crc32c(b"123456789") == 0xE3069283


def test_ggns_pickle_roundtrip(tmp_path):
    grid = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    coll = np.array([[0.5, 1.2], [0.7, 1.2], [0.6, 1.4]])
    traj = {"nodes_grid": np.stack([grid, grid * 1.01]), "triangles_grid": np.array([[0, 1, 2], [0, 2, 3]]),
            "nodes_collider": np.stack([coll, coll - [0, 0.1]]), "triangles_collider": np.array([[0, 1, 2]]),
            "poisson_ratio": 0.3}
    path = tmp_path / "plate.pkl"
    path.write_bytes(pickle.dumps({"train": [traj], "test": [traj]}))
    counts = formats.convert(path, tmp_path / "h5", "ggns")
    assert counts == {"train": 1, "test": 1}
    t = TrajectoryStore(tmp_path / "h5").load("test", 0)
    assert t["world_pos"].shape == (2, 7, 2) and t["node_type"].tolist() == [0] * 4 + [1] * 3
    assert t["body"].tolist() == [0, 0, 1] and t["lame"][2].tolist() == [0, 0]
    path.write_bytes(pickle.dumps([{"nodes_grid": grid}]))
    with pytest.raises(DataError, match="triangles_grid"):
        list(formats.read_ggns(path))


def test_export_xdmf_and_vtk(tmp_path, plate_data):
    import meshio

    t = TrajectoryStore(plate_data).load("train", 1)
    written = export_trajectory(t, tmp_path / "traj.xdmf", "xdmf")
    assert all(p.exists() for p in written) and (tmp_path / "traj.h5").exists()
    with meshio.xdmf.TimeSeriesReader(tmp_path / "traj.xdmf") as reader:
        points, _ = reader.read_points_cells()
        frames = [reader.read_data(k) for k in range(reader.num_steps)]
    assert len(frames) == len(t["world_pos"]) and points.shape[0] == t["mesh_pos"].shape[0]
    np.testing.assert_allclose(frames[-1][1]["displacement"][:, :2], t["world_pos"][-1] - t["mesh_pos"], atol=1e-6)
    paths = export_trajectory(t, tmp_path / "vtk", "vtk")
    m = meshio.read(paths[-1])
    np.testing.assert_allclose(m.points[:, :2], t["world_pos"][-1], atol=1e-6)
    assert "von_mises" in m.cell_data


def test_reshuffled_splits_keep_sizes(plate_data):
    from sgunet.data.splits import reshuffled_splits

    store = TrajectoryStore(plate_data)
    same = reshuffled_splits(store, 0)
    assert same["test"] == [("test", 0), ("test", 1)]
    a, b = reshuffled_splits(store, 1), reshuffled_splits(store, 2)
    assert {k: len(v) for k, v in a.items()} == {"train": 6, "valid": 2, "test": 2}
    assert sorted(sum(a.values(), [])) == sorted(sum(same.values(), []))
    assert a != b


def test_dataset_cache_is_bounded_by_bytes(plate_data):
    one = TrajectoryStore(plate_data).load("train", 0)
    size = sum(v.nbytes for v in one.values() if isinstance(v, np.ndarray))
    ds = TrajectoryDataset(plate_data, "train", [], 0.1, cache_mb=2.5 * size / 2 ** 20)
    for k in range(6):
        ds.trajectory(k)
        assert len(ds._traj) <= 3 and ds._cached_bytes <= ds.cache_bytes + size
    kept = list(ds._traj)
    assert 2 <= len(kept) <= 3 and kept == list(range(6 - len(kept), 6))  # least recently used dropped first
    np.testing.assert_array_equal(ds.trajectory(0)["world_pos"], one["world_pos"])  # reloaded on demand
    assert len(ds._topo) == 6
