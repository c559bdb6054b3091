"""Orthogonal cutting: a rigid tool through a Johnson-Cook workpiece, chip formation and the forces.

Problem (``verification/scenes/cutting.toml``; issue 19, manufacturing scene 3): 2D plane strain,
AISI 1045 steel with the Johnson-Cook law (Johnson & Cook 1983; the parameters of Jaspers &
Dautzenberg 2002: A 615.8 MPa, B 667.7 MPa, n 0.255, C 0.0134, eps_dot0 1/s, m 1.078, T_room 293 K,
T_melt 1623 K; E 210 GPa, nu 0.3, rho 7850 kg/m3, heat capacity 475 J/kg/K, Taylor-Quinney 0.9:
adiabatic heating, no conduction). The workpiece is 0.8 mm x 0.3 mm with its base y = 0 fixed;
the rigid tool (``rigid_tool``: rake angle 0, clearance 11 deg, the 5 um edge radius approximated by
four corners on the arc, Coulomb friction 0.35) moves at the cutting speed 200 m/min (3.333 m/s) in
-x, its lowest point at the uncut chip thickness (feed) t1 = 0.1 mm below the surface; it starts
touching the end x = 0.8 mm and cuts :data:`CUT` = 0.5 mm (150 us; 21 transits of the P wave over the
workpiece's length, no mass scaling). ``integration = "spg"`` (the multiple-stress-point rule, which
the failure effect needs) with the default GMF approximation and reference resets; the chip
separates by the failure effect with the ``plastic_strain`` criterion (a bond breaks when the mean
effective plastic strain of its two particles reaches the critical value: :data:`CRITICAL` at every
level, :data:`CRITICALS` at the coarsest for its effect). No chip self-contact: nothing keeps the
chip from passing through itself or the workpiece where it curls (see the report).

Measured (per mm of width: the plane-strain forces per metre times 1e-3):

* the cutting force ``Fc`` (along the cutting velocity, on the workpiece: the tool's impulses on the
  body along ``v / |v|`` over the time) and the thrust force ``Ft`` (normal to it, pushing the tool
  away from the workpiece, +y), as means over windows of :data:`BIN` of tool travel (the kinematic
  contact makes the per-step values ring); ``Fc_mean``, ``Ft_mean``: the means over the steady part,
  the tool travel :data:`STEADY`; ``Fc_drift_%``: the second half of that window against the first
  (how steady it is);
* the chip thickness ``t2`` at the end: the particles that lay above the feed line within the cut
  (``X0_y > H - t1``, ``X0_x`` beyond the tool's final rake face) and now lie in front of the rake
  face in the band of heights :data:`BAND` above the original surface; ``t2`` their extent normal
  to the rake face (x), plus one spacing (each surface particle stands for half a spacing of
  material beyond it). The chip thickness ratio ``r = t1 / t2`` and the shear angle ``phi`` from
  ``tan phi = r cos(alpha) / (1 - r sin(alpha))`` (Merchant's geometry; alpha = 0: ``tan phi = r``);
* beside it, Merchant's shear-plane estimate (Merchant 1945) as a sanity band, not a reference:
  ``phi_M = 45 + alpha/2 - beta/2`` with ``beta = atan(mu)``, ``Fc = tau_s w t1 cos(beta - alpha) /
  (sin(phi) cos(phi + beta - alpha))`` with ``tau_s = sigma / sqrt(3)``, the flow stress sigma of the
  Johnson-Cook law over the states of :data:`BAND_STATES` (see :func:`merchant`).

Run: ``python -m verification --study cutting [--quick]`` (quick: the coarsest level and one critical
value, written to ``reports/quick/``), or ``python -m verification.cutting [--quick]``.
"""
from __future__ import annotations

import argparse
import copy
import time
import tomllib
from unittest import mock

import numpy as np
import pandas as pd

from .common import (ROOT, begin_study, cached, command_line, markdown_table, new_figure, run_job, save_figure,
                     set_command, write_csv, write_markdown)

STUDY = "cutting"
SCENE = ROOT / "verification" / "scenes" / "cutting.toml"
#: workpiece length and height (m), feed = uncut chip thickness (m), width of the force unit (m)
LW, HW, T1, WIDTH = 0.8e-3, 0.3e-3, 0.1e-3, 1e-3
#: cutting speed (m/s), rake and clearance angles (deg), edge radius (m), friction
V = 200.0 / 60.0
RAKE, CLEARANCE, EDGE_RADIUS, MU = 0.0, 11.0, 5e-6, 0.35
#: tool travel of the run (m); the steady window of it (m) over which the forces are averaged, and
#: the early window (m), after the entry transient, that the runs which stop early still reach
CUT = 0.5e-3
STEADY = (0.25e-3, 0.5e-3)
EARLY = (0.03e-3, 0.06e-3)
#: window of tool travel for the force history (m)
BIN = 10e-6
#: heights above the original surface (m) of the band where the chip thickness is measured (low: the
#: runs stop while the chip is short)
BAND = (0.3 * T1, 0.8 * T1)
#: particle spacings (um): t1 / 4.5, t1 / 6.5, t1 / 8.5, so that the feed line (the tool's lowest point)
#: lies half-way between two rows of particles at every level (a row on it is split by the edge:
#: measured at t1 / 4, that row went under the flank)
LEVELS = (100 / 4.5, 100 / 6.5, 100 / 8.5)
LEVELS_QUICK = (100 / 4.5,)
#: critical effective plastic strain of the failure criterion (all levels), and the sweep at the coarsest
#: (None: no failure effect, a probe of where the run goes without bond failure)
CRITICAL = 2.0
CRITICALS = (1.0, 1.5, 2.0, 3.0, None)
#: [discretization] keys of each spg scheme on top of the scene's (``default``: the scene file)
#: ``beta01``: the stabilization weight 0.1 instead of 1 (the default's stabilization stress carries the
#: elastic shear modulus in the plastic zone, reports/taylor and reports/upsetting; here it spreads the
#: flow over the whole workpiece); ``beta0``: none (at the coarsest level only)
SCHEMES = {"default": {}, "beta01": {"beta": 0.1}, "beta0": {"beta": 0.0}, "beta01_slot": {"beta": 0.1}}
MAIN_SCHEMES = ("default", "beta01")
#: schemes that start the cut in a slot (m) of the uncut layer (see slotted_cloud): a probe of whether
#: the runs stop because of the workpiece's convex end corner (where most of them stop)
SLOT = {"beta01_slot": 0.05e-3}
#: flow-stress states (equivalent plastic strain, strain rate 1/s, temperature K) of the low and high
#: ends of Merchant's band (see merchant())
BAND_STATES = {"low": (0.5, 1e3, 643.0), "high": (2.0, 1e5, 393.0)}


