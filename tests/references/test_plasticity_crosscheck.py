"""spg's finite-strain return map against the independent reference ``references.plasticity``.

The reference is separate code in a different formulation (Simo's incremental form with
``f = F_{n+1} F_n^-1`` and a stored ``be``, numpy ``eigh`` per point, bulk/shear moduli,
``scipy.optimize.brentq`` for the Johnson-Cook increment); spg stores ``Cp^-1``, uses a Jacobi
eigen-solver in numba and a safeguarded Newton iteration. Both implement Simo (1992) with the
Johnson & Cook (1983) flow stress, so they must agree to round-off and solver tolerance.

Paths: 10 points x 20 steps, random non-proportional stretching with partial unloading and a
superposed rotation growing to about a half turn (3D), or about z (plane strain). Agreement
required: 1e-9 relative (stress to its maximum over the path, plastic strain to its maximum,
temperature rise to its maximum, plastic work to its maximum, Cp^-1 absolutely).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

import spg
from references.plasticity import FlowLaw, run_path

P, STEPS = 10, 20


def random_path(seed, scale, plane_strain=False):
    rng = np.random.default_rng(seed)
    Fs = np.zeros((STEPS, P, 3, 3))
    for p in range(P):
        while True:
            G = scale * rng.standard_normal((3, 3))
            W = rng.standard_normal((3, 3))
            W = W - W.T
            if plane_strain:
                G[2, :] = G[:, 2] = 0.0
                W[2, :] = W[:, 2] = 0.0
            W *= 3.0 / np.linalg.norm(W)  # a half turn over the path
            a = np.cumsum(rng.normal(0.05, 0.04, STEPS))  # loading with partial unloading
            Fp = np.array([expm(ak * W) @ (np.eye(3) + ak * G) for ak in a])
            if np.all(np.linalg.det(Fp) > 0.2):
                break
        Fs[:, p] = Fp
    return Fs


def run_spg(mat, Fs, dt, effects):
    state = mat.initial_state(P, effects)
    out = {k: [] for k in ("tau", "ep", "T", "dw", "Cp_inv")}
    for F in Fs:
        tau, state, dw = mat.update(F, state, dt, effects)
        out["tau"].append(tau)
        out["ep"].append(state["plastic_strain"])
        out["T"].append(state.get("temperature", np.full(P, np.nan)))
        out["dw"].append(dw)
        out["Cp_inv"].append(state["Cp_inv"])
    return {k: np.array(v) for k, v in out.items()}


E_MPA = dict(E=200e3, nu=0.3)
SI = dict(E=200e9, nu=0.3)
RHO, CAP, BETA = 7800.0, 450.0, 0.9

CASES = {
    "j2-3d": (spg.materials.J2Plasticity(yield_stress=250.0, hardening=2000.0, **E_MPA),
              FlowLaw(A=250.0, B=2000.0, n=1.0, linear=True, **E_MPA), {"plasticity"}, 0.0, 0.05, False),
    "j2-perfect-plane-strain": (spg.materials.J2Plasticity(yield_stress=250.0, hardening=0.0, **E_MPA),
                                FlowLaw(A=250.0, B=0.0, n=1.0, linear=True, **E_MPA), {"plasticity"}, 0.0,
                                0.05, True),
    "jc-power-law": (spg.materials.JohnsonCook(A=250.0, B=600.0, n=0.4, **E_MPA),
                     FlowLaw(A=250.0, B=600.0, n=0.4, **E_MPA), {"plasticity"}, 0.0, 0.05, False),
    "jc-rate-thermal": (spg.materials.JohnsonCook(A=300e6, B=500e6, n=0.3, C=0.015, eps_dot0=1.0, m=1.1,
                                                  heat_capacity=CAP, taylor_quinney=BETA, density=RHO, **SI),
                        FlowLaw(A=300e6, B=500e6, n=0.3, C=0.015, eps_dot0=1.0, m=1.1,
                                heat=BETA / (RHO * CAP), rate=True, thermal=True, **SI),
                        {"plasticity", "rate_dependence", "thermal_softening"}, 1e-4, 0.1, False),
    "jc-thermal-plane-strain": (spg.materials.JohnsonCook(A=300e6, B=500e6, n=0.5, m=0.8, T_melt=900.0,
                                                          heat_capacity=CAP, density=RHO, **SI),
                                FlowLaw(A=300e6, B=500e6, n=0.5, m=0.8, T_melt=900.0,
                                        heat=0.9 / (RHO * CAP), thermal=True, **SI),
                                {"plasticity", "thermal_softening"}, 1e-4, 0.3, True),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_return_map_matches_reference(case):
    mat, law, effects, dt, scale, plane = CASES[case]
    Fs = random_path(sorted(CASES).index(case), scale, plane)
    got = run_spg(mat, Fs, dt, frozenset(effects))
    tau, ep, T, dw, Cp_inv = run_path(law, Fs, dt)
    assert ep.max() > 0.03 and (ep[-1] > 0).all()  # every point yields, the path is far plastic
    assert np.abs(got["tau"] - tau).max() <= 1e-9 * np.abs(tau).max()
    assert np.abs(got["ep"] - ep).max() <= 1e-9 * ep.max()
    assert np.abs(got["dw"] - dw).max() <= 1e-9 * dw.max()
    assert np.abs(got["Cp_inv"] - Cp_inv).max() <= 1e-9
    if "thermal_softening" in effects:
        rise = T - 293.0
        assert rise.max() > 20.0
        assert np.abs(got["T"] - 293.0 - rise).max() <= 1e-9 * rise.max()
    if plane:
        assert np.abs(got["tau"][..., 0:2, 2]).max() <= 1e-12 * np.abs(tau).max()
