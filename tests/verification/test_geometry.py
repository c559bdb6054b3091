"""Verification: non-convex bodies, a slit and a gap against scikit-fem on the same nodes, and
Nitsche's method on a concave face converging at the optimal rates.

Cases and error measure: ``verification.geometry`` (relative discrete L2 error of the
displacement at the particles against scikit-fem P2 / Q2 on a once-refined mesh). The bands:

* with the boundary opaque to the kernels (``visibility=True``) or without an opening to
  reach across (the L-shape, beams.msh), the default scheme (scni) on the particles of a mesh
  is asserted to be at least as accurate as the first-order element on the same nodes (P1 /
  Q1: the method a user would otherwise run on that mesh); the point rule spg+vci is held to
  the acceptance of reports/irregular on convex bodies (at most 2x the FE error);
* where the kernels reach across a slot or a gap the answer is wrong by O(1) (measured 0.7 ..
  0.94 relative), far outside any discretization error (FE on the same nodes: <= 0.17).
"""
from __future__ import annotations

import numpy as np
import pytest

from verification.geometry import CASES, LEVELS_QUICK, run_case

pytestmark = [pytest.mark.verification, pytest.mark.usefixtures("single_thread")]


def _levels(case):
    return LEVELS_QUICK[CASES[case]]


@pytest.fixture(scope="module")
def results():
    store = {}

    def get(case):
        if case not in store:
            store[case] = [run_case(case, lv, _levels(case)) for lv in _levels(case)]
        return store[case]
    return get


@pytest.mark.parametrize("case", ["slit", "gap"])
def test_kernels_across_an_opening_are_wrong_and_visibility_fixes_it(case, results):
    for res in results(case):
        assert res["scni"] > 0.5, f"{case}: without visibility error {res['scni']:.3g}"
        assert res["fe"] < 0.2
        assert res["scni+vis"] <= res["fe"], f"{case}: scni+vis {res['scni+vis']:.3g} vs FE {res['fe']:.3g}"
        assert res["spg+vci+vis"] <= 2.0 * res["fe"], f"{case}: spg+vci+vis {res['spg+vci+vis']:.3g} vs FE {res['fe']:.3g}"


@pytest.mark.parametrize("case", ["lshape-quad", "lshape-tri"])
def test_l_shape_clamped_on_its_re_entrant_faces(case, results):
    rows = results(case)
    for res in rows:
        assert res["nitsche_scni"] > 0  # the clamped faces are concave: Nitsche terms are built
        assert res["scni"] <= res["fe"], f"{case} level: scni {res['scni']:.3g} vs FE {res['fe']:.3g}"
    # converging under refinement (the re-entrant corner limits the rate; measured factor 1.8 .. 1.9)
    assert rows[-1]["scni"] < rows[0]["scni"] / 1.5


@pytest.mark.long
@pytest.mark.parametrize("case", ["beams", "beams-inner"])
def test_beams_mesh_against_p1_on_the_same_nodes(case, results):
    res = results(case)[0]
    assert res["scni"] <= res["fe"], f"{case}: scni {res['scni']:.3g} vs P1 {res['fe']:.3g}"
    assert res["scni+vis"] <= res["fe"]
    if case == "beams-inner":
        assert res["nitsche_scni"] > 0  # the inner faces of the legs are concave


def test_nitsche_on_a_concave_arc_converges_at_optimal_rates():
    """Lame cylinder (references.cylinder, nu = 0.3) with the exact displacement prescribed on the
    concave inner arc (imposed by Nitsche's method), symmetry on the straight edges, exact
    traction on the outer arc. A linearly complete approximation with consistent integration and
    consistent imposition converges at rate 2 in L2 and 1 in energy; the band is the irregular-
    particle acceptance (L2 >= 1.8, energy >= 0.9 over nr = 4, 8, 16)."""
    import spg
    from references.cylinder import ThickCylinder, annulus_mesh, mesh_quadrature

    ex = ThickCylinder(nu=0.3)
    l2, en, hs = [], [], []
    for nr in (4, 8, 16):
        mesh = annulus_mesh(nr, 2 * nr)
        cloud = spg.ParticleCloud.from_mesh(mesh)
        model = spg.LinearModel(cloud, spg.LinearElastic(ex.E, ex.nu, plane="strain"))
        X = cloud.X
        inner = np.isclose(np.hypot(*X.T), ex.a)
        sol = model.solve(dirichlet=[spg.Dirichlet(inner, ex.displacement),
                                     spg.Dirichlet(np.abs(X[:, 0]) < 1e-12, 0.0, components=[0]),
                                     spg.Dirichlet(np.abs(X[:, 1]) < 1e-12, 0.0, components=[1])],
                          traction=[spg.Traction(lambda x: np.hypot(*x.T) > 1.5, ex.traction)])
        assert model.counts["nitsche_points"] > 0
        q, w = mesh_quadrature(mesh, refine=2)  # the polygonal domain the particles cover
        pv = sol.evaluate(q)
        e_u = pv.u - ex.displacement(q)
        e_s = pv.strain - ex.strain(q)
        s_e = pv.stress - ex.stress(q)
        l2.append(np.sqrt(np.sum(w * np.sum(e_u ** 2, 1)) / np.sum(w * np.sum(ex.displacement(q) ** 2, 1))))
        en.append(np.sqrt(np.sum(w * np.einsum("pij,pij->p", s_e, e_s))
                          / np.sum(w * np.einsum("pij,pij->p", ex.stress(q), ex.strain(q)))))
        hs.append(1.0 / nr)
    r_l2 = np.polyfit(np.log(hs), np.log(l2), 1)[0]
    r_en = np.polyfit(np.log(hs), np.log(en), 1)[0]
    assert r_l2 >= 1.8, f"L2 rate {r_l2:.2f} (errors {l2})"
    assert r_en >= 0.9, f"energy rate {r_en:.2f} (errors {en})"
