"""The axisymmetric upsetting FE (references/upsetting_fe.py) against closed forms and its own
invariants; spg is not involved.

Closed form: frictionless upsetting is homogeneous, ``F = (sigma_y + H eps) / (1 + H / E) pi R0^2
H0 / H`` (references.upsetting_fe.frictionless_force). The run is dynamic (platen 10 m/s); the
radial inertia of the homogeneous flow, ``a_r = 3/4 (v_p / h)^2 r`` (h the half height), adds a mean
pressure ``rho 3/16 (v_p / h)^2 R^2``: 0.1 % of the flow stress at 30 % reduction, 0.3 % at 50 %;
the kinematic platen makes the force ring from step to step (means over 2 % of reduction are
compared). Bound: 1 % (the inertia at 50 % three times over).
"""
import numpy as np
import pytest

from references import upsetting_fe as fe

pytestmark = pytest.mark.verification


@pytest.fixture(scope="module")
def runs():
    out = {}
    for mu in (0.0, 0.3):
        r = fe.UpsetRun(4, friction=mu)
        r.advance()
        out[mu] = r
    return out


def test_frictionless_force_is_the_homogeneous_closed_form(runs):
    run = runs[0.0]
    res = run.result()
    H0, v = fe.UPSET["H0"], fe.UPSET["v_p"]
    for red in (0.1, 0.2, 0.3, 0.4, 0.5):
        t0, t1 = (red - 0.02) * H0 / 2 / v, red * H0 / 2 / v
        F = fe.mean_force(res.history["t"], res.history["impulse"], t0, t1)
        F0 = fe.frictionless_force(0.5 * (t0 + t1) * v)
        assert abs(F / F0 - 1) < 0.01, (red, F, F0)
    # homogeneous: the lateral surface stays straight, at R0 sqrt(H0 / H) less the elastic volume change
    assert res.barrel == pytest.approx(0.0, abs=1e-9)
    assert res.R_max == pytest.approx(fe.UPSET["R0"] * np.sqrt(2.0), rel=3e-3)


def test_coulomb_bound_and_friction_effects(runs):
    # the friction impulse of every node and step is at most mu times its normal impulse (the
    # stick / slip correction), so in sum; friction raises the force and barrels the cylinder
    r0, r3 = runs[0.0], runs[0.3]
    assert r3.friction_impulse <= 0.3 * np.sum(r3.steps_imp) * (1 + 1e-12)
    assert r3.friction_impulse > 0.5 * 0.3 * np.sum(r3.steps_imp)  # it mostly slips
    assert r0.friction_impulse == 0.0
    a, b = r0.result(), r3.result()
    assert b.barrel > 0.1 * fe.UPSET["R0"] and b.R_top < a.R_top
    assert b.W_c > a.W_c


def test_energy_balance(runs):
    # stored elastic energy + plastic work + kinetic = initial kinetic + platen work, to the
    # start-up error of the elastic-plastic transition (the first steps; measured 4e-2 of the
    # then tiny platen work at step 20, falling to 7e-5 of the total at the end): bound 1e-3 at the end
    for run in runs.values():
        assert run.result().energy_error < 1e-3
