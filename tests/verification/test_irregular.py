"""Convergence on irregular particles (verification/irregular.py) and the diagnostics behind it.

Targets and their sources:
* a linearly consistent, stable Galerkin method with a linear basis converges at L2 rate 2 and
  energy rate 1 on non-uniform particles (Chen, Hillman, Rueter 2013, IJNME 95:387); the
  accepted band is L2 >= 1.8, energy >= 0.9 over the three finest levels;
* the finest SPG L2 error is at most 2x that of the first-order FE element on the same nodes;
* conforming smoothing satisfies the linear integration constraint by construction (Chen, Wu,
  Yoon, You 2001, IJNME 50:435): round-off, against O(1e-2) residuals of nodal point rules;
* no volumetric locking: L2 within 3 % at nu = 0.4999 (Q1 on the same mesh: > 15 %).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import spg
from references.cylinder import mesh_quadrature
from references.errors import relative_errors
from verification import irregular

pytestmark = pytest.mark.verification


# ------------------------------------------------------------------ acceptance of the defaults
@pytest.fixture(scope="module")
def rates_2d():
    cases = ("delaunay-s0", "delaunay-s1", "delaunay-s2", "jitter0.3", "cylinder-nu0.3", "cylinder-nu0.4999")
    df = irregular.table(cases=cases, methods=("scni", "fe"), progress=lambda m: None)
    return df, irregular.rates(df)


@pytest.mark.long
@pytest.mark.parametrize("case", ["delaunay-s0", "delaunay-s1", "delaunay-s2", "jitter0.3", "cylinder-nu0.3"])
def test_default_converges_on_irregular_particles(rates_2d, case):
    r = rates_2d[1].set_index(["case", "method"]).loc[(case, "scni")]
    assert r["l2_rate"] >= irregular.ACCEPT["l2_rate"], r.to_dict()
    assert r["energy_rate"] >= irregular.ACCEPT["energy_rate"], r.to_dict()
    assert r["l2_vs_fe"] <= irregular.ACCEPT["l2_vs_fe"], r.to_dict()


@pytest.mark.long
def test_default_does_not_lock(rates_2d):
    df = rates_2d[0]
    sub = df[(df["case"] == "cylinder-nu0.4999")]
    finest = sub[sub["level"] == sub["level"].max()].set_index("method")
    assert finest.loc["scni", "l2"] < 0.03
    # the fully integrated Q1 element on the same mesh locks (the contrast that makes this a test)
    assert finest.loc["fe", "l2"] > 0.1
    r = rates_2d[1].set_index(["case", "method"]).loc[("cylinder-nu0.4999", "scni")]
    assert r["l2_rate"] >= irregular.ACCEPT["l2_rate"]


@pytest.mark.slow
def test_default_converges_on_jittered_tetrahedra():
    df = irregular.table(cases=("slab-tet",), methods=("scni", "fe"), progress=lambda m: None)
    r = irregular.rates(df).set_index("method").loc["scni"]
    assert r["l2_rate"] >= irregular.ACCEPT["l2_rate"] and r["energy_rate"] >= irregular.ACCEPT["energy_rate"]
    assert r["l2_vs_fe"] <= irregular.ACCEPT["l2_vs_fe"]


# ---------------------------------------------------------------------------------- diagnostics
def _square_mesh(n: int, seed: int):
    """Delaunay triangulation of an n x n lattice of the unit square, interior nodes jittered 0.3 h."""
    from scipy.spatial import Delaunay

    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    X = np.stack([x.ravel(), y.ravel()], axis=1)
    inner = np.all((X > 1e-12) & (X < 1 - 1e-12), axis=1)
    X[inner] += np.random.default_rng(seed).uniform(-0.3 / n, 0.3 / n, size=(int(inner.sum()), 2))
    return X, Delaunay(X).simplices


class _Quadratic:
    """u = (x^2 + x y, y^2 - 2 x y) / 2 with its strain; plane strain, E = 1."""

    def __init__(self, nu=0.3):
        self.nu = nu

    def displacement(self, x):
        X, Y = x[:, 0], x[:, 1]
        return 0.5 * np.stack([X ** 2 + X * Y, Y ** 2 - 2 * X * Y], axis=1)

    def strain(self, x):
        X, Y = x[:, 0], x[:, 1]
        G = np.empty((len(x), 2, 2))
        G[:, 0, 0], G[:, 0, 1] = X + 0.5 * Y, 0.5 * X
        G[:, 1, 0], G[:, 1, 1] = -Y, Y - X
        return 0.5 * (G + np.swapaxes(G, 1, 2))

    def body_force(self, mat):
        # b = -div sigma for the constant second gradients of u
        lam, mu = mat.lame_in_plane(2)
        # u_x,xx = 1, u_x,xy = 1/2, u_x,yy = 0 ; u_y,xx = 0, u_y,xy = -1, u_y,yy = 1
        bx = -((lam + 2 * mu) * 1.0 + lam * (-1.0) + mu * (0.0 + (-1.0)))
        by = -(mu * (0.5 + 0.0) + lam * 0.5 + (lam + 2 * mu) * 1.0)
        return lambda x: np.tile([bx, by], (len(x), 1))


def _quadratic_errors(integration: str, n: int, seed: int = 0) -> float:
    X, t = _square_mesh(n, seed)
    cloud = spg.ParticleCloud.from_arrays(X, t, "tri")
    mat = spg.LinearElastic(1.0, 0.3, plane="strain")
    ex = _Quadratic()
    model = spg.LinearModel(cloud, mat, integration=integration)
    on_boundary = np.isin(np.arange(cloud.n), cloud.boundary_particles)
    sol = model.solve(dirichlet=[spg.Dirichlet(lambda X: on_boundary, ex.displacement)],
                      body_force=ex.body_force(mat))
    q = mesh_quadrature(SimpleNamespace(p=X.T, t=t.T), refine=2, order=4)
    return relative_errors(sol.displacement, sol.strain, ex, mat.elasticity(2), *q)["l2"]


@pytest.mark.long
def test_quadratic_field_with_body_force_converges_at_rate_2():
    """A quadratic displacement with its constant body force, exact data on the whole boundary: the
    default must converge at L2 rate >= 1.8 on jittered Delaunay particles (the nodal point rule's
    failure to do so is what this diagnostic shows; recorded, not asserted)."""
    ns = (8, 16, 32)
    h = 1.0 / np.array(ns)
    e = [_quadratic_errors("scni", n) for n in ns]
    rate = np.polyfit(np.log(h), np.log(e), 1)[0]
    assert rate >= 1.8, (e, rate)
    e_gauss = [_quadratic_errors("gauss", n) for n in ns]
    assert np.polyfit(np.log(h), np.log(e_gauss), 1)[0] >= 1.8


def _constraint_residuals(cloud, integration):
    """Per interior particle J: |sum_c w_c grad Psi_J(c)| (the nodal part of the linear integration
    constraint; the boundary integral of Psi_J n vanishes for particles off the hull faces) and
    |sum_s w_s (grad Psi_J(s) - grad Psi_J(anchor))| (the stabilization part), relative to
    V_J / h."""
    disc = spg.Discretization(cloud, spg.Options(integration=integration))
    p = disc.points
    N, d = cloud.n, cloud.dim
    rows = p.rows()
    cons = rows < p.n_consistency
    nodal = np.stack([np.bincount(p.indices[cons], weights=p.weight[rows[cons]] * p.trial[cons, k], minlength=N)
                      for k in range(d)], axis=1)
    interior = np.ones(N, bool)
    interior[cloud.boundary_particles] = False
    far = interior.copy()
    # particles whose support reaches a boundary particle's face are excluded: Psi_J may be non-zero there
    for b in cloud.boundary_particles:
        far &= np.any(np.abs(cloud.X - cloud.X[b]) > 1.6 * disc.support.max(axis=1, keepdims=True), axis=1)
    scale = cloud.volume / cloud.spacing.max(axis=1)
    return np.linalg.norm(nodal, axis=1)[far] / scale[far]


def test_integration_constraint_residual():
    X, t = _square_mesh(12, 1)
    cloud = spg.ParticleCloud.from_arrays(X, t, "tri")
    r_scni = _constraint_residuals(cloud, "scni")
    r_spg = _constraint_residuals(cloud, "spg")
    assert r_scni.size > 10
    assert r_scni.max() < 1e-12
    # nodal point rules violate it on irregular particles by orders of magnitude more (measured O(1e-2))
    assert r_spg.max() > 1e-4


def test_scni_stabilization_points_average_to_the_nodal_gradient():
    """The nodal smoothed gradient is the volume-weighted mean of its sub-cells' (interior sub-cell
    faces cancel), so the stabilization adds no energy for any field whose sub-cell strains are equal."""
    cloud = spg.ParticleCloud.grid((0, 0, 0), (1, 1, 1), (3, 3, 3), cell="tet", jitter=0.3, seed=2)
    p = spg.Discretization(cloud, spg.Options(integration="scni")).points
    N = cloud.n
    for k in range(3):
        G = p.gradient_matrix(k).tocsr()
        w = p.weight
        stab = np.arange(p.n_consistency, p.n_points)
        mean = np.zeros((N, N))
        np.add.at(mean, p.parent[stab], (G[stab].toarray() * w[stab, None]))
        assert np.abs(mean - G[:N].toarray() * w[:N, None]).max() < 1e-13


@pytest.mark.parametrize("cell,shape,jitter", [("tri", (6, 5), 0.3), ("quad", (6, 5), 0.4), ("tet", (3, 3, 2), 0.3),
                                                ("hex", (3, 3, 2), 0.3), ("hex", (3, 2, 2), 0.0)])
def test_scni_linear_patch_and_symmetry(cell, shape, jitter):
    d = len(shape)
    cloud = spg.ParticleCloud.grid((0.0,) * d, (1.0,) * d, shape, cell=cell, jitter=jitter, seed=4)
    mat = spg.LinearElastic(1.0, 0.3, plane="strain" if d == 2 else None)
    A = np.random.default_rng(1).normal(size=(d, d))
    u = lambda X: X @ A.T  # noqa: E731
    model = spg.LinearModel(cloud, mat, integration="scni")
    K = model.stiffness()
    assert abs(K - K.T).max() < 1e-12 * abs(K).max()
    sol = model.solve(dirichlet=[spg.Dirichlet(lambda X: np.isin(np.arange(len(X)), cloud.boundary_particles), u)])
    assert np.abs(sol.coefficients - u(cloud.X)).max() < 1e-10 * np.abs(u(cloud.X)).max()
    # smoothed gradients of a linear field are exact at every point of the seam
    p = model.points
    for k in range(d):
        assert np.abs(p.gradient_matrix(k) @ u(cloud.X) - A[:, k]).max() < 1e-11


@pytest.mark.parametrize("dim", [2, 3])
def test_evaluation_continuous_up_to_the_boundary(dim):
    """Points anywhere in the closed body evaluate (a band of distances 1e-14 h .. 1e-2 h from every
    face of a convex body), and a linear field is reproduced to within the distance to the face
    (points within the hull tolerance take the face's values)."""
    n = 5 if dim == 2 else 3
    cloud = spg.ParticleCloud.grid((0.0,) * dim, (1.0,) * dim, (n,) * dim, jitter=0.2, seed=3,
                                   cell="quad" if dim == 2 else "hex")
    model = spg.LinearModel(cloud, spg.LinearElastic(1.0, 0.3, plane="strain" if dim == 2 else None))
    A = np.random.default_rng(0).normal(size=(dim, dim))
    h = 1.0 / n
    sol = spg.statics.solution.Solution(model, cloud.X @ A.T)
    rng = np.random.default_rng(5)
    for eps in [1e-14, 1e-12, 1e-10, 1e-9, 1e-8, 1e-6, 1e-4, 1e-2]:
        for axis in range(dim):
            for side in (0.0, 1.0):
                pts = rng.uniform(0.1, 0.9, size=(4, dim))
                pts[:, axis] = abs(side - eps * h)
                u = sol.displacement(pts)
                assert np.abs(u - pts @ A.T).max() <= 2 * eps * h * np.abs(A).max() * dim + 1e-12, (eps, axis, side)


@pytest.mark.long
def test_free_square_32_default_has_no_spurious_modes():
    """32 x 32 particles: none of the first 20 non-rigid modes of the default is spurious (Q1 Rayleigh
    quotient over the eigenvalue above modes.SPURIOUS_RATIO), as the issue asks for 16 x 16 and 32 x 32
    (16 x 16: tests/test_verification_modes.py)."""
    from verification import modes

    r = modes.free_body_spectrum(2, 32, modes.DEFAULT_SPG, use_cache=False)
    assert int(np.sum(np.asarray(r["spurious_index"]) > modes.SPURIOUS_RATIO)) == 0
