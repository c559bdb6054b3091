"""Tension to fracture at the coarse level: spg's force against the axisymmetric FE, and separation.

The scene is ``verification/scenes/tension.toml`` (a quarter of a 5 mm x 20 mm J2 steel bar, ends
pulled apart at 2 x 10 m/s, a 1 % radius reduction at mid-length; verification/tension.py), run
here at the coarsest level of the study, 0.625 mm (R0 / 4, 990 particles), with ``integration =
"spg"``, GMF and the failure effect; the FE reference (``references/tension_fe.py``, independent of
spg) on the matched 4x16 mesh (element size R0 / 4) is run here too.

One run with the critical plastic strain CRITICAL_LOW (instead of the scene's 0.8), so that the bar
parts within the test's budget (about 22 % elongation instead of 57 %):

* the force before necking and before the first broken bond (the means over the elongation
  windows 4-5 % and 9-10 %): the coarse O-grid's polygonal cross section (6 segments per quarter)
  holds 1.14 % less area than the circle (its mass, checked below), which lowers the force by as
  much; divided by that area ratio, the force agrees with the FE within BAND: the FE moves by 0.07
  / 0.01 % (F5 / F10) from 4x16 to 16x64 and spg's area-corrected force by 0.07 / 0.08 % between
  its three levels 0.625 / 0.4167 / 0.3125 mm (reports/tension); the sum, 0.15 %, with a margin of
  about three: 0.5 %;
* separation (the fact of the failure effect, docs/method.md section 12, issue 19): the bonds of
  the weakest section break first and the bar parts there, into two pieces, each holding one end,
  that no pair of the approximation joins (the two ends in different connected components of the
  pair graph); the values stay finite with J > 0 to AFTER of elongation after separation, and the
  pieces move apart.
"""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.verification

LEVEL = 0.625
BAND = 0.005
CRITICAL_LOW = 0.2


@pytest.fixture(scope="module")
def fe():
    from verification.tension import fe_simulate

    return fe_simulate(4)


@pytest.fixture(scope="module")
def pulled():
    from verification.tension import simulate

    return simulate(LEVEL, critical=CRITICAL_LOW, max_elongation=0.3)


def test_the_mass_is_the_polygonal_cross_section(pulled):
    n = 24  # the O-grid polygon of 6 segments per quarter: area ratio n sin(2 pi / n) / (2 pi)
    assert pulled["volume_ratio"] == pytest.approx(n * np.sin(2 * np.pi / n) / (2 * np.pi), rel=1e-4)


def test_force_before_necking_agrees_with_the_fe(pulled, fe):
    assert pulled["e_first_broken"] > 0.1  # the windows lie before failure onset
    for key in ("F5_kN", "F10_kN"):
        spg_f = pulled[key] / pulled["volume_ratio"]
        assert abs(spg_f / fe[key] - 1) < BAND, (key, pulled[key], pulled["volume_ratio"], fe[key])


def test_the_bar_separates_into_two_pieces_with_finite_values(pulled):
    from verification.tension import AFTER

    r = pulled
    assert r["status"] == "completed", r["status"]
    assert r["separated"] and r["e_separated"] >= r["e_first_broken"]
    assert r["elongation"] == pytest.approx(r["e_separated"] + AFTER, abs=1e-3)  # ran on after separating
    assert r["finite"] and r["J_min"] > 0.0
    # each piece holds about half the bar; the particles in neither are free mass points of the crack
    # (a free mass point is a component of its own; no third fragment)
    n = r["particles"]
    assert min(r["bottom_piece"], r["top_piece"]) > 0.4 * n
    assert r["others"] <= r["free"] and r["others"] < 0.05 * n
    # the pieces move apart: the gap grows at up to the 20 m/s of the ends over the time after separation
    assert r["pieces_apart_mm"] > 0.0
    assert r["energy_error"] < 0.02
