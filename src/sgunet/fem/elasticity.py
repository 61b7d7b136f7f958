"""Compressible Neo-Hookean elasticity on linear simplices, vectorised over cells.

W(F) = mu/2 (tr F^T F - d) - mu ln J + lam/2 (ln J)^2   (plane strain in 2D).

All per-cell arrays have a leading cell axis C; ``x`` is the current configuration [N, d].
"""
from __future__ import annotations

import numpy as np

from ..mesh import MeshError, orient_cells, signed_volumes, validate_mesh


def lame_from_young(young: float, poisson: float) -> tuple[float, float]:
    """(lam, mu) of Young's modulus E and Poisson's ratio nu (plane strain / 3D)."""
    if not -1.0 < poisson < 0.5:
        raise ValueError(f"Poisson's ratio must lie in (-1, 0.5), got {poisson}")
    mu = young / (2.0 * (1.0 + poisson))
    lam = young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson))
    return lam, mu


def smallest_eigenvalue_sym(a: np.ndarray) -> np.ndarray:
    """Closed-form smallest eigenvalue of batched symmetric 2x2 or 3x3 matrices [C, d, d]."""
    if a.shape[-1] == 2:
        p, q, r = a[:, 0, 0], a[:, 0, 1], a[:, 1, 1]
        return 0.5 * (p + r) - np.sqrt(0.25 * (p - r) ** 2 + q * q)
    q = np.trace(a, axis1=1, axis2=2) / 3
    p1 = a[:, 0, 1] ** 2 + a[:, 0, 2] ** 2 + a[:, 1, 2] ** 2
    p2 = (a[:, 0, 0] - q) ** 2 + (a[:, 1, 1] - q) ** 2 + (a[:, 2, 2] - q) ** 2 + 2 * p1
    p = np.sqrt(p2 / 6) + 1e-300
    b = (a - q[:, None, None] * np.eye(3)) / p[:, None, None]
    phi = np.arccos(np.clip(np.linalg.det(b) / 2, -1, 1)) / 3
    return q + 2 * p * np.cos(phi + 2 * np.pi / 3)


