"""Johnson-Cook with rate dependence and adiabatic heating in the FE reference, against spg.

The FE reference (``references/plasticity_nb.py``, and through it the Gauss points of
``references/explicit_fe.py``) and spg (``spg/materials/johnson_cook.py`` on the kernel
``spg/materials/kernels/hencky.py``) implement the same discrete equations, written
independently: Simo's (1992, CMAME 99:61) Hencky return map with the Johnson & Cook (1983)
flow stress ``(A + B ep^n)(1 + C ln(max(epdot/eps_dot0, 1)))(1 - T*^m)``, the rate
``epdot = dg / dt`` of the step's plastic increment (implicit in the return map), the
temperature of the start of the step (isothermal split) and the adiabatic heating
``dT = taylor_quinney q dg / (rho c_p)``. The third, numpy implementation
``references/plasticity.py`` (LAPACK ``eigh``, ``scipy.optimize.brentq``) is checked alongside.

They differ in what is stored and in round-off only: the FE reference forms the trial elastic
left Cauchy-Green tensor incrementally (``f be_n f^T``, ``f = F_{n+1} F_n^-1``), spg as
``F Cp^-1 F^T``; the two agree to the round-off of ``be`` (~1e-16 times ``|F|^2 |F^-1|^2``,
up to ~1e1 on these paths), which relative to the elastic strain (~sigma / E ~ 4e-3) is
~1e-13 .. 1e-12 of the stress; spg stops its Newton iteration at a residual of 1e-13 of the
trial Mises stress (hence its larger temperature difference: ``dw = q dg`` carries the
residual), the FE reference and the numpy one iterate to round-off. Measured here (steel, 60
steps per path, against spg and against numpy): stress <= 2.0e-12 of the path's largest
stress (the non-proportional path with a half turn), plastic strain <= 4.3e-15 of its final
value, temperature rise <= 1.5e-13 of its final value. Asserted: 1e-11, 1e-13, 1e-12
(five to twenty times the measured, and far below any modelling difference: dropping the
rate term changes the stress of the 1e5/s path by 9 %).

Facts asserted besides the agreement:

* consistency: after every plastic step the Mises stress equals the flow stress at the new
  plastic strain, the step's rate and the temperature of the start of the step;
* energy: the temperature rise equals ``taylor_quinney / (rho c_p)`` times the accumulated
  plastic work ``sum q dg``;
* the paths exercise what they are for: rate factor above 1.05 on the fast paths and exactly 1
  below ``eps_dot0``, softening above 8 %;
* the axisymmetric FE model (``explicit_fe.Forces``, F-bar, per-Gauss-point temperature) under
  a homogeneous deformation on a distorted mesh carries at every Gauss point the plastic
  strain and temperature of spg's update of the same ``F``, and its impact-face force is
  ``pi r^2 sigma_zz`` of spg's stress (1e-9 relative).

Material: the steel case ``CASE_STEEL`` of ``references/explicit_fe.py`` (42CrMo4, SI units).
"""
from __future__ import annotations

import numpy as np
import pytest
import skfem
from scipy.linalg import expm

import spg
from references.explicit_fe import CASE_STEEL, Forces, axisymmetric_model, fe_model
from references.plasticity import FlowLaw, initial_point, return_map
from references.plasticity_nb import jc_return_map_batch

pytestmark = [pytest.mark.verification, pytest.mark.long]

MAT = CASE_STEEL["material"]
EFFECTS = frozenset({"plasticity", "rate_dependence", "thermal_softening"})
STEPS = 60
TOL = {"tau": 1e-11, "ep": 1e-13, "T": 1e-12}


def spg_material():
    return spg.materials.JohnsonCook(
        E=MAT.E, nu=MAT.nu, A=MAT.A, B=MAT.B, n=MAT.n, C=MAT.C, eps_dot0=MAT.eps_dot0, m=MAT.m,
        T_room=MAT.T_room, T_melt=MAT.T_melt, heat_capacity=MAT.heat_capacity,
        taylor_quinney=MAT.taylor_quinney, density=MAT.rho)


FE_KW = dict(E=MAT.E, nu=MAT.nu, A=MAT.A, B=MAT.B, n=MAT.n, C=MAT.C, eps_dot0=MAT.eps_dot0,
             m=MAT.m, T_room=MAT.T_room, T_melt=MAT.T_melt, heat=MAT.heat, rate=True, thermal=True)
LAW = FlowLaw(E=MAT.E, nu=MAT.nu, A=MAT.A, B=MAT.B, n=MAT.n, C=MAT.C, eps_dot0=MAT.eps_dot0,
              m=MAT.m, T_room=MAT.T_room, T_melt=MAT.T_melt, heat=MAT.heat, rate=True,
              thermal=True)


