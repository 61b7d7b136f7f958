"""Energy terms added to the elastic energy: rigid obstacles, moving Dirichlet springs, IPC contact.

Every term has ``energy(x)`` and ``gradient_hessian(x) -> (g [N*d], H)``, H being either
:class:`NodeBlocks` (node-local d x d blocks, added into the elastic pattern) or a SciPy sparse
matrix [N*d, N*d]; optionally ``max_step(x0, x1)`` (largest safe line-search fraction) and
``reset()`` (called at each new load step).

Choice of contact model: rigid obstacles use a node-to-analytic-surface quadratic penalty (exact
signed distances, cheap, penetration controlled by stiffening, see ``solver``); contact between
deformable bodies uses the IPC log-barrier of ``ipctk`` with continuous collision detection in the
line search, so bodies never interpenetrate whatever the mesh resolution (a node-to-surface penalty
would need an active-set search and still let edges cross).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class NodeBlocks:
    """Hessian of a contact term as d x d blocks on the diagonal of some nodes (cheap to assemble)."""

    nodes: np.ndarray  # [n]
    blocks: np.ndarray  # [n, d, d]


# ------------------------------------------------------------------ rigid shapes (signed distances)
class Capsule:
    """Points within ``radius`` of the segment a-b: a circle/sphere when a == b, else a rounded
    cylinder (the MeshGraphNets actuator)."""

    def __init__(self, a, b, radius: float):
        self.a, self.b, self.radius = np.asarray(a, float), np.asarray(b, float), float(radius)

    def signed_distance(self, x: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed distance [n] (< 0 inside), outward unit normal [n, d]) of points x [n, d] to the
        capsule translated by ``offset`` [d]."""
        a, b = self.a + offset, self.b + offset
        ab = b - a
        denom = float(ab @ ab)
        t = np.zeros(len(x)) if denom == 0 else np.clip((x - a) @ ab / denom, 0.0, 1.0)
        diff = x - (a + t[:, None] * ab)
        dist = np.linalg.norm(diff, axis=1)
        normal = diff / np.maximum(dist, 1e-300)[:, None]
        return dist - self.radius, normal


class RigidObstacle:
    """Quadratic penalty E = k/2 sum max(0, -phi(x_v))^2 over candidate nodes against a rigid shape
    translated by ``offset`` (set by the scenario at every load step)."""

    def __init__(self, shape, candidates: np.ndarray, stiffness: float, dim: int):
        self.shape, self.candidates, self.stiffness, self.dim = shape, np.asarray(candidates), stiffness, dim
        self.offset = np.zeros(dim)

    def _gap(self, x):
        phi, normal = self.shape.signed_distance(x[self.candidates], self.offset)
        return -phi, normal  # penetration > 0 inside

    def energy(self, x: np.ndarray) -> float:
        """Penalty energy at positions x [N, d]."""
        p = np.maximum(self._gap(x)[0], 0.0)
        return 0.5 * self.stiffness * float(p @ p)

    def gradient_hessian(self, x: np.ndarray) -> tuple[np.ndarray, NodeBlocks]:
        """Gradient [N*d] and the Hessian as node blocks (outer products of the normals)."""
        pen, normal = self._gap(x)
        g = np.zeros(x.size)
        act = pen > 0
        nodes = self.candidates[act]
        n = normal[act]
        dofs = nodes[:, None] * self.dim + np.arange(self.dim)
        np.add.at(g, dofs.ravel(), (-self.stiffness * pen[act, None] * n).ravel())
        return g, NodeBlocks(nodes, self.stiffness * np.einsum("vi,vj->vij", n, n))

    def penetration(self, x: np.ndarray) -> float:
        """Deepest penetration of a candidate node into the shape (0 if none)."""
        return float(max(0.0, self._gap(x)[0].max()))

    def force(self, x: np.ndarray) -> float:
        """Total contact force magnitude (sum of penalty forces)."""
        return self.stiffness * float(np.maximum(self._gap(x)[0], 0.0).sum())


