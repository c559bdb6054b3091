"""The explicit large-strain FE reference (references.explicit_fe) and its numba return map.

* return map: the numba kernel against the numpy reference (references.plasticity, LAPACK
  eigh; its own Jacobi here) and against spg's J2 (so that one bug cannot hide in both);
* homogeneous deformation patch (axisymmetric on a distorted mesh, 3D on the O-grid): exact
  Hencky stress at every Gauss point, zero interior nodal forces, with nu = 0.4999;
* no volumetric locking: near incompressibility stiffens exactly one mode per element with
  F-bar (one volumetric constraint per element, the count of Nagtegaal, Parks & Rice 1974,
  CMAME 4:153), against almost all deformation modes with full integration;
* the power-iteration stable step against the dense generalized eigenvalue problem;
* wall-free elastic bar in its first free-free mode: energy within 0.1 % over 2000 steps and
  frequency pi c0 / L with the bar speed c0 = sqrt(E / rho) within 2 % (Rayleigh-Love
  correction nu^2 pi^2 R^2 / (4 L^2) ~ 1e-4 here);
* Taylor case A on the coarsest mesh (slow): L_f and R_f inside bands set by the mesh study.
"""
from __future__ import annotations

import numpy as np
import pytest
import skfem
from scipy.linalg import expm

from references.explicit_fe import (CASE_A, Material, Forces, fe_model, axisymmetric_model,
                                    elastic_stiffness, quarter_dims_for_nodes, quarter_model,
                                    richardson, run_taylor,
                                    simulate, stable_step)
from references.plasticity import FlowLaw, initial_point, return_map
from references.plasticity_nb import return_map_batch


def rotating_path(seed, P=12, steps=16, scale=0.06):
    rng = np.random.default_rng(seed)
    out = np.zeros((steps, P, 3, 3))
    for p in range(P):
        G = scale * rng.standard_normal((3, 3))
        W = rng.standard_normal((3, 3))
        W = 3.0 * (W - W.T) / np.linalg.norm(W - W.T)
        a = np.cumsum(rng.normal(0.06, 0.04, steps))  # loading with partial unloading
        out[:, p] = [expm(ak * W) @ (np.eye(3) + ak * G) for ak in a]
    return out


LAWS = {
    "linear": dict(E=117e3, nu=0.35, A=400.0, B=100.0, n=1.0),
    "power": dict(E=200e3, nu=0.3, A=250.0, B=600.0, n=0.4),
}


@pytest.mark.long
@pytest.mark.verification
@pytest.mark.parametrize("name", sorted(LAWS))
def test_numba_return_map_matches_numpy_reference(name):
    par = LAWS[name]
    law = FlowLaw(linear=par["n"] == 1.0, **par)
    Fs = rotating_path(1 + sorted(LAWS).index(name))
    P = Fs.shape[1]
    Fo = np.tile(np.eye(3), (P, 1, 1))
    be = Fo.copy()
    ep = np.zeros(P)
    pts = [initial_point() for _ in range(P)]
    for F in Fs:
        tau, be, ep, dw, psi = return_map_batch(F, Fo, be, ep, **par)
        Fo = F
        for p in range(P):
            t_ref, pts[p], dw_ref = return_map(law, F[p], pts[p], 1.0)
            assert np.abs(tau[p] - t_ref).max() <= 1e-9 * np.abs(t_ref).max()
            assert abs(ep[p] - pts[p].ep) <= 1e-9 * max(pts[p].ep, 1e-3)
            assert abs(dw[p] - dw_ref) <= 1e-9 * max(abs(dw_ref), 1e-3 * par["A"])
            assert np.abs(be[p] - pts[p].be).max() <= 1e-9
    assert ep.min() > 0.005  # every point yields


@pytest.mark.long
@pytest.mark.verification
def test_numba_return_map_matches_spg():
    spg = pytest.importorskip("spg")
    par = LAWS["linear"]
    mat = spg.materials.J2Plasticity(E=par["E"], nu=par["nu"], yield_stress=par["A"],
                                     hardening=par["B"])
    eff = frozenset({"plasticity"})
    Fs = rotating_path(7)
    P = Fs.shape[1]
    state = mat.initial_state(P, eff)
    Fo = np.tile(np.eye(3), (P, 1, 1))
    be = Fo.copy()
    ep = np.zeros(P)
    for F in Fs:
        tau_s, state, dw_s = mat.update(F, state, 0.0, eff)
        tau, be, ep, dw, _ = return_map_batch(F, Fo, be, ep, **par)
        Fo = F
        assert np.abs(tau - tau_s).max() <= 1e-9 * np.abs(tau_s).max()
        assert np.abs(ep - state["plastic_strain"]).max() <= 1e-9 * max(ep.max(), 1e-3)
        assert np.abs(dw - dw_s).max() <= 1e-9 * max(np.abs(dw_s).max(), 1e-3 * par["A"])
    assert ep.min() > 0.005  # every point yields