class NeoHookean:
    """Elastic energy of a simplicial mesh with per-cell Lame parameters.

    Args:
        rest: rest positions [N, d].
        cells: connectivity [C, d+1]; reoriented internally to positive volume.
        lam, mu: per-cell Lame parameters [C] (or scalars).
    """

    def __init__(self, rest, cells, lam, mu, source: str | None = None):
        rest, cells = validate_mesh(rest, cells, source)
        self.rest = rest
        self.cells = orient_cells(rest, cells)
        self.num_nodes, self.dim = rest.shape
        c = len(self.cells)
        self.lam = np.broadcast_to(np.asarray(lam, float), (c,)).copy()
        self.mu = np.broadcast_to(np.asarray(mu, float), (c,)).copy()
        if (self.mu <= 0).any():
            raise MeshError(f"{source or 'material'}: shear modulus mu must be positive")
        self.volume = signed_volumes(rest, self.cells)
        dm = (rest[self.cells[:, 1:]] - rest[self.cells[:, :1]]).transpose(0, 2, 1)  # columns = edges
        dm_inv = np.linalg.inv(dm)
        grad = np.empty((c, self.dim + 1, self.dim))  # shape-function gradients dN_a/dX
        grad[:, 1:, :] = dm_inv
        grad[:, 0, :] = -dm_inv.sum(axis=1)
        self.shape_grad = grad
        self.cell_dofs = (self.cells[:, :, None] * self.dim + np.arange(self.dim)).reshape(c, -1)

    # ---------------------------------------------------------------- kinematics
    def deformation_gradient(self, x: np.ndarray) -> np.ndarray:
        """F [C, d, d] of the configuration x [N, d]."""
        return np.einsum("cai,caj->cij", x[self.cells], self.shape_grad)

    def min_det(self, x: np.ndarray) -> float:
        """Smallest det F over the cells (<= 0: an inverted cell)."""
        return float(np.linalg.det(self.deformation_gradient(x)).min())

    # ---------------------------------------------------------------- energy and derivatives
    def energy(self, x: np.ndarray) -> float:
        """Total elastic energy; +inf if any cell is inverted (J <= 0)."""
        f = self.deformation_gradient(x)
        j = np.linalg.det(f)
        if (j <= 0).any():
            return np.inf
        ln_j = np.log(j)
        i1 = np.einsum("cij,cij->c", f, f)
        w = 0.5 * self.mu * (i1 - self.dim) - self.mu * ln_j + 0.5 * self.lam * ln_j ** 2
        return float(w @ self.volume)

    def first_piola(self, f: np.ndarray) -> np.ndarray:
        """First Piola-Kirchhoff stress P(F) [C, d, d] of the Neo-Hookean energy."""
        f_inv_t = np.linalg.inv(f).transpose(0, 2, 1)
        ln_j = np.log(np.linalg.det(f))
        return self.mu[:, None, None] * (f - f_inv_t) + (self.lam * ln_j)[:, None, None] * f_inv_t

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """dE/dx as a flat vector [N*d]."""
        p = self.first_piola(self.deformation_gradient(x))
        fe = np.einsum("cij,caj->cai", p, self.shape_grad) * self.volume[:, None, None]
        return np.bincount(self.cell_dofs.ravel(), weights=fe.ravel(), minlength=self.num_nodes * self.dim)

    def cell_hessians(self, x: np.ndarray, project: bool = True) -> np.ndarray:
        """Per-cell Hessians [C, (d+1)d, (d+1)d], projected to positive semi-definite if asked.

        dP_ij/dF_kl = mu d_ik d_jl + (mu - lam ln J) Finv_jk Finv_li + lam Finv_ji Finv_lk.
        For lam >= 0 the projection is the closed form of the indefinite middle term (clamping its
        coefficient to |c| <= mu s_min^2, s_min^2 the smallest eigenvalue of F^T F); cells with
        lam < 0 (auxetic materials) are projected by an eigen-decomposition.
        """
        d = self.dim
        f = self.deformation_gradient(x)
        f_inv = np.linalg.inv(f)
        ln_j = np.log(np.linalg.det(f))
        mu, lam = self.mu, self.lam
        gg = np.einsum("caj,cbj->cab", self.shape_grad, self.shape_grad)
        eye = np.eye(d)
        a = np.einsum("caj,cjk->cak", self.shape_grad, f_inv)
        c2 = mu - lam * ln_j
        if project:
            s2 = smallest_eigenvalue_sym(np.einsum("cki,ckj->cij", f, f))
            c2 = np.clip(c2, -mu * s2, mu * s2)
        h = (mu[:, None, None, None, None] * gg[:, :, None, :, None] * eye[None, None, :, None, :]
             + c2[:, None, None, None, None] * np.einsum("cak,cbi->caibk", a, a)
             + lam[:, None, None, None, None] * np.einsum("cai,cbk->caibk", a, a))
        n = (d + 1) * d
        h = h.reshape(-1, n, n) * self.volume[:, None, None]
        if project and (lam < 0).any():
            neg = lam < 0
            w, v = np.linalg.eigh(h[neg])
            h[neg] = np.einsum("cij,cj,ckj->cik", v, np.maximum(w, 0.0), v)
        return h

    # ---------------------------------------------------------------- post-processing
    def cauchy_stress(self, x: np.ndarray) -> np.ndarray:
        """Cauchy stress sigma = P F^T / J per cell [C, d, d] at x [N, d]."""
        f = self.deformation_gradient(x)
        p = self.first_piola(f)
        return np.einsum("cij,ckj->cik", p, f) / np.linalg.det(f)[:, None, None]

    def von_mises(self, x: np.ndarray) -> np.ndarray:
        """Von Mises stress per cell [C] (in 2D of the in-plane stress, as for plane stress output)."""
        s = self.cauchy_stress(x)
        if self.dim == 2:
            sxx, syy, sxy = s[:, 0, 0], s[:, 1, 1], s[:, 0, 1]
            return np.sqrt(sxx ** 2 - sxx * syy + syy ** 2 + 3 * sxy ** 2)
        dev = s - np.trace(s, axis1=1, axis2=2)[:, None, None] / 3 * np.eye(3)
        return np.sqrt(1.5 * np.einsum("cij,cij->c", dev, dev))