class DirichletSpring:
    """k/2 |x_v - target_v|^2: drives nodes along a prescribed path while the line search keeps the
    configuration collision-free (hard Dirichlet jumps could tunnel through a contact partner)."""

    def __init__(self, nodes: np.ndarray, stiffness: float, dim: int):
        self.nodes, self.stiffness, self.dim = np.asarray(nodes), stiffness, dim
        self.target = None
        self._dofs = (self.nodes[:, None] * dim + np.arange(dim)).ravel()

    def energy(self, x: np.ndarray) -> float:
        """Spring energy at positions x [N, d]."""
        r = x[self.nodes] - self.target
        return 0.5 * self.stiffness * float((r * r).sum())

    def gradient_hessian(self, x: np.ndarray) -> tuple[np.ndarray, NodeBlocks]:
        """Gradient [N*d] and the Hessian as node blocks (k I)."""
        g = np.zeros(x.size)
        g[self._dofs] = self.stiffness * (x[self.nodes] - self.target).ravel()
        blocks = np.broadcast_to(self.stiffness * np.eye(self.dim), (len(self.nodes), self.dim, self.dim))
        return g, NodeBlocks(self.nodes, blocks)

    def error(self, x: np.ndarray) -> float:
        """Largest distance of a driven node from its target."""
        return float(np.abs(x[self.nodes] - self.target).max())


class IPCContact:
    """IPC barrier contact between all surfaces of the given deformable cells (ipctk).

    ``dhat`` is the barrier's activation distance. The stiffness ``kappa`` is calibrated so that a
    pair at d = dhat/2 carries ~0.1 E h^2 (ipctk's barrier acts on squared distances; its force at
    dhat/2 was measured as 4.33 kappa dhat^3), which keeps resting gaps near dhat/2.
    """

    def __init__(self, rest: np.ndarray, cells: np.ndarray, young: float, dhat_rel: float = 2e-3):
        import ipctk

        from ..mesh import boundary_facets, mean_edge_length

        self._ipc = ipctk
        ipctk.set_num_threads(1)
        facets = boundary_facets(cells).astype(np.int32)
        if rest.shape[1] == 3:
            edges = ipctk.edges(facets)
            faces = facets
        else:
            edges, faces = facets, np.zeros((0, 3), np.int32)
        self.mesh = ipctk.CollisionMesh.build_from_full_mesh(rest, edges, faces)
        diag = float(np.linalg.norm(np.ptp(rest, axis=0)))
        self.dhat = dhat_rel * diag
        h = mean_edge_length(rest, cells)
        self.kappa = 0.1 * young * h * h / (4.33 * self.dhat ** 3)
        self.barrier = ipctk.BarrierPotential(self.dhat, self.kappa)

    def _collisions(self, x):
        v = self.mesh.vertices(x)
        c = self._ipc.NormalCollisions()
        c.build(self.mesh, v, self.dhat)
        return v, c

    def energy(self, x: np.ndarray) -> float:
        """Barrier energy at positions x [N, d]."""
        v, c = self._collisions(x)
        return float(self.barrier(c, self.mesh, v))

    def gradient_hessian(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """Gradient [N*d] and PSD-projected Hessian [N*d, N*d] of the barrier."""
        v, c = self._collisions(x)
        g = np.asarray(self.mesh.to_full_dof(self.barrier.gradient(c, self.mesh, v))).ravel()
        h = self.barrier.hessian(c, self.mesh, v, self._ipc.PSDProjectionMethod.CLAMP)
        return g, sp.csr_matrix(self.mesh.to_full_dof(h))

    def max_step(self, x0: np.ndarray, x1: np.ndarray) -> float:
        """Largest fraction of the step x0 -> x1 that stays free of intersections (CCD)."""
        return float(self._ipc.compute_collision_free_stepsize(self.mesh, self.mesh.vertices(x0), self.mesh.vertices(x1)))

    def intersects(self, x: np.ndarray) -> bool:
        """Whether any surfaces intersect at x."""
        return bool(self._ipc.has_intersections(self.mesh, self.mesh.vertices(x)))

    def min_distance(self, x: np.ndarray) -> float:
        """Smallest distance between surface pairs within the barrier range (inf if none)."""
        v, c = self._collisions(x)
        return float(c.compute_minimum_distance(self.mesh, v)) if len(c) else float("inf")