def hencky_tau(mat, stretches):
    e = np.log(stretches)
    return mat.K * e.sum() + 2.0 * mat.G * (e - e.sum() / 3.0)


ELASTIC = Material(rho=1000.0, E=1.0, nu=0.4999, A=1e30)


@pytest.mark.long
@pytest.mark.verification
def test_homogeneous_patch_axisymmetric_distorted():
    base = axisymmetric_model(3, 3, R0=1.0, L0=2.0, material=ELASTIC)
    X = base.X.copy()
    inner = (X[:, 0] > 1e-9) & (X[:, 0] < 1 - 1e-9) & (X[:, 1] > 1e-9) & (X[:, 1] < 2 - 1e-9)
    X[inner] += 0.12 * np.random.default_rng(3).uniform(-1, 1, (inner.sum(), 2))
    mesh = skfem.MeshQuad(np.ascontiguousarray(X.T), base.mesh.t)
    m = fe_model("axisymmetric", mesh, skfem.ElementQuad1(), ELASTIC, 1.0, 2.0, 1.0)
    lr, lz = 1.07, 0.9
    x = m.X * np.array([lr, lz])
    fo = Forces(m)
    f, U = fo.step(x)
    assert np.abs(fo.Fo - np.diag([lr, lz, lr])).max() <= 1e-12  # F-bar = F, hoop = r / R
    assert np.abs(f[inner]).max() <= 1e-9 * np.abs(f).max()
    # the face z = 0 carries the axial force pi r^2 sigma_zz (sigma = tau / J)
    tau = hencky_tau(ELASTIC, np.array([lr, lz, lr]))
    face = m.X[:, 1] < 1e-9
    assert abs(-f[face, 1].sum() - np.pi * lr ** 2 * tau[1] / (lr * lr * lz)) <= 1e-9 * abs(tau[1])
    e = np.log([lr, lz, lr])
    psi = 0.5 * ELASTIC.K * e.sum() ** 2 + ELASTIC.G * np.sum((e - e.sum() / 3) ** 2)
    assert abs(U - psi * np.pi * 2.0) <= 1e-9 * U  # reference volume pi R0^2 L0


@pytest.mark.long
@pytest.mark.verification
def test_homogeneous_patch_quarter_cylinder():
    m = quarter_model(2, 2, 3, R0=1.0, L0=1.0, material=ELASTIC)
    st = np.array([1.05, 1.05, 0.92])
    x = m.X * st
    fo = Forces(m)
    f, U = fo.step(x)
    tau = hencky_tau(ELASTIC, st)
    r = np.hypot(m.X[:, 0], m.X[:, 1])
    inner = (r < 1 - 1e-9) & (m.X[:, 2] > 1e-9) & (m.X[:, 2] < 1 - 1e-9)
    assert inner.sum() > 0
    free = ~m.fixed[inner]   # components normal to the symmetry planes carry the reactions
    assert np.abs(f[inner][free]).max() <= 1e-9 * np.abs(f).max()
    # stored energy = psi * reference volume of the full (polygonal) bar
    e = np.log(st)
    psi = 0.5 * ELASTIC.K * e.sum() ** 2 + ELASTIC.G * np.sum((e - e.sum() / 3) ** 2)
    assert abs(U - psi * m.w0.sum()) <= 1e-9 * U
    assert abs(m.mass.sum() - ELASTIC.rho * m.w0.sum()) <= 1e-12 * m.mass.sum()


@pytest.mark.long
@pytest.mark.verification
def test_fbar_has_one_volumetric_constraint_per_element():
    nearly = Material(rho=1000.0, E=1.0, nu=0.499999, A=1e30)
    m = axisymmetric_model(3, 3, R0=1.0, L0=1.0, material=nearly)
    free = ~m.fixed.ravel()
    G = nearly.G
    counts = {}
    for fbar in (True, False):
        lam = np.linalg.eigvalsh(elastic_stiffness(m, fbar=fbar)[np.ix_(free, free)])
        counts[fbar] = int((lam > 1e3 * G).sum())
    n_modes = free.sum() - 1  # one rigid mode: axial translation
    assert counts[True] == m.elements == 9
    assert counts[False] >= 0.8 * n_modes  # full integration: nearly every mode is volumetric


@pytest.mark.long
@pytest.mark.verification
def test_power_iteration_stable_step():
    m = axisymmetric_model(3, 6, material=CASE_A["material"])
    free = ~m.fixed.ravel()
    K = elastic_stiffness(m)[np.ix_(free, free)]
    s = 1.0 / np.sqrt(np.repeat(m.mass, 2)[free])
    lam_exact = np.linalg.eigvalsh(s[:, None] * K * s[None, :]).max()
    dt, lam, _ = stable_step(Forces(m), m.X, m.mass, m.fixed, iterations=100)
    assert lam <= lam_exact * (1 + 1e-6)
    assert lam >= 0.97 * lam_exact
    assert dt <= 0.9 * 2.0 / np.sqrt(lam_exact) / np.sqrt(0.97)


