"""Finite-strain materials: each test checks a closed-form fact with a stated tolerance.

Facts used (Simo 1992, CMAME 99:61; Simo & Hughes 1998, Computational Inelasticity, ch. 9;
Johnson & Cook 1983):

* Hencky elasticity linearises to the isotropic small-strain tangent and is objective;
* with the logarithmic return map, a uniaxial stress path is exactly the 1D model
  ``tau = E (eps - ep)``, ``tau = sigma_f(ep)`` in the total log strain ``eps``; for linear
  hardening ``tau = sigma_y + E_t (eps - sigma_y / E)``, ``E_t = E H / (E + H)``;
* after a plastic step the Mises stress equals the flow stress (consistency), the plastic flow
  is isochoric (``det Cp = 1``) and the plastic history is invariant under a superposed
  rotation;
* Johnson-Cook with ``B = 0`` is perfect plasticity, with ``n = 1`` linear hardening; at a
  constant strain rate the perfectly plastic steady state has ``ep_dot = eps_dot``, so the flow
  stress is ``A (1 + C ln(eps_dot / eps_dot0))``; the temperature rises by
  ``taylor_quinney * dw / (rho c)``.
"""
from __future__ import annotations

import numpy as np
import pytest

import spg
from spg.core.errors import InputError, InputTypeError, SolverError
from spg.materials import J2Plasticity, JohnsonCook, LinearElastic, von_mises

E, NU = 200e3, 0.3          # MPa
SY, H = 250.0, 2000.0       # MPa
PL = frozenset({"plasticity"})


def rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def random_rotation(rng):
    Q, R = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1.0
    return Q


def rotate_back(R, tau):
    """``R^T tau R`` for one R and stresses (P, 3, 3)."""
    return np.einsum("ki,pkl,lj->pij", R, tau, R)


def uniaxial_step(mat, state, eps, dt, effects, lt0=1.0):
    """Stress update at axial log strain ``eps`` with the lateral stretch solved so that
    tau_22 = tau_33 = 0 (Newton on ln lt, central-difference slope; converged to 1e-13 of the
    axial stress plus a round-off floor 1e-14 E). Returns (tau, new state, dw, lt) for the single point."""
    la = np.exp(eps)

    def resid(x):
        F = np.diag([la, np.exp(x), np.exp(x)])[None]
        tau, new, dw = mat.update(F, state, dt, effects)
        return tau[0, 1, 1], (tau, new, dw)

    x = np.log(lt0)
    floor = 1e-14 * mat.E  # round-off of a principal stress computed from log strains
    for _ in range(50):
        r, out = resid(x)
        if abs(r) <= 1e-13 * abs(out[0][0, 0, 0]) + floor:
            return (*out, np.exp(x))
        h = 1e-7
        slope = (resid(x + h)[0] - resid(x - h)[0]) / (2 * h)
        x -= r / slope
    raise AssertionError("lateral Newton did not converge")


def uniaxial_path(mat, strains, dt, effects, state=None):
    state = mat.initial_state(1, effects) if state is None else state
    taus, eps_p, states, dws = [], [], [], []
    lt = 1.0
    for e in strains:
        tau, state, dw, lt = uniaxial_step(mat, state, e, dt, effects, lt)
        taus.append(tau[0])
        states.append(state)
        dws.append(dw[0])
        eps_p.append(state["plastic_strain"][0] if "plastic_strain" in state else 0.0)
    return np.array(taus), np.array(eps_p), states, np.array(dws)


def shear_path(gammas, stretch=0.0):
    """Simple shear F = I + gamma e1 e2 (plus an optional axial stretch), (steps, 1, 3, 3)."""
    Fs = []
    for g in gammas:
        F = np.eye(3)
        F[0, 1] = g
        F[0, 0] += stretch * g
        Fs.append(F[None])
    return Fs


# -- Hencky elasticity ------------------------------------------------------------------------------

