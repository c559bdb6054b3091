"""Zero-energy-mode verification (docs/method.md sections 4 and 10), small versions of
``verification/modes.py``.

Every expected number below is a mathematical fact or comes from docs/method.md section 10 / the
references (scikit-fem P2, Q1/H8), never from spg output. No case touches the report cache.
"""
from __future__ import annotations

import numpy as np
import pytest

from references.modal import cut_between, intruder_count
from verification import modes

pytestmark = pytest.mark.verification

# Cuts between FE eigenvalues k | k+1 that are used below: every well-separated pair (relative gap
# > 2 %) among the first ten FE eigenvalues of the free square.
KMAX = 9


# --------------------------------------------------------------------------------- 1. torus
@pytest.mark.parametrize("dilation", [1.5, 2.0])
@pytest.mark.parametrize("dim,n", [(2, 8), pytest.param(3, 6, marks=pytest.mark.long)])
@pytest.mark.parametrize("integration,stabilization", [("dni", "full"), ("spg", "full"), ("spg", "deviatoric"),
                                                       ("scni", "deviatoric"), ("scni", "full")])
def test_torus_zero_count(dim, n, integration, stabilization, dilation):
    # docs/method.md section 4: DNI on a periodic lattice has 2 translations + 6 spurious zeros in 2D; in 3D the
    # same parity argument (2^3 parity classes x 3 components) gives 24. MNSP leaves the d translations
    # (with the full or the deviatoric C in the stabilization: neither vanishes on a non-zero strain
    # gradient of a parity pattern).
    # SCNI's sub-cell stabilization samples smoothed strains away from the node as well: d zeros.
    expected = {("dni", 2): 8, ("dni", 3): 24, ("spg", 2): 2, ("spg", 3): 3, ("scni", 2): 2,
                ("scni", 3): 3}[(integration, dim)]
    r = modes.torus_zero_count(dim, n, integration, dilation, stabilization=stabilization)
    assert r["zeros"] == expected
    # the count must not hinge on the 1e-10 threshold: the next eigenvalue is far above it
    assert r["next_gap"] > 1e-6


# ------------------------------------------------------------------------ 2. free square
@pytest.fixture(scope="module")
def fe_square():
    """Converged P2 free-square spectrum: n = 16 agrees with n = 32 to ~1e-4 relative, far inside the
    separation of every cut used here (> 2 %)."""
    return modes.fe_reference(2, 16, 20, use_cache=False)


def _cuts(ref):
    return [k for k in modes.well_separated_cuts(ref) if k <= KMAX]


def test_fe_pair_7_8_is_degenerate(fe_square):
    # The square's symmetry makes FE eigenvalues 7 and 8 an exact pair (15.23, 15.23 in the P2 row of
    # docs/method.md section 10), so a cut "between 7 and 8" does not exist; the tests use the cuts 6|7 and 8|9 around it.
    with pytest.raises(ValueError):
        cut_between(fe_square, 7)
    assert {6, 8} <= set(_cuts(fe_square))


# The spg configurations under test: spg.LinearModel's defaults and the configuration of the paper
# (Wu et al. 2018: b = 1/2, D = 1.5, axis, full C); the same configuration when the library defaults are those.
SPG = modes.MAIN_SPG


@pytest.fixture(scope="module")
def square12():
    return {s: modes.free_body_spectrum(2, 12, s, use_cache=False) for s in [modes.DEFAULT_DNI] + SPG}


@pytest.fixture(scope="module")
def square16():
    return {s: modes.free_body_spectrum(2, 16, s, use_cache=False) for s in [modes.DEFAULT_DNI] + SPG}


def test_free_square_12_spurious_modes(square12):
    # docs/method.md section 10: DNI shows spurious modes (far below the FE spectrum), MNSP follows the FE spectrum.
    # A mode is spurious when its energy on the fully integrated Q1 grid of the same nodes exceeds
    # SPURIOUS_RATIO = 5 times its own eigenvalue: smooth modes have 1 + O(h^2), checkerboard-like
    # ones O(1/h^2) (Q1 checkerboard quotient ~ 240 on this grid against omega^2 = O(1)).
    spurious = {s: int(np.sum(np.asarray(r["spurious_index"]) > modes.SPURIOUS_RATIO)) for s, r in square12.items()}
    for s in SPG:
        assert spurious[s] == 0, s
    assert spurious[modes.DEFAULT_DNI] >= 1
    # three rigid modes, zero to round-off relative to the first elastic eigenvalue
    for r in square12.values():
        assert np.max(np.abs(r["rigid"])) < 1e-8 * r["eigenvalues"][0]