# -- geometry ---------------------------------------------------------------------------------------

def tool_polygon(x0: float = LW, y_low: float = HW - T1, re: float = EDGE_RADIUS, clearance: float = CLEARANCE,
                 rake_height: float = 0.7e-3, flank: float = 0.3e-3, arc=(210.0, 240.0, 270.0)) -> np.ndarray:
    """Corners (K, 2) m, counter-clockwise, of the tool with rake angle 0: the rake face x = ``x0``
    from ``y_low + rake_height`` down to the edge rounding, corners on the edge radius ``re`` (centre
    ``(x0 + re, y_low + re)``) at the angles ``arc`` and at ``270 + clearance`` deg (the polygon is
    inscribed in the arc), the flank face at ``clearance`` deg over ``flank``, the back face up."""
    cx, cy = x0 + re, y_low + re
    pts = [(x0, y_low + rake_height), (x0, cy)]
    for a in (*arc, 270.0 + clearance):
        th = np.deg2rad(a)
        pts.append((cx + re * np.cos(th), cy + re * np.sin(th)))
    c = np.deg2rad(clearance)
    end = (pts[-1][0] + flank * np.cos(c), pts[-1][1] + flank * np.sin(c))
    pts += [end, (end[0], y_low + rake_height)]
    return np.array(pts)


def size(h: float) -> tuple[float, float]:
    """The workpiece's length and height (m) at the spacing ``h`` (m): :data:`LW` and :data:`HW`
    rounded to whole spacings (square cells)."""
    return float(np.round(LW / h) * h), float(np.round(HW / h) * h)


def slotted_cloud(slot: float):
    """A ``build_cloud`` for the scene's box with the uncut layer removed over ``slot`` (m) at the
    tool's end: the box's quad cells whose centre lies above the feed line and beyond ``LW - slot``
    are dropped, with the particles no cell uses. The tool then starts over the base (its flank
    clears it) and meets the layer's end face after ``slot`` of travel, at a re-entrant corner of
    the workpiece instead of its convex end corner."""
    from spg.geometry.particles import ParticleCloud
    from spg.geometry.shapes import SHAPES

    def build(geo: dict, dim: int):
        cloud = SHAPES.get(geo["shape"]).build(geo, dim)
        lw, hw = geo["upper"]
        X, cells = cloud.X, np.asarray(cloud.cells)
        c = X[cells].mean(axis=1)
        keep = cells[~((c[:, 1] > hw - T1) & (c[:, 0] > lw - slot))]
        used = np.unique(keep)
        new = np.full(X.shape[0], -1, dtype=np.int64)
        new[used] = np.arange(used.size)
        return ParticleCloud.from_arrays(X[used], new[keep], cloud.cell_type)

    return build


# -- Merchant --------------------------------------------------------------------------------------

def flow_stress(eps: float, rate: float, T: float) -> float:
    """The Johnson-Cook flow stress (Pa) of the scene's material at plastic strain ``eps``, strain
    rate ``rate`` (1/s) and temperature ``T`` (K)."""
    m = scene_dict()["material"]
    Ts = (T - m["T_room"]) / (m["T_melt"] - m["T_room"])
    return float((m["A"] + m["B"] * eps ** m["n"]) * (1 + m["C"] * np.log(max(rate, m["eps_dot0"]) / m["eps_dot0"]))
                 * (1 - max(Ts, 0.0) ** m["m"]))


def merchant(phi_deg: float | None = None) -> dict:
    """Merchant's shear-plane estimate (Merchant 1945): shear angle ``phi_M = 45 + alpha/2 - beta/2``
    (deg), ``beta = atan(mu)``, and the cutting and thrust forces (N per mm of width)
    ``Fc = tau w t1 cos(beta - alpha) / (sin phi cos(phi + beta - alpha))``, ``Ft = Fc tan(beta -
    alpha)``, ``tau = sigma / sqrt(3)``, at the two ends of the band of flow stresses
    :data:`BAND_STATES`. ``phi_deg``: use this shear angle instead of Merchant's (the measured one).

    The band's ends: the primary shear zone of Merchant's geometry shears the chip by ``gamma = cot
    phi + tan(phi - alpha)`` = 2.1 at phi_M (an equivalent strain gamma / sqrt(3) = 1.2), at a rate
    ``V cos(alpha) / cos(phi - alpha) / delta`` of about 4e5 1/s for a zone a tenth of t1 thick
    (equivalent 2.4e5), and heats it adiabatically by up to ``0.9 sigma eps / (rho c)`` = 350 K.
    Low end: strain 0.5 (where the zone starts to flow), 1e3 1/s, the full adiabatic rise (643 K);
    high end: strain 2 (past the zone's exit), 1e5 1/s, a rise of 100 K (most heat conducted away);
    the spread covers the uncertain zone thickness and heat partition, not a calibrated value."""
    a, b = np.deg2rad(RAKE), np.arctan(MU)
    phi_m = np.pi / 4 + a / 2 - b / 2
    phi = phi_m if phi_deg is None else np.deg2rad(phi_deg)
    geo = WIDTH * T1 * np.cos(b - a) / (np.sin(phi) * np.cos(phi + b - a))
    out = {"phi_deg": float(np.rad2deg(phi)), "beta_deg": float(np.rad2deg(b))}
    for end, (eps, rate, T) in BAND_STATES.items():
        sig = flow_stress(eps, rate, T)
        out[f"sigma_{end}_MPa"] = sig / 1e6
        out[f"Fc_{end}_N_per_mm"] = sig / np.sqrt(3) * geo
        out[f"Ft_{end}_N_per_mm"] = out[f"Fc_{end}_N_per_mm"] * np.tan(b - a)
    return out