def uniaxial(strain, rate):
    """Isochoric uniaxial stretch to the log strain ``strain`` at the log strain rate ``rate``
    (1/s): ``(F (STEPS, 3, 3), dt)``."""
    e = np.linspace(0.0, strain, STEPS + 1)[1:]
    Fs = np.array([np.diag([np.exp(x), np.exp(-x / 2), np.exp(-x / 2)]) for x in e])
    return Fs, abs(strain) / STEPS / rate


def shear(gamma, rate):
    g = np.linspace(0.0, gamma, STEPS + 1)[1:]
    Fs = np.array([np.eye(3) + x * np.outer([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]) for x in g])
    return Fs, gamma / STEPS / rate


def nonproportional(dt):
    """Tension to 0.2, then shear in another plane with partial unloading under a rotation
    growing to about a half turn."""
    W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    F0 = np.diag([np.exp(0.2), np.exp(-0.1), np.exp(-0.1)])
    Fs = []
    for k in range(STEPS):
        s = (k + 1) / STEPS
        if s <= 0.4:
            Fs.append(np.diag([np.exp(0.5 * s), np.exp(-0.25 * s), np.exp(-0.25 * s)]))
        else:
            g = 2.0 * (s - 0.4) * (1.0 - 0.3 * np.sin(20.0 * s))
            Fs.append(expm(5.0 * (s - 0.4) * W) @ (np.eye(3) + g * np.outer([0, 0, 1.0], [1.0, 0, 0])) @ F0)
    return np.array(Fs), dt


PATHS = {
    **{f"uniaxial {'tension' if s > 0 else 'compression'} {r:g}/s": uniaxial(0.6 * s, r)
       for r in (1e-3, 1.0, 1e3, 1e5) for s in (1, -1)},
    "simple shear 1e4/s": shear(1.5, 1e4),
    "non-proportional": nonproportional(1e-6),
}


def drive(Fs, dt):
    """Both implementations (and the numpy one) along ``Fs``; per step their stress, plastic
    strain, temperature and plastic work."""
    mat = spg_material()
    state = mat.initial_state(1, EFFECTS)
    Fo, be, ep, T = np.eye(3)[None], np.eye(3)[None], np.zeros(1), np.full(1, MAT.T_room)
    pt = initial_point(MAT.T_room)
    out = {k: [] for k in ("tau_s", "ep_s", "T_s", "tau", "ep", "T", "dw", "tau_np", "ep_np", "T_np")}
    for F in Fs:
        tau_s, state, _ = mat.update(F[None], state, dt, EFFECTS)
        tau, be, ep, T, dw, _ = jc_return_map_batch(F[None], Fo, be, ep, T, dt, **FE_KW)
        Fo = F[None]
        tau_np, pt, _ = return_map(LAW, F, pt, dt)
        for k, v in (("tau_s", tau_s[0]), ("ep_s", state["plastic_strain"][0]),
                     ("T_s", state["temperature"][0]), ("tau", tau[0]), ("ep", ep[0]),
                     ("T", T[0]), ("dw", dw[0]), ("tau_np", tau_np), ("ep_np", pt.ep),
                     ("T_np", pt.T)):
            out[k].append(v)
    return {k: np.array(v) for k, v in out.items()}


def mises(tau):
    d = tau - np.trace(tau, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) / 3.0
    return np.sqrt(1.5 * np.einsum("...ij,...ij->...", d, d))


@pytest.fixture(scope="module")
def driven():
    return {name: drive(*p) for name, p in PATHS.items()}


@pytest.mark.parametrize("name", sorted(PATHS))
def test_fe_return_map_agrees_with_spg(driven, name):
    r = driven[name]
    rise = r["T"][-1] - MAT.T_room
    for ref in ("_s", "_np"):
        assert np.abs(r["tau"] - r["tau" + ref]).max() <= TOL["tau"] * np.abs(r["tau" + ref]).max()
        assert np.abs(r["ep"] - r["ep" + ref]).max() <= TOL["ep"] * r["ep" + ref][-1]
        assert np.abs(r["T"] - r["T" + ref]).max() <= TOL["T"] * rise
    assert r["ep"][-1] > 0.3          # far into the plastic range
    assert rise > 150.0               # the heating is not a detail (T* > 0.1)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_consistency_and_heating(driven, name):
    """Mises stress = flow stress after every plastic step (at the new ep, the step's rate and
    the temperature of its start); temperature rise = heat * sum of the plastic work."""
    Fs, dt = PATHS[name]
    r = driven[name]
    ep_old = np.r_[0.0, r["ep"][:-1]]
    T_old = np.r_[MAT.T_room, r["T"][:-1]]
    dg = r["ep"] - ep_old
    flowing = dg > 0
    assert flowing.sum() >= STEPS // 2
    sig_f = MAT.flow_stress(r["ep"], dg / dt, T_old)
    q = mises(r["tau"])
    assert np.abs(q[flowing] - sig_f[flowing]).max() <= 1e-12 * sig_f.max()
    assert np.all(q[~flowing] <= sig_f[~flowing] * (1 + 1e-12))
    # dw = q dg and T - T_room = heat sum dw
    assert np.abs(r["dw"] - q * dg).max() <= 1e-12 * r["dw"].max()
    assert abs(r["T"][-1] - MAT.T_room - MAT.heat * r["dw"].sum()) <= 1e-12 * (r["T"][-1] - MAT.T_room)