def test_free_square_12_dni_intruders(square12, fe_square):
    # docs/method.md section 10: DNI has spurious eigenvalues far below the FE ones -> intruders below every cut.
    w = square12[modes.DEFAULT_DNI]["eigenvalues"]
    for k in _cuts(fe_square):
        assert intruder_count(w, fe_square, cut_between(fe_square, k)) >= 1, k


@pytest.mark.xfail(strict=True, reason=(
    "measured: on 12x12 particles spg (both configurations) has 2 intruders below the 6|7 cut and 1 below 8|9; "
    "they are physical modes with spurious index ~1.1 that are too soft (FE 15.23 pair at 13.9, 20.35 at "
    "16.0-16.2), not spurious modes; they are gone at 16x16 (next test). The scni default likewise: 2 below "
    "6|7 and 1 below 8|9 (its 7th/8th pair at 14.02 vs FE 15.23, 9th at 17.08 vs 20.35; 0 spurious modes "
    "among the first 20), none at 16x16. Recorded in reports/modes/modes.md."))
@pytest.mark.parametrize("scheme", SPG)
def test_free_square_12_spg_no_intruders_around_pair_7_8(square12, fe_square, scheme):
    # Study plan: no intruders below the cut "between FE eigenvalues 7 and 8" on 12x12 particles. That
    # cut is degenerate (see above); the two well-defined cuts around it are 6|7 and 8|9.
    w = square12[scheme]["eigenvalues"]
    assert [intruder_count(w, fe_square, cut_between(fe_square, k)) for k in (6, 8)] == [0, 0]


@pytest.mark.long
def test_free_square_16_no_intruders(square16, fe_square):
    # MNSP follows the FE spectrum with no intruders (docs/method.md section 10): on the next refinement of the
    # study (16x16 particles) the default spg has exactly the FE count below every well-separated cut
    # among the first ten FE eigenvalues, including 6|7 and 8|9 around the 7/8 pair; DNI's spurious
    # branch does not go away (intruders below every cut).
    w_dni = square16[modes.DEFAULT_DNI]["eigenvalues"]
    for k in _cuts(fe_square):
        cut = cut_between(fe_square, k)
        for s in SPG:
            assert intruder_count(square16[s]["eigenvalues"], fe_square, cut) == 0, (s, k)
        assert intruder_count(w_dni, fe_square, cut) >= 1, k


# ----------------------------------------------------------------- 3. Rayleigh quotients
@pytest.fixture(scope="module")
def torus_rq():
    return {(dim, s): modes.rayleigh_case(dim, cells, s, periodic=True, use_cache=False)
            for dim, cells in ((2, 12), (3, 6)) for s in [modes.DEFAULT_DNI] + SPG}


@pytest.mark.parametrize("dim", [2, 3])
def test_rayleigh_torus(torus_rq, dim):
    # docs/method.md section 4: on a uniform lattice the nodal derivative operator is antisymmetric, so
    # checkerboard / saw-tooth patterns have zero strain at every node: DNI's quotient is exactly zero
    # (round-off). MNSP samples the strain away from the nodes and must keep an O(1) fraction of the
    # fully integrated Q1/H8 value for the checkerboard; we require at least 10 %.
    for r in torus_rq[(dim, modes.DEFAULT_DNI)]:
        assert abs(r["ratio"]) < 1e-12, r
    for s in SPG:
        for r in torus_rq[(dim, s)]:
            if r["pattern"].startswith("checker"):
                assert r["ratio"] >= 0.1, (s, r)
    # with the full C in the stabilization every pattern keeps >= 10 %
    for r in torus_rq[(dim, modes.PAPER_SPG)]:
        assert r["ratio"] >= 0.1, r


@pytest.mark.xfail(strict=True, reason=(
    "measured: with the deviatoric stabilization (the multiple-stress-point rule, b = 0.5, axis) the longitudinal saw-tooth ((-1)^i in u_x "
    "and its rotations) keeps only 8.3 % (2D torus) / 6.3 % (3D torus) of the Q1/H8 quotient; its strain "
    "gradient is largely volumetric, which the deviatoric C does not penalize. Recorded in "
    "reports/modes/modes.md."))
@pytest.mark.parametrize("dim", [2, 3])
def test_rayleigh_torus_deviatoric_sawtooth(torus_rq, dim):
    # The same 10 % requirement for every pattern with the deviatoric stabilization.
    for r in torus_rq[(dim, "spg b=0.5 D=1.5 axis dev")]:
        assert r["ratio"] >= 0.1, r


