"""Quasi-static solver: projected Newton with a line search that never accepts an inverted element,
load stepping with automatic step cutting, and penalty stiffening until contact penetration is
below tolerance."""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import scipy.sparse as sp

from .assembly import SparsePattern
from .contact import NodeBlocks
from .elasticity import NeoHookean
from .linear import make_linear_solver

log = logging.getLogger(__name__)


class SimulationError(RuntimeError):
    """A load step that did not converge even after cutting it; the trajectory must be discarded."""


@dataclass
class SolverStats:
    """Counters and extremes of one simulation, stored with its trajectory."""

    newton_iterations: int = 0
    load_steps: int = 0
    step_cuts: int = 0
    stiffenings: int = 0
    line_search_failures: int = 0
    max_penetration: float = 0.0
    min_det_f: float = 1.0
    wall_time: float = 0.0
    linear_solver: str = ""
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Flat dict of the counters, ``extra`` merged in."""
        out = {k: v for k, v in self.__dict__.items() if k != "extra"}
        out.update(self.extra)
        return out


class QuasiStaticSolver:
    """Minimises elastic energy + contact/spring terms over the free degrees of freedom.

    Args:
        elastic: the Neo-Hookean energy of all deformable cells.
        fixed: bool [N] (or [N, d]) of prescribed degrees of freedom (clamped or driven nodes).
        terms: extra energy terms (see ``contact``).
        tol: Newton stops when the largest update is below ``tol`` x the mesh bounding-box diagonal
            (or the out-of-balance force has dropped below ``force_rtol`` x its value at the start).
        penetration_tol: largest accepted obstacle penetration (absolute length).
    """

    def __init__(self, elastic: NeoHookean, fixed: np.ndarray, terms: Sequence = (), linear_solver: str = "auto",
                 tol: float = 1e-6, max_iter: int = 60, penetration_tol: float = np.inf, max_cuts: int = 6,
                 max_stiffenings: int = 4, force_rtol: float = 1e-6):
        self.elastic = elastic
        d = elastic.dim
        fixed = np.asarray(fixed, bool)
        if fixed.ndim == 1:
            fixed = np.repeat(fixed[:, None], d, axis=1)
        self.free = ~fixed.ravel()
        self.terms = list(terms)
        self.pattern = SparsePattern(elastic.cell_dofs, elastic.num_nodes * d, d)
        self.pattern.set_free(self.free)
        self.solve_linear = make_linear_solver(linear_solver)
        self.scale = float(np.linalg.norm(np.ptp(elastic.rest, axis=0)))
        self.tol, self.max_iter, self.force_rtol = tol, max_iter, force_rtol
        self.penetration_tol, self.max_cuts, self.max_stiffenings = penetration_tol, max_cuts, max_stiffenings
        self.stats = SolverStats(linear_solver=self.solve_linear.name)

    # ---------------------------------------------------------------- energy
    def total_energy(self, x: np.ndarray) -> float:
        """Elastic plus contact energy at x [N, d] (inf where a cell is inverted)."""
        e = self.elastic.energy(x)
        if not np.isfinite(e):
            return np.inf
        return e + sum(t.energy(x) for t in self.terms)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Gradient of the total energy [N*d]."""
        g = self.elastic.gradient(x)
        for t in self.terms:
            g = g + t.gradient_hessian(x)[0]
        return g

    def residual(self, x: np.ndarray) -> float:
        """Largest out-of-balance force at a free degree of freedom."""
        return float(np.abs(self.gradient(x)[self.free]).max())

    def _system(self, x):
        g = self.elastic.gradient(x)
        data = self.pattern.data(self.elastic.cell_hessians(x))
        extra = None
        for t in self.terms:
            gt, h = t.gradient_hessian(x)
            g = g + gt
            if isinstance(h, NodeBlocks):
                if len(h.nodes):
                    np.add.at(data, self.pattern.node_block_positions(h.nodes).ravel(), np.asarray(h.blocks).ravel())
            elif h is not None:
                h = sp.csr_matrix(h)[self.free][:, self.free]
                extra = h if extra is None else extra + h
        k = self.pattern.free_matrix(data)
        if extra is not None:
            k = (k + extra).tocsr()
        return g, k

    # ---------------------------------------------------------------- Newton
    def newton(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        """Newton with line search from x [N, d] to equilibrium: (positions, converged)."""
        x = x.copy()
        d = self.elastic.dim
        energy = self.total_energy(x)
        if not np.isfinite(energy):
            return x, False
        initial_force = None
        for _ in range(self.max_iter):
            self.stats.newton_iterations += 1
            g, k = self._system(x)
            force = float(np.abs(g[self.free]).max()) if self.free.any() else 0.0
            initial_force = force if initial_force is None else initial_force
            dx = np.zeros(x.size)
            dx[self.free] = self.solve_linear(k, -g[self.free])
            if not np.isfinite(dx).all():
                return x, False
            if np.abs(dx).max() < self.tol * self.scale or force <= self.force_rtol * initial_force:
                return x, True
            step = dx.reshape(-1, d)
            alpha = 1.0
            for t in self.terms:
                if hasattr(t, "max_step"):
                    alpha = min(alpha, t.max_step(x, x + step))
            slope = float(g @ dx)
            for _ in range(40):
                trial = x + alpha * step
                e_trial = self.total_energy(trial)  # +inf for an inverted element: always rejected
                if e_trial <= energy + 1e-4 * alpha * slope or (
                        np.isfinite(e_trial) and abs(e_trial - energy) <= 1e-13 * max(abs(energy), 1e-30)):
                    break
                alpha *= 0.5
            else:
                self.stats.line_search_failures += 1
                return x, False
            x, energy = trial, e_trial
        return x, False

    # ---------------------------------------------------------------- load path
    def solve_path(self, x0: np.ndarray, num_steps: int,
                   apply_load: Callable[[float, np.ndarray], np.ndarray]) -> list[np.ndarray]:
        """Solve the load path s = 1/T, 2/T, ..., 1 and return the T+1 states (x0 first).

        ``apply_load(s, x)`` moves obstacles/targets to load parameter ``s`` and returns ``x`` with
        the prescribed degrees of freedom set. A failing step is halved up to ``max_cuts`` times.
        """
        t_start = time.perf_counter()
        if not np.isfinite(self.elastic.energy(x0)):
            raise SimulationError("the starting configuration has an inverted element (det F <= 0)")
        nominal = 1.0 / num_steps
        states = [x0.copy()]
        x, s = x0.copy(), 0.0
        x_prev, s_prev = None, None
        ds_try = nominal
        for k in range(1, num_steps + 1):
            target = k * nominal
            while s < target - 1e-12:
                ds = min(ds_try, target - s)
                x_new, ok = self._step(x, s + ds, x_prev, s_prev, s, apply_load)
                if ok:
                    x_prev, s_prev, x, s = x, s, x_new, s + ds
                    ds_try = min(2 * ds_try, nominal)
                    self.stats.load_steps += 1
                    continue
                ds_try = ds / 2
                self.stats.step_cuts += 1
                if ds_try < nominal / 2 ** self.max_cuts:
                    raise SimulationError(f"Newton did not converge at load step {k}/{num_steps} "
                                          f"after {self.max_cuts} step cuts")
            x = self._enforce_penetration(x, s, apply_load)
            self.stats.min_det_f = min(self.stats.min_det_f, self.elastic.min_det(x))
            states.append(x.copy())
        self.stats.wall_time += time.perf_counter() - t_start
        return states

    def _step(self, x, s_new, x_prev, s_prev, s, apply_load):
        """Solve at load ``s_new`` from the extrapolated state (if admissible), else from ``x``."""
        starts = [apply_load(s_new, x.copy())]
        if x_prev is not None:
            guess = apply_load(s_new, x + (x - x_prev) * (s_new - s) / (s - s_prev))
            safe = all(t.max_step(starts[0], guess) >= 1.0 for t in self.terms if hasattr(t, "max_step"))
            if safe and np.isfinite(self.total_energy(guess)):
                starts.insert(0, guess)
        for start in starts:
            for t in self.terms:
                if hasattr(t, "reset"):
                    t.reset()
            x_new, ok = self.newton(start)
            if ok:
                return x_new, True
        return x, False

    def _enforce_penetration(self, x, s, apply_load):
        obstacles = [t for t in self.terms if hasattr(t, "penetration")]
        for _ in range(self.max_stiffenings):
            worst = max((t.penetration(x) for t in obstacles), default=0.0)
            if worst <= self.penetration_tol:
                break
            for t in obstacles:
                t.stiffness *= 10.0
            self.stats.stiffenings += 1
            x_new, ok = self.newton(apply_load(s, x.copy()))
            if not ok:
                raise SimulationError("Newton did not converge after stiffening the contact penalty")
            x = x_new
        pen = max((t.penetration(x) for t in obstacles), default=0.0)
        self.stats.max_penetration = max(self.stats.max_penetration, pen)
        return x
