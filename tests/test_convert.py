"""``sgunet convert`` on bad input: a clear one-line error naming file, record and field, rc != 0,
and nothing left behind; good input: atomic, GGNS folders, per-node stress, positive cells."""
import json
import pickle
import subprocess
import sys

import numpy as np
import pytest

from sgunet.data.formats import convert
from sgunet.data.storage import DataError, TrajectoryStore
from sgunet.mesh import signed_volumes

from helpers import DEEPMIND_META, deepmind_folder, deepmind_traj

META = DEEPMIND_META

def ggns_traj(triangles=((0, 1, 2), (0, 2, 3))):
    grid = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    coll = np.array([[0.5, 1.2], [0.7, 1.2], [0.6, 1.4]])
    return {"nodes_grid": np.stack([grid, grid * 1.01]), "triangles_grid": np.array(triangles),
            "nodes_collider": np.stack([coll, coll - [0, 0.1]]), "triangles_collider": np.array([[0, 1, 2]]),
            "poisson_ratio": 0.3}


def _no_feature(root):
    deepmind_folder(root, meta={"trajectory_length": 3})


def _no_shape(root):
    meta = json.loads(json.dumps(META))
    del meta["features"]["world_pos"]["shape"]
    deepmind_folder(root, meta=meta)


def _wrong_t(root):
    meta = json.loads(json.dumps(META))
    meta["features"]["world_pos"]["shape"] = [4, -1, 4]
    deepmind_folder(root, meta=meta)


def _empty_train(root):
    deepmind_folder(root, splits=("valid",))
    (root / "train.tfrecord").write_bytes(b"")


def _truncated_test(root):
    deepmind_folder(root)
    data = (root / "test.tfrecord").read_bytes()
    (root / "test.tfrecord").write_bytes(data[: len(data) - 30])


def _no_tfrecords(root):
    root.mkdir()
    (root / "meta.json").write_text(json.dumps(META))


def _bad_json(root):
    deepmind_folder(root, meta="{not json")


def _ggns_empty(root):
    root.mkdir()
    (root / "plate_train.pkl").write_bytes(pickle.dumps([]))


def _ggns_bad_triangles(root):
    root.mkdir()
    (root / "plate_train.pkl").write_bytes(pickle.dumps([ggns_traj(triangles=((0, 1), (2, 3)))]))


BAD = [  # (case, format, make, expected text in the one-line error)
    ("meta without features", "deepmind", _no_feature, r"meta\.json: field 'features' is missing"),
    ("feature without shape", "deepmind", _no_shape, r"meta\.json: feature 'world_pos' lacks 'shape'"),
    ("wrong T in a shape", "deepmind", _wrong_t, r"train\.tfrecord: record 0: feature 'world_pos' has 45 values"),
    ("empty train.tfrecord", "deepmind", _empty_train, r"train\.tfrecord: holds zero records"),
    ("truncated tfrecord", "deepmind", _truncated_test, r"test\.tfrecord: record 1: truncated"),
    ("no tfrecords", "deepmind", _no_tfrecords, r"no train\.tfrecord, valid\.tfrecord, test\.tfrecord to convert"),
    ("invalid JSON", "deepmind", _bad_json, r"meta\.json: not valid JSON"),
    ("nonexistent source", "deepmind", lambda root: None, r"src: no such file or folder"),
    ("GGNS empty list", "ggns", _ggns_empty, r"plate_train\.pkl: split 'train' holds no trajectories"),
    ("GGNS bad triangles", "ggns", _ggns_bad_triangles,
     r"plate_train\.pkl: trajectory train\[0\]: field 'triangles_grid' must be integer \[F, 3\]"),
]


@pytest.mark.parametrize("case,fmt,make,message", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_clear_error_and_leaves_nothing(tmp_path, case, fmt, make, message):
    src, out = tmp_path / "src", tmp_path / "out"
    make(src)
    with pytest.raises(DataError, match=message):
        convert(src, out, fmt)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == (["src"] if src.exists() else [])


def test_cli_error_is_one_line_with_nonzero_rc(tmp_path):
    _no_shape(tmp_path / "src")
    r = subprocess.run([sys.executable, "-m", "sgunet", "convert", str(tmp_path / "src"), "--format", "deepmind",
                        "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "lacks 'shape'" in r.stderr
    assert not (tmp_path / "out").exists()


def test_non_empty_out_is_refused_unless_overwrite(tmp_path):
    src = deepmind_folder(tmp_path / "src")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(DataError, match="exists and is not empty"):
        convert(src, out, "deepmind")
    assert (out / "keep.txt").read_text() == "mine"
    assert convert(src, out, "deepmind", overwrite=True) == {"train": 2, "valid": 2, "test": 2}
    assert not (out / "keep.txt").exists() and (out / "meta.json").exists()


def test_deepmind_keeps_node_stress_and_orients_cells(tmp_path):
    src = deepmind_folder(tmp_path / "src", splits=("train",))
    convert(src, tmp_path / "out", "deepmind")
    t = TrajectoryStore(tmp_path / "out").load("train", 0)
    raw = deepmind_traj()
    np.testing.assert_array_equal(t["stress_node"], raw["stress"][..., 0])
    assert t["stress"].shape == (3, 2)
    assert (signed_volumes(t["mesh_pos"].astype(float), t["cells"]) > 0).all()
    assert sorted(map(sorted, t["cells"].tolist())) == sorted(map(sorted, raw["cells"][0].tolist()))


def test_ggns_folder_becomes_train_valid_test(tmp_path):
    src = tmp_path / "ggns"
    src.mkdir()
    for name, n in (("train", 3), ("eval", 2), ("test", 1)):
        (src / f"deformable_plate_{name}.pkl").write_bytes(pickle.dumps([ggns_traj()] * n))
    assert convert(src, tmp_path / "out", "ggns") == {"test": 1, "train": 3, "valid": 2}
    assert set(TrajectoryStore(tmp_path / "out").meta["splits"]) == {"train", "valid", "test"}