def test_hencky_small_strain_tangent_is_linear_elasticity():
    """Central-difference tangent of tau at F = I (h = 1e-5, truncation O(h^2)) equals
    LinearElastic.elasticity(3) to 1e-8 relative; the skew part of grad u does not enter."""
    mat = LinearElastic(E, NU)
    h = 1e-5
    voigt = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]
    D = np.zeros((6, 6))
    rng = np.random.default_rng(3)
    for k, (i, j) in enumerate(voigt):
        G = np.zeros((3, 3))
        if i == j:
            G[i, i] = 1.0
        else:  # engineering shear gamma = 1 plus an arbitrary skew (rotation) part
            w = rng.standard_normal()
            G[i, j] = 0.5 + w
            G[j, i] = 0.5 - w
        Fp = (np.eye(3) + h * G)[None]
        Fm = (np.eye(3) - h * G)[None]
        tp = mat.update(Fp, {}, 0.0)[0][0]
        tm = mat.update(Fm, {}, 0.0)[0][0]
        d = (tp - tm) / (2 * h)
        D[:, k] = [d[a, b] for a, b in voigt]
    C = mat.elasticity(3)
    assert np.abs(D - C).max() / np.abs(C).max() < 1e-8


def test_hencky_closed_form_and_rigid_rotations():
    """tau = lambda tr(ln V) 1 + 2 mu ln V (ln V from numpy's eigh) to 1e-12; R F leaves R^T tau R
    unchanged to 1e-12 (90 degrees and random R); a pure rotation gives zero stress."""
    mat = LinearElastic(E, NU)
    rng = np.random.default_rng(0)
    F = np.eye(3) + 0.3 * rng.standard_normal((20, 3, 3))
    F[np.linalg.det(F) < 0, :, 0] *= -1.0
    tau, state, dw = mat.update(F, {}, 0.0)
    assert state == {} and np.all(dw == 0.0)
    ev, Q = np.linalg.eigh(np.einsum("pik,pjk->pij", F, F))
    lnv = 0.5 * np.log(ev)
    lam, mu = mat.elastic_moduli()
    ref = np.einsum("pik,pk,pjk->pij", Q, lam * lnv.sum(1)[:, None] + 2 * mu * lnv, Q)
    scale = np.abs(ref).max()
    assert np.abs(tau - ref).max() / scale < 1e-12
    for R in [rot_z(np.pi / 2), random_rotation(rng), random_rotation(rng)]:
        tau_r = mat.update(np.einsum("ij,pjk->pik", R, F), {}, 0.0)[0]
        assert np.abs(rotate_back(R, tau_r) - tau).max() / scale < 1e-12
        tau0 = mat.update(R[None], {}, 0.0)[0]
        assert np.abs(tau0).max() < 1e-12 * E


def test_linear_elastic_keeps_small_strain_api():
    mat = LinearElastic(1.0, 0.25, plane="strain")
    lam, mu = mat.lame
    assert mat.elastic_moduli() == (lam, mu)
    assert np.isclose(mat.bulk_modulus, lam + 2 * mu / 3)
    assert mat.elasticity(2).shape == (3, 3)
    assert np.allclose(mat.deviatoric_elasticity(2) @ np.array([1.0, 1.0, 0.0]), 0.0)
    assert np.isclose(mat.wave_speed(2.0, 2), np.sqrt((lam + 2 * mu) / 2.0))
    with pytest.raises(InputError, match="plane"):
        LinearElastic(1.0, 0.3, plane="stress").update(np.eye(3)[None], {}, 0.0)


# -- J2 ---------------------------------------------------------------------------------------------

