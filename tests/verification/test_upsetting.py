"""Upsetting at the coarse level: spg's press force and barrel against the axisymmetric FE.

The scene is ``verification/scenes/upsetting.toml`` (an eighth of a D0 = H0 = 10 mm J2 copper
cylinder, platen 10 m/s, to 50 % height; verification/upsetting.py), run here at the coarsest level
of the study, 1.25 mm (R0 / 4, 150 particles, about 2 s each), with the library defaults; the FE
reference (``references/upsetting_fe.py``, independent of spg) on the matched 4x4 mesh (element
size R0 / 4) is run here too.

Tolerance of the press force (the mean over the reduction windows 18-20 % and 28-30 %), from the
measured mesh dependence (reports/upsetting, friction 0.1): the FE moves by 0.2 / 0.4 % (F20 /
F30) from 4x4 to 32x32; spg by 0.8 % from 1.25 to 0.625 mm; the coarse O-grid's polygonal cross
section holds 1.14 % less area than the circle (its mass, checked below), which lowers the force
by as much. Sum 2.3 %, rounded to 2.5 %. Frictionless, the force is also compared with the
homogeneous closed form corrected by that area: bound 0.5 % (the radial inertia of the flow adds
0.1 % at 30 %, the FE itself differs from the closed form by up to 0.2 % in these windows).
"""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.verification

LEVEL = 1.25
BAND = 0.025


def _fe(mu):
    from verification.upsetting import fe_simulate

    return fe_simulate(4, mu)


@pytest.fixture(scope="module")
def spg_runs():
    from verification.upsetting import simulate

    return {mu: simulate(LEVEL, mu) for mu in (0.0, 0.1, 0.3)}


def test_fe_reference_barrels_more_with_friction():
    # the reference itself (no spg): friction raises the force and the barrel, frictionless is homogeneous
    r = {mu: _fe(mu) for mu in (0.0, 0.1, 0.3)}
    assert abs(r[0.0]["barrel_mm"]) < 1e-9
    assert 0.1 < r[0.1]["barrel_mm"] < r[0.3]["barrel_mm"]
    assert r[0.0]["F30_kN"] < r[0.1]["F30_kN"] < r[0.3]["F30_kN"]


@pytest.mark.long
def test_frictionless_force_is_the_closed_form_of_the_discrete_area(spg_runs):
    from references.upsetting_fe import frictionless_force

    r = spg_runs[0.0]
    assert r["status"] == "completed"
    # the O-grid polygon of 6 segments per quarter: area ratio n sin(2 pi / n) / (2 pi), n = 24
    n = 24
    assert r["volume_ratio"] == pytest.approx(n * np.sin(2 * np.pi / n) / (2 * np.pi), rel=1e-9)
    for red, key in ((0.2, "F20_kN"), (0.3, "F30_kN")):
        F0 = frictionless_force((red - 0.01) * 5e-3) / 1e3 * r["volume_ratio"]
        assert abs(r[key] / F0 - 1) < 0.005, (key, r[key], F0)
    assert abs(r["barrel_mm"]) < 1e-6


@pytest.mark.long
def test_press_force_friction_01_agrees_with_fe(spg_runs):
    r, fe = spg_runs[0.1], _fe(0.1)
    assert r["status"] == "completed" and r["max_energy_error"] < 1e-3
    for key in ("F20_kN", "F30_kN"):
        assert abs(r[key] / fe[key] - 1) < BAND, (key, r[key], fe[key])


@pytest.mark.long
def test_friction_barrels_the_cylinder(spg_runs):
    # frictionless: homogeneous (no barrel); the barrel grows with friction (as in the FE)
    b = {mu: spg_runs[mu]["barrel_mm"] for mu in spg_runs}
    assert abs(b[0.0]) < 1e-6
    assert 0.1 < b[0.1] < b[0.3]
    assert spg_runs[0.3]["R_top_mm"] < spg_runs[0.1]["R_top_mm"] < spg_runs[0.0]["R_top_mm"]


@pytest.mark.xfail(strict=True, reason=(
    "measured with the library default (SCNI, beta = 1) at 1.25 mm: F20 / F30 +6.1 / +8.7 % against the "
    "matched FE 4x4 (+7.8 / +10.8 % against 32x32; the same at 0.833 and 0.625 mm), barrel 1.10 mm against "
    "the FE's 1.96 mm: the top face slides out instead of the free surface folding onto the platen. The "
    "stabilization is the cause: with beta = 0 the same runs are within 1.6 % of the FE (see "
    "test_without_stabilization_friction_03_agrees_with_fe and reports/upsetting)"))
@pytest.mark.long
def test_press_force_friction_03_agrees_with_fe(spg_runs):
    r, fe = spg_runs[0.3], _fe(0.3)
    for key in ("F20_kN", "F30_kN"):
        assert abs(r[key] / fe[key] - 1) < BAND, (key, r[key], fe[key])


@pytest.mark.long
def test_without_stabilization_friction_03_agrees_with_fe():
    # the probe behind the xfail above: beta = 0 (not the default). At friction 0.3 the FE itself
    # moves by 1.6 / 1.9 % (F20 / F30) from 4x4 to 32x32 (the free surface folds onto the platen
    # node by node), so the band is the friction-0.1 band plus 1.5 %: 4 %. The barrel: the FE moves by
    # 5 % from 4x4 to 32x32, spg beta0 by 0.31 mm (16 % of its 0.625 mm value) from 1.25 to 0.625 mm
    # (1.64 -> 1.95 mm): bound 25 %
    from verification.upsetting import simulate

    r, fe = simulate(LEVEL, 0.3, "beta0"), _fe(0.3)
    for key in ("F20_kN", "F30_kN"):
        assert abs(r[key] / fe[key] - 1) < BAND + 0.015, (key, r[key], fe[key])
    assert abs(r["barrel_mm"] / fe["barrel_mm"] - 1) < 0.25
