"""Checks of the scikit-fem references and of the shared error integrator.

Reproduced numbers (docs/method.md section 10, FE baseline with the benchmark BCs,
nx:ny = 4:1, plane stress): relative L2 and relative energy errors for
Q1 h = 1.5 / 0.375, P1 h = 1.5 / 0.375, P2 h = 1.5, and the tip deflections.
Tolerances: 2 % relative on the error norms measured with the default background
rule of :func:`references.errors.cantilever_quadrature` (512 x 128 cells,
4 x 4 Gauss), 0.1 % relative on the same norms integrated with the elements'
own exact Gauss rule, and 1e-4 relative on the tip deflections.
"""

import time

import numpy as np
import pytest
import skfem

from references.cantilever import TimoshenkoBeam, TimoshenkoSlab
from references.errors import (background_quadrature, cantilever_quadrature,
                               integrate, relative_errors, strain_to_voigt)
from references.fem import (FESolution, fe_linear_elasticity, solve_cantilever_fe,
                            solve_elasticity_fe, solve_slab_fe, structured_mesh)
from references.materials import voigt_elasticity

# element, h, rel. L2, rel. energy, tip u_y  (docs/method.md section 10, computed with scikit-fem)
BASELINE = [
    ("Q1", 1.5, 7.214e-3, 8.872e-2, 8.8346e-3),
    ("Q1", 0.375, 4.550e-4, 2.226e-2, 8.8959e-3),
    ("P1", 1.5, 4.875e-2, 2.226e-1, 8.4625e-3),
    ("P1", 0.375, 3.212e-3, 5.702e-2, 8.8712e-3),
    ("P2", 1.5, 4.629e-6, 2.134e-3, 8.9000e-3),
]


@pytest.fixture(scope="module")
def beam():
    return TimoshenkoBeam()


@pytest.fixture(scope="module")
def quad(beam):
    """Default background rule: 4x finer than h = 0.375, 4 x 4 Gauss per cell."""
    return cantilever_quadrature(beam)


class LinearField:
    """u = a + B x with a general non-symmetric B (exact patch-test field)."""

    def __init__(self, dim, seed=0):
        rng = np.random.default_rng(seed)
        self.a = rng.normal(size=dim) * 1e-3
        self.B = rng.normal(size=(dim, dim)) * 1e-3

    def displacement(self, x):
        return self.a + np.asarray(x) @ self.B.T

    def strain(self, x):
        e = 0.5 * (self.B + self.B.T)
        return np.broadcast_to(e, (np.asarray(x).shape[0],) + e.shape).copy()


def jittered_mesh(element, lower, upper, cells, amount=0.3, seed=0):
    """Structured mesh with interior vertices moved by up to ``amount * h``."""
    mesh = structured_mesh(element, lower, upper, cells)
    h = (np.asarray(upper) - np.asarray(lower)) / np.asarray(cells)
    rng = np.random.default_rng(seed)
    p = mesh.p.copy()
    interior = np.setdiff1d(np.arange(mesh.nvertices), mesh.boundary_nodes())
    p[:, interior] += amount * h[:, None] * rng.uniform(-1, 1, (p.shape[0], interior.size))
    return type(mesh)(p, mesh.t)


def random_inside(lower, upper, n, seed=1):
    rng = np.random.default_rng(seed)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    return lower + (upper - lower) * rng.random((n, lower.size))


# --------------------------------------------------------------------------- error integrator
def test_background_quadrature_exactness():
    pts, w = background_quadrature([0.0, -1.0], [2.0, 3.0], (3, 5), order=4)
    assert pts.shape == (3 * 5 * 16, 2) and w.shape == (240,)
    assert np.isclose(w.sum(), 8.0)
    # degree 7 per variable per cell is exact
    f = pts[:, 0] ** 7 * pts[:, 1] ** 6
    exact = (2.0 ** 8 / 8) * ((3.0 ** 7 - (-1.0) ** 7) / 7)
    assert np.isclose(w @ f, exact, rtol=1e-13)
    p3, w3 = background_quadrature([0, 0, 0], [1, 2, 3], 2, order=3)
    assert p3.shape == (8 * 27, 3) and np.isclose(w3.sum(), 6.0)
    assert np.isclose(integrate(lambda x: x[:, 2] ** 5, p3, w3, chunk=7), 2 * 3 ** 6 / 6)


def test_default_background_is_fine(beam, quad):
    pts, w = quad
    assert pts.shape == (512 * 128 * 16, 2)
    assert np.isclose(w.sum(), beam.L * beam.D)


