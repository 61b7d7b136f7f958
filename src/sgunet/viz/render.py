"""Matplotlib renderings in the style of the paper's figures: meshes coloured by displacement
magnitude, prediction next to ground truth, and validation-RMSE curves."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from ..mesh import boundary_facets  # noqa: E402


def _box(rows: dict) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box [d], [d] of every frame of every row: one frame of reference for all
    panels, so that a bend (or a fold) shows as what it is."""
    frames = [np.asarray(p) for p in rows.values()]
    return np.min([p.min(axis=(0, 1)) for p in frames], axis=0), np.max([p.max(axis=(0, 1)) for p in frames], axis=0)


def _draw(ax, x, cells, color, vmax, box, cmap="viridis"):
    lo, hi = box
    if x.shape[1] == 2:
        ax.tripcolor(x[:, 0], x[:, 1], cells, color, shading="gouraud", vmin=0, vmax=vmax, cmap=cmap)
        ax.triplot(x[:, 0], x[:, 1], cells, lw=0.2, color="k", alpha=0.4)
        ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.axis("off")
        return
    faces = boundary_facets(cells)
    polys = Poly3DCollection(x[faces], cmap=cmap, linewidths=0.05, edgecolors="k")
    polys.set_array(color[faces].mean(axis=1))
    polys.set_clim(0, vmax)
    ax.add_collection3d(polys)
    ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1]); ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(np.maximum(hi - lo, 1e-9))
    ax.axis("off")


def compare_frames(rows: dict, cells: np.ndarray, mesh_pos: np.ndarray, steps: list[int], out: str | Path,
                   title: str = "") -> Path:
    """``rows``: {label: positions [T, N, d]}; one column per label, one row per step; PNG."""
    d = mesh_pos.shape[1]
    labels = list(rows)
    vmax = max(float(np.linalg.norm(p[s] - mesh_pos, axis=1).max()) for p in rows.values() for s in steps) or 1.0
    box = _box({label: np.asarray(p)[steps] for label, p in rows.items()})
    fig = plt.figure(figsize=(3.2 * len(labels), 3.0 * len(steps)))
    for r, s in enumerate(steps):
        for c, label in enumerate(labels):
            ax = fig.add_subplot(len(steps), len(labels), r * len(labels) + c + 1,
                                 projection="3d" if d == 3 else None)
            x = rows[label][s]
            _draw(ax, x, cells, np.linalg.norm(x - mesh_pos, axis=1), vmax, box)
            ax.set_title(f"{label}\nt={s}", fontsize=8)  # a run id is as wide as its column
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(0, vmax))
    fig.colorbar(sm, ax=fig.axes, shrink=0.6, label="displacement magnitude")
    if title:
        fig.suptitle(title)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return Path(out)


def animate(rows: dict, cells: np.ndarray, mesh_pos: np.ndarray, out: str | Path, fps: int = 10,
            stride: int = 1) -> Path:
    """GIF of all labels side by side over time."""
    d = mesh_pos.shape[1]
    labels = list(rows)
    num = len(next(iter(rows.values())))
    vmax = max(float(np.linalg.norm(p - mesh_pos, axis=2).max()) for p in rows.values()) or 1.0
    box = _box(rows)
    fig = plt.figure(figsize=(3.2 * len(labels), 3.2))
    axes = [fig.add_subplot(1, len(labels), i + 1, projection="3d" if d == 3 else None) for i in range(len(labels))]

    def frame(t):
        for ax, label in zip(axes, labels):
            ax.clear()
            x = rows[label][t]
            _draw(ax, x, cells, np.linalg.norm(x - mesh_pos, axis=1), vmax, box)
            ax.set_title(f"{label}\nt={t}", fontsize=8)

    anim = FuncAnimation(fig, frame, frames=range(0, num, stride))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    anim.save(out, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return Path(out)


def validation_curves(runs: dict, out: str | Path, title: str = "validation rollout RMSE", xlabel: str = "training step",
                      ylabel: str = "rollout RMSE") -> Path:
    """``runs``: {label: [(x, rmse), ...]}; one line per run, log-scale RMSE (also used for the
    error against rollout step and against wall-clock time)."""
    # beyond 10 lines the default colours repeat and an inner legend covers the axes: 20 colours
    # times 4 line styles, and the legend in columns beside the axes
    drawn = [(label, points) for label, points in runs.items() if points]
    many = len(drawn) > 10
    fig, ax = plt.subplots(figsize=(9.0 if many else 5.5, 4.5 if many else 3.8))
    styles = ("-", "--", ":", "-.")
    for i, (label, points) in enumerate(drawn):
        s, r = zip(*points)
        look = {"color": plt.cm.tab20(i % 20), "linestyle": styles[(i // 20) % 4]} if many else {}
        ax.plot(s, r, marker="o", ms=3, label=label, **look)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_yscale("log")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if many:
        ax.legend(fontsize=6, ncol=2, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        ax.legend(fontsize=8)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return Path(out)
