"""Stop conditions of the explicit FE reference (references.explicit_fe.Run; issue 19, "Hard
cases side by side with FE"): J <= 0 at a Gauss point, a stable step below 1e-3 of the first.

* a case built to invert: one axisymmetric element in free flight (no wall, a material of
  negligible stiffness) with the velocity ``v_z = -Z / T`` has ``F = diag(1, 1 - t / T, 1)``
  (F_rr, F_zz, F_thth = r / R) exactly, so ``J = 1 - t / T`` at every Gauss point reaches 0 at
  ``t = T`` (the stress stays of order 1 Pa until J is close to 0): the run must stop there
  (within one step) naming J, and not before;
* a stable step below 1e-3 of the first stops the run before the step is taken;
* case A on the coarsest mesh (4 x 40) meets no stop condition and gives the numbers of the
  committed mesh study ``references/data/taylor_fe_caseA.csv`` (written before the checks
  existed; the checks only read the state).
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from references.explicit_fe import (CASE_A, Material, Run, axisymmetric_model, mesh_model,
                                    run_taylor, taylor_run)

pytestmark = pytest.mark.verification

DATA = Path(__file__).resolve().parents[2] / "references" / "data" / "taylor_fe_caseA.csv"


def _free_flight(T, dt):
    soft = Material(rho=8930.0, E=1.0, nu=0.3, A=1e12)   # stresses of order 1 Pa: free flight
    m = axisymmetric_model(1, 1, R0=1e-3, L0=1e-3, material=soft)
    v = np.zeros_like(m.X)
    v[:, 1] = -m.X[:, 1] / T
    return Run(m, v, t_end=2.0 * T, wall=False, fixed_dt=dt)


def test_inverting_element_stops_at_J_zero():
    T, dt = 1e-5, 1e-7                      # J = 1 - t / T reaches 0 after T / dt = 100 steps
    run = _free_flight(T, dt)
    run.advance()
    assert run.status == "stopped"
    assert run.stop_reason.startswith("J = "), run.stop_reason
    assert T - 1e-9 * T <= run.stop_time <= T + dt * (1 + 1e-9)
    assert run.stop_step in (100, 101)
    res = run.result()
    assert res.status == "stopped" and res.stop_step == run.stop_step
    assert res.history["t"][-1] < run.stop_time      # the history ends before the bad state


def test_small_stable_step_stops_before_the_step():
    run = taylor_run(mesh_model("axi", "2x20"), label="2x20")
    run.dt_meas = 0.5e-3 * run.dt_first             # as if the measured step had dropped
    run.advance()
    assert run.status == "stopped" and run.stop_step == 0 and run.stop_time == 0.0
    assert "below 0.001 of the first" in run.stop_reason


def test_case_A_coarse_runs_to_the_end_with_the_committed_numbers():
    with open(DATA) as fh:
        row = next(r for r in csv.DictReader(fh) if r["model"] == "axisymmetric" and r["mesh"] == "4x40")
    res = run_taylor(mesh_model("axi", "4x40"), v0=CASE_A["v0"], t_end=CASE_A["t_end"], label="4x40")
    assert res.status == "completed" and res.stop_reason == ""
    assert res.steps == int(row["steps"])
    assert f"{res.L_f * 1e3:.4f}" == row["L_f_mm"]
    assert f"{res.R_f * 1e3:.4f}" == row["R_f_mm"]
    assert f"{res.energy_error:.3e}" == row["energy_error"]
