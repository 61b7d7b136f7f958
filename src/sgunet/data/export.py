"""Export trajectories to VTK (one file per step) or XDMF time series through meshio, for ParaView."""
from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np


def _cell_block(cells: np.ndarray):
    return [("triangle" if cells.shape[1] == 3 else "tetra", cells.astype(np.int64))]


def _points3(x: np.ndarray) -> np.ndarray:
    return np.pad(x, ((0, 0), (0, 3 - x.shape[1]))) if x.shape[1] < 3 else x


def export_trajectory(traj: dict, out: str | Path, fmt: str = "xdmf", extra_point_data: dict | None = None) -> list[Path]:
    """Write ``traj`` (storage fields) to ``out`` (.xdmf file or a folder of .vtu files).

    Point data: displacement, node_type (+ ``extra_point_data`` {name: [T, N, k]}); cell data:
    body, von Mises stress.
    """
    import meshio

    out = Path(out)
    cells = _cell_block(traj["cells"])
    rest = traj["mesh_pos"]
    frames = traj["world_pos"]
    extra = extra_point_data or {}

    def point_data(t):
        data = {"displacement": _points3(frames[t] - rest), "node_type": traj["node_type"].astype(np.float64)}
        data.update({k: np.asarray(v[t], np.float64) for k, v in extra.items()})
        return data

    def cell_data(t):
        data = {}
        if "body" in traj:
            data["body"] = [traj["body"].astype(np.float64)]
        if "stress" in traj:
            data["von_mises"] = [traj["stress"][t].astype(np.float64)]
        return data

    if fmt == "xdmf":
        out = out.resolve()
        out.parent.mkdir(parents=True, exist_ok=True)
        # meshio writes the heavy-data .h5 into the working directory, and the .xdmf refers to it by name
        with contextlib.chdir(out.parent), meshio.xdmf.TimeSeriesWriter(out.name) as writer:
            writer.write_points_cells(_points3(rest), cells)
            for t in range(len(frames)):
                writer.write_data(float(t), point_data=point_data(t), cell_data=cell_data(t))
        return [out, out.with_suffix(".h5")]
    if fmt == "vtk":
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for t in range(len(frames)):
            p = out / f"step_{t:04d}.vtu"
            meshio.Mesh(_points3(frames[t]), cells, point_data=point_data(t), cell_data=cell_data(t)).write(p)
            paths.append(p)
        return paths
    raise ValueError(f"unknown export format '{fmt}' (choose xdmf or vtk)")
