"""The three data-set scenarios; each is one seeded, reproducible function returning a trajectory.

A trajectory is a dict of NumPy arrays (the storage fields, see ``docs/data-format.md``) plus
``attrs`` (scenario, seed, parameters, solver statistics). Rigid obstacles are part of the mesh:
their own cells, body id and node type 1, moved rigidly, as in MeshGraphNets' deforming plate.
"""
from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..mesh import CLAMPED, NORMAL, OBSTACLE, mean_edge_length
from . import geometry
from .contact import Capsule, DirichletSpring, IPCContact, RigidObstacle
from .elasticity import NeoHookean, lame_from_young
from .solver import QuasiStaticSolver



@dataclass
class Body:
    """One body of a scene: mesh points [n, d], cells [c, d+1], Lame parameters, or rigid."""

    points: np.ndarray
    cells: np.ndarray
    lam: float = 0.0
    mu: float = 0.0
    rigid: bool = False


class Scene:
    """Deformable bodies first, then rigid ones, concatenated into one mesh."""

    def __init__(self, bodies: list[Body]):
        self.bodies = sorted(bodies, key=lambda b: b.rigid)
        offsets = np.cumsum([0] + [len(b.points) for b in self.bodies])
        self.points = np.concatenate([b.points for b in self.bodies])
        self.cells = np.concatenate([b.cells + o for b, o in zip(self.bodies, offsets)])
        self.body = np.concatenate([np.full(len(b.cells), i) for i, b in enumerate(self.bodies)]).astype(np.int32)
        self.lame = np.concatenate([np.tile([b.lam, b.mu], (len(b.cells), 1)) for b in self.bodies])
        self.rigid_node = np.concatenate([np.full(len(b.points), b.rigid) for b in self.bodies])
        self.rigid_cell = np.concatenate([np.full(len(b.cells), b.rigid) for b in self.bodies])
        self.num_deformable_nodes = int((~self.rigid_node).sum())
        self.node_type = np.where(self.rigid_node, OBSTACLE, NORMAL).astype(np.int32)
        deform = ~self.rigid_cell
        self.elastic = NeoHookean(self.points[: self.num_deformable_nodes], self.cells[deform],
                                  self.lame[deform, 0], self.lame[deform, 1])

    def trajectory(self, states: Sequence[np.ndarray], rigid_offsets: Sequence[np.ndarray], solver: QuasiStaticSolver,
                   scenario: str, seed: int, params: dict) -> dict:
        """Stack solved deformable states with the rigid bodies moved by ``rigid_offsets`` [T, d]."""
        n_def = self.num_deformable_nodes
        frames, stress = [], []
        deform = ~self.rigid_cell
        for x, off in zip(states, rigid_offsets):
            full = self.points.copy()
            full[:n_def] = x
            full[n_def:] += off
            frames.append(full)
            s = np.zeros(len(self.cells))
            s[deform] = self.elastic.von_mises(x)
            stress.append(s)
        attrs = {"scenario": scenario, "seed": int(seed), **params, **solver.stats.as_dict()}
        return {
            "mesh_pos": self.points.astype(np.float32),
            "world_pos": np.stack(frames).astype(np.float32),
            "cells": self.cells.astype(np.int32),
            "node_type": self.node_type,
            "body": self.body,
            "lame": self.lame.astype(np.float32),
            "stress": np.stack(stress).astype(np.float32),
            "attrs": attrs,
        }


def _rigid_path(start, end, steps):
    return [start + (end - start) * k / steps for k in range(steps + 1)]


def _solve_with_obstacle(scene: Scene, obstacle: RigidObstacle, fixed, start, end, steps, linear_solver, pen_tol,
                         max_iter: int = 60):
    solver = QuasiStaticSolver(scene.elastic, fixed, [obstacle], linear_solver=linear_solver, penetration_tol=pen_tol,
                               max_iter=max_iter)

    def apply_load(s, x):
        obstacle.offset = start + (end - start) * s
        return x

    states = solver.solve_path(scene.elastic.rest.copy(), steps, apply_load)
    return solver, states, _rigid_path(start, end, steps)