# -- spg --------------------------------------------------------------------------------------------

def scene_dict(spacing_um: float = 25.0, critical: float = CRITICAL, cut: float = CUT, scheme: str = "default") -> dict:
    """The scene file with the spacing (um), the critical plastic strain and the end time of a cut
    of ``cut`` (m); the tool's corners from :func:`tool_polygon`; no output folder."""
    with open(SCENE, "rb") as fh:
        d = copy.deepcopy(tomllib.load(fh))
    h = float(spacing_um) * 1e-6
    lw, hw = size(h)
    d["geometry"]["spacing"] = h
    d["geometry"]["upper"] = [lw, hw]
    if critical is None:  # no failure effect (a probe: where the run goes without separation)
        d.pop("failure")
        d["scene"]["effects"] = [e for e in d["scene"]["effects"] if e != "failure"]
    else:
        d["failure"]["plastic_strain"] = float(critical)
    d["scene"]["end_time"] = float(cut) / V
    sch = copy.deepcopy(SCHEMES[scheme])
    fail_keys = sch.pop("failure", {})
    d["discretization"].update(sch)
    if "failure" in d:
        d["failure"].update(fail_keys)
    tool = [b for b in d["boundary"] if b["type"] == "rigid_tool"][0]
    tool["vertices"] = tool_polygon(lw, hw - T1).tolist()
    d.pop("output", None)
    return d


def window_mean(travel, impulse, t, s0: float, s1: float) -> float:
    """Mean force over the tool travel ``(s0, s1]`` (m): the impulses of the steps ending in it over
    the time they cover (``travel``, ``impulse`` and ``t`` per step)."""
    travel, impulse, t = (np.asarray(a, float) for a in (travel, impulse, t))
    k = np.flatnonzero((travel > s0 * (1 + 1e-12)) & (travel <= s1 * (1 + 1e-12)))
    if k.size < 2:
        return float("nan")
    start = t[k[0] - 1] if k[0] > 0 else 0.0
    return float(impulse[k].sum() / (t[k[-1]] - start))


def chip(X0, x, x_tool: float, h: float, hw: float = HW) -> dict:
    """Chip measurements at the end (see the module docstring): ``t2_mm``, ``ratio`` (t1 / t2),
    ``phi_deg``, ``chip_top_mm`` (the highest chip particle above the original surface), ``chip_band_n``
    (the particles of the band) and the thickness profile with height (``profile``)."""
    cut = (X0[:, 1] > hw - T1) & (X0[:, 0] > x_tool + 0.5 * h)
    front = x[:, 0] < x_tool + 0.5 * h
    up = x[:, 1] - hw
    out = {"chip_top_mm": float(up[cut].max() * 1e3) if cut.any() else float("nan")}
    sel = cut & front & (up > BAND[0]) & (up <= BAND[1])
    out["chip_band_n"] = int(sel.sum())
    if sel.sum() >= 2:
        t2 = float(x[sel, 0].max() - x[sel, 0].min() + h)
        r = T1 / t2
        a = np.deg2rad(RAKE)
        out.update(t2_mm=t2 * 1e3, ratio=r, phi_deg=float(np.rad2deg(np.arctan2(r * np.cos(a), 1 - r * np.sin(a)))))
    else:
        out.update(t2_mm=float("nan"), ratio=float("nan"), phi_deg=float("nan"))
    prof = {"height_mm": [], "t2_mm": []}
    for y0 in np.arange(0.0, 0.6e-3, 0.25 * T1):
        s = cut & front & (up > y0) & (up <= y0 + 0.25 * T1)
        if s.sum() >= 2:
            prof["height_mm"].append(float((y0 + 0.125 * T1) * 1e3))
            prof["t2_mm"].append(float((x[s, 0].max() - x[s, 0].min() + h) * 1e3))
    out["profile"] = prof
    return out


def _stop_point(job, status: str) -> dict:
    """Where a run that stopped with J <= 0 at an integration point stopped: the point's distance
    from its parent particle and from the nearest of its neighbours in the reference (um), the
    largest gradient of its shape functions (1/um) and its parent's initial position (mm)."""
    import re

    m = re.search(r"integration point (\d+) of particle (\d+)", status)
    if not m:
        return {}
    k, i = int(m.group(1)), int(m.group(2))
    p, X = job.body.points, job.body.cloud.X
    if k >= p.n_points:
        return {}
    a, b = p.indptr[k], p.indptr[k + 1]
    nb = p.indices[a:b]
    grad = np.linalg.norm(p.trial[a:b], axis=1) if p.trial is not None and p.trial.shape[0] == p.indices.shape[0] \
        else np.full(1, np.nan)
    return {"stop_particle": i, "stop_particle_X0_mm": (job.body.X0[i] * 1e3).tolist(),
            "stop_point_from_parent_um": float(np.linalg.norm(p.x[k] - X[i]) * 1e6),
            "stop_point_nearest_neighbour_um": float(np.min(np.linalg.norm(X[nb] - p.x[k], axis=1)) * 1e6),
            "stop_point_neighbours": int(nb.size), "stop_point_max_gradient_per_um": float(np.max(grad) * 1e-6)}