def test_strain_to_voigt_engineering_shear():
    e2 = np.array([[[1.0, 0.5], [0.5, 2.0]]])
    assert np.allclose(strain_to_voigt(e2), [[1.0, 2.0, 1.0]])
    e3 = np.arange(9.0).reshape(1, 3, 3)
    e3 = 0.5 * (e3 + e3.transpose(0, 2, 1))
    assert np.allclose(strain_to_voigt(e3)[0],
                       [0, 4, 8, 2 * e3[0, 1, 2], 2 * e3[0, 0, 2], 2 * e3[0, 0, 1]])


def test_errors_zero_for_exact_and_known_perturbation(beam):
    pts, w = cantilever_quadrature(beam, h_min=1.5, refine=2)
    C = beam.elasticity()
    e0 = relative_errors(beam.displacement, beam.strain, beam, C, pts, w)
    assert e0["l2"] == 0.0 and e0["energy"] == 0.0
    assert np.isclose(e0["energy_norm"], beam.energy_norm, rtol=1e-12)
    # u_h = (1 + a) u  =>  both relative errors equal |a|
    a = 0.037
    e1 = relative_errors(lambda x: (1 + a) * beam.displacement(x),
                         lambda x: (1 + a) * beam.strain(x), beam, C, pts, w, chunk=1000)
    assert np.isclose(e1["l2"], a, rtol=1e-12) and np.isclose(e1["energy"], a, rtol=1e-12)
    # rigid translation c: energy error 0, absolute L2 error |c| sqrt(area)
    c = np.array([3e-4, -4e-4])
    e2 = relative_errors(lambda x: beam.displacement(x) + c, beam.strain, beam, C, pts, w)
    assert e2["energy"] == 0.0
    assert np.isclose(e2["l2_abs"], 5e-4 * np.sqrt(beam.L * beam.D), rtol=1e-12)


# --------------------------------------------------------------------------- FE machinery
def test_stiffness_symmetric_and_rigid_modes():
    mesh = structured_mesh("Q1", [0, 0], [4, 2], (4, 2))
    basis, K = fe_linear_elasticity(mesh, "Q1", 1.0, 0.3, "stress")
    assert abs(K - K.T).max() < 1e-12
    x, y = basis.doflocs
    ix = basis.split_indices()
    for mode in ((1, 0), (0, 1), None):
        r = np.zeros(basis.N)
        if mode is None:       # infinitesimal rotation (-y, x)
            r[ix[0]], r[ix[1]] = -y[ix[0]], x[ix[1]]
        else:
            r[ix[0]], r[ix[1]] = mode
        assert np.abs(K @ r).max() < 1e-12


@pytest.mark.verification
@pytest.mark.parametrize("element", ["P1", "Q1", "P2", "Q2"])
def test_patch_test_2d(element):
    """Linear field on the boundary of a jittered mesh is reproduced exactly,
    at the nodes and at arbitrary points (same evaluation machinery as for SPG)."""
    field_ = LinearField(2, seed=3)
    mesh = jittered_mesh(element, [0, 0], [4, 3], (4, 3), seed=2)
    sol = solve_elasticity_fe(mesh, element, 100.0, 0.3, "stress",
                              dirichlet="boundary", displacement=field_.displacement,
                              exact=field_)
    scale = np.abs(field_.B).max()
    nod = sol.nodal_displacement()
    assert np.abs(nod - field_.displacement(mesh.p.T)).max() < 1e-12 * scale
    x = random_inside([0, 0], [4, 3], 500)
    assert np.abs(sol.displacement(x) - field_.displacement(x)).max() < 1e-12 * scale
    assert np.abs(sol.strain(x) - field_.strain(x)).max() < 1e-12 * scale
    pts, w = background_quadrature([0, 0], [4, 3], (8, 6), 3)
    err = relative_errors(sol.displacement, sol.strain, field_, sol.C, pts, w)
    assert err["l2"] < 1e-12 and err["energy"] < 1e-11


@pytest.mark.verification
@pytest.mark.parametrize("element", ["P1", "Q1"])
def test_patch_test_3d(element):
    field_ = LinearField(3, seed=4)
    mesh = jittered_mesh(element, [0, 0, 0], [2, 2, 2], (2, 2, 2), amount=0.2, seed=5)
    sol = solve_elasticity_fe(mesh, element, 100.0, 0.25, None, dirichlet="boundary",
                              displacement=field_.displacement, exact=field_)
    scale = np.abs(field_.B).max()
    x = random_inside([0, 0, 0], [2, 2, 2], 300)
    assert np.abs(sol.displacement(x) - field_.displacement(x)).max() < 1e-12 * scale
    assert np.abs(sol.strain(x) - field_.strain(x)).max() < 1e-11 * scale