def test_j2_uniaxial_linear_hardening_closed_form():
    """Uniaxial Kirchhoff stress vs total log strain: E eps below yield, sigma_y + E_t (eps -
    sigma_y/E) above, E_t = E H/(E + H); ep = (tau - sigma_y)/H; tolerance 1e-8 of sigma_y.
    Tension to 5 %, then unloading elastically and reloading in compression."""
    mat = J2Plasticity(E, NU, SY, H)
    strains = np.linspace(0.0, 0.05, 51)[1:]
    tau, ep, states, _ = uniaxial_path(mat, strains, 0.0, PL)
    Et = E * H / (E + H)
    exact = np.where(strains <= SY / E, E * strains, SY + Et * (strains - SY / E))
    assert np.abs(tau[:, 0, 0] - exact).max() < 1e-8 * SY
    assert np.abs(ep - np.maximum(exact - SY, 0.0) / H).max() < 1e-8 * SY / E
    assert np.abs(tau[:, 1, 1]).max() < 1e-8 * SY and np.abs(tau[:, 2, 2]).max() < 1e-8 * SY
    # unload: elastic with slope E from the last point while |tau| < flow stress
    t_end, ep_end = tau[-1, 0, 0], ep[-1]
    back = np.linspace(0.05, 0.0, 26)[1:]
    tau_b, ep_b, _, _ = uniaxial_path(mat, back, 0.0, PL, state=states[-1])
    flow = SY + H * ep_end
    elastic = E * (back - 0.05) + t_end > -flow
    assert np.abs(tau_b[elastic, 0, 0] - (t_end + E * (back[elastic] - 0.05))).max() < 1e-8 * SY
    assert np.all(ep_b[elastic] == ep_end)
    # reverse yield in compression: tau = -(sigma_y + H ep), ep = ep_end + |d eps_p|
    yielded = ~elastic
    assert yielded.any()
    tau_c = tau_b[yielded, 0, 0]
    assert np.abs(-tau_c - (SY + H * ep_b[yielded])).max() < 1e-8 * SY
    # total strain = elastic + plastic (axial plastic strain decreases by the new plastic strain)
    eps_p_axial = ep_end - (ep_b[yielded] - ep_end)
    assert np.abs(tau_c / E + eps_p_axial - back[yielded]).max() < 1e-12 + 1e-8 * SY / E


def test_j2_simple_shear_consistency_monotone_isochoric():
    """Simple shear to gamma = 0.5 (10 points with different stretches): after yield the Mises
    Kirchhoff stress equals sigma_y + H ep to 1e-10, ep is nondecreasing and strictly increasing
    once yielded, and det Cp = 1 to 1e-12."""
    mat = J2Plasticity(E, NU, SY, H)
    gam = np.linspace(0.0, 0.5, 101)[1:]
    stretches = np.linspace(-0.2, 0.2, 10)
    state = mat.initial_state(10, PL)
    ep_old = state["plastic_strain"].copy()
    yielded_once = np.zeros(10, bool)
    for g in gam:
        F = np.tile(np.eye(3), (10, 1, 1))
        F[:, 0, 1] = g
        F[:, 0, 0] += stretches * g
        tau, state, dw = mat.update(F, state, 0.0, PL)
        ep = state["plastic_strain"]
        plastic = ep > ep_old
        q = von_mises(tau)
        if plastic.any():
            flow = mat.flow_stress(ep[plastic])
            assert np.abs(q[plastic] - flow).max() / SY < 1e-10
            assert np.all(dw[plastic] > 0)
        assert np.all(dw[~plastic] == 0.0)
        assert np.all(q <= mat.flow_stress(ep) * (1 + 1e-12))
        assert np.all(ep >= ep_old)
        assert np.all(plastic[yielded_once])  # monotone loading keeps yielding
        yielded_once |= plastic
        assert np.abs(np.linalg.det(state["Cp_inv"]) - 1.0).max() < 1e-12
        ep_old = ep.copy()
    assert yielded_once.all() and ep_old.min() > 0.1