def simulate(spacing_um: float, critical: float | None = CRITICAL, cut: float = CUT, scheme: str = "default") -> dict:
    """One spg case: the forces, the chip and the run's state (see the module docstring)."""
    import spg
    from spg.explicit.failure import Failure
    from spg.explicit.tool import RigidTool

    t0, c0 = time.perf_counter(), time.process_time()
    h = float(spacing_um) * 1e-6
    sc = spg.Scene.from_dict(scene_dict(spacing_um, critical, cut, scheme))
    slot = SLOT.get(scheme)
    if slot:
        with mock.patch("spg.scene.scene.build_cloud", slotted_cloud(slot)):
            job = sc.build()
    else:
        job = sc.build()
    body = job.body
    X0 = body.X0.copy()
    tool = [c for c in job.conditions if isinstance(c, RigidTool)][0]
    eff = ([e for e in job.effects if isinstance(e, Failure)] or [None])[0]
    counts = eff.counts if eff is not None else dict.fromkeys(("broken", "free", "refused", "failure_resets",
                                                                "failed_resets"), 0)
    ev = tool.velocity / np.linalg.norm(tool.velocity)
    en = np.array([-ev[1], ev[0]])  # normal to the velocity, away from the workpiece (+y for v = -x)
    if en[1] < 0:
        en = -en
    ts, Ic, It, act, work = [], [], [], [], [0.0]
    state = {"first_broken_us": None, "max_error": 0.0}

    def record(j):
        ts.append(j.integ.time)
        Ic.append(float(tool.impulse_vector @ ev) * WIDTH)  # N s per m of width -> per mm
        It.append(float(-tool.impulse_vector @ en) * WIDTH)
        act.append(tool.active)
        work[0] += float(tool.impulse_vector @ tool.velocity) * WIDTH  # the tool's force times its travel
        if state["first_broken_us"] is None and counts["broken"]:
            state["first_broken_us"] = j.integ.time * 1e6
        if j.integ.step % 200 == 0:
            state["max_error"] = max(state["max_error"], abs(float(j.monitor.error())))

    job.callback = record
    setup = time.perf_counter() - t0
    status, hist, steps, resets = run_job(job)
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    ts_a = np.array(ts)
    s = V * ts_a
    reached = float(s[-1]) if s.size else 0.0
    edges = np.arange(0.0, cut + 0.5 * BIN, BIN)
    curve = {"travel_mm": ((edges[:-1] + edges[1:]) / 2 * 1e3).tolist(),
             "Fc": [window_mean(s, Ic, ts_a, a, b) for a, b in zip(edges[:-1], edges[1:])],
             "Ft": [window_mean(s, It, ts_a, a, b) for a, b in zip(edges[:-1], edges[1:])]}

    def mean(F, a, b):  # over (a, b] if the run reached b
        return window_mean(s, F, ts_a, a, b) if reached >= b * (1 - 1e-9) else float("nan")

    mid = 0.5 * (STEADY[0] + STEADY[1])
    Fc1, Fc2 = mean(Ic, STEADY[0], mid), mean(Ic, mid, STEADY[1])
    last = (max(reached - 0.02e-3, 0.0), reached)
    x = body.positions(job.integ.d)
    x_tool = float(tool.corners(job.integ.time)[:, 0].min())
    fields = job.fields()
    eps = fields.get("plastic_strain", np.zeros(1))
    T = fields.get("temperature", np.full(1, np.nan))
    ch = chip(X0, x, x_tool, h, size(h)[1])
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(fields["stress"])))
    Wc = float(hist["contact_work"].iloc[-1]) * WIDTH if len(hist) else float("nan")
    out = dict(status=status, particles=int(X0.shape[0]), time_us=float(job.integ.time * 1e6),
               travel_mm=reached * 1e3, completed=status == "completed",
               Fc_mean=mean(Ic, *STEADY), Ft_mean=mean(It, *STEADY), Fc_first=Fc1, Fc_second=Fc2,
               Fc_drift_pct=float(100 * (Fc2 / Fc1 - 1)) if np.isfinite(Fc1) and Fc1 else float("nan"),
               Fc_early=mean(Ic, *EARLY), Ft_early=mean(It, *EARLY),
               Fc_last=window_mean(s, Ic, ts_a, *last), Ft_last=window_mean(s, It, ts_a, *last),
               **{k: v for k, v in ch.items() if k != "profile"}, chip_profile=ch["profile"],
               peak_eps=float(np.max(eps)), peak_T=float(np.nanmax(T)), J_min=float(np.min(fields["J"])),
               finite=finite, broken=int(counts["broken"]), free=int(counts["free"]),
               refused=int(counts["refused"]), failure_resets=int(counts["failure_resets"]),
               failed_resets=int(counts["failed_resets"]), first_broken_us=state["first_broken_us"],
               max_active=int(max(act) if act else 0),
               energy_error=abs(float(job.monitor.error())),
               max_energy_error=max(state["max_error"], abs(float(job.monitor.error()))),
               tool_work_mJ=Wc * 1e3, tool_force_work_mJ=work[0] * 1e3,
               plastic_work_mJ=float(hist["plastic_work"].iloc[-1]) * WIDTH * 1e3 if len(hist) else float("nan"),
               steps=int(steps), resets=int(resets), dt_ns=float(job.dt * 1e9), setup_s=setup, wall_s=wall_s,
               cpu_s=cpu_s, threads=int(job.threads), curve=curve, **_stop_point(job, status),
               final={"x_mm": (x[:, 0] * 1e3).tolist(), "y_mm": (x[:, 1] * 1e3).tolist(), "eps": eps.tolist(),
                      "x_tool_mm": x_tool * 1e3})
    return out