@pytest.mark.parametrize("element", ["P1", "P2", "Q1", "Q2"])
def test_point_evaluation_matches_dofs_and_skfem(beam, element):
    sol = solve_cantilever_fe(beam, element, 3.0)
    b = sol.basis
    # at the vertices: the nodal values
    assert np.allclose(sol.displacement(sol.mesh.p.T), sol.nodal_displacement(),
                       rtol=0, atol=1e-14)
    # at every DOF location: the DOF value of that component (P2 / Q2 midpoints too)
    comp = np.empty(b.N, dtype=int)
    for c, ix in enumerate(b.split_indices()):
        comp[ix] = c
    ud = sol.displacement(b.doflocs.T)
    assert np.allclose(ud[np.arange(b.N), comp], sol.u, rtol=0, atol=1e-14)
    # at arbitrary points: scikit-fem's own probes
    x = random_inside(beam.lower, beam.upper, 300, seed=7)
    ref = b.interpolator(sol.u)(x.T).T
    assert np.allclose(sol.displacement(x), ref, rtol=0, atol=1e-14)
    # gradients at element quadrature points: scikit-fem's interpolate
    gb = skfem.Basis(sol.mesh, b.elem, intorder=3)
    xq = np.asarray(gb.global_coordinates()).reshape(2, -1).T
    g_ref = gb.interpolate(sol.u).grad.reshape(2, 2, -1).transpose(2, 0, 1)
    e_ref = 0.5 * (g_ref + g_ref.transpose(0, 2, 1))
    assert np.allclose(sol.strain(xq), e_ref, rtol=0, atol=1e-12 * np.abs(e_ref).max())


def test_boundary_data_imposed(beam):
    sol = solve_cantilever_fe(beam, "P2", 3.0)
    b = sol.basis
    d0 = b.get_dofs(lambda x: np.isclose(x[0], 0.0)).all()
    comp = np.empty(b.N, dtype=int)
    for c, ix in enumerate(b.split_indices()):
        comp[ix] = c
    exact = beam.displacement(b.doflocs[:, d0].T)[np.arange(d0.size), comp[d0]]
    assert d0.size == 2 * (2 * 4 + 1)          # vertices and edge midpoints
    assert np.allclose(sol.u[d0], exact, rtol=0, atol=1e-16)
    # on the edge: exact at the DOF points (u_x is cubic in y there, so only
    # interpolated); u_y(0, y) = 3 nu P L y^2 / (6 E I) is quadratic, so exact
    y = np.linspace(-beam.D / 2, beam.D / 2, 9)
    edge = np.stack([np.zeros_like(y), y], axis=1)
    assert np.allclose(sol.displacement(edge), beam.displacement(edge), rtol=0, atol=1e-16)
    y = np.random.default_rng(0).uniform(-beam.D / 2, beam.D / 2, 50)
    edge = np.stack([np.zeros_like(y), y], axis=1)
    assert np.allclose(sol.displacement(edge)[:, 1], beam.displacement(edge)[:, 1],
                       rtol=0, atol=1e-16)


def test_fe_interface_attributes(beam):
    sol = solve_cantilever_fe(beam, "Q1", 1.5)
    assert isinstance(sol, FESolution)
    assert sol.nnodes == 33 * 9 and sol.ndofs == 2 * 33 * 9
    assert sol.h == 1.5 and sol.element == "Q1" and sol.mesh.t.shape[1] == 32 * 8
    assert set(sol.timings) == {"setup", "assembly", "solve"}
    assert np.allclose(sol.C, voigt_elasticity(beam.E, beam.nu, "stress"))
    with pytest.raises(ValueError):
        solve_cantilever_fe(beam, "Q1", 1.7)


# --------------------------------------------------------------------------- baseline
@pytest.mark.long
@pytest.mark.verification
@pytest.mark.parametrize("element,h,l2,energy,tip", BASELINE,
                         ids=[f"{e}-h{h}" for e, h, *_ in BASELINE])
def test_fe_baseline_reproduced(beam, quad, element, h, l2, energy, tip):
    sol = solve_cantilever_fe(beam, element, h)
    err = sol.errors(*quad)
    assert err["l2"] == pytest.approx(l2, rel=0.02)
    assert err["energy"] == pytest.approx(energy, rel=0.02)
    assert sol.tip_deflection == pytest.approx(tip, rel=1e-4)
    # exact integration with the elements' own Gauss rule: the table to 0.1 %
    # (the background rule is within 0.2 %; it is slightly off for triangles,
    # whose strain jumps across the diagonal inside background cells)
    exq = sol.errors_element_quadrature(8)
    assert exq["l2"] == pytest.approx(l2, rel=1e-3)
    assert exq["energy"] == pytest.approx(energy, rel=1e-3)
    assert err["energy"] == pytest.approx(exq["energy"], rel=2e-3)


