"""Unit tests of the statics core: stiffness structure, null spaces, patch tests, errors.

Every expected value is a mathematical fact of the discretization:
* rigid-body motions are reproduced exactly by linearly consistent shape functions, so they
  lie in the null space of K and a free body has exactly 3 (2D) / 6 (3D) zero eigenvalues;
* on a periodic lattice the nodal derivative operator is antisymmetric, so DNI has the
  saw-tooth/checkerboard null space (2^d parity classes x d components) and MNSP removes
  all but the d translations (docs/method.md section 4);
* the linear patch test passes to round-off wherever the nodal integration satisfies the
  linear integration constraint: uniform tensor grids, and any particle set with VCI.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import spg
from spg.statics.boundary import rigid_modes


def material(d, nu=0.3):
    return spg.LinearElastic(1.0, nu, plane="stress" if d == 2 else None)


def grid(d, n, jitter=0.0, cell=None, seed=0):
    cell = cell or ("quad" if d == 2 else "hex")
    return spg.ParticleCloud.grid((0.0,) * d, (1.0,) * d, (n,) * d, jitter=jitter, seed=seed, cell=cell)


def on_boundary(cloud):
    mask = np.zeros(cloud.n, dtype=bool)
    mask[cloud.boundary_particles] = True
    return lambda X: mask


def linear_field(d, seed=7):
    rng = np.random.default_rng(seed)
    B = rng.standard_normal((d, d)) * 0.1  # general, non-symmetric
    a = rng.standard_normal(d) * 0.01
    return (lambda X: X @ B.T + a), B


def count_zero(ev, rel=1e-10):
    ev = np.abs(ev)
    return int(np.sum(ev < rel * ev.max()))


@pytest.mark.parametrize("d,n", [(2, 6), (3, 3)])
@pytest.mark.parametrize("integration", ["dni", "spg"])
def test_free_body_null_space(d, n, integration):
    cloud = grid(d, n, jitter=0.25)
    model = spg.LinearModel(cloud, material(d), integration=integration)
    K = model.stiffness()
    assert K.shape == (d * cloud.n, d * cloud.n)
    Kd = K.toarray()
    assert np.abs(Kd - Kd.T).max() <= 1e-12 * np.abs(Kd).max()  # symmetric without VCI
    R, _ = rigid_modes(cloud.X)
    # rigid modes in the null space (coefficients of a rigid motion are the motion at X_J)
    assert np.abs(Kd @ R).max() <= 1e-10 * np.abs(Kd).max() * np.abs(R).max()
    assert count_zero(np.linalg.eigvalsh(Kd)) == (3 if d == 2 else 6)


def test_internal_forces_sum_to_zero():
    cloud = grid(2, 7, jitter=0.3)
    model = spg.LinearModel(cloud, material(2))
    rng = np.random.default_rng(1)
    f = model.internal_force(rng.standard_normal((cloud.n, 2)))
    assert np.abs(f.sum(axis=0)).max() <= 1e-12 * np.abs(f).max()


@pytest.mark.parametrize("d,n,dni_zeros", [(2, 8, 8), pytest.param(3, 6, 24, marks=[pytest.mark.long, pytest.mark.verification])])
@pytest.mark.parametrize("dilation", [1.5, 2.0])
def test_periodic_lattice_zero_modes(d, n, dni_zeros, dilation):
    cloud = spg.ParticleCloud.grid((0.0,) * d, (1.0,) * d, (n,) * d, periodic=True, cell="quad" if d == 2 else "hex")
    mat = material(d)
    dni = spg.LinearModel(cloud, mat, integration="dni", dilation=dilation).stiffness().toarray()
    mnsp = spg.LinearModel(cloud, mat, integration="spg", dilation=dilation).stiffness().toarray()
    assert count_zero(np.linalg.eigvalsh(dni)) == dni_zeros  # d translations + spurious parity modes
    assert count_zero(np.linalg.eigvalsh(mnsp)) == d  # translations only


@pytest.mark.parametrize("d,n", [(2, 6), (3, 3)])
@pytest.mark.parametrize("integration", ["dni", "spg"])
def test_dirichlet_patch_uniform(d, n, integration):
    cloud = grid(d, n)
    u, B = linear_field(d)
    model = spg.LinearModel(cloud, material(d), integration=integration)
    sol = model.solve(dirichlet=[spg.Dirichlet(on_boundary(cloud), u)])
    scale = np.abs(u(cloud.X)).max()
    assert np.abs(sol.coefficients - u(cloud.X)).max() <= 1e-10 * scale
    pts = np.random.default_rng(2).uniform(0.05, 0.95, (40, d))
    assert np.abs(sol.displacement(pts) - u(pts)).max() <= 1e-10 * scale
    assert np.abs(sol.displacement_gradient(pts) - B).max() <= 1e-9 * np.abs(B).max()


@pytest.mark.parametrize("d,n,cell", [(2, 7, "quad"), (2, 7, "tri"), (3, 3, "hex"), (3, 3, "tet")])
@pytest.mark.parametrize("integration", ["dni", "spg"])
def test_dirichlet_patch_jittered_vci(d, n, cell, integration):
    cloud = grid(d, n, jitter=0.4, cell=cell, seed=3)
    u, B = linear_field(d)
    model = spg.LinearModel(cloud, material(d), integration=integration, vci=True)
    sol = model.solve(dirichlet=[spg.Dirichlet(on_boundary(cloud), u)])
    scale = np.abs(u(cloud.X)).max()
    assert np.abs(sol.coefficients - u(cloud.X)).max() <= 1e-10 * scale
    # the uncorrected scheme fails on the same particles (the integration constraint is violated)
    plain = spg.LinearModel(cloud, material(d), integration=integration, vci=False)
    err = np.abs(plain.solve(dirichlet=[spg.Dirichlet(on_boundary(cloud), u)]).coefficients - u(cloud.X)).max()
    assert err > 1e-6 * scale


def test_vci_stiffness_is_nonsymmetric_and_conserves_rigid_modes():
    cloud = grid(2, 6, jitter=0.3)
    K = spg.LinearModel(cloud, material(2), integration="spg", vci=True).stiffness().toarray()
    assert np.abs(K - K.T).max() > 1e-8 * np.abs(K).max()
    R, _ = rigid_modes(cloud.X)
    assert np.abs(K @ R).max() <= 1e-10 * np.abs(K).max()


def constant_stress(mat, d, B):
    from spg.statics.model import tensor_to_voigt_strain, voigt_to_tensor

    eps = 0.5 * (B + B.T)
    return voigt_to_tensor(tensor_to_voigt_strain(eps[None]) @ mat.elasticity(d).T, d)[0]


def pin_rigid(cloud, u):
    """Dirichlet data u on d(d+1)/2 DOFs of three hull particles that remove the rigid modes."""
    X = cloud.X
    d = cloud.dim
    b = cloud.boundary_particles
    i0 = b[np.argmin(X[b, 0])]
    i1 = b[np.argmax(X[b, 0])]
    sel = lambda i: (lambda Y: np.arange(len(Y)) == i)
    bcs = [spg.Dirichlet(sel(i0), u), spg.Dirichlet(sel(i1), u, components=list(range(1, d)))]
    if d == 3:
        i2 = b[np.argmax(X[b, 1])]
        bcs.append(spg.Dirichlet(sel(i2), u, components=[2]))
    return bcs


@pytest.mark.parametrize("d,n,jitter", [(2, 6, 0.0), (2, 6, 0.4), (3, 3, 0.0), (3, 3, 0.3)])
def test_traction_patch_vci(d, n, jitter):
    """Constant stress: traction sigma n on every facet, rigid modes pinned at d(d+1)/2 DOFs.

    Nodal integration of boundary particles violates the integration constraint even on a
    uniform grid (nodal points sit at the dual-cell centroids), so the traction version needs
    VCI; with it the exact linear solution solves the discrete equations.
    """
    cloud = grid(d, n, jitter=jitter, seed=4)
    mat = material(d)
    u, B = linear_field(d)
    sigma = constant_stress(mat, d, B)
    load = [spg.Traction(lambda x: np.ones(len(x), bool), lambda x, nrm: nrm @ sigma.T)]
    scale = np.abs(u(cloud.X)).max()
    sol = spg.LinearModel(cloud, mat, integration="spg", vci=True).solve(dirichlet=pin_rigid(cloud, u), traction=load)
    assert np.abs(sol.coefficients - u(cloud.X)).max() <= 1e-10 * scale


def test_curved_boundary_patch_2d():
    """Curved boundaries in 2D: a disk (convex: GMF imposes Dirichlet data directly) and a graded
    quarter annulus (concave inner arc) under the constant-stress traction load, both with VCI."""
    import skfem
    from references.cylinder import annulus_mesh

    mat = material(2)
    u, B = linear_field(2)
    disk = spg.ParticleCloud.from_mesh(skfem.MeshTri.init_circle(3))
    sol = spg.LinearModel(disk, mat, integration="spg", vci=True).solve(dirichlet=[spg.Dirichlet(on_boundary(disk), u)])
    assert np.abs(sol.coefficients - u(disk.X)).max() <= 1e-10 * np.abs(u(disk.X)).max()

    ring = spg.ParticleCloud.from_mesh(annulus_mesh(6, 8, grading=2.0))
    sigma = constant_stress(mat, 2, B)
    load = [spg.Traction(lambda x: np.ones(len(x), bool), lambda x, n: n @ sigma.T)]
    sol = spg.LinearModel(ring, mat, integration="spg", vci=True).solve(dirichlet=pin_rigid(ring, u), traction=load)
    assert np.abs(sol.coefficients - u(ring.X)).max() <= 1e-10 * np.abs(u(ring.X)).max()


def test_curved_boundary_vci_patch_3d():
    """Tetrahedral ball (convex polyhedral hull): facet GMF evaluation and VCI pass the patch test."""
    import skfem

    cloud = spg.ParticleCloud.from_mesh(skfem.MeshTet.init_ball(nrefs=1))
    u, _ = linear_field(3)
    model = spg.LinearModel(cloud, material(3), integration="spg", vci=True, dilation=1.6)
    sol = model.solve(dirichlet=[spg.Dirichlet(on_boundary(cloud), u)])
    assert np.all(np.isfinite(model.facet_shape_functions.values))
    assert np.abs(sol.coefficients - u(cloud.X)).max() <= 1e-10 * np.abs(u(cloud.X)).max()


def test_no_nan_at_hull_particles_3d():
    cloud = grid(3, 4)
    model = spg.LinearModel(cloud, material(3))
    sf = model.shape_functions
    assert np.all(np.isfinite(sf.values)) and np.all(np.isfinite(sf.gradients))
    assert np.isfinite(model.stiffness().data).all()


def test_solution_evaluates_on_boundary_points():
    cloud = grid(2, 6)
    u, B = linear_field(2)
    sol = spg.LinearModel(cloud, material(2)).solve(dirichlet=[spg.Dirichlet(on_boundary(cloud), u)])
    pts = np.array([[1.0, 0.37], [0.41, 0.0], [0.0, 0.5]])
    assert np.abs(sol.displacement(pts) - u(pts)).max() < 1e-12
    s = sol.stress(np.array([[0.5, 0.5]]))
    assert s.shape == (1, 2, 2)


def test_amg_solver_matches_direct():
    cloud = grid(2, 12, jitter=0.2)
    model = spg.LinearModel(cloud, material(2))
    fixed = spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0)
    load = spg.Traction(lambda x: np.isclose(x[:, 0], 1.0), (0.0, 1e-2))
    a = model.solve(dirichlet=[fixed], traction=[load], solver="direct").coefficients
    b = model.solve(dirichlet=[fixed], traction=[load], solver="amg", tol=1e-12).coefficients
    assert np.abs(a - b).max() <= 1e-8 * np.abs(a).max()


def test_lumped_mass():
    cloud = grid(2, 4)
    m = spg.LinearModel(cloud, material(2)).lumped_mass(2.0)
    assert m.shape == (2 * cloud.n,)
    assert np.isclose(m.sum(), 2 * 2.0 * 1.0)


def test_deviatoric_stabilization_does_not_lock():
    """Thick cylinder at nu = 0.4999: the deviatoric stabilisation stays close to the exact radial
    displacement where the full-C stabilisation stiffens (measured earlier on an 11 x 21 particle cylinder: 1.6 % vs 15 %)."""
    from references.cylinder import ThickCylinder, annulus_mesh

    exact = ThickCylinder(nu=0.4999)
    cloud = spg.ParticleCloud.from_mesh(annulus_mesh(10, 20))
    mat = spg.LinearElastic(1.0, 0.4999, plane="strain")
    bcs = [spg.Dirichlet(lambda X: X[:, 1] == 0.0, 0.0, components=[1]),
           spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0, components=[0])]
    inner = spg.Traction(lambda x: np.hypot(x[:, 0], x[:, 1]) < 1.0 + 1e-6, exact.traction)
    pts = np.array([[1.5 * np.cos(t), 1.5 * np.sin(t)] for t in np.linspace(0.2, 1.3, 5)])
    ur = exact.radial_displacement(1.5)
    errs = {}
    for stab in ["full", "deviatoric"]:
        sol = spg.LinearModel(cloud, mat, stabilization=stab).solve(dirichlet=bcs, traction=[inner])
        u = sol.displacement(pts)
        errs[stab] = np.abs(np.hypot(u[:, 0], u[:, 1]) - ur).max() / ur
    assert errs["deviatoric"] < 0.05
    assert errs["full"] > 2 * errs["deviatoric"]


# -- input validation -----------------------------------------------------------------------------

def test_errors():
    cloud = grid(2, 4)
    mat = material(2)
    with pytest.raises(ValueError, match="dilation"):
        spg.LinearModel(cloud, mat, dilation=0.9)
    with pytest.raises(ValueError, match="Poisson"):
        spg.LinearElastic(1.0, 0.5, plane="strain")
    with pytest.raises(ValueError, match="Young"):
        spg.LinearElastic(-1.0, 0.3, plane="strain")
    with pytest.raises(ValueError, match="plane"):
        spg.LinearModel(cloud, spg.LinearElastic(1.0, 0.3))
    with pytest.raises(ValueError, match="integration"):
        spg.LinearModel(cloud, mat, integration="nodal")
    rk = spg.LinearModel(cloud, mat, approximation="rk", essential="strong")
    with pytest.raises(ValueError, match="does not interpolate"):
        rk.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0, 0.0)])
    model = spg.LinearModel(cloud, mat)
    with pytest.raises(ValueError, match="interior"):
        model.solve(dirichlet=[spg.Dirichlet(lambda X: np.abs(X[:, 0] - 0.5) < 1e-9, 0.0)])
    with pytest.raises(ValueError, match="selects no particle"):
        model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] > 5, 0.0)])
    with pytest.raises(ValueError, match="selects no boundary facet"):
        model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0, 0.0)],
                    traction=[spg.Traction(lambda x: x[:, 0] > 5, (1.0, 0.0))])
    with pytest.raises(ValueError, match="rotation"):
        # one fixed particle leaves the rotation free
        model.solve(dirichlet=[spg.Dirichlet(lambda X: np.all(X == 0, axis=1), 0.0)])
    with pytest.raises(ValueError, match="translation x"):
        model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0, 0.0, components=[1])])
    with pytest.raises(ValueError, match="boolean"):
        model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0], 0.0)])
    with pytest.raises(ValueError, match="translation"):
        model.solve(traction=[spg.Traction(lambda x: x[:, 0] == 1, (1.0, 0.0))])


def test_too_few_neighbours_is_an_error():
    cloud = grid(2, 4)
    model = spg.LinearModel(cloud, material(2), approximation="rk", dilation=1.0)
    with pytest.raises(spg.ShapeFunctionError, match="neighbours"):
        model.stiffness()


def test_deterministic():
    cloud = grid(2, 6, jitter=0.3, seed=5)
    a = spg.LinearModel(cloud, material(2)).stiffness()
    b = spg.LinearModel(spg.ParticleCloud.grid((0, 0), (1, 1), (6, 6), jitter=0.3, seed=5), material(2)).stiffness()
    assert (a != b).nnz == 0