def case(spacing_um: float, critical: float | None = CRITICAL, scheme: str = "default", use_cache: bool = True) -> dict:
    params = {"method": "spg", "spacing_um": float(spacing_um), "critical": critical, "cut": CUT, "scheme": scheme,
              "scheme_keys": SCHEMES[scheme], "scene": SCENE.read_text()}
    if scheme in SLOT:
        params["slot"] = SLOT[scheme]
    return cached(STUDY, params, lambda: simulate(spacing_um, critical, scheme=scheme), use_cache)


# -- the study --------------------------------------------------------------------------------------

SCALARS = ["scheme", "h_um", "critical", "particles", "status", "time_us", "travel_mm", "Fc_early", "Ft_early",
           "Fc_last", "Ft_last", "Fc_mean", "Ft_mean", "Fc_drift_pct", "t2_mm", "ratio", "phi_deg", "chip_top_mm",
           "chip_band_n", "peak_eps", "peak_T", "J_min", "broken", "free", "failure_resets", "failed_resets",
           "first_broken_us", "first_broken_mm", "energy_error", "tool_work_mJ", "tool_force_work_mJ", "plastic_work_mJ", "steps",
           "resets", "dt_ns", "wall_s", "threads", "stop_particle_X0_mm", "stop_point_from_parent_um",
           "stop_point_nearest_neighbour_um", "stop_point_max_gradient_per_um"]


def cases(quick: bool) -> list:
    """(scheme, spacing um, critical) of the study: every level of the main schemes at CRITICAL, the
    critical sweep at the coarsest level, and beta0 and beta01_slot at the coarsest (quick: the
    coarsest level at CRITICAL, both main schemes)."""
    levels = LEVELS_QUICK if quick else LEVELS
    out = [(sch, h, CRITICAL) for sch in MAIN_SCHEMES for h in levels]
    if not quick:
        out += [(sch, levels[0], c) for sch in MAIN_SCHEMES for c in CRITICALS if c != CRITICAL]
        out += [("beta0", levels[0], CRITICAL), ("beta01_slot", levels[0], CRITICAL)]
    return out


def curve_mean(r: dict, key: str, a: float, b: float) -> float:
    """Mean of the force history ``r["curve"][key]`` over the tool travel ``(a, b]`` (m): the mean of
    its :data:`BIN` windows there (equal in travel, so equal in time); NaN if the run ended before
    ``b``."""
    if r["travel_mm"] * 1e-3 < b * (1 - 1e-9):
        return float("nan")
    s = np.array(r["curve"]["travel_mm"]) * 1e-3
    v = np.array(r["curve"][key], float)
    k = (s > a) & (s < b)
    return float(np.mean(v[k])) if k.any() else float("nan")


def compute(quick: bool = False, progress=print, use_cache: bool = True):
    recs = []
    for sch, h, c in cases(quick):
        progress(f"{STUDY}: {sch} h = {h:.4g} um, critical {c}")
        r = case(h, c, sch, use_cache)
        # the early window from the stored history (the window is the study's choice, not the case's)
        r = dict(r, Fc_early=curve_mean(r, "Fc", *EARLY), Ft_early=curve_mean(r, "Ft", *EARLY))
        if not r["chip_top_mm"] > BAND[1] * 1e3:  # the chip has not filled the band yet: no thickness
            r.update(t2_mm=float("nan"), ratio=float("nan"), phi_deg=float("nan"))
        r["first_broken_mm"] = V * r["first_broken_us"] * 1e3 * 1e-6 if r["first_broken_us"] else float("nan")
        recs.append(dict(r, scheme=sch, h_um=round(h, 3), critical=c))
    df = pd.DataFrame([{k: r.get(k) for k in SCALARS} for r in recs])
    return df, recs