def test_j2_rotation_after_yield():
    """After yield, a 90-degree rotation (and a random one) superposed on the next steps,
    F_rot = R F, gives R^T tau(R F) R = tau(F) to 1e-10 and the same plastic history."""
    mat = J2Plasticity(E, NU, SY, H)
    rng = np.random.default_rng(5)
    P = 10
    G = 0.02 * rng.standard_normal((P, 3, 3))
    state = mat.initial_state(P, PL)
    for k in range(1, 11):
        _, state, _ = mat.update(np.eye(3) + k * G, state, 0.0, PL)
    assert state["plastic_strain"].min() > 0.0
    for R in [rot_z(np.pi / 2), random_rotation(rng)]:
        s_ref, s_rot = state, state
        for k in range(11, 16):
            F = np.eye(3) + k * G
            tau, s_ref, _ = mat.update(F, s_ref, 0.0, PL)
            tau_r, s_rot, _ = mat.update(np.einsum("ij,pjk->pik", R, F), s_rot, 0.0, PL)
            scale = np.abs(tau).max()
            assert np.abs(rotate_back(R, tau_r) - tau).max() / scale < 1e-10
            assert np.abs(s_rot["plastic_strain"] - s_ref["plastic_strain"]).max() < 1e-12
            assert np.abs(s_rot["Cp_inv"] - s_ref["Cp_inv"]).max() < 1e-10


def test_update_leaves_input_state_untouched():
    mat = J2Plasticity(E, NU, SY, H)
    state = mat.initial_state(3, PL)
    copy = {k: v.copy() for k, v in state.items()}
    F = np.tile(np.diag([1.05, 0.98, 0.98]), (3, 1, 1))
    tau1, new, _ = mat.update(F, state, 0.0, PL)
    assert new["plastic_strain"].min() > 0
    for k in state:
        assert np.array_equal(state[k], copy[k]) and new[k] is not state[k]
    tau2, _, _ = mat.update(F, state, 0.0, PL)  # a rejected step repeated: identical result
    assert np.array_equal(tau1, tau2)


# -- Johnson-Cook -----------------------------------------------------------------------------------

def test_johnson_cook_B0_is_perfect_plasticity():
    """B = 0, C = 0, m arbitrary (no thermal effect): uniaxial Kirchhoff stress = A after yield to
    1e-10, identical to J2 with zero hardening."""
    jc = JohnsonCook(E, NU, A=SY, B=0.0, n=0.5, C=0.0, m=2.5)
    j2 = J2Plasticity(E, NU, SY, 0.0)
    strains = np.linspace(0.0, 0.03, 31)[1:]
    for eff in [PL, frozenset({"plasticity", "rate_dependence"})]:
        tau, ep, _, _ = uniaxial_path(jc, strains, 1e-3, eff)
        after = strains > SY / E
        assert np.abs(tau[after, 0, 0] - SY).max() < 1e-10 * SY
        assert np.abs(tau[~after, 0, 0] - E * strains[~after]).max() < 1e-10 * SY
    tau2, ep2, _, _ = uniaxial_path(j2, strains, 0.0, PL)
    assert np.abs(tau - tau2).max() < 1e-10 * SY and np.abs(ep - ep2).max() < 1e-12


def test_johnson_cook_n0_is_perfect_plasticity_at_A_plus_B():
    """n = 0 (ep^0 = 1, also at ep = 0): uniaxial stress A + B after yield to 1e-10."""
    jc = JohnsonCook(E, NU, A=SY, B=100.0, n=0.0)
    strains = np.linspace(0.0, 0.03, 31)[1:]
    tau, ep, _, _ = uniaxial_path(jc, strains, 0.0, PL)
    after = strains > (SY + 100.0) / E
    assert np.abs(tau[after, 0, 0] - (SY + 100.0)).max() < 1e-10 * SY
    assert np.all(ep[~after] == 0.0) and np.all(ep[after] > 0.0)


def test_johnson_cook_n1_matches_j2():
    """n = 1 (Newton) equals J2 with hardening B (closed form) to 1e-10 on a random 3D path."""
    jc = JohnsonCook(E, NU, A=SY, B=H, n=1.0)
    j2 = J2Plasticity(E, NU, SY, H)
    rng = np.random.default_rng(11)
    P = 10
    G = 0.01 * rng.standard_normal((P, 3, 3))
    s1, s2 = jc.initial_state(P, PL), j2.initial_state(P, PL)
    for k in range(1, 21):
        F = np.einsum("ij,pjk->pik", rot_z(0.1 * k), np.eye(3) + k * G)
        t1, s1, w1 = jc.update(F, s1, 0.0, PL)
        t2, s2, w2 = j2.update(F, s2, 0.0, PL)
        assert np.abs(t1 - t2).max() < 1e-10 * np.abs(t2).max()
        assert np.abs(s1["plastic_strain"] - s2["plastic_strain"]).max() < 1e-10 * SY / E
        assert np.abs(w1 - w2).max() <= 1e-10 * max(np.abs(w2).max(), 1e-300)
    assert s2["plastic_strain"].min() > 0


