"""Orthogonal cutting at the coarse level: the tool's first 0.06 mm into the AISI 1045 workpiece.

The scene is ``verification/scenes/cutting.toml`` as it stands (the library defaults with
``integration = "spg"``, the failure effect with the critical plastic strain 2), run by
``verification.cutting.simulate`` at the coarsest level of the study, h = t1 / 4.5 = 22.2 um (555
particles), for a tool travel of 0.06 mm (18 us, about 7 000 steps; the study's runs all reach it:
reports/cutting). Facts checked, each with where its bound comes from:

* the uncut layer is lifted, not ploughed: every particle that started above the feed line in the
  part of the layer the tool's edge has passed (by more than one spacing) now lies in front of the
  rake face, above the feed line, and the layer rose above the original surface by more than one
  spacing (the resolution). The flank clears the feed line by the 11 deg clearance, so material of
  the layer beneath the tool could only be there by being pushed below the feed line (ploughing,
  which a row of particles on the feed line showed: reports/cutting);
* the work book: the tool does the work W_tool = sum of its impulses times its velocity (its force
  times its travel); the contact work the integrator books on the body is less by the friction
  dissipated on the rake and flank faces, which is positive and at most mu (N_rake + N_flank) V t
  <= mu (Fc + Ft) / Fc W_tool (Coulomb: the friction impulse at most mu times the normal one; the
  sliding speeds at most V: the machined surface passes the flank at V and a chip thicker than t1
  is slower than V; Fc >= N_rake and Ft >= N_flank to the first order in mu and the clearance);
  and the energy balance error stays at round-off (1e-9) while no reset after bond failure has
  failed (the book is an identity of the scheme, section 11 of docs/method.md);
* the cutting force over 0.03-0.06 mm of travel lies within Merchant's band (Merchant 1945; the
  flow-stress ends of ``verification.cutting.BAND_STATES``) widened by a factor of 2 each way:
  Merchant's estimate is for the steady state of a perfectly plastic shear plane, this is the entry
  transient at 4.5 particles across the uncut chip thickness; the factor is a sanity bound (the
  stabilization of the default scheme stiffens the flow, reports/cutting), not a calibration.
"""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.verification

LEVEL = 100 / 4.5  # um
TRAVEL = 0.06e-3  # m
FACTOR = 2.0


@pytest.fixture(scope="module")
def cut():
    from verification.cutting import simulate

    return simulate(LEVEL, cut=TRAVEL)


def test_the_scene_tool_is_the_study_polygon():
    import tomllib

    from verification.cutting import SCENE, tool_polygon

    with open(SCENE, "rb") as fh:
        d = tomllib.load(fh)
    tool = [b for b in d["boundary"] if b["type"] == "rigid_tool"][0]
    assert np.max(np.abs(np.array(tool["vertices"]) - tool_polygon())) < 1e-12


def test_the_uncut_layer_is_lifted_in_front_of_the_rake_face(cut):
    from verification.cutting import T1, size

    assert cut["status"] == "completed", cut["status"]
    assert cut["travel_mm"] == pytest.approx(TRAVEL * 1e3, rel=1e-6)
    h = LEVEL * 1e-6
    lw, hw = size(h)
    f = cut["final"]
    x, y = np.array(f["x_mm"]) * 1e-3, np.array(f["y_mm"]) * 1e-3
    x_rake = f["x_tool_mm"] * 1e-3
    import spg
    from verification.cutting import scene_dict

    X0 = spg.Scene.from_dict(scene_dict(LEVEL, cut=TRAVEL)).build().body.X0
    layer = (X0[:, 1] > hw - T1) & (X0[:, 0] > x_rake + h)
    assert layer.sum() >= 5  # two columns of the 5 rows of the layer
    # positions are the approximation's, the contact holds the coefficients on the rake face: 0.1 h
    assert np.all(x[layer] < x_rake + 0.1 * h), "a particle of the uncut layer is under or behind the tool"
    assert np.all(y[layer] > hw - T1)
    assert y[layer].max() - hw > h


def test_the_tool_work_is_booked(cut):
    from verification.cutting import MU

    W_body, W_tool = cut["tool_work_mJ"], cut["tool_force_work_mJ"]
    assert W_body > 0
    # friction at the faces dissipates: the work on the body is below the tool's, by at most
    # mu (Fc + Ft) / Fc of it (the sliding speeds are at most V: see the module docstring)
    c = cut["curve"]
    s = np.array(c["travel_mm"])
    k = (s > 0.03) & (s <= 0.06)
    Fc, Ft = float(np.mean(np.array(c["Fc"])[k])), float(np.mean(np.array(c["Ft"])[k]))
    assert 0 < W_tool - W_body < MU * (1 + Ft / Fc) * W_tool, (W_tool, W_body, Fc, Ft)
    if cut["failed_resets"] == 0:
        assert cut["energy_error"] < 1e-9


def test_the_entry_cutting_force_lies_in_the_widened_merchant_band(cut):
    from verification.cutting import merchant

    m = merchant()
    c = cut["curve"]
    s = np.array(c["travel_mm"])
    k = (s > 0.03) & (s <= 0.06)
    Fc = float(np.mean(np.array(c["Fc"])[k]))  # the bins are equal in travel, so the mean of their means
    assert m["Fc_low_N_per_mm"] / FACTOR < Fc < FACTOR * m["Fc_high_N_per_mm"], (Fc, m)
    Ft = float(np.mean(np.array(c["Ft"])[k]))
    assert Ft > 0  # the workpiece pushes the tool away from it