def _plots(recs, quick: bool) -> list[str]:
    names = []
    mer = merchant()
    main = [r for r in recs if r["critical"] == CRITICAL and r["scheme"] in MAIN_SCHEMES]
    fig, axes = new_figure(2, width=5.5, height=3.8)
    for ax, key in zip(axes, ("Fc", "Ft")):
        for r in main:
            c = r["curve"]
            ax.plot(c["travel_mm"], c[key], "-" if r["scheme"] == "default" else "--", lw=1.2,
                    label=f"{r['scheme']} h = {r['h_um']:.3g} um")
        lo, hi = mer[f"{key}_low_N_per_mm"], mer[f"{key}_high_N_per_mm"]
        ax.axhspan(lo, hi, color="0.85", label="Merchant band")
        ax.set_xlabel("tool travel (mm)")
        ax.set_ylabel(("cutting" if key == "Fc" else "thrust") + " force (N per mm of width)")
        ax.set_xlim(0, max(0.1, max(r["travel_mm"] for r in main) * 1.05))
        ax.legend(fontsize=7)
    names.append(save_figure(fig, STUDY, "forces.png"))
    sweep = [r for r in recs if r["h_um"] == round(LEVELS[0], 3) and r["scheme"] in MAIN_SCHEMES]
    if not quick and sweep:
        fig, axes = new_figure(2, width=5.5, height=3.8)
        for ax, sch in zip(axes, MAIN_SCHEMES):
            for r in (q for q in sweep if q["scheme"] == sch):
                c = r["curve"]
                ax.plot(c["travel_mm"], c["Fc"], lw=1.1,
                        label="no failure effect" if r["critical"] is None else f"critical {r['critical']:g}")
            ax.axhspan(mer["Fc_low_N_per_mm"], mer["Fc_high_N_per_mm"], color="0.85", label="Merchant band")
            ax.set_title(f"{sch}, h = {LEVELS[0]:.3g} um", fontsize=9)
            ax.set_xlabel("tool travel (mm)")
            ax.set_ylabel("cutting force (N per mm)")
            ax.set_xlim(0, max(0.1, max(r["travel_mm"] for r in sweep) * 1.05))
            ax.legend(fontsize=7)
        names.append(save_figure(fig, STUDY, "critical.png"))
    import matplotlib.pyplot as plt

    ncol = min(3, len(main))
    nrow = int(np.ceil(len(main) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.8 * ncol, 3.0 * nrow), squeeze=False)
    for ax in axes.ravel()[len(main):]:
        ax.set_visible(False)
    for ax, r in zip(axes.ravel(), main):
        f = r["final"]
        scat = ax.scatter(f["x_mm"], f["y_mm"], c=np.minimum(f["eps"], 3.0), s=2, cmap="viridis", vmin=0, vmax=3)
        lw, hw = size(r["h_um"] * 1e-6)
        P = tool_polygon(lw, hw - T1) * 1e3
        P[:, 0] += f["x_tool_mm"] - P[:, 0].min()
        ax.fill(P[:, 0], P[:, 1], color="0.6", alpha=0.6)
        ax.set_aspect("equal")
        ax.set_xlim(f["x_tool_mm"] - 0.4, f["x_tool_mm"] + 0.15)
        ax.set_ylim(0.1, 0.5)
        ax.set_title(f"{r['scheme']} {r['h_um']:.3g} um, stop at {r['time_us']:.1f} us", fontsize=8)
        ax.set_xlabel("x (mm)", fontsize=7)
    fig.colorbar(scat, ax=list(axes.ravel()), shrink=0.8, label="effective plastic strain (clipped at 3)")
    names.append(save_figure(fig, STUDY, "chip.png", tight_layout=False))
    return names


def _stop(r) -> str:
    st = r["status"]
    if st == "completed":
        return "completed"
    why = "J <= 0" if "J = " in st else ("energy balance" if "energy balance" in st else st[:60])
    out = f"stopped at {r['time_us']:.1f} us ({r['travel_mm']:.3f} mm of travel): {why}"
    if r.get("stop_point_from_parent_um") is not None and np.isfinite(r.get("stop_point_from_parent_um") or np.nan):
        X = r["stop_particle_X0_mm"]
        out += (f" at a stress point of the particle that started at ({X[0]:.3f}, {X[1]:.3f}) mm, "
                f"{r['stop_point_from_parent_um']:.1f} um from it in the reference and "
                f"{r['stop_point_nearest_neighbour_um']:.1f} um from its nearest neighbour, shape-function gradients "
                f"up to {r['stop_point_max_gradient_per_um']:.3g} per um")
    if r["failed_resets"]:
        out += f"; {r['failed_resets']} reset(s) after bond failure failed (inverted source-mesh cells)"
    return out


def _join(g, key: str, fmt: str) -> str:
    return ", ".join(format(r[key], fmt) if r[key] is not None else "-" for r in g)