@pytest.mark.long
@pytest.mark.verification
def test_free_bar_first_mode_energy_and_bar_speed():
    """Free-free bar started in its first discrete axial mode (velocity): energy within 0.1 %
    over 2000 steps; the mode frequency is pi c / L with c the bar speed sqrt(E / rho)."""
    mat = Material(rho=8930.0, E=117e9, nu=0.35, A=1e30)
    R0, L0 = 1e-3, 20e-3
    m = axisymmetric_model(2, 40, R0=R0, L0=L0, material=mat)
    free = ~m.fixed.ravel()
    K = elastic_stiffness(m)[np.ix_(free, free)]
    s = 1.0 / np.sqrt(np.repeat(m.mass, 2)[free])
    lam, Y = np.linalg.eigh(s[:, None] * K * s[None, :])
    first = np.flatnonzero(lam > 1e-6 * lam.max())[0]   # after the rigid axial translation
    mode = np.zeros(m.X.size)
    mode[free] = s * Y[:, first]
    vel = mode.reshape(m.X.shape)
    vel *= 1.0 / np.abs(vel).max()
    res = simulate(m, vel, nsteps=2000, wall=False, record_every=1)
    h = res.history
    assert np.abs(h["err"]).max() < 1e-3
    # the kinetic energy oscillates at twice the mode frequency
    T = h["T"] - 0.5 * (h["T"].max() + h["T"].min())
    t = h["t"]
    down = np.flatnonzero((T[:-1] > 0) & (T[1:] <= 0))
    tc = t[down] - T[down] * (t[down + 1] - t[down]) / (T[down + 1] - T[down])
    assert len(tc) >= 5
    half_period = np.mean(np.diff(tc))
    c = 2.0 * L0 / (2.0 * half_period)       # mode period 2 L / c
    c0 = np.sqrt(mat.E / mat.rho)
    assert abs(c / c0 - 1) < 0.02
    assert abs(np.sqrt(lam[first]) * L0 / (np.pi * c0) - 1) < 0.02  # the discrete mode itself


def test_quarter_mesh_node_count():
    for target in (779, 2257, 5000):
        dims = quarter_dims_for_nodes(target)
        m = quarter_model(*dims)
        layer = len(m.face)
        assert abs(m.nodes - target) <= layer  # within one layer of nodes
    assert quarter_dims_for_nodes(779) == (2, 2, 40)


def test_richardson_and_extrapolate():
    assert richardson([1, 0.5, 0.25], [1.0, 0.5, 0.25]) == pytest.approx((0.0, 1.0))
    assert richardson([1, 0.5, 0.25], [7.4, 7.3, 7.25])[0] == pytest.approx(7.2)
    assert np.isnan(richardson([1, 0.5, 0.25], [7.4, 7.2, 7.3])[1])


# Case-A mesh study (references/data/taylor_fe_caseA.csv, axisymmetric 4x40 / 8x80 / 16x160):
# Richardson values L_f = 21.470 mm, R_f = 7.375 mm; the 4 x 40 mesh differs from them by
# e_L = 0.024 mm and e_R = 0.197 mm. The bands are the extrapolated values +- 1.2 e: the coarse
# mesh may not be further from the converged value than the mesh study says it is (+20 %).
L_EXT, E_L = 21.470e-3, 0.024e-3
R_EXT, E_R = 7.375e-3, 0.197e-3


@pytest.mark.slow
def test_taylor_case_a_coarse_mesh():
    res = run_taylor(axisymmetric_model(4, 40), label="4x40")
    assert res.wall_time < 120.0
    assert abs(res.L_f - L_EXT) <= 1.2 * E_L
    assert abs(res.R_f - R_EXT) <= 1.2 * E_R
    assert res.peak_eps > 3.0
    assert res.max_energy_error < 0.01
    # full integration locks: the footprint is far too small
    locked = run_taylor(axisymmetric_model(4, 40), label="4x40 full", fbar=False)
    assert locked.R_f < 0.8 * res.R_f


@pytest.mark.slow
def test_quarter_bar_matches_axisymmetric():
    """Same radial resolution (4 elements along a symmetry plane, 40 layers): the 3D quarter
    bar on the symmetry plane agrees with the axisymmetric model."""
    axi = run_taylor(axisymmetric_model(4, 40))
    hexa = run_taylor(quarter_model(2, 2, 40))
    assert abs(hexa.L_f / axi.L_f - 1) < 2e-3
    assert abs(hexa.R_f_plane / axi.R_f - 1) < 5e-3
    assert hexa.max_energy_error < 0.01
