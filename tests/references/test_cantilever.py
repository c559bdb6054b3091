"""Checks of the analytic Timoshenko cantilever / slab and of the material matrices.

Reference numbers of docs/method.md section 10 (standard data set of Belytschko, Lu & Gu 1994,
L = 48, D = 12, E = 3e7, nu = 0.3, P = 1000): tip deflection 0.0089000
(plane strain 0.008138), strain energy 4.474667, energy norm 2.99154 =
sqrt(2 U).
"""

import numpy as np
import pytest

from references.cantilever import TimoshenkoBeam, TimoshenkoSlab, tensor_to_voigt
from references.errors import background_quadrature
from references.materials import (effective_plane_strain_constants,
                                  plane_stress_lame, voigt_elasticity)

PLANES = ["stress", "strain"]


def random_points(obj, n=200, seed=0, margin=0.05):
    """Points strictly inside the box of ``obj`` (shape (n, d))."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(obj.lower), np.asarray(obj.upper)
    span = hi - lo
    return lo + margin * span + (1 - 2 * margin) * span * rng.random((n, lo.size))


def fd_gradient(f, x, step):
    """Central-difference gradient of a vector field f: (n, d) -> (n, m); (n, m, d)."""
    d = x.shape[1]
    cols = []
    for j in range(d):
        e = np.zeros(d)
        e[j] = step
        cols.append((f(x + e) - f(x - e)) / (2 * step))
    return np.stack(cols, axis=-1)


# --------------------------------------------------------------------------- materials
def test_voigt_plane_stress_is_inverse_compliance():
    E, nu = 3.0e7, 0.3
    S = np.array([[1, -nu, 0], [-nu, 1, 0], [0, 0, 2 * (1 + nu)]]) / E
    assert np.allclose(voigt_elasticity(E, nu, "stress") @ S, np.eye(3), atol=1e-12)


def test_voigt_plane_matrices_from_3d():
    E, nu = 210e3, 0.28
    C3 = voigt_elasticity(E, nu, None, dim=3)
    ip = [0, 1, 5]                      # xx, yy, xy in the 3D ordering
    # plane strain: eps_zz = 0 -> sub-matrix of the 3D law
    assert np.allclose(voigt_elasticity(E, nu, "strain"), C3[np.ix_(ip, ip)])
    # plane stress: sigma_zz = 0 -> static condensation of eps_zz
    Cps = C3[np.ix_(ip, ip)] - np.outer(C3[ip, 2], C3[2, ip]) / C3[2, 2]
    assert np.allclose(voigt_elasticity(E, nu, "stress"), Cps)
    lam_s, mu = plane_stress_lame(E, nu)
    assert np.isclose(lam_s, E * nu / (1 - nu ** 2))
    # 3D law with engineering shear: sigma_xy = mu * gamma_xy
    assert np.isclose(C3[5, 5], E / (2 * (1 + nu)))


def test_voigt_rejects_bad_input():
    with pytest.raises(ValueError):
        voigt_elasticity(1.0, 0.3, "membrane")
    with pytest.raises(ValueError):
        voigt_elasticity(1.0, 0.5, "stress")
    with pytest.raises(ValueError):
        TimoshenkoBeam(plane="axisymmetric")


# --------------------------------------------------------------------------- 2D beam
@pytest.mark.parametrize("plane", PLANES)
def test_strain_is_derivative_of_displacement(plane):
    beam = TimoshenkoBeam(plane=plane)
    x = random_points(beam)
    G = fd_gradient(beam.displacement, x, 1e-3)    # cubic field: FD error ~ h^2 u'''
    eps_fd = 0.5 * (G + np.swapaxes(G, 1, 2))
    eps = beam.strain(x)
    scale = np.abs(eps).max()
    assert np.abs(eps_fd - eps).max() < 1e-7 * scale
    assert np.allclose(eps, np.swapaxes(eps, 1, 2))


@pytest.mark.parametrize("plane", PLANES)
def test_hooke_law_sign_convention(plane):
    """eps from differentiating u equals C^-1 sigma (the sign check of the brief)."""
    beam = TimoshenkoBeam(plane=plane)
    x = random_points(beam, seed=1)
    C = beam.elasticity()
    sig_from_eps = tensor_to_voigt(beam.strain(x)) @ C.T
    sig = tensor_to_voigt(beam.stress(x), engineering=False)
    assert np.abs(sig_from_eps - sig).max() < 1e-10 * np.abs(sig).max()


def test_load_direction_and_bending_sign():
    beam = TimoshenkoBeam()
    assert beam.tip_deflection > 0            # P in +y lifts the free end
    s_top = beam.stress(np.array([[1.0, beam.D / 2]]))[0]
    s_bot = beam.stress(np.array([[1.0, -beam.D / 2]]))[0]
    assert s_top[0, 0] < 0 < s_bot[0, 0]      # hogging near the support
    flipped = TimoshenkoBeam(P=-1000.0)
    assert np.isclose(flipped.tip_deflection, -beam.tip_deflection)


@pytest.mark.parametrize("plane", PLANES)
def test_equilibrium(plane):
    beam = TimoshenkoBeam(plane=plane)
    x = random_points(beam, seed=2)
    G = fd_gradient(beam.stress, x, 1e-3)          # (n, 2, 2, 2): d sigma_ij / d x_k
    div = np.einsum("nijj->ni", G)
    assert np.abs(div).max() < 1e-8 * beam.P / beam.D ** 2


def test_end_resultants_and_free_edges():
    beam = TimoshenkoBeam()
    xi, wi = np.polynomial.legendre.leggauss(6)
    y = 0.5 * beam.D * xi
    w = 0.5 * beam.D * wi
    end = np.stack([np.full_like(y, beam.L), y], axis=1)
    t = beam.traction(end, np.array([1.0, 0.0]))
    assert np.allclose(w @ t, [0.0, beam.P], atol=1e-9 * beam.P)
    assert abs(w @ (y * t[:, 0])) < 1e-9 * beam.P * beam.D   # no end moment
    # support reaction: force -P and moment -P L on x = 0 (outward normal -x)
    sup = np.stack([np.zeros_like(y), y], axis=1)
    r = beam.traction(sup, np.array([-1.0, 0.0]))
    assert np.allclose(w @ r, [0.0, -beam.P], atol=1e-9 * beam.P)
    assert np.isclose(w @ (-y * r[:, 0]), -beam.P * beam.L)
    # top and bottom edges are traction free
    xs = np.linspace(0, beam.L, 7)
    for sgn in (1, -1):
        pts = np.stack([xs, np.full_like(xs, sgn * beam.D / 2)], axis=1)
        assert np.abs(beam.traction(pts, np.array([0.0, sgn]))).max() < 1e-9


@pytest.mark.parametrize("plane", PLANES)
def test_fixed_end_displacement_is_not_clamped(plane):
    beam = TimoshenkoBeam(plane=plane)
    E, nu = (beam.E, beam.nu) if plane == "stress" else \
        effective_plane_strain_constants(beam.E, beam.nu)
    I = beam.D ** 3 / 12
    y = np.linspace(-beam.D / 2, beam.D / 2, 9)
    u = beam.displacement(np.stack([np.zeros_like(y), y], axis=1))
    ux = -beam.P * y * (2 + nu) * (y ** 2 - beam.D ** 2 / 4) / (6 * E * I)
    uy = beam.P * 3 * nu * y ** 2 * beam.L / (6 * E * I)
    assert np.allclose(u[:, 0], ux, rtol=1e-13, atol=1e-20)
    assert np.allclose(u[:, 1], uy, rtol=1e-13, atol=1e-20)
    assert np.abs(u).max() > 1e-3 * beam.tip_deflection   # genuinely non-zero
    # the centre of the support does not move
    assert np.allclose(beam.displacement(np.array([[0.0, 0.0]])), 0.0)


def test_reference_numbers():
    beam = TimoshenkoBeam()
    assert round(beam.tip_deflection, 7) == 0.0089000
    assert round(TimoshenkoBeam(plane="strain").tip_deflection, 6) == 0.008138
    assert round(beam.strain_energy, 6) == 4.474667
    assert round(beam.energy_norm, 5) == 2.99154
    assert np.isclose(beam.energy_norm, np.sqrt(2 * beam.strain_energy))


@pytest.mark.parametrize("plane", PLANES)
def test_energies_by_quadrature(plane):
    """Closed-form energies agree with Gauss quadrature of the fields (exact for
    these polynomials) - 1/2 int sigma:eps and int eps:C:eps."""
    beam = TimoshenkoBeam(plane=plane)
    pts, w = background_quadrature(beam.lower, beam.upper, (4, 2), order=4)
    U = w @ beam.energy_density(pts)
    U_se = 0.5 * w @ np.einsum("pij,pij->p", beam.stress(pts), beam.strain(pts))
    e = tensor_to_voigt(beam.strain(pts))
    en2 = w @ np.einsum("pi,ij,pj->p", e, beam.elasticity(), e)
    assert np.isclose(U, beam.strain_energy, rtol=1e-12)
    assert np.isclose(U_se, beam.strain_energy, rtol=1e-12)
    assert np.isclose(np.sqrt(en2), beam.energy_norm, rtol=1e-12)


# --------------------------------------------------------------------------- 3D slab
@pytest.fixture(scope="module")
def slab():
    return TimoshenkoSlab(TimoshenkoBeam(), W=3.0)


def test_slab_strain_hooke_equilibrium(slab):
    x = random_points(slab, seed=3)
    u = slab.displacement(x)
    assert u.shape == (x.shape[0], 3) and np.all(u[:, 2] == 0)
    G = fd_gradient(slab.displacement, x, 1e-3)
    eps_fd = 0.5 * (G + np.swapaxes(G, 1, 2))
    eps = slab.strain(x)
    assert np.abs(eps_fd - eps).max() < 1e-7 * np.abs(eps).max()
    sig = slab.stress(x)
    assert np.allclose(sig[:, 2, 2], slab.beam.nu * (sig[:, 0, 0] + sig[:, 1, 1]))
    sig_from_eps = tensor_to_voigt(eps) @ slab.elasticity().T
    assert np.abs(sig_from_eps - tensor_to_voigt(sig, engineering=False)).max() \
        < 1e-10 * np.abs(sig).max()
    div = np.einsum("nijj->ni", fd_gradient(slab.stress, x, 1e-3))
    assert np.abs(div).max() < 1e-8 * slab.beam.P / slab.beam.D ** 2
    # in-plane fields are those of the plane-strain beam
    ps = TimoshenkoBeam(plane="strain")
    assert np.allclose(u[:, :2], ps.displacement(x[:, :2]), rtol=1e-14, atol=0)


def test_slab_boundary_tractions(slab):
    n = 50
    # z faces: only a normal traction (rollers with u_z = 0 are consistent)
    for zf, nz in ((0.0, -1.0), (slab.W, 1.0)):
        x = random_points(slab, n, seed=5)
        x[:, 2] = zf
        t = slab.traction(x, np.array([0.0, 0.0, nz]))
        assert np.abs(t[:, :2]).max() < 1e-12
    # y faces: traction free
    for yf in (-1, 1):
        x = random_points(slab, n, seed=6)
        x[:, 1] = yf * slab.beam.D / 2
        assert np.abs(slab.traction(x, np.array([0.0, yf, 0.0]))).max() < 1e-9
    # end face: resultant (0, P W, 0)
    pts2, w2 = background_quadrature([-slab.beam.D / 2, 0.0], [slab.beam.D / 2, slab.W],
                                     (2, 1), order=4)
    x = np.column_stack([np.full(w2.size, slab.beam.L), pts2])
    t = slab.traction(x, np.array([1.0, 0.0, 0.0]))
    assert np.allclose(w2 @ t, [0.0, slab.beam.P * slab.W, 0.0], atol=1e-9 * slab.beam.P)


def test_slab_reference_numbers(slab):
    assert round(slab.tip_deflection, 6) == 0.008138
    pts, w = background_quadrature(slab.lower, slab.upper, (4, 2, 1), order=4)
    assert np.isclose(w @ slab.energy_density(pts), slab.strain_energy, rtol=1e-12)
    assert np.isclose(slab.strain_energy,
                      slab.W * TimoshenkoBeam(plane="strain").strain_energy)
    assert np.isclose(slab.energy_norm, np.sqrt(2 * slab.strain_energy))
