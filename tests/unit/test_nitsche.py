"""spg.statics.nitsche: Dirichlet data where the approximation does not interpolate (Nitsche's method)."""
import numpy as np
import pytest

import spg
from spg.statics import nitsche
from spg.statics.boundary import dirichlet_table
from references.cylinder import annulus_mesh

pytestmark = pytest.mark.usefixtures("single_thread")


def _affine(d, seed=0):
    rng = np.random.default_rng(seed)
    a, B = rng.standard_normal(d) * 1e-3, rng.standard_normal((d, d)) * 1e-3
    return lambda X: a + X @ B.T


def _boundary_mask(cloud):
    m = np.zeros(cloud.n, dtype=bool)
    m[cloud.boundary_particles] = True
    return m


@pytest.mark.parametrize("E,nu", [(1.0, 0.3), (210e9, 0.45)])
def test_max_modulus_is_the_largest_eigenvalue_of_the_isotropic_tensor(E, nu):
    # isotropic C: eigenvalues 3 lambda + 2 mu (volumetric) and 2 mu (deviatoric) in 3D;
    # plane strain in-plane: 2 (lambda + mu) and 2 mu
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    assert nitsche.max_modulus(spg.LinearElastic(E, nu).elasticity(3)) == pytest.approx(3 * lam + 2 * mu, rel=1e-12)
    C2 = spg.LinearElastic(E, nu, plane="strain").elasticity(2)
    assert nitsche.max_modulus(C2) == pytest.approx(2 * (lam + mu), rel=1e-12)


def test_convex_body_is_unchanged():
    """On a convex body the GMF functions interpolate on every hull face, so no Nitsche term is
    built and the solution is the coefficient-imposition one, bit for bit."""
    cloud = spg.ParticleCloud.grid((0, 0), (1, 1), (8, 8), jitter=0.3, seed=2)
    u = _affine(2)
    mask = _boundary_mask(cloud)
    table, source = dirichlet_table(cloud, [spg.Dirichlet(mask, u)])
    disc = spg.Discretization(cloud)
    assert nitsche.plan(disc, ~np.isnan(table), source) is None
    mat = spg.LinearElastic(1.0, 0.3, plane="strain")
    kw = dict(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0, 0.0)],
              traction=[spg.Traction(lambda x: np.isclose(x[:, 0], 1), (0.1, 0.02))])
    a = spg.LinearModel(cloud, mat).solve(**kw).coefficients
    b = spg.LinearModel(cloud, mat, essential="strong").solve(**kw).coefficients
    assert np.array_equal(a, b)


def annulus():
    return spg.ParticleCloud.from_mesh(annulus_mesh(6, 9, grading=2.0))


def test_concave_arc_is_found_and_only_it():
    """Quarter annulus, data on every boundary particle: the Nitsche facets are exactly the
    inner (concave) arc; the straight edges and the outer arc keep coefficient imposition."""
    cloud = annulus()
    table, source = dirichlet_table(cloud, [spg.Dirichlet(_boundary_mask(cloud), 0.0)])
    pl = nitsche.plan(spg.Discretization(cloud), ~np.isnan(table), source)
    on_arc = np.isclose(np.hypot(*cloud.X.T), 1.0)
    inner = np.flatnonzero(on_arc[cloud.facets.nodes].all(axis=1))
    assert inner.size == 9  # nt = 9 cells along the arc
    assert np.array_equal(np.sort(pl.facets), np.sort(inner))
    # the particles of the inner arc are imposed weakly except its two end points, which sit on
    # the straight edges (convex hull corners, where GMF is Kronecker)
    weak = _boundary_mask(cloud) & ~pl.strong.reshape(cloud.n, 2).all(axis=1)
    ends = on_arc & ((np.abs(cloud.X[:, 0]) < 1e-12) | (np.abs(cloud.X[:, 1]) < 1e-12))
    assert np.array_equal(weak, on_arc & ~ends)


