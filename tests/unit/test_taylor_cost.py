"""The cost arithmetic of the Taylor report (verification/taylor_cost.py) on synthetic data
that follows an exact power law ``err = 10 * t^-0.5`` (so the 1 % target is met at t = 100)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from verification.taylor_cost import target_table, time_to_target


def _cases(times):
    t = np.asarray(times, float)
    return pd.DataFrame(dict(level=[f"c{k}" for k in range(t.size)], cpu_s=t, err=10.0 * t ** -0.5))


def test_interpolation_between_cases_is_exact_on_a_power_law():
    r = time_to_target(_cases([25.0, 400.0, 1600.0]), "err", 1.0)
    assert r["reached"] and r["time_s"] == pytest.approx(100.0, rel=1e-12)
    assert "between c0 and c1" in r["how"]
    assert r["best_err"] == pytest.approx(10.0 / 40.0)


def test_extrapolation_when_no_case_reaches_the_target():
    r = time_to_target(_cases([4.0, 16.0, 36.0]), "err", 1.0)
    assert not r["reached"] and r["time_s"] == pytest.approx(100.0, rel=1e-10)
    assert r["best_err"] == pytest.approx(10.0 / 6.0)


def test_cheapest_case_below_target_and_non_converging_methods():
    r = time_to_target(_cases([400.0, 900.0]), "err", 1.0)
    assert r["reached"] and r["time_s"] == 400.0
    flat = pd.DataFrame(dict(level=["a", "b"], cpu_s=[1.0, 10.0], err=[5.0, 6.0]))
    r = time_to_target(flat, "err", 1.0)
    assert not r["reached"] and np.isnan(r["time_s"]) and "does not fall" in r["how"]
    one = pd.DataFrame(dict(level=["a"], cpu_s=[1.0], err=[5.0]))
    assert np.isnan(time_to_target(one, "err", 1.0)["time_s"])


def test_target_table_has_one_row_per_method_and_quantity():
    df = pd.DataFrame(dict(method=["m", "m", "n"], level=["a", "b", "c"], cpu_s=[1.0, 4.0, 2.0],
                           **{"R_f_err_%": [4.0, 2.0, 0.5], "L_f_err_%": [1.0, 0.5, 0.1]}))
    t = target_table(df, 1.0)
    assert len(t) == 4
    row = t[(t["method"] == "m") & (t["quantity"] == "R_f")].iloc[0]
    assert not row["reached"] and row["cpu_s"] == pytest.approx(16.0)


def test_an_error_that_dips_below_the_target_and_rises_again_has_not_reached_it():
    g = pd.DataFrame(dict(level=["a", "b", "c"], cpu_s=[1.0, 10.0, 30.0], err=[5.0, 0.4, 1.3]))
    r = time_to_target(g, "err", 1.0)
    assert not r["reached"] and np.isnan(r["time_s"]) and "not monotone" in r["how"]
    assert r["best_err"] == pytest.approx(0.4)
    g = pd.DataFrame(dict(level=["a", "b", "c"], cpu_s=[1.0, 10.0, 100.0], err=[0.5, 2.0, 0.2]))
    r = time_to_target(g, "err", 1.0)
    assert r["reached"] and "between b and c" in r["how"]
    assert r["time_s"] == pytest.approx(10.0 * 10.0 ** (np.log(0.5) / np.log(0.1)), rel=1e-12)