def _findings(df, recs) -> list[str]:
    mer = merchant()
    lines = []
    for sch in MAIN_SCHEMES:
        g = [r for r in recs if r["scheme"] == sch and r["critical"] == CRITICAL]
        if not g:
            continue
        lines.append(f"- {sch}, critical {CRITICAL:g}, h = {_join(g, 'h_um', '.3g')} um "
                     f"({_join(g, 'particles', 'd')} particles): Fc over the early window "
                     f"{EARLY[0] * 1e3:g}-{EARLY[1] * 1e3:g} mm {_join(g, 'Fc_early', '.0f')} N/mm, Ft "
                     f"{_join(g, 'Ft_early', '.0f')} N/mm; Fc over the last 0.02 mm before the end "
                     f"{_join(g, 'Fc_last', '.0f')} N/mm; steady mean {_join(g, 'Fc_mean', '.0f')} N/mm "
                     f"(NaN: the run did not reach {STEADY[1] * 1e3:g} mm); chip ratio {_join(g, 'ratio', '.2f')}, "
                     f"shear angle {_join(g, 'phi_deg', '.1f')} deg (at the end, band {BAND[0] * 1e3:g}-"
                     f"{BAND[1] * 1e3:g} mm above the surface; chip top {_join(g, 'chip_top_mm', '.3f')} mm).")
        for r in g:
            lines.append(f"  - {r['h_um']:.3g} um: {_stop(r)}.")
    for sch in MAIN_SCHEMES:
        g = sorted([r for r in recs if r["scheme"] == sch and r["h_um"] == round(LEVELS[0], 3)],
                   key=lambda r: (r["critical"] is None, r["critical"] or 0))
        if len(g) > 1:
            end = np.floor(min(r["travel_mm"] for r in g) * 1e-3 / BIN) * BIN
            lines.append(f"- critical sweep, {sch}, {LEVELS[0]:.3g} um; Fc over the travel {EARLY[0] * 1e3:g}-"
                         f"{end * 1e3:.2f} mm that every run of the sweep reached: " + "; ".join(
                             f"{'no failure' if r['critical'] is None else r['critical']}: "
                             f"{curve_mean(r, 'Fc', EARLY[0], end):.0f} N/mm, first bond broken at "
                             f"{r['first_broken_mm']:.3f} mm, {r['broken']} broken, {_stop(r)}" for r in g) + ".")
    for sch in ("beta0", "beta01_slot"):
        for r in (q for q in recs if q["scheme"] == sch):
            extra = f" (the first {SLOT[sch] * 1e3:g} mm of travel over the slot)" if sch in SLOT else ""
            lines.append(f"- {sch}, {r['h_um']:.3g} um{extra}: Fc over the last 0.02 mm {r['Fc_last']:.0f} N/mm; "
                         f"{_stop(r)}.")
    lines.append(f"- Merchant's band (phi_M = {mer['phi_deg']:.1f} deg, beta = {mer['beta_deg']:.1f} deg): Fc "
                 f"{mer['Fc_low_N_per_mm']:.0f}-{mer['Fc_high_N_per_mm']:.0f} N/mm, Ft {mer['Ft_low_N_per_mm']:.0f}-"
                 f"{mer['Ft_high_N_per_mm']:.0f} N/mm, chip ratio tan(phi_M) = {np.tan(np.deg2rad(mer['phi_deg'])):.2f}.")
    return lines


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS_QUICK if quick else LEVELS
    begin_study(STUDY, quick, f"h = {', '.join(f'{h:.4g}' for h in levels)} um; schemes {', '.join(MAIN_SCHEMES)}; "
                f"critical plastic strain {CRITICAL:g}" + ("" if quick else f" (sweep {CRITICALS} at {levels[0]:.4g} um)"))
    df, recs = compute(quick, progress)
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
    mer = merchant()
    band = pd.DataFrame([{"end": e, "strain": BAND_STATES[e][0], "rate_per_s": BAND_STATES[e][1],
                          "T_K": BAND_STATES[e][2], "sigma_MPa": mer[f"sigma_{e}_MPa"],
                          "Fc_N_per_mm": mer[f"Fc_{e}_N_per_mm"], "Ft_N_per_mm": mer[f"Ft_{e}_N_per_mm"]}
                         for e in BAND_STATES])
    write_csv(band, STUDY, "merchant.csv", index=False)
    plots = _plots(recs, quick)
    body = [BODY_TEXT,
            f"The cases are cached as they finish; their set-up and run took {df['wall_s'].sum() / 60:.1f} min in all "
            f"({len(df)} cases, one thread each, one case at a time on a 2-core machine with the other core busy; "
            "each case's `wall_s`, `steps` and `particles` are in the table). All runs stop early (below), which "
            "is why the cost is far below the 150 us the cut was sized for.",
            "## Results",
            "Forces in N per mm of width. `Fc_early` / `Ft_early`: the means over the tool travel "
            f"{EARLY[0] * 1e3:g}-{EARLY[1] * 1e3:g} mm (after the entry; NaN if not reached); `Fc_last`: over the "
            "last 0.02 mm before the run ended; `Fc_mean`: over the steady window "
            f"{STEADY[0] * 1e3:g}-{STEADY[1] * 1e3:g} mm (NaN if not reached). Chip `t2_mm`, `ratio` = t1 / t2, "
            "`phi_deg`: at the end of the run. `tool_work_mJ`: the contact work booked by the integrator (per mm "
            "of width); `tool_force_work_mJ`: the sum over the steps of the tool's impulse times its velocity, the work "
            "the tool does (larger by the friction dissipated on its faces, which the body does not receive). "
            "`first_broken_mm`: the travel at the first broken bond. `stop_*`: where a run that "
            "stopped with J <= 0 stopped. `wall_s`: set-up and run, one thread.",
            markdown_table(df.assign(status=df["status"].str.slice(0, 70)), index=False, floatfmt=".4g"),
            "## Findings (measured)", *_findings(df, recs), FINDINGS_TEXT,
            "## Merchant's shear-plane estimate (a sanity band, not a reference)",
            MERCHANT_TEXT, markdown_table(band, index=False, floatfmt=".4g"),
            "## Plots", *[f"![{p}]({p})" for p in plots]]
    write_markdown(STUDY, "Orthogonal cutting (AISI 1045, Johnson-Cook, rigid tool)", body)
    return df


BODY_TEXT = (
    "2D plane strain, per mm of width. AISI 1045, Johnson-Cook (Johnson & Cook 1983; the parameters of Jaspers & "
    "Dautzenberg 2002) with rate dependence and adiabatic heating (Taylor-Quinney 0.9, no conduction). Workpiece "
    "0.8 mm x 0.3 mm (rounded to whole spacings), its base y = 0 and its far end x = 0 fixed (with the base alone "
    "fixed, measured at 25 um, the whole 0.3 mm plate flowed over its base: the cutting force over the base "
    "length left ahead of the tool exceeds the shear flow stress). Tool: `rigid_tool`, rake 0 deg, clearance 11 "
    "deg, the 5 um edge radius approximated by corners on the arc at 210, 240, 270 and 281 deg (inscribed; at "
    "most 0.17 um inside the arc, far below the spacings), Coulomb friction 0.35, 200 m/min in -x, its lowest "
    "point t1 = 0.1 mm below the surface; it starts touching the end face and would cut 0.5 mm (150 us). No mass "
    "scaling. `integration = \"spg\"` (the failure effect needs a point rule), GMF, reference resets on the "
    "default trigger; the failure effect with the `plastic_strain` criterion. Schemes: `default` (the library's "
    "stabilization weight beta = 1), `beta01` (beta = 0.1), `beta0` (none; coarsest level only). No chip "
    "self-contact (nothing keeps the chip from passing through itself or the workpiece). See "
    "`verification/cutting.py` for the definitions; `python -m verification --study cutting` regenerates this page "
    "(the cases are cached in `reports/.cache/cutting`).")

