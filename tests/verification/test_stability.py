"""Verification: hard explicit-dynamics cases stay numerically stable with the shipped scheme.

Cases and the pass criterion: ``verification.stability`` (quick sizes here: Taylor bar at
1.6 mm spacing, 2e4 steps of free vibration). A passing run reaches its end time with finite
values and J > 0 at every integration point in every step (the engine stops the run
otherwise) and keeps the energy balance error at or below 2 % (the engine's warning level)
at every output step. Direct nodal integration is run beside it in the report only: it is
allowed to fail there (reports/stability).
"""
from __future__ import annotations

from functools import lru_cache

import pytest

from verification.stability import CASES, ENERGY_BOUND
from verification.stability import run_case as _run_case

pytestmark = [pytest.mark.verification, pytest.mark.usefixtures("single_thread"),
              pytest.mark.filterwarnings("ignore::RuntimeWarning")]


@lru_cache(maxsize=None)
def run_case(case, scheme, quick):
    """One run per case for the whole module (the vibration case serves two tests)."""
    return _run_case(case, scheme, quick)


#: the two high-velocity Taylor impacts cost about 2.5 minutes together: they run with ``-m slow``
#: (and at full size in the stability report); the default run keeps the jittered Taylor bar
SLOW_CASES = ("taylor-1.5x", "taylor-2x")


#: measured miss (reports/stability, and the same message at 8ae4513 and after the layout change):
#: the 2x-velocity Taylor impact inverts a point near the impact face (J = -1.9e-4 at point 302 of
#: particle 1, step 946, t = 29.9 us) after its reference resets; strict, so a fix shows up
TAYLOR_2X_MISS = pytest.mark.xfail(strict=True, reason="measured: taylor-2x stops at J < 0 (step 946, t = 29.9 us)")


def _marks(c):
    if c not in SLOW_CASES:
        return c
    return pytest.param(c, marks=[pytest.mark.slow] + ([TAYLOR_2X_MISS] if c == "taylor-2x" else []))


@pytest.mark.long
@pytest.mark.parametrize("case", [_marks(c) for c in CASES])
def test_spg_stays_stable(case):
    r = run_case(case, "spg", quick=True)
    assert r["status"] == "completed", r["message"]
    assert r["J_min"] > 0.0
    assert r["energy_error_max"] <= ENERGY_BOUND, f"energy balance error {r['energy_error_max']:.3g}"
    if case.startswith("taylor-") and case != "taylor-jitter0.45":
        assert r["resets"] >= 1  # the high-velocity impacts need reference resets (counted)


@pytest.mark.long
def test_long_vibration_keeps_the_soft_pattern_bounded():
    """The pattern is the softest non-rigid mode of DNI on the particles, given 1e-3 m/s. A
    bounded oscillation of stiffness k has amplitude v / sqrt(k) (0.1 um here for spg); the
    largest amplitude over the run must stay within 3x of the largest amplitude in its first
    tenth (no secular growth)."""
    r = run_case("vibration-1e5", "spg", quick=True)
    assert r["cb_stiffness"] > 0
    assert r["cb_amplitude_max"] <= 3.0 * r["cb_amplitude_first_tenth"]
