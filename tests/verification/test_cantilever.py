"""Verification tests of the cantilever convergence study and the cost-of-accuracy helpers.

Targets (docs/method.md section 10): a stable, linearly consistent method converges at rate 2 in
the relative L2 error and 1 in the relative energy error; accepted band 10 % below (>= 1.8,
>= 0.9), rates fitted by least squares over the three finest levels. Tip deflection
u_y(48, 0) = 0.0089000 (closed form, re-derived by ``TimoshenkoBeam.tip_deflection``), accepted
within 0.5 % at the finest level. The errors are measured on a background Gauss rule 4 times
finer than the finest level (never the method's own quadrature).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from verification import cantilever as cant
from verification.common import fitted_rate
from verification.cost import time_to_target

# Small levels for the default run: 4:1 grids of 17x5, 33x9 and 65x17 particles.
LEVELS = (3.0, 1.5, 0.75)
QUAD = cant.QUAD_QUICK  # 4x4 Gauss on cells 0.1875 = finest test level / 4
L2_MIN = (1.0 - cant.RATE_BAND) * cant.EXPECTED["l2"]  # 1.8
ENERGY_MIN = (1.0 - cant.RATE_BAND) * cant.EXPECTED["energy"]  # 0.9
TIP_TOL = 0.005
TIP_EXACT = 0.0089000  # docs/method.md section 10 (Timoshenko & Goodier closed form)

CASES = [("regular", "scni"), ("jitter0.3", "scni"), ("regular", "spg"), ("jitter0.3", "spg+vci")]
# Measured misses (the rate and tip targets above kept, not loosened): on 30 %-jittered particles spg+vci's
# L2 error does not converge at rate 2 and its tip deflection stays above 0.5 %; first-order
# VCI restores the linear patch test but leaves an O(1) integration bias for linearly varying
# stress on irregular particles. Numbers are in reports/cantilever/cantilever.md.
_JITTER_MISS = pytest.mark.xfail(
    strict=True, reason="measured miss of the rate / tip target on jittered particles (spg+vci): "
                        "L2 rate < 1.8 and tip error > 0.5 % at h = 0.75; see reports/cantilever")
CASES_MISS = [("regular", "scni"), ("jitter0.3", "scni"), ("regular", "spg"),
              pytest.param("jitter0.3", "spg+vci", marks=_JITTER_MISS)]


@lru_cache(maxsize=None)
def _series(particles: str, method: str, levels=LEVELS, report: bool = False):
    quad = cant.QUAD_FULL if report else QUAD
    # the default run always recomputes; the report-level run may reuse the study's case cache
    # (its key contains a hash of the spg sources, so a cached case belongs to this code)
    return [cant.cantilever_case(method, h, particles, quad, use_cache=report) for h in levels]


def _fitted(cases, key, n=3):
    cases = sorted(cases, key=lambda c: c["h"])[:n]
    return fitted_rate([c["h"] for c in cases], [c[key] for c in cases])


def test_exact_tip_deflection_matches_benchmark():
    # closed form (Timoshenko & Goodier) vs the tabulated value 0.0089000 (docs/method.md section 10)
    assert cant.beam().tip_deflection == pytest.approx(TIP_EXACT, rel=1e-6)


@pytest.mark.verification
def test_fe_q1_baseline_through_the_study_pipeline():
    # FE baseline of docs/method.md section 10 (scikit-fem Q1, h = 1.5): rel. L2 7.214e-3, rel. energy
    # 8.872e-2, tip 8.8346e-3. Checks the shared error measurement used for every SPG case.
    r = cant.cantilever_case("Q1", 1.5, "regular", QUAD, use_cache=False)
    assert r["l2"] == pytest.approx(7.214e-3, rel=5e-3)
    assert r["energy"] == pytest.approx(8.872e-2, rel=5e-3)
    assert r["tip"] == pytest.approx(8.8346e-3, rel=1e-3)


@pytest.mark.long
@pytest.mark.verification
@pytest.mark.parametrize("particles,method", CASES_MISS)
def test_l2_rate(particles, method):
    rate = _fitted(_series(particles, method), "l2")
    assert rate >= L2_MIN, f"{method} on {particles}: L2 rate {rate:.3f} < {L2_MIN}"


@pytest.mark.long
@pytest.mark.verification
@pytest.mark.parametrize("particles,method", CASES)
def test_energy_rate(particles, method):
    rate = _fitted(_series(particles, method), "energy")
    assert rate >= ENERGY_MIN, f"{method} on {particles}: energy rate {rate:.3f} < {ENERGY_MIN}"


@pytest.mark.long
@pytest.mark.verification
@pytest.mark.parametrize("particles,method", CASES_MISS)
def test_tip_deflection_at_finest_level(particles, method):
    finest = min(_series(particles, method), key=lambda c: c["h"])
    err = finest["tip"] / TIP_EXACT - 1.0
    assert abs(err) <= TIP_TOL, f"{method} on {particles}, h={finest['h']}: tip {finest['tip']:.6e} ({100 * err:+.3f} %)"


@pytest.mark.verification
@pytest.mark.slow
@pytest.mark.parametrize("particles,method", CASES_MISS)
def test_report_levels(particles, method):
    # report-job levels h = 6 ... 0.1875, rates over 0.75, 0.375, 0.1875 (background cells 0.047)
    cases = _series(particles, method, cant.LEVELS_FULL, True)
    l2, en = _fitted(cases, "l2"), _fitted(cases, "energy")
    finest = min(cases, key=lambda c: c["h"])
    tip = finest["tip"] / TIP_EXACT - 1.0
    assert l2 >= L2_MIN, f"L2 rate {l2:.3f}"
    assert en >= ENERGY_MIN, f"energy rate {en:.3f}"
    assert abs(tip) <= TIP_TOL, f"tip error {100 * tip:+.3f} %"


@pytest.mark.verification
@pytest.mark.slow
def test_slab_spg_rates():
    # 3D plane-strain slab: same expected rates; tip u_y(L, 0, W/2) = 0.008138 (plane strain,
    # docs/method.md section 10), within 0.5 % at the finest level
    cases = [cant.slab_case("spg", h, cant.SLAB_QUAD_FULL) for h in cant.SLAB_LEVELS_FULL]
    l2, en = _fitted(cases, "l2"), _fitted(cases, "energy")
    finest = min(cases, key=lambda c: c["h"])
    assert l2 >= L2_MIN, f"slab L2 rate {l2:.3f}"
    assert en >= ENERGY_MIN, f"slab energy rate {en:.3f}"
    assert finest["tip"] == pytest.approx(cant.slab().tip_deflection, rel=TIP_TOL)


# -- cost helpers (pure functions) ----------------------------------------------------------

def test_time_to_target_interpolates_a_power_law_exactly():
    # e = 0.1 t^-1/2 reaches 1e-2 at t = 100; log-log interpolation is exact for a power law
    t = np.array([1.0, 10.0, 1000.0, 1e4])
    r = time_to_target(t, 0.1 * t ** -0.5, 1e-2)
    assert r["status"] == "interpolated"
    assert r["time"] == pytest.approx(100.0, rel=1e-12)
    assert r["bracket"] == (10.0, 1000.0)


def test_time_to_target_reports_a_miss():
    r = time_to_target([1.0, 2.0, 4.0], [0.2, 0.05, 0.03], 0.01)
    assert r["status"] == "not reached" and np.isnan(r["time"])
    assert r["best_error"] == 0.03 and r["best_time"] == 4.0
    assert r["miss_factor"] == pytest.approx(3.0)


def test_time_to_target_at_coarsest_level():
    r = time_to_target([1.0, 3.0], [1e-3, 1e-4], 0.01)
    assert r["status"] == "at the coarsest level" and r["time"] == 1.0