MERCHANT_TEXT = (
    "phi_M = 45 deg + alpha/2 - beta/2 with beta = atan(mu) = 19.3 deg and alpha = 0: phi_M = 35.4 deg; "
    "Fc = tau_s w t1 cos(beta - alpha) / (sin(phi) cos(phi + beta - alpha)), Ft = Fc tan(beta - alpha), "
    "tau_s = sigma / sqrt(3) (Merchant 1945), w = 1 mm, t1 = 0.1 mm. The flow stress sigma is the scene's "
    "Johnson-Cook law at two states that bracket the primary shear zone: Merchant's geometry shears the chip by "
    "gamma = cot(phi) + tan(phi - alpha) = 2.1 (equivalent strain 1.2) at a rate of about 4e5 1/s for a zone a "
    "tenth of t1 thick (equivalent 2.4e5 1/s), heating it adiabatically by up to 0.9 sigma eps / (rho c) = "
    "350 K. Low end: strain 0.5, 1e3 1/s, the full adiabatic rise (643 K); high end: strain 2, 1e5 1/s, a rise "
    "of 100 K. The spread stands for the unknown zone thickness and heat partition; it is not a calibration.")

FINDINGS_TEXT = """## What the numbers say

**No run reaches the steady state.** Every run stops after 0.07 to 0.24 mm of tool travel (0.7 to 2.4
uncut chip thicknesses), while the chip is still forming:
the steady-window means `Fc_mean` / `Ft_mean` are not measured at any level, and the chip thickness
ratio and shear angle are given only where the chip filled the measuring band by the stop (the default
scheme at 22.2 and 15.4 um: ratio 0.63 / 0.62, shear angle 32.1 / 31.8 deg, against tan(phi_M) = 0.71
and 35.4 deg; an entry value, not a steady one; with beta = 0.1 the measuring band is disturbed by
particles freed by the failure effect that fly off, `chip_top_mm` up to 3.6 mm, so its ratios are not
chip ratios). The forces are the entry transient: over 0.03-0.06 mm of travel the
default scheme's cutting force is 314 / 303 / 295 N/mm at the three levels (above Merchant's band,
159-249 N/mm, and growing with travel to 400-510 N/mm at the stop), beta = 0.1 gives 252 / 230 /
212 N/mm (at the band's high end and falling with refinement); the thrust force 109-115 N/mm
(default) and 63-83 N/mm (beta = 0.1) against the band's 56-87 N/mm.

**Why the runs stop.** The failure effect cuts bonds, but the nodal domains of the point rule are
built on the source mesh, whose connectivity a reference reset keeps (it leaves out the cells across
broken bonds, `spg.geometry.cut`, but not cells stretched around the tool edge before any bond breaks).
The first bond breaks only shortly before each stop: within 0.002 mm of travel in the default runs and
within 0.04 mm with beta = 0.1 (`first_broken_mm`; the sweep with beta = 0.1: at 0.072 / 0.083 / 0.099 /
0.119 mm for the critical value 1 / 1.5 / 2 / 3); until then the
layer parts from the workpiece by flowing around the tool edge, and the domains of the particles on
the parting line (most of the stops are at the particles of the workpiece's end face just below the
feed line, which the edge drags) are stretched across it. When the bonds break, the functions are
rebuilt on those domains: in every run that stops with J <= 0 the failing stress point lies 9 to 24 um
(about one spacing) from its particle and 5 to 19 um from its nearest neighbour, outside the material
its neighbours span, with shape-function gradients of 0.05 to 25 per um (the `stop_*` columns). Only
the run without stabilization (beta = 0) still has a reset after bond failure fail on an inverted
source-mesh cell; it then rebuilds the shape functions in the old reference, the positions jump and
the energy balance error passes its 5 % limit. Without the failure effect the runs get furthest
(0.24 / 0.16 mm) and stop at J <= 0 the same way: the limitation is the domains, not the criterion.
Starting the cut in a slot of the uncut layer (`beta01_slot`: the end corner replaced by a
re-entrant one after 0.05 mm of travel over the base) stops after 0.039 mm of cutting: the stop is
not an artefact of the entry corner alone.

**The critical value** does not move the cutting force before the stop: no bond breaks before the
runs are close to their end, so the force histories of the sweep are identical to the last digit over
the travel every run of the sweep reached (403 N/mm default, 256 N/mm beta = 0.1, over their common
windows); it moves where the first bond breaks and so where the run stops (with beta = 0.1 the first
bond from 0.072 mm at 1.0 to 0.119 mm at 3.0, the stop from 0.072 to 0.157 mm).

**The stabilization.** The default stabilization (beta = 1) carries the elastic shear modulus in the
plastic zone (reports/taylor, reports/upsetting); here it spreads the flow over the whole workpiece
ahead of the tool (the uncut layer bulges over more than 0.3 mm ahead of it, `chip.png`) and the force rises
with travel to twice Merchant's high end. With beta = 0.1 the flow localises in a shear zone from the
edge to the free surface and the force lies at Merchant's high end; without stabilization (beta = 0)
the run stops earliest. beta = 0.1 is a probe of the cause, not a recommendation.

**Not done.** Chip self-contact (the chip folding onto itself or the workpiece) is not implemented:
the runs stop before the chip curls. A cut to the steady state needs integration domains that the
separation cuts as well as the bonds (domains rebuilt without the source mesh at a reset, or stress
points kept inside the hull of their neighbours), which is beyond this scene.
"""
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verification.cutting", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--h", type=float, help="one case: the spacing (um)")
    ap.add_argument("--critical", type=float, default=CRITICAL)
    ap.add_argument("--cut", type=float, default=CUT * 1e3, help="tool travel (mm) of the single case")
    a = ap.parse_args(argv)
    set_command(command_line(argv, module="verification.cutting"))
    progress = lambda m: print(time.strftime("%H:%M:%S"), m, flush=True)  # noqa: E731
    if a.h is not None:
        r = simulate(a.h, a.critical, a.cut * 1e-3)
        for k, v in r.items():
            if k not in ("curve", "final", "chip_profile"):
                print(f"{k}: {v}")
        return 0
    run(quick=a.quick, progress=progress)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
