"""Procedural CAD-like geometry and meshing with gmsh (OpenCASCADE kernel).

Every builder returns ``(points, cells)`` of one body, meshed to a target element size; random
shapes (``cad_part``) are seeded by an integer, so the same arguments always give the same mesh. Parts: plates and blocks with holes, L-brackets, tubes, slotted
blocks, all with fillets; plus the rigid obstacles (disk, sphere, capsule actuator).
"""
from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator, Sequence

import numpy as np

from ..mesh import MeshError, orient_cells, validate_mesh

_GMSH_LOCK = threading.Lock()  # gmsh holds global state: one model at a time per process


class GeometryError(RuntimeError):
    """gmsh could not build or mesh a part."""


@contextlib.contextmanager
def gmsh_model(name: str) -> Iterator:
    """An initialised gmsh with a new model ``name`` (one at a time: gmsh is global), finalised after."""
    import gmsh

    with _GMSH_LOCK:
        gmsh.initialize(interruptible=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.option.setNumber("General.NumThreads", 1)
            gmsh.model.add(name)
            yield gmsh
        except MeshError:
            raise
        except Exception as exc:  # gmsh raises bare Exceptions with its own message
            raise GeometryError(f"gmsh failed on '{name}': {exc}") from exc
        finally:
            gmsh.finalize()


def _mesh_and_extract(gmsh, dim: int, size: float, optimize: bool, name: str):
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.3 * size)
    gmsh.model.mesh.generate(dim)
    if optimize and dim == 3:
        gmsh.model.mesh.optimize("Netgen")
    tags, xyz, _ = gmsh.model.mesh.getNodes()
    etype = 2 if dim == 2 else 4
    elem_tags, node_tags = gmsh.model.mesh.getElementsByType(etype)
    if len(elem_tags) == 0:
        raise GeometryError(f"gmsh produced no {'triangles' if dim == 2 else 'tetrahedra'} for '{name}'")
    lookup = np.zeros(int(tags.max()) + 1, np.int64)
    lookup[tags.astype(np.int64)] = np.arange(len(tags))
    cells = lookup[node_tags.astype(np.int64)].reshape(-1, dim + 1)
    used, cells = np.unique(cells, return_inverse=True)
    points = xyz.reshape(-1, 3)[used][:, :dim]
    cells = cells.reshape(-1, dim + 1)
    points, cells = validate_mesh(points, cells, source=f"gmsh mesh of '{name}'")
    return points, orient_cells(points, cells)


