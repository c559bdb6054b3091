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


#: cases where the default is measured to stop (a failure of the method, kept visible: strict, so
#: that a fix shows up as XPASS): taylor-3x at the quick 1.6 mm, J < 0 at an integration point at
#: t = 12.5 us (reports/quick/stability, python -m verification --study stability --quick)
FAILING_CASES = {"taylor-3x": "the default stops at J <= 0 at 3x the case-A velocity (reports/stability)"}


def _marks(c):
    marks = [pytest.mark.slow] if c in SLOW_CASES or c in FAILING_CASES else []
    if c in FAILING_CASES:
        marks.append(pytest.mark.xfail(reason=FAILING_CASES[c], strict=True))
    return pytest.param(c, marks=marks) if marks else c


@pytest.mark.long
@pytest.mark.parametrize("case", [_marks(c) for c in CASES])
def test_default_stays_stable(case):
    """The library default (SCNI, co-rotational stabilization, resets) at the quick sizes: all but
    taylor-3x complete (measured; at the report's 1.2 mm the 2x-velocity bar stops at J < 0,
    reports/stability)."""
    r = run_case(case, "default", quick=True)
    assert r["status"] == "completed", r["message"]
    assert r["J_min"] > 0.0
    assert r["energy_error_max"] <= ENERGY_BOUND, f"energy balance error {r['energy_error_max']:.3g}"
    if case.startswith("taylor-") and case != "taylor-jitter0.45":
        assert r["resets"] >= 1  # the high-velocity impacts need reference resets (counted)


@pytest.mark.long
def test_long_vibration_keeps_the_soft_pattern_bounded():
    """The pattern is the softest non-rigid mode of DNI on the particles, given 1e-3 m/s. A
    bounded oscillation of stiffness k has amplitude v / sqrt(k) (a few um here); the
    largest amplitude over the run must stay within 3x of the largest amplitude in its first
    tenth (no secular growth). Measured with the default: stiffness 7.8e9 1/s^2, amplitude 2.5e-6 m in
    the first tenth, 2.8e-6 m over the run."""
    r = run_case("vibration-1e5", "default", quick=True)
    assert r["cb_stiffness"] > 0
    assert r["cb_amplitude_max"] <= 3.0 * r["cb_amplitude_first_tenth"]