def test_johnson_cook_rate_factor():
    """Uniaxial at constant log strain rate 10/s with B = 0: every plastic step satisfies
    Mises tau = A (1 + C ln(dep/(dt eps_dot0))) to 1e-10, and the steady state (ep_dot = eps_dot)
    has tau = A (1 + C ln(eps_dot/eps_dot0)) to 1e-10, i.e. exactly (1 + C ln rate) times the
    rate-independent result."""
    A, C, e0, rate = SY, 0.02, 1e-3, 10.0
    jc = JohnsonCook(E, NU, A=A, B=0.0, n=1.0, C=C, eps_dot0=e0)
    eff = frozenset({"plasticity", "rate_dependence"})
    dt = 2e-5
    strains = rate * dt * np.arange(1, 201)
    tau, ep, _, _ = uniaxial_path(jc, strains, dt, eff)
    dep = np.diff(np.concatenate([[0.0], ep]))
    plastic = dep > 0
    expected = A * (1 + C * np.log(np.maximum(dep[plastic] / (dt * e0), 1.0)))
    assert np.abs(von_mises(tau[plastic]) - expected).max() < 1e-10 * A
    factor = 1 + C * np.log(rate / e0)
    tau0, _, _, _ = uniaxial_path(jc, strains, dt, PL)  # same material without the rate effect
    assert np.abs(tau[-1, 0, 0] - A * factor) < 1e-10 * A
    assert np.abs(tau[-1, 0, 0] / tau0[-1, 0, 0] - factor) < 1e-10
    # a rate below eps_dot0 does not soften: the factor is clamped at 1
    jc_slow = JohnsonCook(E, NU, A=A, B=0.0, n=1.0, C=C, eps_dot0=1e6)
    tau_s, _, _, _ = uniaxial_path(jc_slow, strains[:60], dt, eff)
    assert np.abs(tau_s[-1, 0, 0] - A) < 1e-10 * A


def test_johnson_cook_adiabatic_heating_and_softening():
    """SI units; with thermal_softening: T_{n+1} - T_n = taylor_quinney dw/(rho c) to 1e-10,
    dw = Mises(tau_{n+1}) dep (plastic work), total rise = taylor_quinney W/(rho c), and the
    flow stress at each plastic step is (A + B ep^n)(1 - T*^m) at the step's initial T."""
    rho, c, beta = 7800.0, 450.0, 0.9
    jc = JohnsonCook(200e9, 0.3, A=300e6, B=500e6, n=0.3, m=1.1, T_room=293.0, T_melt=1793.0,
                     heat_capacity=c, taylor_quinney=beta, density=rho)
    eff = frozenset({"plasticity", "thermal_softening"})
    state = jc.initial_state(4, eff)
    assert np.all(state["temperature"] == 293.0)
    W = np.zeros(4)
    stretch = np.array([0.0, 0.3, -0.3, 1.0])
    for g in np.linspace(0.0, 1.0, 81)[1:]:
        F = np.tile(np.eye(3), (4, 1, 1))
        F[:, 0, 1] = g
        F[:, 0, 0] += stretch * g
        tau, new, dw = jc.update(F, state, 0.0, eff)
        dep = new["plastic_strain"] - state["plastic_strain"]
        dT = new["temperature"] - state["temperature"]
        assert np.abs(dT - beta * dw / (rho * c)).max() <= 1e-10 * max(np.abs(dT).max(), 1e-300)
        assert np.abs(dw - von_mises(tau) * dep).max() <= 1e-10 * max(dw.max(), 1e-300)
        pl = dep > 0
        if pl.any():
            flow = jc.flow_stress(new["plastic_strain"][pl], temperature=state["temperature"][pl])
            assert np.abs(von_mises(tau[pl]) - flow).max() < 1e-10 * 300e6
        W += dw
        state = new
    rise = state["temperature"] - 293.0
    assert rise.min() > 50.0
    assert np.abs(rise - beta * W / (rho * c)).max() < 1e-10 * rise.max()