# ------------------------------------------------------------------ 2D
def trapezoid_plate(bottom: float, top: float, height: float, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Trapezoid with its bottom edge on y = 0, centred on x = 0."""
    with gmsh_model("trapezoid") as gmsh:
        geo = gmsh.model.occ
        corners = [(-bottom / 2, 0), (bottom / 2, 0), (top / 2, height), (-top / 2, height)]
        pts = [geo.addPoint(x, y, 0) for x, y in corners]
        lines = [geo.addLine(pts[i], pts[(i + 1) % 4]) for i in range(4)]
        geo.addPlaneSurface([geo.addCurveLoop(lines)])
        geo.synchronize()
        return _mesh_and_extract(gmsh, 2, size, False, "trapezoid")


def disk(center: Sequence[float], radius: float, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated disk: (points [n, 2], cells [c, 3]), element size ``size``."""
    with gmsh_model("disk") as gmsh:
        gmsh.model.occ.addDisk(center[0], center[1], 0, radius, radius)
        gmsh.model.occ.synchronize()
        return _mesh_and_extract(gmsh, 2, size, False, "disk")


# ------------------------------------------------------------------ 3D solids
def capsule(a: Sequence[float], b: Sequence[float], radius: float, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Sphere (a == b) or cylinder with hemispherical ends from a to b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    with gmsh_model("capsule") as gmsh:
        occ = gmsh.model.occ
        parts = [(3, occ.addSphere(*a, radius))]
        if np.linalg.norm(b - a) > 0:
            parts.append((3, occ.addSphere(*b, radius)))
            parts.append((3, occ.addCylinder(*a, *(b - a), radius)))
            occ.fuse(parts[:1], parts[1:])
        occ.synchronize()
        return _mesh_and_extract(gmsh, 3, size, False, "capsule")


def _holes(occ, rng, x0, y0, length, width, z0, height, count, rmin=0.06, rmax=0.16):
    tools = []
    for _ in range(count):
        r = rng.uniform(rmin, rmax) * min(length, width)
        margin = r + 0.15 * min(length, width)
        if length - 2 * margin <= 0 or width - 2 * margin <= 0:
            continue
        x = x0 + rng.uniform(margin, length - margin)
        y = y0 + rng.uniform(margin, width - margin)
        tools.append((3, occ.addCylinder(x, y, z0 - 0.1 * height, 0, 0, 1.2 * height, r)))
    return tools


def _fillet_vertical_edges(gmsh, volume, radius, box):
    x0, y0, z0, x1, y1, z1 = box
    edges = []
    for x, y in [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]:
        found = gmsh.model.getEntitiesInBoundingBox(x - 1e-6, y - 1e-6, z0 - 1e-6, x + 1e-6, y + 1e-6, z1 + 1e-6, 1)
        edges += [t for _, t in found]
    if not edges:
        return [(3, volume)]
    return gmsh.model.occ.fillet([volume], edges, [radius])


def plate_with_holes(length: float, width: float, thickness: float, holes: Sequence[tuple[float, float, float]],
                     size: float, optimize: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Box [0,L]x[0,W]x[0,T] minus vertical cylinders ``holes`` = [(x, y, r), ...]."""
    with gmsh_model("plate") as gmsh:
        occ = gmsh.model.occ
        body = [(3, occ.addBox(0, 0, 0, length, width, thickness))]
        if holes:
            tools = [(3, occ.addCylinder(x, y, -0.1, 0, 0, thickness + 0.2, r)) for x, y, r in holes]
            body, _ = occ.cut(body, tools)
        occ.synchronize()
        return _mesh_and_extract(gmsh, 3, size, optimize, "plate")


def _filleted_box(gmsh, length, width, height, radius):
    vol = gmsh.model.occ.addBox(0, 0, 0, length, width, height)
    gmsh.model.occ.synchronize()
    return _fillet_vertical_edges(gmsh, vol, radius, (0, 0, 0, length, width, height))


def _block_with_holes(gmsh, rng):
    occ = gmsh.model.occ
    length, width, height = rng.uniform(1.6, 2.4), rng.uniform(1.0, 1.6), rng.uniform(0.35, 0.6)
    body = _filleted_box(gmsh, length, width, height, rng.uniform(0.1, 0.25))
    tools = _holes(occ, rng, 0, 0, length, width, 0, height, int(rng.integers(1, 4)))
    if tools:
        body, _ = occ.cut(body, tools)
    return body


def _l_bracket(gmsh, rng):
    occ = gmsh.model.occ
    a, b, t, depth = rng.uniform(1.2, 1.8), rng.uniform(0.6, 1.0), rng.uniform(0.2, 0.35), rng.uniform(0.8, 1.2)
    body, _ = occ.fuse([(3, occ.addBox(0, 0, 0, a, depth, t))], [(3, occ.addBox(0, 0, 0, t, depth, b))])
    occ.synchronize()
    inner = gmsh.model.getEntitiesInBoundingBox(t - 1e-3, -1e-3, t - 1e-3, t + 1e-3, depth + 1e-3, t + 1e-3, 1)
    if inner:
        body = occ.fillet([body[0][1]], [e[1] for e in inner], [0.5 * t])
    hole = occ.addCylinder(0.7 * a, depth / 2, -0.1, 0, 0, t + 0.2, min(0.15, depth / 4))
    body, _ = occ.cut(body, [(3, hole)])
    return body


def _tube(gmsh, rng):
    occ = gmsh.model.occ
    r, h = rng.uniform(0.35, 0.6), rng.uniform(0.6, 1.0)
    outer = occ.addCylinder(0, 0, 0, 0, 0, h, r)
    inner = occ.addCylinder(0, 0, -0.1, 0, 0, h + 0.2, r * rng.uniform(0.4, 0.6))
    body, _ = occ.cut([(3, outer)], [(3, inner)])
    return body


def _slotted_block(gmsh, rng):
    occ = gmsh.model.occ
    length, width, height = rng.uniform(1.4, 2.2), rng.uniform(0.8, 1.3), rng.uniform(0.3, 0.55)
    body = _filleted_box(gmsh, length, width, height, rng.uniform(0.08, 0.2))
    slot_w = rng.uniform(0.12, 0.25) * width
    slot_l = rng.uniform(0.4, 0.6) * length
    x = rng.uniform(0.15 * length, 0.85 * length - slot_l)
    slot = occ.addBox(x, (width - slot_w) / 2, -0.1 * height, slot_l, slot_w, 1.2 * height)
    body, _ = occ.cut(body, [(3, slot)])
    return body


PART_KINDS = {"block_with_holes": _block_with_holes, "l_bracket": _l_bracket, "tube": _tube,
              "slotted_block": _slotted_block}


def cad_part(kind: str, seed: int, size: float, optimize: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Mesh of one procedural part; the same (kind, seed, size) always gives the same mesh."""
    if kind not in PART_KINDS:
        raise ValueError(f"unknown part kind '{kind}' (known: {', '.join(PART_KINDS)})")
    rng = np.random.default_rng(seed)
    with gmsh_model(kind) as gmsh:
        PART_KINDS[kind](gmsh, rng)
        gmsh.model.occ.synchronize()
        return _mesh_and_extract(gmsh, 3, size, optimize, f"{kind}#{seed}")
