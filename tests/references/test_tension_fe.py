"""The axisymmetric tension FE (references/tension_fe.py) against closed forms and its own
invariants; spg is not involved.

Closed form: a perfect bar (no imperfection) pulled with frictionless grips from the homogeneous
stretching velocity stays homogeneous, ``F = sigma A0 exp(-eps)``, ``eps = ln(1 + e)``
(references.tension_fe.homogeneous_force). The run is dynamic (10 m/s each end, 1000 1/s); the
axial velocity field is linear in Z and needs no acceleration, the radial one decelerates as the
bar thins (``a_r ~ (eps_dot / 2)^2 r``: a radial stress ``rho a_r R ~ 3 kPa``, 1e-5 of the flow
stress), and the start from the elastic radial velocity leaves a radial ringing; bound 0.5 % on
the mean over 1 % of elongation (the ringing of the step force averages out within it).
"""
import numpy as np
import pytest

from references import tension_fe as fe

pytestmark = pytest.mark.verification


@pytest.fixture(scope="module")
def perfect():
    return fe.run_tension(4, elongation=0.35, delta=0.0, profile_at=(0.3,))


@pytest.fixture(scope="module")
def imperfect():
    return fe.run_tension(4, elongation=0.6, profile_at=(0.6,))


def test_perfect_bar_is_the_homogeneous_closed_form(perfect):
    h = perfect.history
    assert perfect.status == "completed"
    for e in (0.05, 0.1, 0.2, 0.3, 0.35):
        F = fe.mean_force(h["t"], h["F"], e - 0.01, e)
        F0 = fe.homogeneous_force(e - 0.005)
        assert abs(F / F0 - 1) < 5e-3, (e, F, F0)
    # homogeneous: the lateral surface stays straight at R0 / sqrt(1 + e) (less the elastic volume
    # change, sigma (1 - 2 nu) / E = 1e-3)
    z, r = perfect.profiles[0.3].T
    assert np.ptp(r) < 1e-6 * fe.TENSION["R0"]
    assert r.mean() == pytest.approx(fe.TENSION["R0"] / np.sqrt(1.3), rel=2e-3)


def test_the_imperfect_bar_necks_at_mid_length_after_its_force_maximum(imperfect):
    res = imperfect
    h = res.history
    assert res.status == "completed"
    e = np.arange(0.02, 0.6 + 1e-9, 0.01)
    F = np.array([fe.mean_force(h["t"], h["F"], a - 0.01, a) for a in e])
    e_max = e[np.argmax(F)]
    # the weakest (mid-length) section reaches Considere's strain first: the maximum is at or before
    # the homogeneous bar's (elongation exp(1/3) - 1 = 0.396), and after it the force falls
    e_c = np.expm1(fe.considere_strain())
    assert 0.3 < e_max <= e_c + 0.01
    assert F[-1] < 0.9 * F.max()
    # the neck is at mid-length, far thinner than the homogeneous bar at 60 %
    r_neck = h["rec_r_neck"][-1]
    assert r_neck < 0.8 * fe.TENSION["R0"] / np.sqrt(1.6)
    z, r = res.profiles[0.6].T
    assert r_neck == r.min() and z[np.argmin(r)] == 0.0


def test_energy_balance(imperfect, perfect):
    # stored elastic energy + plastic work + kinetic = initial kinetic + the work of the driven ends,
    # to the start-up error of the elastic-plastic transition (the first steps, of a tiny scale):
    # bound 1e-3 at the end
    for res in (imperfect, perfect):
        assert res.energy_error < 1e-3
