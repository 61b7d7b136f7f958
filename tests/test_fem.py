import numpy as np
import pytest
from scipy.optimize import brentq

from sgunet.fem import geometry
from sgunet.fem.contact import Capsule, RigidObstacle
from sgunet.fem.elasticity import NeoHookean, lame_from_young
from sgunet.fem.solver import QuasiStaticSolver, SimulationError

E, NU = 1e4, 0.3
LAM, MU = lame_from_young(E, NU)


@pytest.fixture(scope="module")
def block():
    pts, tets = geometry.plate_with_holes(1.0, 0.5, 0.5, [], 0.2)
    return pts, tets


def _uniaxial(block, stretch):
    pts, tets = block
    body = NeoHookean(pts, tets, LAM, MU)
    fixed = np.zeros(pts.shape, bool)
    tol = 1e-9
    fixed[pts[:, 0] < tol, 0] = True  # symmetry planes (rollers)
    fixed[pts[:, 1] < tol, 1] = True
    fixed[pts[:, 2] < tol, 2] = True
    end = pts[:, 0] > 1 - tol
    fixed[end, 0] = True
    solver = QuasiStaticSolver(body, fixed, tol=1e-10)

    def load(s, x):
        x[end, 0] = 1.0 + (stretch - 1.0) * s
        return x

    x = solver.solve_path(pts.copy(), 4, load)[-1]
    return body, solver, x


def analytic_uniaxial(l1):
    """Cauchy sigma_11 of compressible Neo-Hookean in uniaxial stress (sigma_22 = sigma_33 = 0)."""
    def s22(l2):
        return MU * (l2 - 1 / l2) + LAM * np.log(l1 * l2 * l2) / l2
    l2 = brentq(s22, 0.3, 1.5)
    j = l1 * l2 * l2
    p11 = MU * (l1 - 1 / l1) + LAM * np.log(j) / l1
    return p11 * l1 / j, l2


def test_patch_test_reproduces_homogeneous_deformation(block):
    pts, tets = block
    body = NeoHookeanFEM = NeoHookean(pts, tets, LAM, MU)
    a = np.array([[1.1, 0.05, 0.0], [0.02, 0.95, 0.03], [0.0, -0.04, 1.05]])
    on_boundary = np.zeros(len(pts), bool)
    from sgunet.mesh import boundary_facets
    on_boundary[np.unique(boundary_facets(body.cells))] = True
    solver = QuasiStaticSolver(NeoHookeanFEM, on_boundary, tol=1e-12)
    affine = pts @ a.T + [0.01, 0.02, 0.03]

    def load(s, x):
        x[on_boundary] = pts[on_boundary] + s * (affine[on_boundary] - pts[on_boundary])
        return x

    x = solver.solve_path(pts.copy(), 2, load)[-1]
    assert (~on_boundary).sum() > 5
    np.testing.assert_allclose(x, affine, atol=1e-9)


def test_uniaxial_stretch_matches_analytic_stress(block):
    body, solver, x = _uniaxial(block, 1.3)
    sigma = body.cauchy_stress(x)
    expected, l2 = analytic_uniaxial(1.3)
    assert abs(sigma[:, 0, 0].mean() - expected) / expected < 0.01
    assert np.abs(sigma[:, 1, 1]).max() < 0.01 * expected
    assert solver.residual(x) < 1e-6 * E


def test_small_strain_limit_is_linear_elasticity(block):
    eps = 1e-5
    body, _, x = _uniaxial(block, 1 + eps)
    sigma = body.cauchy_stress(x)[:, 0, 0].mean()
    assert abs(sigma - E * eps) / (E * eps) < 0.01
    lateral = (x[:, 1].max() - 0.5) / 0.5
    assert abs(lateral + NU * eps) / (NU * eps) < 0.01


