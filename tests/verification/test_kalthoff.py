"""Edge-on impact (Kalthoff-Winkler) at the coarsest level of verification/kalthoff.py.

The plane-strain half model (100 x 100 mm, a 50 mm slit notch one spacing wide, 25 mm from the
symmetry line, the struck face at 16 m/s), h = 2.5 mm (1681 particles, about 35 s on one thread),
the ``principal_stress`` criterion with the ``tip_stress`` calibration sigma_c = K_Ic / sqrt(pi h)
(K_Ic = sqrt(E' G_c), G_c = 22 kJ/m^2), to 90 us.

Facts checked, none from a run of this code:

* the notch is a slit: no point of one face sees a particle of the other (the visibility criterion);
* nothing breaks before the P wave can have reached the notch tip (50 mm / c_d, c_d the
  plane-strain P-wave speed, 8.8 us), and the first bond that breaks anywhere is at the notch tip
  (within 2 h of it);
* the crack from the notch runs at least 30 mm (it leaves the tip rather than arresting);
* its angle to the notch direction is within 70 +- 15 degrees. 70: the experiments (Kalthoff &
  Winkler 1988). The band: on a square set of spacing h the crack is a zigzag of broken bonds whose
  directions are 0, 45 and 90 degrees; over the 20 mm of the fit annulus (10 to 30 mm from the tip)
  one spacing of sideways wander turns the fitted line by atan(2.5 / 20) = 7 degrees, and the
  damage band at this spacing is 2 to 4 spacings wide: twice that, rounded up, 15 degrees.
  The method misses it at this level (the measured angle is in the xfail reason; the study's
  report gives all levels), so the angle test is a strict xfail: it fails the day the angle
  comes inside the band, so that the mark is removed.

The measurement functions are checked on synthetic cracks first.
"""
from __future__ import annotations

import numpy as np
import pytest

from verification import kalthoff as kw

pytestmark = pytest.mark.verification

H_MM = 2.5
BAND = 15.0


def test_the_angle_fit_recovers_a_known_line():
    tip = kw.notch_tip(H_MM * 1e-3)
    rng = np.random.default_rng(1)
    for deg in (30.0, 70.0, 95.0):
        s = np.linspace(0.01, 0.03, 12)
        d = np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg))])
        n = np.array([-d[1], d[0]])
        pts = tip + s[:, None] * d + rng.uniform(-2e-4, 2e-4, (12, 1)) * n
        assert kw.crack_angle(pts, tip) == pytest.approx(deg, abs=1.5)


def test_the_crack_from_the_notch_leaves_out_damage_elsewhere():
    h = H_MM * 1e-3
    tip = kw.notch_tip(h)
    d = np.array([np.cos(np.radians(60.0)), np.sin(np.radians(60.0))])
    path = tip + np.outer(np.arange(1, 16) * h, d)  # a crack grown from the tip, one bond per h
    spall = np.array([[0.09, 0.002], [0.09 + h, 0.002]])  # damage far from it, broken first
    bridge = np.array([[0.07, 0.01]])  # out of reach of either when it breaks
    mid = np.vstack([spall, path, bridge])
    t = np.concatenate([[1e-6, 2e-6], 10e-6 + 1e-7 * np.arange(15), [40e-6]])
    crack, front = kw.crack_from_notch(mid, t, h)
    assert crack.tolist() == list(range(2, 17))
    assert front.tolist() == list(range(2, 17))
    m = kw.measure(mid, t, h)
    assert m["initiation_us"] == pytest.approx(10.0)
    assert m["angle_deg"] == pytest.approx(60.0, abs=1e-6)


@pytest.fixture(scope="module")
def coarse():
    r = kw.simulate(H_MM, "tip_stress")
    r.update(kw.measure(r["mid"], r["t_break"], H_MM * 1e-3))
    return r


@pytest.mark.long
def test_the_crack_starts_at_the_notch_tip_after_the_wave_arrives(coarse):
    r = coarse
    assert r["pairs_across"] == 0
    c_d = np.sqrt(kw.E * (1 - kw.NU) / ((1 + kw.NU) * (1 - 2 * kw.NU) * kw.RHO))
    t_arrive = kw.NOTCH_LENGTH / c_d
    t = np.asarray(r["t_break"])
    assert t.size > 0
    assert t.min() > t_arrive
    tip = kw.notch_tip(H_MM * 1e-3)
    first = np.asarray(r["mid"])[np.argmin(t)]
    assert np.linalg.norm(first - tip) <= 2 * H_MM * 1e-3
    assert r["initiation_us"] == pytest.approx(t.min() * 1e6)
    assert r["length_mm"] >= 30.0


@pytest.mark.long
@pytest.mark.xfail(strict=True, reason="at h = 2.5 mm the crack from the notch runs at 45 degrees to the notch "
                                       "(measured, verification/kalthoff.py; 43 before the resets across the crack, "
                                       "when the run stopped at 79 us) against the experiments' 70 +- 15")
def test_the_crack_angle_is_near_the_experiments(coarse):
    assert coarse["fit_points"] >= 3
    assert abs(coarse["angle_deg"] - 70.0) <= BAND
