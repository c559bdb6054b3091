"""Coarse Taylor bar (case A) against the explicit FE reference: the default run's Taylor fact.

The scene is ``verification/scenes/taylor_a.toml`` (3D quarter bar, J2 copper,
227 m/s onto a rigid frictionless wall) at 0.8 mm spacing (1230 particles, 4 particle
spacings across the radius), run to t = 40 us, the time at which the FE footprint has
almost reached its final value (the FE R_f(t) is flat after about 48 us) at half the cost of
the full 80 us.

Reference values at t = 40 us, from ``references/data/taylor_fe_caseA_history.csv``
(``references/explicit_fe.py``, axisymmetric Q1 F-bar, independent of spg):

* finest FE mesh 16x160: L_f = 24.600 mm, R_f = 7.250 mm;
* matched coarse FE mesh 4x40 (radial element size 0.8 mm, the spg spacing):
  L_f = 24.595 mm, R_f = 7.092 mm.

Bands: the FE itself misses the fine-mesh R_f by 2.2 % on the matched coarse mesh
(7.092 vs 7.250) and L_f by 0.02 %. A method of comparable accuracy at this resolution should
stay within about that discretization error of the fine result; we allow 1.5 times the coarse
FE error for R_f (3.3 %, rounded to 3.5 %), and for L_f, whose FE error is far below any
spg-vs-FE modelling difference, the 0.5 % that the project asks of the converged FE against the
published L_f. Both bands are two-sided: a footprint that is too large fails as well.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from verification.common import ROOT

pytestmark = pytest.mark.verification

T_END = 40e-6
FE_FINE = {"L_f": 24.5997, "R_f": 7.2499}     # 16x160 at 40.004 us (history CSV)
FE_COARSE = {"L_f": 24.5946, "R_f": 7.0920}   # 4x40 at 40.011 us (history CSV)
BAND = {"L_f": 0.005, "R_f": 0.035}


def _fe_at(mesh: str, t_us: float) -> dict:
    h = pd.read_csv(ROOT / "references" / "data" / "taylor_fe_caseA_history.csv")
    g = h[(h["model"] == "axisymmetric") & (h["mesh"] == mesh)]
    k = int(np.argmin(np.abs(g["t_us"].to_numpy() - t_us)))
    return {"L_f": float(g["L_f_mm"].iloc[k]), "R_f": float(g["R_f_mm"].iloc[k]), "t_us": float(g["t_us"].iloc[k])}


def test_reference_values_are_those_of_the_fe_history():
    """The constants above are the FE history's rows nearest 40 us (no spg number enters)."""
    for mesh, ref in (("16x160", FE_FINE), ("4x40", FE_COARSE)):
        fe = _fe_at(mesh, 40.0)
        assert abs(fe["t_us"] - 40.0) < 0.1
        assert fe["L_f"] == pytest.approx(ref["L_f"], abs=1e-4)
        assert fe["R_f"] == pytest.approx(ref["R_f"], abs=1e-4)
    # the band on R_f is 1.5 x the coarse FE error, rounded up
    assert BAND["R_f"] >= 1.5 * (1 - FE_COARSE["R_f"] / FE_FINE["R_f"])


@pytest.fixture(scope="module")
def coarse_run():
    from verification.taylor import simulate

    return simulate(0.8, "default", end_time=T_END)


@pytest.mark.long
def test_coarse_taylor_bar_runs_and_conserves_energy(coarse_run):
    r = coarse_run
    assert r["status"] == "completed", r["status"]
    assert r["time_us"] >= 40.0 - 1e-6
    for k in ("L_f_mm", "R_f_mm", "peak_eps", "J_min", "J_max", "energy_error"):
        assert np.isfinite(r[k]), k
    # J > 0 at every integration point is enforced by the run (it stops with J <= 0);
    # the particle averages must be positive too
    assert r["J_min"] > 0.0
    assert r["max_energy_error"] < 0.02


@pytest.mark.xfail(strict=True, reason=(
    "measured with the library default (SCNI, beta = 1): L_f 24.534 mm (-0.27 %, inside its band) but R_f "
    "6.953 mm, -4.1 % against the fine FE 7.250 mm (band 3.5 %) and -2.0 % against the matched coarse FE mesh "
    "4x40 (7.092 mm). The stabilization is the cause (reports/taylor: with beta = 0 the 80 us footprint is "
    "1.8 % above the extrapolated FE at this spacing, but beta = 0 fails the hard cases of reports/stability)"))
@pytest.mark.long
def test_coarse_taylor_bar_length_and_footprint_in_fe_bands(coarse_run):
    r = coarse_run
    L, R = r["L_f_mm"], r["R_f_mm"]
    assert abs(L / FE_FINE["L_f"] - 1.0) <= BAND["L_f"], f"L_f = {L:.4f} mm vs FE {FE_FINE['L_f']} mm"
    assert abs(R / FE_FINE["R_f"] - 1.0) <= BAND["R_f"], f"R_f = {R:.4f} mm vs FE {FE_FINE['R_f']} mm"