def test_newton_failure_names_the_point(monkeypatch):
    jc = JohnsonCook(E, NU, A=SY, B=500.0, n=0.3)
    state = jc.initial_state(3, PL)
    F = np.tile(np.eye(3), (3, 1, 1))
    F[1, 0, 1] = 0.1  # only point 1 yields
    monkeypatch.setattr(spg.materials.base, "NEWTON_MAXIT", 1)
    with pytest.raises(SolverError, match="point 1"):
        jc.update(F, state, 0.0, PL)


def test_inverted_point_is_named():
    F = np.tile(np.eye(3), (4, 1, 1))
    F[2, 0, 0] = -1.0
    with pytest.raises(InputError, match="point 2"):
        LinearElastic(E, NU).update(F, {}, 0.0)


# -- effects ------------------------------------------------------------------------------------------

def test_effects_allocate_only_what_they_need():
    le = LinearElastic(E, NU)
    j2 = J2Plasticity(E, NU, SY, H)
    jc = JohnsonCook(E, NU, SY, 100.0, 0.5, C=0.01, heat_capacity=450.0, density=7.8e-9)
    assert le.effects_supported == frozenset()
    assert j2.effects_supported == frozenset({"plasticity"})
    assert jc.effects_supported == spg.materials.EFFECTS
    for m in (le, j2, jc):
        assert m.initial_state(5) == {}
        tau, st, dw = m.update(np.tile(np.eye(3) * 1.01, (5, 1, 1)), {}, 0.0)  # elastic scene
        assert st == {} and np.all(dw == 0)
    assert set(j2.initial_state(5, PL)) == {"Cp_inv", "plastic_strain"}
    assert set(jc.initial_state(5, PL)) == {"Cp_inv", "plastic_strain"}
    assert set(jc.initial_state(5, {"plasticity", "rate_dependence"})) == {"Cp_inv", "plastic_strain"}
    st = jc.initial_state(5, {"plasticity", "thermal_softening"}, temperature=400.0)
    assert set(st) == {"Cp_inv", "plastic_strain", "temperature"} and np.all(st["temperature"] == 400.0)
    assert st["Cp_inv"].shape == (5, 3, 3) and np.array_equal(st["Cp_inv"][3], np.eye(3))


def test_unsupported_effects_are_refused():
    with pytest.raises(InputError, match="plasticity"):
        LinearElastic(E, NU).initial_state(2, {"plasticity"})
    with pytest.raises(InputError, match="plasticity"):
        LinearElastic(E, NU).update(np.eye(3)[None], {}, 0.0, {"plasticity"})
    with pytest.raises(InputError, match="thermal_softening"):
        J2Plasticity(E, NU, SY, H).initial_state(2, {"plasticity", "thermal_softening"})
    with pytest.raises(InputError, match="heat_capacity"):
        JohnsonCook(E, NU, SY, 0.0, 1.0, density=7800.0).initial_state(2, {"plasticity", "thermal_softening"})
    with pytest.raises(InputError, match="density"):
        JohnsonCook(E, NU, SY, 0.0, 1.0, heat_capacity=450.0).initial_state(2, {"plasticity", "thermal_softening"})
    jc = JohnsonCook(E, NU, SY, 0.0, 1.0, C=0.1)
    with pytest.raises(InputError, match="needs 'plasticity'"):
        jc.initial_state(2, {"rate_dependence"})
    with pytest.raises(InputError, match="unknown"):
        jc.initial_state(2, {"plastisity"})
    eff = {"plasticity", "rate_dependence"}
    with pytest.raises(InputError, match="dt"):
        jc.update(np.eye(3)[None], jc.initial_state(1, eff), -1.0, eff)
    # dt = 0 with a rate term: no plastic increment in zero time (unbounded rate factor), so the
    # elastic trial with the committed history, far beyond the yield stress, state unchanged
    st = jc.initial_state(1, eff)
    F = np.diag([1.05, 1.0 / 1.05, 1.0])[None]
    tau, new, dw = jc.update(F, st, 0.0, eff)
    tau_el, _, _ = LinearElastic(E, NU).update(F, {}, 0.0)
    assert np.allclose(tau, tau_el, rtol=1e-13, atol=0) and dw[0] == 0.0
    assert new["plastic_strain"][0] == 0.0 and np.array_equal(new["Cp_inv"], st["Cp_inv"])
    with pytest.raises(InputError, match="Cp_inv"):
        jc.update(np.eye(3)[None], {}, 1.0, eff)