def test_agrees_with_scikit_fem(block):
    """Same mesh, same Neo-Hookean energy, same Dirichlet load, solved by scikit-fem's own forms."""
    pytest.importorskip("skfem")
    from skfem import Basis, BilinearForm, ElementTetP1, ElementVector, LinearForm, MeshTet, condense, solve
    from skfem.helpers import ddot, grad

    pts, tets = block
    body = NeoHookean(pts, tets, LAM, MU)
    mesh = MeshTet(pts.T.copy(), body.cells.T.copy())
    basis = Basis(mesh, ElementVector(ElementTetP1()), intorder=1)

    def kinematics(w):
        f = grad(w["u"]) + np.eye(3)[:, :, None, None]
        fi = np.linalg.inv(f.transpose(2, 3, 0, 1)).transpose(2, 3, 0, 1)
        return f, fi, np.linalg.det(f.transpose(2, 3, 0, 1))

    @BilinearForm
    def tangent(du, v, w):
        f, fi, j = kinematics(w)
        fit = fi.transpose(1, 0, 2, 3)
        g = grad(du)
        t2 = np.einsum("ij...,kj...,kl...->il...", fit, g, fit)
        tr = np.einsum("ij...,ji...->...", fi, g)
        return ddot(MU * g + (MU - LAM * np.log(j)) * t2 + LAM * tr * fit, grad(v))

    @LinearForm
    def residual(v, w):
        f, fi, j = kinematics(w)
        fit = fi.transpose(1, 0, 2, 3)
        return ddot(MU * (f - fit) + LAM * np.log(j) * fit, grad(v))

    clamp = pts[:, 0] < 1e-9
    end = pts[:, 0] > 1 - 1e-9
    target = np.zeros_like(pts)
    target[end] = [0.05, -0.08, 0.04]  # pull and shear the free end
    fixed = clamp | end
    dofs = (np.flatnonzero(fixed)[:, None] * 3 + np.arange(3)).ravel()
    ours = QuasiStaticSolver(body, fixed, tol=1e-11)

    def load(s, x):
        x[fixed] = pts[fixed] + s * target[fixed]
        return x

    x_ours = ours.solve_path(pts.copy(), 5, load)[-1]
    u = np.zeros(basis.N)
    for s in np.linspace(0.2, 1.0, 5):
        u[dofs] = (s * target).ravel()[dofs]
        for _ in range(30):
            uh = basis.interpolate(u)
            du = solve(*condense(tangent.assemble(basis, u=uh), -residual.assemble(basis, u=uh), D=dofs))
            u += du
            if np.abs(du).max() < 1e-12:
                break
    disp_ours = (x_ours - pts).ravel()
    free = np.setdiff1d(np.arange(basis.N), dofs)
    assert np.abs(disp_ours[free] - u[free]).max() < 0.01 * np.abs(u[free]).max()


def test_sphere_contact_penetration_and_equilibrium():
    pts, tets = geometry.plate_with_holes(1.0, 0.4, 0.06, [(0.5, 0.2, 0.05)], 0.05)
    from sgunet.mesh import mean_edge_length
    h = mean_edge_length(pts, tets)
    body = NeoHookean(pts, tets, *lame_from_young(1e5, 0.4))
    sphere = Capsule([0.8, 0.2, 0.06 + 0.1 + 0.003], [0.8, 0.2, 0.06 + 0.1 + 0.003], 0.1)
    obstacle = RigidObstacle(sphere, np.arange(len(pts)), 1e6, 3)
    solver = QuasiStaticSolver(body, pts[:, 0] < 1e-9, [obstacle], penetration_tol=0.01 * h)

    def load(s, x):
        obstacle.offset = np.array([0, 0, -0.15 * s])
        return x

    x = solver.solve_path(pts.copy(), 10, load)[-1]
    assert obstacle.force(x) > 0
    assert obstacle.penetration(x) < 0.01 * h
    assert solver.residual(x) < 1e-4 * obstacle.force(x)
    assert solver.stats.min_det_f > 0


def test_inverted_start_and_non_convergence_are_clear(block):
    pts, tets = block
    body = NeoHookean(pts, tets, LAM, MU)
    flipped = pts.copy()
    flipped[:, 0] *= -1
    solver = QuasiStaticSolver(body, pts[:, 0] < 1e-9)
    with pytest.raises(SimulationError, match="inverted"):
        solver.solve_path(flipped, 2, lambda s, x: x)
    end = pts[:, 0] > 1 - 1e-9
    crush = QuasiStaticSolver(body, (pts[:, 0] < 1e-9) | end, max_iter=3, max_cuts=1)

    def load(s, x):
        x[end, 0] = 1.0 - 1.2 * s  # push the end through the clamp: no admissible state
        return x

    with pytest.raises(SimulationError, match="did not converge"):
        crush.solve_path(pts.copy(), 1, load)


def test_gmsh_failure_is_named():
    with pytest.raises(geometry.GeometryError, match="gmsh"):
        geometry.plate_with_holes(1.0, 0.5, 0.1, [(0.5, 0.25, 2.0)], 0.1)  # hole removes the whole plate
    with pytest.raises(ValueError, match="unknown part kind"):
        geometry.cad_part("gear", 0, 0.1)


@pytest.mark.parametrize("kind", sorted(geometry.PART_KINDS))
def test_cad_parts_mesh(kind):
    pts, tets = geometry.cad_part(kind, seed=1, size=0.2, optimize=False)
    assert len(pts) > 50 and tets.shape[1] == 4