#: paths whose plastic rate is far above eps_dot0 = 1/s, and the one below it
FAST = ("uniaxial tension 1000/s", "uniaxial compression 1000/s", "uniaxial tension 100000/s",
        "uniaxial compression 100000/s", "simple shear 1e4/s", "non-proportional")
SLOW = ("uniaxial tension 0.001/s", "uniaxial compression 0.001/s")


def test_paths_exercise_rate_and_softening(driven):
    assert set(FAST + SLOW) <= set(PATHS)
    for name, (Fs, dt) in PATHS.items():
        r = driven[name]
        dg = np.diff(np.r_[0.0, r["ep"]])
        rate_factor = 1.0 + MAT.C * np.log(np.maximum(dg / dt / MAT.eps_dot0, 1.0))
        if name in FAST:
            assert rate_factor.max() > 1.05, name
        if name in SLOW:
            assert rate_factor.max() == 1.0, name
        Ts = (r["T"][-1] - MAT.T_room) / (MAT.T_melt - MAT.T_room)
        assert Ts ** MAT.m > 0.08, name
    # the rate term matters: without it the fast path's final stress would be ~10 % lower
    r = driven["uniaxial tension 100000/s"]
    q = mises(r["tau"])[-1]
    no_rate = MAT.flow_stress(r["ep"][-1], 0.0, r["T"][-2])
    assert q / no_rate - 1 > 0.08


def test_axisymmetric_fe_gauss_points_follow_spg():
    """Homogeneous axisymmetric compression ``F = diag(lr, lz, lr)`` of a distorted 3x3 mesh at
    ~1e4/s: every Gauss point of ``Forces`` (F-bar, temperature state) has spg's plastic
    strain and temperature, and the impact face carries ``pi r^2 sigma_zz``."""
    base = axisymmetric_model(3, 3, R0=1e-3, L0=2e-3, material=MAT)
    X = base.X.copy()
    inner = (X[:, 0] > 1e-12) & (X[:, 0] < 1e-3 - 1e-12) & (X[:, 1] > 1e-12) & (X[:, 1] < 2e-3 - 1e-12)
    X[inner] += 1.2e-4 * np.random.default_rng(5).uniform(-1, 1, (inner.sum(), 2))
    m = fe_model("axisymmetric", skfem.MeshQuad(np.ascontiguousarray(X.T), base.mesh.t),
                 skfem.ElementQuad1(), MAT, 1e-3, 2e-3, 1.0)
    fo = Forces(m)
    mat = spg_material()
    state = mat.initial_state(1, EFFECTS)
    dt = 2e-6
    face = m.X[:, 1] < 1e-12
    for k in range(1, 41):
        lz = np.exp(-0.01 * k)          # log strain rate 0.01 / 2e-6 = 5e3 /s
        lr = np.exp(0.004 * k)          # not isochoric: a pressure as well
        F = np.diag([lr, lz, lr])
        f, _ = fo.step(m.X * np.array([lr, lz]), dt)
        tau, state, _ = mat.update(F[None], state, dt, EFFECTS)
        ep_s, T_s = state["plastic_strain"][0], state["temperature"][0]
        assert np.abs(fo.epo - ep_s).max() <= 1e-9 * ep_s + 1e-15
        assert np.abs(fo.To - T_s).max() <= 1e-9 * (T_s - MAT.T_room) + 1e-12
        sig_zz = tau[0, 1, 1] / (lr * lr * lz)
        assert abs(-f[face, 1].sum() - np.pi * (lr * 1e-3) ** 2 * sig_zz) <= 1e-9 * abs(np.pi * 1e-6 * sig_zz)
    assert ep_s > 0.2 and T_s - MAT.T_room > 50.0
