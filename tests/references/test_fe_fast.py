"""The fused FE force kernel (references.fe_fast) against the straightforward one it replaces.

``references.fe_fast.element_forces`` claims the floating-point operations of
``references.explicit_fe._element_forces_plain`` + the sequential scatter, in the same order
(tuples in registers instead of small arrays, a node gather instead of the scatter). So the
two must agree exactly, not merely to round-off: nodal forces, elastic energy, plastic work
and the whole history (F-bar gradient, ``be``, plastic strain, temperature), step after step
on a deformed mesh far into the plastic range, for the axisymmetric Q1 and the hex8 models,
J2 with linear hardening (case A) and Johnson-Cook with rate and heating (steel case), with
and without F-bar, and the elastic trial of the stable-step estimate. A result independent of
the numba thread count (race-free gather) is checked with all threads against one, and the
committed coarse Taylor rows are recomputed (slow).
"""
from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pandas as pd
import pytest

from references.explicit_fe import (CASE_A, CASE_STEEL, CASES, Forces, _row, axisymmetric_model,
                                    mesh_model, quarter_model, run_taylor)

pytestmark = [pytest.mark.verification, pytest.mark.long]


def deformed(model, k):
    """Step ``k`` of a non-uniform compression with a smooth perturbation (strains ~ 0.03 k,
    far beyond yield), the same positions for both kernels."""
    X, R0 = model.X, model.R0
    s = np.array([1.0, -1.3, 0.5])[: X.shape[1]] if X.shape[1] == 3 else np.array([0.6, -1.3])
    pert = 0.05 * R0 * np.sin(X * (k + 3) / R0) * (k + 1) / 4
    return X * (1.0 + 0.03 * (k + 1) * s * (1.0 + X[:, -1:] / model.L0)) + pert


MODELS = {
    "axi-A": lambda: axisymmetric_model(3, 5, material=CASE_A["material"]),
    "axi-steel": lambda: axisymmetric_model(3, 5, material=CASE_STEEL["material"]),
    "hex-A": lambda: quarter_model(1, 1, 3, material=CASE_A["material"]),
    "hex-steel": lambda: quarter_model(1, 1, 3, material=CASE_STEEL["material"]),
}


@pytest.mark.parametrize("fbar", [True, False])
@pytest.mark.parametrize("name", sorted(MODELS))
def test_fast_kernel_equals_plain_kernel(name, fbar):
    m = MODELS[name]()
    fast, plain = Forces(m, fbar, "fast"), Forces(m, fbar, "plain")
    for k in range(5):
        x = deformed(m, k)
        f1, U1 = fast.step(x, 1e-7)
        f2, U2 = plain.step(x, 1e-7)
        assert np.array_equal(f1, f2) and U1 == U2 and fast.Wp == plain.Wp
        for a, b in ((fast.Fo, plain.Fo), (fast.beo, plain.beo), (fast.epo, plain.epo),
                     (fast.To, plain.To)):
            assert np.array_equal(a, b)
        xt = x * 1.001
        assert np.array_equal(fast.trial(xt), plain.trial(xt))
    assert np.abs(f1).max() > 0.0 and fast.epo.min() > 0.05   # every Gauss point yielded
    if "steel" in name:
        assert fast.To.min() > m.material.T_room + 10.0        # and heated


def test_fast_kernel_thread_count_independent():
    m = quarter_model(2, 2, 6, material=CASE_STEEL["material"])
    old = numba.get_num_threads()
    out = []
    try:
        for nt in (1, numba.config.NUMBA_NUM_THREADS):
            numba.set_num_threads(nt)
            fo = Forces(m)
            for k in range(3):
                f, _ = fo.step(deformed(m, k), 1e-7)
            out.append((f.copy(), fo.epo.copy(), fo.To.copy()))
    finally:
        numba.set_num_threads(old)
    for a, b in zip(*out):
        assert np.array_equal(a, b)


DATA = Path(__file__).resolve().parents[2] / "references" / "data"


@pytest.mark.slow
@pytest.mark.parametrize("case, stem", [("A", "taylor_fe_caseA"), ("steel", "taylor_fe_steel")])
def test_committed_coarse_rows_are_what_the_code_computes(case, stem):
    """Re-run the 4x40 mesh of each committed Taylor table with the fast kernel: its row and
    its history (about every microsecond) are reproduced to the printed digits. For case A the
    table was computed by the former straightforward kernel (before issue 17), so this is also
    the check that the fast kernel and the in-place stepping change no result."""
    c = CASES[case]
    res = run_taylor(mesh_model("axi", "4x40", c), v0=c["v0"], t_end=c["t_end"], label="4x40")
    table = pd.read_csv(DATA / f"{stem}.csv", dtype=str, keep_default_na=False)  # "nan" as written
    row = table[(table["model"] == "axisymmetric") & (table["mesh"] == "4x40")].iloc[0]
    got = _row(res)
    for col in ("L_f_mm", "R_f_mm", "R_f_plane_mm", "R_contact_mm", "lip_mm", "peak_eps",
                "energy_error", "max_energy_error", "steps") + (("D_f_mm", "length_mm", "z_min_mm",
                                                                 "T_max_K") if case == "steel" else ()):
        assert str(got[col]) == row[col], col
    hist = pd.read_csv(DATA / f"{stem}_history.csv")
    hist = hist[(hist["model"] == "axisymmetric") & (hist["mesh"] == "4x40")]
    h = res.history
    for _, r in hist.iterrows():
        k = int(np.argmin(np.abs(h["t"] * 1e6 - r["t_us"])))
        assert abs(h["t"][k] * 1e6 - r["t_us"]) < 5e-4
        assert abs(h["L_f"][k] * 1e3 - r["L_f_mm"]) <= 0.6e-4
        assert abs(h["R_f"][k] * 1e3 - r["R_f_mm"]) <= 0.6e-4
        assert abs(h["T"][k] - r["kinetic_J"]) <= 0.6e-4
