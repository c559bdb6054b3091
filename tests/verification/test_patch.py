"""Verification: linear patch tests (docs/method.md section 10), via ``verification.patch.run_case``.

Facts asserted (docs/method.md sections 4 and 6; Chen et al. 2001 and Chen, Hillman & Rueter 2013):

* an affine field ``u = a + B X`` is an exact solution; a linearly consistent Galerkin method
  reproduces it to round-off iff its integration satisfies the first-order integration
  constraint. Pass criterion: round-off, ~1e-12 relative; we assert 1e-10
  relative to max|u| for displacements (nodal coefficients and random interior points) and
  1e-9 relative to max|B| for gradients (differentiation amplifies round-off by ~1/h);
* on uniform quad/hex grids the nodal rule satisfies the constraint for interior test
  functions, so DNI and SPG pass the Dirichlet version without correction;
* VCI enforces the constraint by construction on any particle set, so dni+vci and spg+vci pass
  both versions on every particle set, cell type and curved body;
* on jittered sets the uncorrected nodal rule violates the constraint and the patch test fails
  by far more than round-off (> 1e-6): the reason VCI exists.

Sizes are the study's quick sizes (6x6 cells in 2D, 3x3x3 in 3D) plus the fixed curved meshes.
"""
from __future__ import annotations

import pytest

from verification.patch import CELLS, CONCAVE_DIRICHLET, CURVED, GRID_SETS, SEEDS, run_case

# tiny models: numba's parallel launch overhead would dominate (see tests/conftest.py)
pytestmark = [pytest.mark.verification, pytest.mark.usefixtures("single_thread")]

DISP_TOL = 1e-10  # relative to max|u| (round-off is ~1e-12 relative)
GRAD_TOL = 1e-9  # relative to max|B|
FAIL_MIN = 1e-6  # an uncorrected failure is many orders above round-off
SMALL = {2: 6, 3: 3}




def _run(dim, version, pset, cell, scheme, seed=0, essential="auto"):
    res = run_case(dim, version, pset, cell, scheme, n=SMALL[dim], seed=seed, essential=essential)
    if res["status"].startswith("cloud not constructible"):
        pytest.skip(f"{dim}D {pset}/{cell} seed {seed}: {res['status']}")
    assert res["status"] == "ok", res["status"]
    return res


def _assert_passes(res, label):
    assert res["err_nodal"] <= DISP_TOL, f"{label}: nodal error {res['err_nodal']:.3g}"
    assert res["err_points"] <= DISP_TOL, f"{label}: point error {res['err_points']:.3g}"
    assert res["err_grad"] <= GRAD_TOL, f"{label}: gradient error {res['err_grad']:.3g}"


@pytest.mark.parametrize("dim,cell", [(2, "quad"), (3, "hex")])
@pytest.mark.parametrize("scheme", ["dni", "spg"])
def test_uncorrected_pass_dirichlet_on_uniform_grids(dim, cell, scheme):
    res = _run(dim, "dirichlet", "uniform", cell, scheme)
    # the first-order integration constraint holds for every interior test function
    assert res["defect"] <= 1e-12
    _assert_passes(res, f"{dim}D uniform/{cell} {scheme}")


BOX_CASES = [(dim, version, pset, cell, seed) for dim in (2, 3) for version in ("dirichlet", "traction")
             for pset in GRID_SETS for cell in CELLS[dim]
             for seed in (SEEDS if pset.startswith("jitter") else (0,))]
# curved bodies: the disk and balls are convex (Dirichlet data exact on the hull on coefficients);
# the annulus (concave inner arc) and scikit-fem's beams.msh are not, and their Dirichlet data is
# imposed by Nitsche's method on the facets where the approximation does not interpolate
CURVED_CASES = [(dim, version, pset, cell, 0) for dim, version, pset, cell in CURVED]


@pytest.mark.parametrize("dim,version,pset,cell,seed", BOX_CASES + CURVED_CASES)
def test_vci_passes_everywhere(dim, version, pset, cell, seed):
    for scheme in ("dni+vci", "spg+vci"):
        _assert_passes(_run(dim, version, pset, cell, scheme, seed),
                       f"{dim}D {version} {pset}/{cell} seed {seed} {scheme}")


@pytest.mark.parametrize("dim,version,pset,cell,seed", BOX_CASES + CURVED_CASES)
def test_scni_passes_everywhere(dim, version, pset, cell, seed):
    # conforming smoothing satisfies the integration constraint by construction (Chen, Wu, Yoon, You
    # 2001), and its traction loads use the same boundary points as the smoothed gradients, so both
    # versions of the patch test pass to round-off on every particle set, without any correction
    _assert_passes(_run(dim, version, pset, cell, "scni", seed), f"{dim}D {version} {pset}/{cell} seed {seed} scni")


@pytest.mark.parametrize("dim,cell", [(2, "quad"), (2, "tri"), (3, "hex"), (3, "tet")])
@pytest.mark.parametrize("pset", ["jitter0.2", "jitter0.45"])
@pytest.mark.parametrize("version", ["dirichlet", "traction"])
def test_uncorrected_fail_on_jittered_sets(dim, cell, pset, version):
    for scheme in ("dni", "spg"):
        res = _run(dim, version, pset, cell, scheme)
        label = f"{dim}D {version} {pset}/{cell} {scheme}"
        assert res["defect"] > FAIL_MIN, f"{label}: integration-constraint defect {res['defect']:.3g}"
        assert res["err_nodal"] > FAIL_MIN, f"{label}: nodal error {res['err_nodal']:.3g}"


@pytest.mark.parametrize("dim,version,pset,cell", CONCAVE_DIRICHLET)
def test_coefficient_imposition_fails_on_concave_faces(dim, version, pset, cell):
    # the reason for spg.statics.nitsche: on a concave face interior particles' convex functions do not
    # vanish, so the exact data on the boundary coefficients alone does not give the exact field
    # (measured 7e-5 .. 1e-1); with essential="auto" the same cases pass (test_*_passes_everywhere)
    for scheme in ("scni", "spg+vci"):
        res = _run(dim, version, pset, cell, scheme, essential="strong")
        err = max(res["err_nodal"], res["err_points"])
        assert err > FAIL_MIN, f"{dim}D {pset}/{cell} {scheme} on coefficients only: error {err:.3g}"