def test_fe_solve_is_fast(beam):
    t0 = time.perf_counter()
    sol = solve_cantilever_fe(beam, "Q1", 0.375)
    wall = time.perf_counter() - t0
    assert sol.ndofs == 2 * 129 * 33
    assert sum(sol.timings.values()) < 5.0 and wall < 5.0


def test_plane_strain_fe_tip(beam):
    ps = TimoshenkoBeam(plane="strain")
    sol = solve_cantilever_fe(ps, "P2", 1.5)
    assert sol.tip_deflection == pytest.approx(0.008138, rel=2e-4)
    assert np.allclose(sol.C, voigt_elasticity(ps.E, ps.nu, "strain"))


# --------------------------------------------------------------------------- 3D slab
@pytest.fixture(scope="module")
def slab():
    return TimoshenkoSlab(TimoshenkoBeam(), W=3.0)


@pytest.mark.verification
@pytest.mark.parametrize("element", ["Q1", "P1"])
def test_slab_error_decreases(slab, element):
    pts, w = cantilever_quadrature(slab, h_min=1.5, refine=2, order=3)
    errs = []
    for h in (3.0, 1.5):
        sol = solve_slab_fe(slab, element, h)
        assert sol.dim == 3 and sol.C.shape == (6, 6)
        errs.append(sol.errors(pts, w))
    l2 = [e["l2"] for e in errs]
    en = [e["energy"] for e in errs]
    assert l2[1] < l2[0] / 3.0            # second order in L2
    assert en[1] < en[0] / 1.7            # first order in energy
    assert sol.tip_deflection == pytest.approx(slab.tip_deflection, rel=0.1)


def test_slab_q1_equals_2d_plane_strain(slab):
    """z-independent trilinear hexahedra with rollers reproduce 2D plane-strain Q1."""
    sol3 = solve_slab_fe(slab, "Q1", 1.5)
    sol2 = solve_cantilever_fe(TimoshenkoBeam(plane="strain"), "Q1", 1.5)
    x2 = random_inside([0, -6], [48, 6], 200, seed=9)
    x3 = np.column_stack([x2, np.random.default_rng(1).uniform(0, slab.W, 200)])
    u3 = sol3.displacement(x3)
    assert np.abs(u3[:, 2]).max() < 1e-12 * np.abs(u3).max()
    assert np.allclose(u3[:, :2], sol2.displacement(x2), rtol=0, atol=1e-11 * np.abs(u3).max())
    e3 = sol3.strain(x3)
    assert np.allclose(e3[:, :2, :2], sol2.strain(x2), rtol=0, atol=1e-9 * np.abs(e3).max())


def test_slab_q2_accurate(slab):
    sol = solve_slab_fe(slab, "Q2", 3.0)
    pts, w = cantilever_quadrature(slab, h_min=3.0, refine=2, order=4)
    err = sol.errors(pts, w)
    exq = sol.errors_element_quadrature(8)
    assert err["l2"] < 5e-5 and err["energy"] < 1e-2
    assert err["l2"] == pytest.approx(exq["l2"], rel=1e-3)
    assert err["energy"] == pytest.approx(exq["energy"], rel=1e-3)
    assert sol.tip_deflection == pytest.approx(slab.tip_deflection, rel=1e-4)


# --------------------------------------------------------------------------- slow studies
@pytest.mark.slow
@pytest.mark.verification
@pytest.mark.parametrize("element,rl2,ren", [("Q1", 2.0, 1.0), ("P1", 2.0, 1.0),
                                            ("P2", 3.0, 2.0)])
def test_cantilever_convergence_rates(beam, quad, element, rl2, ren):
    hs = (1.5, 0.75, 0.375)
    errs = [solve_cantilever_fe(beam, element, h).errors(*quad) for h in hs]
    for key, rate in (("l2", rl2), ("energy", ren)):
        e = np.array([x[key] for x in errs])
        rates = np.log2(e[:-1] / e[1:])
        assert rates[-1] == pytest.approx(rate, abs=0.2), (key, rates)


@pytest.mark.slow
@pytest.mark.verification
@pytest.mark.parametrize("element,h", [("Q1", 0.75), ("P2", 1.5), ("Q2", 1.5)])
def test_slab_fine(slab, element, h):
    sol = solve_slab_fe(slab, element, h)
    exq = sol.errors_element_quadrature(6)
    assert sol.tip_deflection == pytest.approx(slab.tip_deflection, rel=5e-3)
    assert exq["energy"] < 0.05