# ------------------------------------------------------------------ 2D deformable plate (GGNS-like)
def deformable_plate(seed: int, steps: int = 50, linear_solver: str = "auto", target_vertices: int = 95,
                     poisson_choices: Sequence[float] = (-0.5, 0.0, 0.49), young: float = 5000.0) -> dict:
    """Trapezoid plate clamped at its bottom edge, pushed down by a rigid circle at constant velocity."""
    rng = np.random.default_rng(seed)
    bottom, top, height = rng.uniform(0.9, 1.3), rng.uniform(0.4, 0.9), rng.uniform(0.8, 1.1)
    area = 0.5 * (bottom + top) * height
    size = float(np.sqrt(area / (0.866 * target_vertices)))
    pts, tri = geometry.trapezoid_plate(bottom, top, height, size)
    poisson = float(rng.choice(poisson_choices))
    lam, mu = lame_from_young(young, poisson)
    radius = rng.uniform(0.15, 0.6) * top
    cx = rng.uniform(-0.4, 0.4) * top
    start = np.array([0.0, 0.0])
    depth = rng.uniform(0.1, 0.3) * height
    end = np.array([0.0, -depth - 0.01 * height])
    center = np.array([cx, height + radius + 0.01 * height])
    disk_pts, disk_tri = geometry.disk(center, radius, 2 * size)
    scene = Scene([Body(pts, tri, lam, mu), Body(disk_pts, disk_tri, rigid=True)])
    h = mean_edge_length(pts, tri)
    obstacle = RigidObstacle(Capsule(center, center, radius), np.arange(len(pts)), stiffness=100.0 * young, dim=2)
    fixed = pts[:, 1] < 1e-9 * height
    # auxetic plates converge slowly (the eigen-projected Hessian of lam < 0 is far from exact):
    # 2D iterations cost milliseconds, so allow many
    solver, states, offsets = _solve_with_obstacle(scene, obstacle, fixed, start, end, steps, linear_solver, 0.01 * h,
                                                   max_iter=300)
    scene.node_type[: len(pts)][fixed] = CLAMPED
    params = {"poisson": poisson, "young": young, "radius": float(radius), "depth": float(depth),
              "element_size": h}
    return scene.trajectory(states, offsets, solver, "deformable_plate", seed, params)


# ------------------------------------------------------------------ 3D deforming plate (MeshGraphNets-like)
def deforming_plate(seed: int, steps: int = 400, linear_solver: str = "auto", target_vertices: int = 1300,
                    young: float = 1e5, path_fraction: float = 1.0) -> dict:
    """Plate with holes clamped at x = 0, pushed down by a rigid sphere or capsule actuator.

    ``path_fraction`` < 1 solves only the first part of the actuator's travel in ``steps`` steps
    (``steps=10, path_fraction=0.1``: the first 10 steps of the 100-step path; used for timing)."""
    rng = np.random.default_rng(seed)
    length, width, thick = rng.uniform(0.8, 1.2), rng.uniform(0.3, 0.5), rng.uniform(0.05, 0.08)
    holes = []
    for _ in range(int(rng.integers(0, 3))):
        r = rng.uniform(0.03, 0.07)
        holes.append((rng.uniform(0.25, 0.85) * length, rng.uniform(0.35, 0.65) * width, r))
    volume = length * width * thick
    size = float(0.0315 * (volume / 0.02 * 1341 / target_vertices) ** (1 / 3))
    pts, tet = geometry.plate_with_holes(length, width, thick, holes, size)
    poisson = float(rng.uniform(0.3, 0.45))
    lam, mu = lame_from_young(young, poisson)
    radius = rng.uniform(0.08, 0.14)
    cx, cy = rng.uniform(0.55, 0.9) * length, rng.uniform(0.3, 0.7) * width
    cz = thick + radius + 0.005
    half = rng.choice([0.0, rng.uniform(0.1, 0.25) * width])
    a, b = np.array([cx, cy - half, cz]), np.array([cx, cy + half, cz])
    act_pts, act_tet = geometry.capsule(a, b, radius, 1.5 * size)
    scene = Scene([Body(pts, tet, lam, mu), Body(act_pts, act_tet, rigid=True)])
    h = mean_edge_length(pts, tet)
    obstacle = RigidObstacle(Capsule(a, b, radius), np.arange(len(pts)), stiffness=10.0 * young, dim=3)
    depth = rng.uniform(0.15, 0.3)
    start, end = np.zeros(3), np.array([0.0, 0.0, -depth - 0.005]) * path_fraction
    fixed = pts[:, 0] < 1e-9
    solver, states, offsets = _solve_with_obstacle(scene, obstacle, fixed, start, end, steps, linear_solver, 0.01 * h)
    scene.node_type[: len(pts)][fixed] = CLAMPED
    params = {"poisson": poisson, "young": young, "radius": float(radius), "depth": float(depth),
              "actuator_half_length": float(half), "num_holes": len(holes), "element_size": h}
    return scene.trajectory(states, offsets, solver, "deforming_plate", seed, params)