@pytest.mark.parametrize("dim", [2, 3])
def test_rayleigh_torus_default_keeps_every_pattern(torus_rq, dim):
    # The library default (smoothed strains on sub-cells, deviatoric stabilization) must keep at least
    # 10 % of the fully integrated Q1/H8 quotient for every checkerboard and saw-tooth pattern: the
    # sub-cell gradients of a saw-tooth are not purely volumetric, unlike the stress-point differences.
    for r in torus_rq[(dim, modes.DEFAULT_SPG)]:
        assert r["ratio"] >= 0.1, r


def test_rayleigh_open_grid_2d():
    # Open grid: the spg quotients stay >= 10 % of Q1 (as on the torus). DNI's interior rows give zero
    # energy (as on the torus), only the boundary layer stores energy: O(n) boundary nodes with energy
    # O(E) each (2D) against the Q1 value O(E n^2), so DNI / Q1 ~ 1/n: going from 11 to 23 cells must
    # multiply it by ~11/23 (we allow 0.7x .. 1.3x of that for the O(1/n^2) corner terms).
    small = {s: modes.rayleigh_case(2, 11, s, use_cache=False) for s in [modes.DEFAULT_DNI] + SPG}
    large = {s: modes.rayleigh_case(2, 23, s, use_cache=False) for s in [modes.DEFAULT_DNI] + SPG}
    for grid in (small, large):
        for s in SPG:
            for r in grid[s]:
                assert r["ratio"] >= 0.1, (s, r)
            for rd, rs in zip(grid[modes.DEFAULT_DNI], grid[s]):
                assert rd["pattern"] == rs["pattern"]
                assert 0.0 < rd["ratio"] < rs["ratio"], (s, rd, rs)
    for a, b in zip(small[modes.DEFAULT_DNI], large[modes.DEFAULT_DNI]):
        q = b["ratio"] / a["ratio"]
        assert 0.7 * 11 / 23 <= q <= 1.3 * 11 / 23, (a["pattern"], q)


# --------------------------------------------------------------------------- 4. dynamics
STEPS = 1000
# Amplitudes are in units of s = |P v0|_M / omega_ref: the pattern part of the initial velocity
# divided by omega_ref = sqrt(smallest Q1 pattern Rayleigh quotient). A pattern oscillating at omega
# reaches |P v0| / omega; with spg pattern quotients of about 10 % of Q1 or more (section 3) omega >=
# sqrt(0.1) omega_ref, i.e. <= 3.2 s, and BOUND = 10 s leaves a factor 3 for the coupling to the other
# modes (the patterns are not eigenvectors).
BOUND = 10.0


@pytest.fixture(scope="module")
def dyn():
    return {(p, s): modes.dynamic_run(20, p, s, STEPS, use_cache=False)
            for p in (False, True) for s in [modes.DEFAULT_DNI] + SPG}


def test_dynamics_energy(dyn):
    # Leapfrog on a linear symmetric system conserves 1/2 v^{n+1/2} M v^{n+1/2} + 1/2 d^n K d^{n+1}
    # exactly; only round-off may change it.
    for r in dyn.values():
        assert r["energy_mod_dev"] < 1e-10


def test_dynamics_torus(dyn):
    # On the torus the DNI patterns are exact null vectors of the symmetric K and the lumped mass is
    # uniform, so (q^T M d)'' = -q^T K d = 0: the pattern displacement grows exactly linearly,
    # a(t) = a(v0) t, without bound. spg stiffens the patterns: bounded.
    dni = dyn[(True, modes.DEFAULT_DNI)]
    assert modes.linear_growth_error(dni) < 1e-6
    assert dni["amp_final"] / dni["scale"] > 10 * BOUND
    for s in SPG:
        sp = dyn[(True, s)]
        assert max(sp["amp"]) / sp["scale"] <= BOUND, s


def test_dynamics_free_plate(dyn):
    # Free plate: spg's pattern amplitude stays below the bound. The boundary rows give DNI's patterns
    # a small stiffness, so they cannot grow without bound, but their content sits in the spurious
    # branch with omega^2 = O(1) instead of omega^2 = O(Q1 quotient) ~ 10^2 .. 10^3 on this grid: the
    # same kick must give a clearly larger pattern amplitude (we require more than 2x spg's).
    dni = dyn[(False, modes.DEFAULT_DNI)]
    for s in SPG:
        sp = dyn[(False, s)]
        assert max(sp["amp"]) / sp["scale"] <= BOUND, s
        assert max(dni["amp"]) > 2.0 * max(sp["amp"]), s
