"""Verification of the library defaults (small versions of ``verification/ablation.py``).

Every test uses the options of ``spg.LinearModel`` as they are now (read with
``inspect.signature``), so it checks whatever the defaults are. Expected numbers are physical
facts, published or earlier measured values, or the library's accuracy targets (stated below),
never spg output of the same run; FE yardsticks are scikit-fem.
Where the ablation study measured a miss for a specific option set, the test carries an
``xfail(strict=True)`` that applies to exactly that option set, with the measured number in the
reason: the evidence stays visible, and the mark stops applying (the test must then pass or fail
on its merits) as soon as the defaults change. No case touches the report cache.
"""
from __future__ import annotations

import numpy as np
import pytest

from verification import ablation

pytestmark = pytest.mark.verification

DEFAULTS = ablation.full_options({})
#: an option set for which the ablation study (spg commit 4ef2de5) measured a miss of test (c):
#: the library defaults of that commit (deviatoric stabilization, beta = 1/2, axis stress points)
MEASURED_DEVIATORIC = ablation.full_options({"approximation": "gmf", "dilation": 1.5, "integration": "spg",
                                             "vci": False, "beta": 0.5, "stress_points": "axis",
                                             "stabilization": "deviatoric", "support": "box",
                                             "nodal_points": "particle"})

# Cylinder mesh of the tests: the report's 10 x 20 cells (11 x 21 = 231 particles). Coarser meshes
# do not work with the error rule exact.quadrature(40, 80, 4): its outermost Gauss points then lie
# outside the polygonal hull of the particles, where the convex (GMF) approximation is undefined.
SMALL = ablation.CYL_MESH


@pytest.fixture(scope="module")
def incompressible():
    """Cylinder at nu = 0.4999, grading 1 and 4, 10 x 20 cells: Q1 FE and spg (defaults, full, deviatoric)."""
    out = {}
    for g in ablation.CYL_GRADINGS:
        out[("Q1", g)] = ablation.fe_cylinder_case(0.4999, g, *SMALL, use_cache=False)
        out[("defaults", g)] = ablation.cylinder_case(DEFAULTS, 0.4999, g, *SMALL, use_cache=False)
        for stab in ("full", "deviatoric"):
            opts = ablation.full_options({"stabilization": stab})
            out[(stab, g)] = ablation.cylinder_case(opts, 0.4999, g, *SMALL, use_cache=False)
    return out


@pytest.mark.parametrize("grading", ablation.CYL_GRADINGS)
def test_defaults_do_not_lock(incompressible, grading):
    # Target: the library with its defaults must not lock at nu = 0.4999. Fact used as the
    # contrast: fully integrated Q1 locks on this problem (about 72 % error measured earlier on 11 x 21 particles),
    # so a discretization with < 5 % L2 error on the same nodes does not lock.
    q1 = incompressible[("Q1", grading)]
    spg_ = incompressible[("defaults", grading)]
    assert q1["l2"] > 0.30
    assert spg_["status"] == "ok"
    assert spg_["l2"] < ablation.LOCKING_L2


@pytest.mark.parametrize("grading", ablation.CYL_GRADINGS)
def test_deviatoric_stabilization_beats_full_near_incompressibility(incompressible, grading):
    # docs/method.md section 4: the full-C stabilization penalizes volumetric strain gradients with the bulk
    # modulus (measured earlier on 11 x 21 particles: 15 % radial error vs 1.6 % with the deviatoric part only, a factor ~9);
    # the test asks for the weaker factor 3 on the L2 error.
    full = incompressible[("full", grading)]
    dev = incompressible[("deviatoric", grading)]
    assert full["status"] == dev["status"] == "ok"
    assert full["l2"] >= 3.0 * dev["l2"]


@pytest.mark.xfail(condition=DEFAULTS == MEASURED_DEVIATORIC, strict=True,
                   reason="measured (ablation, 10x20 cylinder, grading 4, nu=0.3): with "
                          "stabilization='deviatoric' the energy error is 5.03e-2 vs Q1 4.15e-2 (ratio 1.21 > 1.1); "
                          "target of the library ('at least as accurate as Q1 FE on the same nodes')")
def test_defaults_energy_error_on_graded_curved_set_not_worse_than_q1():
    # Target: at least as accurate as Q1 FE on the same nodes, also on graded and
    # curved-boundary particle sets. Same nodes (annulus_mesh(10, 20, grading=4)), same conditions,
    # same polar background quadrature; 1.1 allows 10 % for "as accurate as".
    q1 = ablation.fe_cylinder_case(0.3, 4.0, *ablation.CYL_MESH, use_cache=False)
    spg_ = ablation.cylinder_case(DEFAULTS, 0.3, 4.0, *ablation.CYL_MESH, use_cache=False)
    assert spg_["status"] == "ok"
    assert spg_["energy"] <= 1.1 * q1["energy"]


@pytest.mark.long
def test_critical_time_step_sanity_band():
    # Sanity band, not a sharp fact: the SPG stable step 2/omega_max on the free 12 x 12 square
    # (lumped mass) must be of the order of the fully integrated Q1 step on the same grid, within a
    # factor [0.3, 3] (both are O(h / c_d); a much smaller step means a spuriously stiff mode, a much
    # larger one a missing stiffness scale).
    q1 = ablation.q1_spectrum_case(use_cache=False)
    rec = ablation.spectrum_case(DEFAULTS, use_cache=False)
    assert rec["status"] == "ok"
    ratio = np.sqrt(q1["omega2_max"] / rec["omega2_max"])
    assert 0.3 <= ratio <= 3.0


@pytest.fixture(scope="module")
def square_reference():
    """Converged P2 free-square spectrum (n = 16 agrees with n = 32 to ~1e-4, references/modal tests)."""
    return ablation.fe_reference(16, ablation.FE_REF_COUNT, use_cache=False)


def _spectrum(options, reference):
    rec = ablation.spectrum_case(options, use_cache=False)
    assert rec["status"] == "ok"
    return ablation.spectrum_metrics(rec, reference, ablation.q1_spectrum_case(use_cache=False))


@pytest.mark.long
def test_defaults_have_no_spurious_modes(square_reference):
    # A stable discretization has no checkerboard-like mode in the low spectrum: every one of the
    # first 20 modes has a Q1 Rayleigh quotient (same nodes) close to its own eigenvalue (smooth
    # modes: ~1, spurious ones: O(1/h^2), > 20 on this grid), and no eigenvalue intrudes below the
    # cut between P2 eigenvalues 4 and 5 (26 % gap).
    m = _spectrum(DEFAULTS, square_reference)
    assert m["spurious"] == 0
    assert m[f"intr {ablation.CUTS[0]}|{ablation.CUTS[0] + 1}"] <= 0


@pytest.mark.long
def test_spurious_mode_count_detects_weak_stabilization(square_reference):
    # docs/method.md section 10 (table of spectra): with beta = 1/2 and dilation 2.0 a weakly stabilized pair intrudes into
    # the low spectrum of the free 12 x 12 square (axis points, full-C stabilization). The
    # metric used for the defaults above must see it.
    opts = ablation.full_options({"beta": 0.5, "dilation": 2.0, "stabilization": "full", "integration": "spg",
                                  "vci": False, "stress_points": "axis"})
    m = _spectrum(opts, square_reference)
    assert m["spurious"] >= 2
    assert m[f"intr {ablation.CUTS[0]}|{ablation.CUTS[0] + 1}"] >= 1