@pytest.mark.parametrize("integration,vci", [("scni", False), ("spg", True), ("dni", True)])
def test_nitsche_system_is_positive_definite(integration, vci):
    """The penalty alpha = 4 lambda_max(C) A_p / V_p makes the Nitsche form coercive: the
    condensed system of the annulus clamped on every boundary particle is positive definite
    (symmetric part for the Petrov-Galerkin VCI)."""
    cloud = annulus()
    mat = spg.LinearElastic(1.0, 0.45, plane="strain")
    disc = spg.Discretization(cloud, spg.Options(integration=integration, vci=vci))
    K = spg.statics.solution.stiffness(disc, mat)
    table, source = dirichlet_table(cloud, [spg.Dirichlet(_boundary_mask(cloud), 0.0)])
    pl = nitsche.plan(disc, ~np.isnan(table), source)
    KN, _ = nitsche.terms(disc, mat.elasticity(2), pl, np.zeros((pl.count, 2)))
    A = (K + KN).toarray()
    free = ~pl.strong
    S = A[np.ix_(free, free)]
    assert np.linalg.eigvalsh(0.5 * (S + S.T))[0] > 0.0


@pytest.mark.parametrize("integration,vci", [("scni", False), ("spg", True)])
def test_rk_statics_is_solvable_and_passes_the_patch_test(integration, vci):
    """The reproducing kernel interpolates nowhere; with essential='auto' its Dirichlet data is
    imposed by Nitsche's method everywhere, consistently, so the linear patch test passes to
    round-off (a linear field is in the RK space and satisfies every Nitsche term)."""
    cloud = spg.ParticleCloud.grid((0, 0), (1, 1), (8, 8), jitter=0.3, seed=1)
    u = _affine(2, 3)
    model = spg.LinearModel(cloud, spg.LinearElastic(1.0, 0.3, plane="strain"), approximation="rk",
                            integration=integration, vci=vci)
    sol = model.solve(dirichlet=[spg.Dirichlet(_boundary_mask(cloud), u)])
    pts = cloud.X[~_boundary_mask(cloud)] * 0.97 + 0.015
    err = np.abs(sol.displacement(pts) - u(pts)).max() / np.abs(u(cloud.X)).max()
    assert err < 1e-10
    assert model.counts["nitsche_points"] > 0


def test_rk_with_strong_imposition_is_refused():
    cloud = spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4))
    rk = spg.LinearModel(cloud, spg.LinearElastic(1.0, 0.3, plane="strain"), approximation="rk", essential="strong")
    with pytest.raises(ValueError, match="does not interpolate"):
        rk.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0, 0.0)])


def test_essential_option_is_validated():
    with pytest.raises(ValueError, match="essential"):
        spg.Options(essential="weak")


def test_component_data_on_a_concave_face():
    """Only the normal component prescribed on the concave arc (a roller), exact field elsewhere:
    the affine field is still reproduced to round-off, so the projection on the prescribed
    components is consistent."""
    cloud = annulus()
    u = _affine(2, 4)
    X = cloud.X
    ends = (np.abs(X[:, 0]) < 1e-12) | (np.abs(X[:, 1]) < 1e-12)
    inner = np.isclose(np.hypot(*X.T), 1.0) & ~ends  # the arc's end points keep both components
    mask = _boundary_mask(cloud)
    model = spg.LinearModel(cloud, spg.LinearElastic(1.0, 0.3, plane="strain"))
    sol = model.solve(dirichlet=[spg.Dirichlet(mask & ~inner, u), spg.Dirichlet(inner, u, components=[0])],
                      traction=[spg.Traction(lambda x: np.hypot(*x.T) < 1.0 + 1e-9,
                                             lambda x, n: n @ _stress(u, model).T * np.array([0.0, 1.0]))])
    err = np.abs(sol.nodal_displacement - u(X)).max() / np.abs(u(X)).max()
    assert err < 1e-10


def _stress(u, model):
    d = 2
    B = np.array([(u(np.eye(d)[k][None]) - u(np.zeros((1, d))))[0] for k in range(d)]).T
    e = 0.5 * (B + B.T)
    C = model.material.elasticity(d)
    s = C @ np.array([e[0, 0], e[1, 1], 2 * e[0, 1]])
    return np.array([[s[0], s[2]], [s[2], s[1]]])
