"""Unit tests of the scikit-fem modal reference and the Q1/H8 Rayleigh quotients."""
import numpy as np
import pytest

from references.modal import (
    cut_between,
    fe_free_spectrum,
    fe_spectrum_convergence,
    free_body_matrices,
    intruder_count,
)
from references.materials import model_lame
from references.rayleigh import (
    checkerboard,
    checkerboard3d,
    grid_indices,
    grid_spacing,
    q1_extreme_eigenvalues,
    q1_matrices,
    q1_rayleigh_quotient,
    sawtooth,
    sawtooth3d,
    translation,
)

# docs/method.md section 10, FE P2 row: free unit square, plane stress, nu = 0.3, E = rho = 1
P2_TABLE = np.array([5.92, 6.71, 6.71, 7.59, 9.81, 13.10, 15.23])


# ----------------------------------------------------------------------------- modal
def test_lame_plane_stress():
    lam, mu = model_lame(1.0, 0.3, "stress")
    assert np.isclose(mu, 1.0 / 2.6)
    assert np.isclose(lam, 0.3 / (1 - 0.3**2))  # E nu / (1 - nu^2)
    lam3, _ = model_lame(1.0, 0.3, "strain")
    assert np.isclose(lam3, 0.3 / (1.3 * 0.4))


@pytest.mark.verification
def test_free_square_has_three_rigid_modes_and_matches_method_table():
    s = fe_free_spectrum(n=16, count=10)
    assert s.n_near_zero == 3
    assert s.rigid.shape == (3,)
    assert np.max(np.abs(s.rigid)) < 1e-9 * s.eigenvalues[0]
    assert s.eigenvalues.shape == (10,)
    assert np.all(np.diff(s.eigenvalues) >= 0) and s.eigenvalues[0] > 0
    np.testing.assert_allclose(s.eigenvalues[:7], P2_TABLE, atol=0.005 + 1e-12)
    assert s.dim == 2 and s.element == "P2" and s.mass == "consistent"
    assert s.ndofs == free_body_matrices(n=16)[0].shape[0]


@pytest.mark.verification
def test_free_spectrum_scales_with_E_over_rho_L2():
    a = fe_free_spectrum(n=4, count=5)
    b = fe_free_spectrum(lower=(0, 0), upper=(2, 2), E=200.0, rho=5.0, n=4, count=5)
    np.testing.assert_allclose(b.eigenvalues, a.eigenvalues * 200.0 / (5.0 * 4.0), rtol=1e-9)


@pytest.mark.verification
@pytest.mark.parametrize("element,n", [("P2", 2), ("Q2", 2), ("Q1", 3)])
def test_free_cube_has_six_rigid_modes(element, n):
    s = fe_free_spectrum(lower=(0, 0, 0), upper=(1, 1, 1), element=element, n=n, count=6)
    assert s.dim == 3
    assert s.n_near_zero == 6
    assert s.rigid.shape == (6,)
    assert np.max(np.abs(s.rigid)) < 1e-9 * s.eigenvalues[0]
    assert s.eigenvalues[0] > 0.5


@pytest.mark.verification
@pytest.mark.parametrize("element", ["P2", "Q2"])
def test_square_symmetry_pair_is_degenerate(element):
    s = fe_free_spectrum(n=8, count=8, element=element)
    w = s.eigenvalues
    assert abs(w[2] - w[1]) < 1e-8 * w[1]
    assert abs(w[7] - w[6]) < 1e-8 * w[6]
    assert w[3] - w[2] > 1e-2 * w[2]  # a genuinely distinct neighbour


@pytest.mark.verification
def test_spectrum_converges_under_refinement():
    df = fe_spectrum_convergence(levels=(4, 8, 16), count=10)
    r1 = df["rel_change 4->8"].to_numpy()
    r2 = df["rel_change 8->16"].to_numpy()
    assert np.all(r2 < r1)
    assert np.all(r2 < 1e-2) and np.all(r2[:8] < 1e-3)
    assert np.all(df["order"] > 3.0)  # P2 eigenvalues converge ~h^4
    assert np.all(df["converged_digits"] >= 2)
    # consistent P2 mass: eigenvalues decrease monotonically towards the limit
    assert np.all(df["n=16"] <= df["n=8"] + 1e-12) and np.all(df["n=8"] <= df["n=4"] + 1e-12)
    assert df.attrs["element"] == "P2" and len(df.attrs["ndofs"]) == 3


def test_lumped_mass_only_for_linear_elements():
    with pytest.raises(ValueError):
        fe_free_spectrum(n=2, element="P2", mass="lumped")
    with pytest.raises(ValueError):
        fe_free_spectrum(n=2, element="Q2", mass="lumped")
    s = fe_free_spectrum(n=8, element="P1", mass="lumped", count=4)
    assert s.n_near_zero == 3 and s.mass == "lumped"
    s = fe_free_spectrum(n=8, element="Q1", mass="lumped", count=4)
    assert s.n_near_zero == 3