# -- bad parameters -----------------------------------------------------------------------------------

@pytest.mark.parametrize("make, name", [
    (lambda: LinearElastic(0.0, 0.3), "E"),
    (lambda: LinearElastic(-1.0, 0.3), "E"),
    (lambda: LinearElastic(1.0, 0.5), "nu"),
    (lambda: LinearElastic(1.0, -1.0), "nu"),
    (lambda: LinearElastic(np.inf, 0.3), "E"),
    (lambda: LinearElastic(np.array(-2.0), 0.3), "E"),
    (lambda: J2Plasticity(E, NU, 0.0, H), "yield_stress"),
    (lambda: J2Plasticity(E, NU, SY, -1.0), "hardening"),
    (lambda: J2Plasticity(E, 0.6, SY, H), "nu"),
    (lambda: J2Plasticity(E, NU, SY, H, density=-1.0), "density"),
    (lambda: JohnsonCook(E, NU, A=SY, B=1.0, n=-0.1), "n"),
    (lambda: JohnsonCook(E, NU, A=0.0, B=1.0, n=0.1), "A"),
    (lambda: JohnsonCook(E, NU, A=SY, B=-1.0, n=0.1), "B"),
    (lambda: JohnsonCook(E, NU, A=SY, B=1.0, n=0.1, C=-0.1), "C"),
    (lambda: JohnsonCook(E, NU, A=SY, B=1.0, n=0.1, eps_dot0=0.0), "eps_dot0"),
    (lambda: JohnsonCook(E, NU, A=SY, B=1.0, n=0.1, m=0.0), "m"),
    (lambda: JohnsonCook(E, NU, A=SY, B=1.0, n=0.1, T_melt=293.0), "T_melt"),
    (lambda: JohnsonCook(E, NU, A=SY, B=1.0, n=0.1, T_room=2000.0), "T_melt"),
    (lambda: JohnsonCook(E, NU, A=SY, B=1.0, n=0.1, heat_capacity=0.0), "heat_capacity"),
    (lambda: JohnsonCook(E, NU, A=SY, B=1.0, n=0.1, taylor_quinney=1.5), "taylor_quinney"),
])
def test_bad_values_raise_input_error(make, name):
    with pytest.raises(InputError, match=rf"\b{name}\b"):
        make()


@pytest.mark.parametrize("make, name", [
    (lambda v: LinearElastic(v, 0.3), "E"),
    (lambda v: LinearElastic(1.0, v), "nu"),
    (lambda v: J2Plasticity(E, NU, v, H), "yield_stress"),
    (lambda v: J2Plasticity(E, NU, SY, v), "hardening"),
    (lambda v: JohnsonCook(E, NU, A=SY, B=1.0, n=v), "n"),
    (lambda v: JohnsonCook(E, NU, A=SY, B=1.0, n=0.5, T_melt=v), "T_melt"),
])
@pytest.mark.parametrize("value", [None, 1.0 + 2.0j, "200", True])
def test_bad_types_raise_input_type_error(make, name, value):
    with pytest.raises(InputTypeError, match=rf"\b{name}\b"):
        make(value)