# ------------------------------------------------------------------ 3D pre-training pairs (ABCD-like)
PART_ORDER = tuple(geometry.PART_KINDS)


@functools.lru_cache(maxsize=64)
def base_geometry(index: int, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Geometry ``index`` of the pool: kind cycles through the part kinds, the shape is seeded by index."""
    kind = PART_ORDER[index % len(PART_ORDER)]
    return geometry.cad_part(kind, seed=1000 + index, size=size)


def _rotate_z(points, angle, center):
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return (points - center) @ rot.T + center


def abcd(seed: int, steps: int = 20, linear_solver: str = "auto", pool_size: int = 40,
         element_size: float = 0.15) -> dict:
    """Two procedural parts from a pool of ``pool_size`` base geometries, stacked and pressed together:
    the lower part clamped at its base, the upper part's top face driven down; IPC contact."""
    rng = np.random.default_rng(seed)
    ga, gb = (int(i) for i in rng.integers(0, pool_size, size=2))
    pa, ta = base_geometry(ga, element_size)
    pb, tb = base_geometry(gb, element_size)
    pa = pa - [*(pa[:, :2].min(0) + pa[:, :2].max(0)) / 2, pa[:, 2].min()]
    center_b = np.array([*(pb[:, :2].min(0) + pb[:, :2].max(0)) / 2, pb[:, 2].min()])
    pb = _rotate_z(pb - center_b, rng.uniform(0, 2 * np.pi), np.zeros(3))
    diag = float(np.linalg.norm(np.ptp(np.vstack([pa, pb]), axis=0)))
    gap = 0.02 * diag
    pb = pb + [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), pa[:, 2].max() + gap]
    materials = []
    for _ in range(2):
        young = float(np.exp(rng.uniform(np.log(5e4), np.log(2e5))))
        materials.append((young, float(rng.uniform(0.2, 0.45))))
    (ea, na), (eb, nb) = materials
    scene = Scene([Body(pa, ta, *lame_from_young(ea, na)), Body(pb, tb, *lame_from_young(eb, nb))])
    points = scene.points
    bottom = np.flatnonzero(points[:, 2] < pa[:, 2].min() + 1e-6 * diag)
    top = len(pa) + np.flatnonzero(pb[:, 2] > pb[:, 2].max() - 1e-6 * diag)
    h = mean_edge_length(points, scene.cells)
    young_max = max(ea, eb)
    contact = IPCContact(points, scene.cells, young_max)
    spring = DirichletSpring(top, stiffness=1e3 * young_max * h, dim=3)
    fixed = np.zeros(len(points), bool)
    fixed[bottom] = True
    press = rng.uniform(0.04, 0.1)
    travel = gap + press
    target0 = points[top].copy()
    solver = QuasiStaticSolver(scene.elastic, fixed, [spring, contact], linear_solver=linear_solver,
                               tol=1e-5, max_iter=80)
    if contact.intersects(points):
        raise geometry.GeometryError(f"abcd seed {seed}: the two parts intersect at rest")

    def apply_load(s, x):
        spring.target = target0 - [0.0, 0.0, travel * s]
        return x

    states = solver.solve_path(points.copy(), steps, apply_load)
    scene.node_type[bottom] = CLAMPED
    scene.node_type[top] = OBSTACLE  # driven (prescribed-motion) boundary nodes
    solver.stats.extra.update(min_contact_distance=contact.min_distance(states[-1]),
                              intersections=int(contact.intersects(states[-1])),
                              driven_error=spring.error(states[-1]))
    params = {"geometry_a": ga, "geometry_b": gb, "young_a": ea, "young_b": eb, "poisson_a": na,
              "poisson_b": nb, "press": float(press), "pool_size": pool_size, "element_size": h}
    return scene.trajectory(states, [np.zeros(3)] * len(states), solver, "abcd", seed, params)


SCENARIOS = {
    "deformable_plate": {"fn": deformable_plate, "steps": 50, "splits": {"train": 675, "valid": 135, "test": 135}},
    "deforming_plate": {"fn": deforming_plate, "steps": 400, "splits": {"train": 1000, "valid": 100, "test": 100}},
    "abcd": {"fn": abcd, "steps": 20, "splits": {"train": 18000, "valid": 1000, "test": 1000}},
}