def test_right_mesh_splits_pair_only_slightly():
    w = fe_free_spectrum(n=8, count=3, mesh="right").eigenvalues
    assert abs(w[2] - w[1]) < 1e-3 * w[1]


def test_cut_and_intruders():
    ref = np.array([5.0, 6.0, 6.0, 7.5, 10.0])
    cut = cut_between(ref, 1)
    assert np.isclose(cut, np.sqrt(30.0))
    assert intruder_count([5.1, 6.1, 6.1, 7.6], ref, cut) == 0
    assert intruder_count([3.0, 3.1, 5.2, 6.2], ref, cut) == 2
    assert intruder_count([5.6, 6.2], ref, cut_between(ref, 3)) == -1
    assert intruder_count(np.array([1.0, 2.0, 5.5, 7.0]), ref, cut_between(ref, 4)) == 0
    with pytest.raises(ValueError):
        cut_between(ref, 2)  # inside the degenerate pair
    with pytest.raises(ValueError):
        cut_between(ref, 5)


def test_intruders_accept_spectra():
    fine = fe_free_spectrum(n=16, count=8)
    other = fe_free_spectrum(n=8, count=8, element="Q2")
    for k in (1, 3, 4, 5, 6):
        assert intruder_count(other, fine, cut_between(fine, k)) == 0
    stiff = fe_free_spectrum(n=2, count=8, element="P1")  # too stiff: first mode above the cut
    assert intruder_count(stiff, fine, cut_between(fine, 1)) == -1


# -------------------------------------------------------------------------- rayleigh
def test_patterns_on_grid():
    h = 0.5
    X = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5], [0.5, 0.5], [1.0, 0.5]])
    cb = checkerboard(X, h, component=1)
    np.testing.assert_array_equal(cb[:, 1], [1, -1, -1, 1, -1])
    np.testing.assert_array_equal(cb[:, 0], 0)
    st = sawtooth(X, h, axis=0, component=0)
    np.testing.assert_array_equal(st[:, 0], [1, -1, 1, -1, 1])
    X3 = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1.0]])
    np.testing.assert_array_equal(checkerboard3d(X3, 1.0, 2)[:, 2], [1, -1, 1, -1])
    np.testing.assert_array_equal(sawtooth3d(X3, 1.0, 2, 0)[:, 0], [1, 1, 1, -1])
    with pytest.raises(ValueError):
        grid_indices(X + 0.1 * np.array([1.0, 0.0]) * np.arange(5)[:, None], h, lower=(0, 0))


def test_callable_and_array_patterns_agree():
    lo, up, sh = (0.0, 0.0), (2.0, 1.0), (6, 3)
    h = grid_spacing(lo, up, sh)
    _, _, basis = q1_matrices(lo, up, sh)
    U = sawtooth(basis.mesh.p.T, h, axis=1, component=0)
    a = q1_rayleigh_quotient(lo, up, sh, U)
    b = q1_rayleigh_quotient(lo, up, sh, lambda X: sawtooth(X, h, 1, 0))
    assert np.isclose(a, b) and a > 0


@pytest.mark.verification
def test_q1_checkerboard_matches_closed_form():
    # fully integrated Q1 hourglass: u^T K u = (4/3)(C11 + mu) per cell, lumped u^T M u = rho h^2
    E, nu, rho = 3.0, 0.3, 2.0
    for n in (4, 8):
        h = 1.0 / n
        r = q1_rayleigh_quotient((0, 0), (1, 1), (n, n), lambda X: checkerboard(X, h, 0),
                                 E=E, nu=nu, rho=rho)
        C11, mu = E / (1 - nu**2), E / (2 * (1 + nu))
        assert np.isclose(r, 4.0 / 3.0 * (C11 + mu) / (rho * h**2))


@pytest.mark.verification
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_spurious_patterns_have_positive_energy_within_q1_spectrum(dim, mass):
    lo, up = (0.0,) * dim, (1.0,) * dim
    sh = (6,) * dim if dim == 2 else (3,) * dim
    h = grid_spacing(lo, up, sh)
    E, rho = 2.0, 3.0
    ext = q1_extreme_eigenvalues(lo, up, sh, E=E, rho=rho, mass=mass)
    assert abs(ext.lowest) < 1e-9 * ext.lowest_nonrigid
    scale = E / (rho * h[0] ** 2)
    patterns = [lambda X, c=c: checkerboard(X, h, c) for c in range(dim)]
    patterns += [lambda X, a=a, c=c: sawtooth(X, h, a, c) for a in range(dim) for c in range(dim)]
    for p in patterns:
        r = q1_rayleigh_quotient(lo, up, sh, p, E=E, rho=rho, mass=mass)
        assert 0.1 * scale < r < 100 * scale
        assert ext.lowest - 1e-12 <= r <= ext.highest * (1 + 1e-8)
    for c in range(dim):
        t = q1_rayleigh_quotient(lo, up, sh, lambda X, c=c: translation(X, c), E=E, rho=rho, mass=mass)
        assert abs(t) < 1e-12 * scale
