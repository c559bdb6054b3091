"""Tension to fracture: a round bar pulled at constant end velocity until it separates.

Problem (``verification/scenes/tension.toml``; issue 19, manufacturing scene 2): a J2 steel bar with
linear hardening (E 200 GPa, nu 0.3, rho 7850 kg/m3, sigma_y 400 MPa, H 600 MPa; Considere's
necking strain (H - sigma_y) / H = 1/3, an engineering elongation of 39.6 %), 5 mm diameter x 20 mm
length, the end faces pulled apart at 10 m/s each (20 m/s relative, a nominal strain rate of 1000
1/s), axially only (frictionless grips). The pull to 50 % elongation takes 500 us, 126 transits of
the bar wave over the length (L / c0 = 3.96 us, c0 = sqrt(E / rho)); no mass scaling. The neck is put
at mid-length by a radius reduction of 1 % there, over one diameter (R(Z) = R0 (1 - 0.01 (1 + cos(pi
Z / w)) / 2) for |Z| < w = 2.5 mm, Z from the mid-length section; ``references.tension_fe.
radius_profile``), the same in both methods. Both start with the homogeneous elastic stretching
velocity (``references.tension_fe.initial_velocity``), so that the ends do not strike the bar.

spg: a quarter of the bar over its full length (symmetry planes x = 0 and y = 0; the crack is free to
form anywhere), the ends ``velocity`` conditions on z, ``integration = "spg"`` with the default GMF
approximation (the failure effect needs a point rule), the failure effect with the ``plastic_strain``
criterion (the mean of the two particles' effective plastic strains; critical value
:data:`CRITICAL`, and :data:`CRITICALS` at the coarsest level for its effect). The scene file
cannot express the imperfection: the study maps the particles of its cylinder radially onto
``radius_profile`` (and their cells with them) before the body is built (:func:`imperfect_cloud`).

Reference: the axisymmetric explicit FE of ``references/tension_fe.py`` (Q1 F-bar, the half length
by symmetry, the end nodes driven at the same velocity; no failure model) on nr x 4 nr meshes.

Measured: the force on the full bar (spg: the internal force on the driven particles of each end,
times 4 for the quarter, the mean of the two ends; FE: on its driven nodes), its mean over the
elongation windows (e - 0.01, e]; the neck radius (spg: the mean radius of the lateral-surface
particles of the mid-length layer; FE: the lateral node on Z = 0); the strain along the bar before
the force maximum, ``eps(Z) = 2 ln(R(Z) / r(Z))`` of the lateral surface (its spread over the layers
outside the imperfection, |Z| > w); the elongation at the first broken bond and at separation (the
particles of the two ends in different connected components of the graph of the approximation's
pairs, owner and neighbour of every integration point), after which the run goes on for
:data:`AFTER` of elongation and checks that both pieces keep finite values and J > 0.

Run: ``python -m verification --study tension [--quick]`` (quick: the coarsest spg level and the FE
meshes 4 and 8, written to ``reports/quick/``), or ``python -m verification.tension [--quick]``.
"""
from __future__ import annotations

import argparse
import copy
import time
import tomllib
from unittest import mock

import numpy as np
import pandas as pd

from .common import (ROOT, begin_study, cached, command_line, markdown_table, new_figure, save_figure, set_command,
                     run_job, write_csv, write_markdown)

STUDY = "tension"
SCENE = ROOT / "verification" / "scenes" / "tension.toml"
R0, L, V_END, W = 2.5e-3, 20e-3, 10.0, 2.5e-3
#: critical effective plastic strain of the failure criterion (all levels) and the values run at the
#: coarsest level for its effect
CRITICAL = 0.8
CRITICALS = (0.5, 0.8, 1.0)
#: spg particle spacings (mm): R0 / 4, R0 / 6, R0 / 8
LEVELS = (0.625, 0.4167, 0.3125)
LEVELS_QUICK = (0.625,)
#: FE meshes nr x 4 nr of the half bar (element size R0 / nr); the spg level of the same size
FE_MESHES = (4, 6, 8, 16)
FE_MESHES_QUICK = (4, 8)
FE_MATCH = {0.625: 4, 0.4167: 6, 0.3125: 8}
#: the pull goes on to this elongation at most (engineering, full bar); after separation for AFTER more
MAX_ELONGATION = 0.7
AFTER = 0.02
FE_ELONGATION = 0.6
#: elongations at which the force (mean over (e - WINDOW, e]) and the neck radius are compared
ELONGATIONS = (0.05, 0.1, 0.2, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55)
WINDOW = 0.01
#: elongations of the strain profiles (before the force maximum at about 0.40)
PROFILES = (0.1, 0.2, 0.3)
RECORD_EVERY = 10
#: [discretization] keys of each spg scheme added to the scene's: ``default`` the scene file; ``beta0``
#: without the stabilization (the probe of the Taylor and upsetting studies: its stress stiffens the
#: plastic zone), run at the coarsest level to show where a difference to the FE after necking
#: comes from, not as a recommendation (it fails hard cases of reports/stability)
SCHEMES = {"default": {}, "beta0": {"beta": 0.0}}


# -- the force ----------------------------------------------------------------------------------

def mean_force(t, F, e0: float, e1: float) -> float:
    """Mean force (N) over the elongation window ``(e0, e1]`` (``t`` the end times of the steps,
    ``F`` the force at them), weighted by the steps."""
    t, F = np.asarray(t, float), np.asarray(F, float)
    t0, t1 = e0 * L / (2 * V_END), e1 * L / (2 * V_END)
    k = np.flatnonzero((t > t0 * (1 + 1e-12)) & (t <= t1 * (1 + 1e-12)))
    if k.size < 2:
        return float("nan")
    dt = np.diff(np.concatenate([[t[k[0] - 1] if k[0] > 0 else 0.0], t[k]]))
    return float(np.sum(F[k] * dt) / dt.sum())


def force_curve(t, F, step: float = 0.01, upto: float = MAX_ELONGATION + AFTER) -> dict:
    edges = np.arange(0.0, upto + 1e-9, step)
    return {"elongation": (0.5 * (edges[:-1] + edges[1:])).tolist(),
            "F_kN": [mean_force(t, F, a, b) / 1e3 for a, b in zip(edges[:-1], edges[1:])]}


def forces_at(t, F, until: float = np.inf) -> dict:
    """``F<e>_kN`` at :data:`ELONGATIONS` up to ``until`` (NaN beyond: after failure onset)."""
    return {f"F{int(round(100 * e))}_kN": (mean_force(t, F, e - WINDOW, e) / 1e3 if e <= until else float("nan"))
            for e in ELONGATIONS}


def peak(curve: dict, until: float = np.inf) -> tuple[float, float]:
    """The largest window force (kN) up to ``until`` and its elongation."""
    e, f = np.array(curve["elongation"]), np.array(curve["F_kN"], float)
    ok = np.isfinite(f) & (e <= until)
    if not ok.any():
        return float("nan"), float("nan")
    k = np.flatnonzero(ok)[np.argmax(f[ok])]
    return float(f[k]), float(e[k])


def strain_band(Z, r) -> dict:
    """Of the lateral surface (``Z`` the distance from the mid-length section, ``r`` the current
    radius): ``eps = 2 ln(R(Z) / r)``; its mean, and its spread (max - min) over |Z| > w."""
    from references.tension_fe import radius_profile

    Z, r = np.abs(np.asarray(Z, float)), np.asarray(r, float)
    eps = 2.0 * np.log(radius_profile(Z) / r)
    out = Z > W * (1 + 1e-9)
    return {"eps_mid": float(eps[np.argmin(Z)]), "eps_out_mean": float(eps[out].mean()),
            "eps_out_spread": float(eps[out].max() - eps[out].min())}


# -- spg ----------------------------------------------------------------------------------------

def scene_dict(spacing_mm: float, critical: float = CRITICAL, max_elongation: float = MAX_ELONGATION,
               scheme: str = "default") -> dict:
    with open(SCENE, "rb") as fh:
        d = copy.deepcopy(tomllib.load(fh))
    d["geometry"]["spacing"] = float(spacing_mm) * 1e-3
    d["failure"]["plastic_strain"] = float(critical)
    d["discretization"].update(copy.deepcopy(SCHEMES[scheme]))
    d["scene"]["end_time"] = (max_elongation + AFTER) * L / (2 * V_END)
    d.pop("output", None)
    return d


def imperfect_cloud(geo: dict, dim: int):
    """The cylinder of the scene's geometry with its particles mapped radially onto the imperfect
    radius, ``(x, y) R(Z) / R0`` (the cells with them)."""
    from references.tension_fe import radius_profile
    from spg.geometry.particles import ParticleCloud
    from spg.geometry.shapes import disk, extrude

    p2, q = disk(geo["radius"], geo["spacing"], geo.get("sector", "full"))
    P, H = extrude(p2, q, geo["length"], geo["spacing"])
    P[:, :2] *= (radius_profile(P[:, 2] - 0.5 * geo["length"]) / geo["radius"])[:, None]
    return ParticleCloud.from_arrays(P, H, "hex", orientation="any")


def _layers(X, x):
    """Per layer of lateral-surface particles (reference radius R(Z)): Z - L/2 and the mean current radius."""
    from references.tension_fe import radius_profile

    Z = X[:, 2] - 0.5 * L
    outer = np.flatnonzero(np.abs(np.hypot(X[:, 0], X[:, 1]) - radius_profile(Z)) < 1e-6 * R0)
    key = np.round(X[outer, 2] / (1e-6 * L)).astype(np.int64)
    rows = []
    for k in np.unique(key):
        j = outer[key == k]
        rows.append((float(Z[j[0]]), float(np.hypot(x[j, 0], x[j, 1]).mean())))
    rows.sort()
    return np.array([a for a, _ in rows]), np.array([b for _, b in rows])


def components(body, n: int) -> np.ndarray:
    """Connected components of the particles in the graph of the approximation's pairs (owner and
    neighbour of every integration point)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    p = body.points
    rows = np.repeat(np.arange(p.n_points), np.diff(p.indptr))
    own = p.parent[rows]
    ok = own >= 0
    g = coo_matrix((np.ones(int(ok.sum())), (own[ok], p.indices[ok])), shape=(n, n))
    return connected_components(g, directed=False)[1]


def simulate(spacing_mm: float, critical: float = CRITICAL, max_elongation: float = MAX_ELONGATION,
             scheme: str = "default") -> dict:
    """One spg case (see the module docstring); ``max_elongation``: where the pull ends at the latest
    (plus :data:`AFTER`)."""
    import spg
    from references.tension_fe import initial_velocity
    from spg.explicit.conditions import PrescribedVelocity
    from spg.explicit.failure import Failure

    t0, c0 = time.perf_counter(), time.process_time()
    d = scene_dict(spacing_mm, critical, max_elongation, scheme)
    with mock.patch("spg.scene.scene.build_cloud", imperfect_cloud):
        sc = spg.Scene.from_dict(d)
        job = sc.build()
    body = job.body
    X = body.X0.copy()
    n = X.shape[0]
    nu = float(d["material"]["nu"])
    job.initial_velocity = initial_velocity(X - np.array([0.0, 0.0, 0.5 * L]), V_END, L, nu)
    ends = [c for c in job.conditions if isinstance(c, PrescribedVelocity)]
    bot, top = (ends[0], ends[1]) if X[ends[0].particles, 2].mean() < X[ends[1].particles, 2].mean() else \
        (ends[1], ends[0])
    eff = [e for e in job.effects if isinstance(e, Failure)][0]
    mid_layer = None
    ts, Fs, rec = [], [], {k: [] for k in ("elongation", "F_top_kN", "F_bot_kN", "r_neck_mm", "r_min_mm", "broken")}
    profiles, events = {}, {"first_broken": None, "separated": None}
    todo = list(PROFILES)
    state = {"last_broken": 0, "max_error": 0.0}

    def elong(t):
        return 2.0 * V_END * t / L

    def record(j):
        nonlocal mid_layer
        t = j.integ.time
        f = j.integ.f_int
        Ft, Fb = 4.0 * float(f[top.particles, 2].sum()), -4.0 * float(f[bot.particles, 2].sum())
        ts.append(t)
        Fs.append(0.5 * (Ft + Fb))
        e = elong(t)
        nb = eff.counts["broken"]
        if nb and events["first_broken"] is None:
            events["first_broken"] = e
        if j.integ.step % RECORD_EVERY == 0 or (todo and e >= todo[0]):
            state["max_error"] = max(state["max_error"], abs(float(j.monitor.error())))
            x = j.body.positions(j.integ.d)
            Z, r = _layers(X, x)
            rec["elongation"].append(e)
            rec["F_top_kN"].append(Ft / 1e3)
            rec["F_bot_kN"].append(Fb / 1e3)
            rec["r_neck_mm"].append(float(r[np.argmin(np.abs(Z))] * 1e3))
            rec["r_min_mm"].append(float(r.min() * 1e3))
            rec["broken"].append(int(nb))
            while todo and e >= todo[0] * (1 - 1e-12):
                profiles[f"{todo.pop(0):g}"] = {"Z_mm": (Z * 1e3).tolist(), "r_mm": (r * 1e3).tolist(),
                                                **strain_band(Z, r)}
        # separation: checked after each failure reset (the pairs change only there) and then every 50 steps
        if events["separated"] is None and nb and (nb != state["last_broken"] or j.integ.step % 50 == 0):
            state["last_broken"] = nb
            comp = components(j.body, n)
            if not np.intersect1d(comp[bot.particles], comp[top.particles]).size:
                events["separated"] = e
                j.end_time = min(j.end_time, t + AFTER * L / (2 * V_END))

    job.callback = record
    setup = time.perf_counter() - t0
    status, hist, steps, resets = run_job(job)
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    x = body.positions(job.integ.d)
    fields = job.fields()
    comp = components(body, n)
    cb, ct = np.unique(comp[bot.particles]), np.unique(comp[top.particles])
    pieces = {"bottom_piece": int(np.isin(comp, cb).sum()), "top_piece": int(np.isin(comp, ct).sum())}
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(fields["stress"])))
    J_min = float(np.min(fields["J"]))
    e_sep = events["separated"]
    from references.tension_fe import radius_profile

    zq = np.linspace(-0.5 * L, 0.5 * L, 4001)
    exact = float(np.trapezoid(np.pi * radius_profile(zq) ** 2, zq)) / 4.0
    volume_ratio = float(body.mass.sum() / (float(d["material"]["density"]) * exact))
    onset = events["first_broken"] if events["first_broken"] is not None else np.inf
    curve = force_curve(ts, Fs)
    Fmax, e_Fmax = peak(curve, onset)
    out = dict(status=status, particles=n, elongation=elong(job.integ.time),
               e_first_broken=events["first_broken"], e_separated=e_sep,
               separated=e_sep is not None and not np.intersect1d(cb, ct).size, finite=finite, J_min=J_min,
               pieces_apart_mm=float((x[comp == ct[0], 2].min() - x[comp == cb[0], 2].max()) * 1e3)
               if e_sep is not None else float("nan"),
               free=int(eff.counts["free"]), broken=int(eff.counts["broken"]), refused=int(eff.counts["refused"]),
               failure_resets=int(eff.counts["failure_resets"]), failed_resets=int(eff.counts["failed_resets"]),
               others=int(n - pieces["bottom_piece"] - pieces["top_piece"]), **pieces,
               peak_eps=float(np.max(fields.get("plastic_strain", [0.0]))),
               energy_error=abs(float(job.monitor.error())),
               max_energy_error=max(state["max_error"], abs(float(job.monitor.error()))),
               volume_ratio=volume_ratio,
               steps=int(steps), resets=int(resets), setup_s=setup, wall_s=wall_s, cpu_s=cpu_s,
               threads=int(job.threads), F_max_kN=Fmax, e_F_max=e_Fmax, **forces_at(ts, Fs, onset),
               curve=curve, records=rec, profiles=profiles)
    return out


def case(spacing_mm: float, critical: float = CRITICAL, scheme: str = "default", use_cache: bool = True) -> dict:
    params = {"method": "spg", "spacing_mm": float(spacing_mm), "critical": float(critical),
              "scene": SCENE.read_text(), "max_elongation": MAX_ELONGATION, "after": AFTER}
    if scheme != "default":  # the key of the default cases stays what it was before the schemes
        params["scheme"] = scheme
    return cached(STUDY, params, lambda: simulate(spacing_mm, critical, scheme=scheme), use_cache)


# -- FE -----------------------------------------------------------------------------------------

def fe_simulate(nr: int) -> dict:
    import numba

    from references import tension_fe as fe

    numba.set_num_threads(1)
    fe.run_tension(2, elongation=0.01)  # compile outside the timed run
    t0, c0 = time.perf_counter(), time.process_time()
    res = fe.run_tension(nr, elongation=FE_ELONGATION, v_end=V_END, profile_at=PROFILES)
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    h = res.history
    curve = force_curve(h["t"], h["F"], upto=FE_ELONGATION)
    Fmax, e_Fmax = peak(curve)
    rec = {"elongation": h["rec_elongation"].tolist(), "r_neck_mm": (h["rec_r_neck"] * 1e3).tolist()}
    # the run stores the current (z, r) of the lateral nodes, sorted by their reference Z: the profile
    # is taken against the reference Z (as spg's), where the imperfect radius R(Z) is defined
    model, _, outer = fe.tension_model(nr, res.nz)
    Zref = model.X[outer, 1]
    profiles = {f"{e:g}": {"Z_mm": (Zref * 1e3).tolist(), "r_mm": (p[:, 1] * 1e3).tolist(),
                           **strain_band(Zref, p[:, 1])} for e, p in res.profiles.items()}
    return dict(status=res.status, nodes=res.nodes, elongation=res.elongation, peak_eps=res.peak_eps,
                energy_error=res.energy_error, max_energy_error=res.max_energy_error, steps=res.steps,
                wall_s=wall_s, cpu_s=cpu_s, threads=1, F_max_kN=Fmax, e_F_max=e_Fmax, **forces_at(h["t"], h["F"]),
                curve=curve, records=rec, profiles=profiles)


def fe_case(nr: int, use_cache: bool = True) -> dict:
    params = {"method": "fe", "mesh": int(nr), "v_end": V_END, "elongation": FE_ELONGATION,
              "profiles": list(PROFILES), "profile_z": "reference"}
    return cached(STUDY, params, lambda: fe_simulate(nr), use_cache, sources=("references",))


# -- the study ----------------------------------------------------------------------------------

FORCE_COLS = [f"F{int(round(100 * e))}_kN" for e in ELONGATIONS]
SCALARS = ["method", "scheme", "critical", "level", "h_mm", "size", "status", "elongation", *FORCE_COLS, "F_max_kN", "e_F_max",
           "volume_ratio", "e_first_broken", "e_separated", "separated", "finite", "J_min", "pieces_apart_mm", "bottom_piece",
           "top_piece", "others", "free", "broken", "refused", "failure_resets", "failed_resets", "peak_eps",
           "energy_error", "max_energy_error", "steps", "resets", "wall_s", "cpu_s", "threads"]


def neck_at(rec: dict, e: float, key: str = "r_neck_mm") -> float:
    el = np.asarray(rec["elongation"], float)
    if not el.size or e > el.max() + 1e-9 or key not in rec:
        return float("nan")
    return float(np.interp(e, el, np.asarray(rec[key], float)))


def compute(quick: bool = False, progress=print, use_cache: bool = True):
    levels = LEVELS_QUICK if quick else LEVELS
    meshes = FE_MESHES_QUICK if quick else FE_MESHES
    recs = []
    for nr in meshes:
        progress(f"{STUDY}: FE {nr}x{4 * nr}")
        r = fe_case(nr, use_cache)
        recs.append(dict(r, method="FE", scheme="Q1 F-bar", critical=float("nan"), level=f"{nr}x{4 * nr}", h_mm=R0 * 1e3 / nr,
                         size=r["nodes"]))
    runs = ([(levels[0], c, "default") for c in CRITICALS] + [(h, CRITICAL, "default") for h in levels[1:]]
            + [(levels[0], CRITICAL, s) for s in SCHEMES if s != "default"])
    for h, c, sch in runs:
        progress(f"{STUDY}: spg {sch} {h} mm, critical plastic strain {c}")
        r = case(h, c, sch, use_cache)
        recs.append(dict(r, method="spg", scheme=sch, critical=c, level=f"{h:g} mm", h_mm=h, size=r["particles"]))
    df = pd.DataFrame([{k: r.get(k) for k in SCALARS} for r in recs])
    return df, recs


def comparison(df: pd.DataFrame, recs) -> pd.DataFrame:
    """Each spg run against the FE of the same element size and the finest FE: signed force
    differences (%) at the elongations up to the run's first broken bond, and the neck radius (mm)."""
    fe = {r["h_mm"]: r for r in recs if r["method"] == "FE"}
    finest = min(fe)
    rows = []
    for r in recs:
        if r["method"] != "spg":
            continue
        row = {"scheme": r["scheme"], "critical": r["critical"], "spg_level": r["level"]}
        for name, ref in (("matched", fe.get(R0 * 1e3 / FE_MATCH.get(r["h_mm"], np.nan))), ("finest", fe[finest])):
            if ref is None:
                continue
            row[f"fe_{name}"] = ref["level"]
            for c in FORCE_COLS:
                row[f"{c[:-3]}_vs_{name}_%"] = 100 * (r[c] / ref[c] - 1) if r[c] is not None else float("nan")
            row[f"Fmax_vs_{name}_%"] = 100 * (r["F_max_kN"] / ref["F_max_kN"] - 1)
        ref = fe[finest]
        for c in FORCE_COLS:  # divided by the area ratio of the O-grid polygon (the mass ratio)
            row[f"{c[:-3]}_area_vs_finest_%"] = (100 * (r[c] / r["volume_ratio"] / ref[c] - 1)
                                                 if r[c] is not None else float("nan"))
        for e in (0.3, 0.4, 0.45, 0.5):
            row[f"r_neck{int(round(100 * e))}_mm"] = neck_at(r["records"], e)
            row[f"r_min{int(round(100 * e))}_mm"] = neck_at(r["records"], e, "r_min_mm")
            row[f"r_neck{int(round(100 * e))}_fe_mm"] = neck_at(fe[finest]["records"], e)
        rows.append(row)
    return pd.DataFrame(rows)


def uniformity(recs) -> pd.DataFrame:
    rows = []
    for r in recs:
        for e, p in r["profiles"].items():
            rows.append({"method": r["method"], "scheme": r["scheme"], "level": r["level"], "critical": r["critical"],
                         "elongation": float(e),
                         "eps_nominal": float(np.log1p(float(e))), "eps_mid": p["eps_mid"],
                         "eps_out_mean": p["eps_out_mean"], "eps_out_spread": p["eps_out_spread"]})
    return pd.DataFrame(rows)


def _plots(recs) -> list[str]:
    from references.tension_fe import homogeneous_force

    names = []
    fig, axes = new_figure(2, width=5.0, height=4.0)
    ax, bx = axes
    e = np.linspace(0.0, MAX_ELONGATION, 200)
    ax.plot(100 * e, homogeneous_force(e) / 1e3, color="0.6", lw=2, alpha=0.6, label="homogeneous perfect bar")
    for r in recs:
        c = r["curve"]
        if r["method"] == "FE" and r["level"] not in ("4x16", "16x64"):
            continue
        if r["method"] == "spg" and r["critical"] != CRITICAL and r["level"] != f"{LEVELS[0]:g} mm":
            continue
        style = "--" if r["method"] == "FE" else "-"
        lab = f"FE {r['level']}" if r["method"] == "FE" else \
            f"spg {'' if r['scheme'] == 'default' else r['scheme'] + ' '}{r['level']} (eps_c {r['critical']:g})"
        ax.plot(100 * np.array(c["elongation"]), c["F_kN"], style if r["method"] == "FE" else "-",
                lw=1.0 if r["method"] == "FE" else 1.3, label=lab,
                **({"color": {"4x16": "0.55", "16x64": "0.0"}.get(r["level"], "k")} if r["method"] == "FE" else {}))
        if r["method"] == "spg" and r.get("e_first_broken") is not None:
            ax.axvline(100 * r["e_first_broken"], lw=0.5, ls=":", color=ax.lines[-1].get_color())
        rec = r["records"]
        bx.plot(100 * np.array(rec["elongation"]), rec["r_neck_mm"], style if r["method"] == "FE" else "-",
                lw=1.0, label=lab, **({"color": {"4x16": "0.55", "16x64": "0.0"}.get(r["level"], "k")}
                                      if r["method"] == "FE" else {}))
    ax.set_xlabel("elongation (%)")
    ax.set_ylabel("force on the full bar (kN)")
    ax.set_ylim(0, None)
    ax.legend(fontsize=7)
    bx.set_xlabel("elongation (%)")
    bx.set_ylabel("neck radius at mid-length (mm)")
    bx.legend(fontsize=7)
    names.append(save_figure(fig, STUDY, "force.png"))
    fig, axes = new_figure(len(PROFILES), width=3.6, height=3.4)
    for ax, pe in zip(axes, PROFILES):
        for r in recs:
            p = r["profiles"].get(f"{pe:g}")
            if p is None or (r["method"] == "spg" and (r["critical"] != CRITICAL or r["scheme"] != "default")) or \
                    (r["method"] == "FE" and r["level"] not in ("16x64",)):
                continue
            Z = np.abs(np.array(p["Z_mm"]))
            from references.tension_fe import radius_profile

            eps = 2 * np.log(radius_profile(Z * 1e-3) / (np.array(p["r_mm"]) * 1e-3))
            k = np.argsort(np.array(p["Z_mm"]))
            ax.plot(np.array(p["Z_mm"])[k], eps[k], "k--" if r["method"] == "FE" else "o-", ms=2, lw=1,
                    label=f"{r['method']} {r['level']}")
        ax.axhline(np.log1p(pe), color="0.6", lw=1)
        ax.set_title(f"elongation {100 * pe:g} %", fontsize=9)
        ax.set_xlabel("Z from mid-length (mm)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("2 ln(R / r) of the lateral surface")
    names.append(save_figure(fig, STUDY, "strain.png"))
    return names


def _findings(df, cmp_, uni) -> list[str]:
    """Lines of measured numbers: the FE's force maximum and mesh spread; per spg run the force
    differences to the finest FE (raw and divided by the area ratio) up to failure onset, the force
    maximum, the failure elongations and the state at the end; the strain spread before the maximum."""
    lines = []
    fe = df[df["method"] == "FE"]
    fin = fe[fe["h_mm"] == fe["h_mm"].min()].iloc[0]
    spread = {c: 100 * (fe[c].max() - fe[c].min()) / fin[c] for c in FORCE_COLS}
    lines.append(f"- FE ({', '.join(fe['level'])}): force maximum {fe['F_max_kN'].min():.3f} .. "
                 f"{fe['F_max_kN'].max():.3f} kN at elongation {', '.join(f'{v:.3f}' for v in fe['e_F_max'])} "
                 f"(the homogeneous bar's Considere point: {np.expm1(1 / 3):.3f}); spread of the window force over the "
                 f"meshes (max - min, % of the finest): " + ", ".join(f"{e:g}: {spread[c]:.2f}" for e, c in
                                                                        zip(ELONGATIONS, FORCE_COLS)) + ".")
    sp = df[df["method"] == "spg"]
    for _, r in sp.iterrows():
        c = cmp_[(cmp_["spg_level"] == r["level"]) & (cmp_["critical"] == r["critical"])
                 & (cmp_["scheme"] == r["scheme"])].iloc[0]
        raw = ", ".join(f"{e:g}: {c[f'F{int(round(100 * e))}_vs_finest_%']:+.2f}" for e in ELONGATIONS
                        if np.isfinite(c[f"F{int(round(100 * e))}_vs_finest_%"]))
        area = ", ".join(f"{e:g}: {c[f'F{int(round(100 * e))}_area_vs_finest_%']:+.2f}" for e in ELONGATIONS
                         if np.isfinite(c[f"F{int(round(100 * e))}_area_vs_finest_%"]))
        sep = (f"separated at {r['e_separated']:.4f} into two pieces ({r['bottom_piece']} / {r['top_piece']} "
               f"particles, {r['others']} in neither; {r['free']} free mass points)" if r["separated"] else
               "NOT separated")
        fb = f"{r['e_first_broken']:.4f}" if r["e_first_broken"] is not None and np.isfinite(r["e_first_broken"]) \
            else "none"
        lines.append(f"- spg {r['scheme']} {r['level']}, critical {r['critical']:g}: force vs the finest FE (%, at elongation) {raw}; "
                     f"divided by the area ratio {r['volume_ratio']:.4f}: {area}; F_max {r['F_max_kN']:.3f} kN at "
                     f"{r['e_F_max']:.3f}; first broken bond at elongation {fb}, {sep}; at the end: finite values "
                     f"{r['finite']}, J_min {r['J_min']:.3g}, energy error {r['energy_error']:.2g}; status "
                     f"{r['status'][:160]}; {r['wall_s']:.0f} s.")
    for (m, sch, lev, crit), g in uni.groupby(["method", "scheme", "level", "critical"], sort=False, dropna=False):
        if m == "spg" and (crit != CRITICAL or sch != "default"):
            continue
        lines.append(f"- strain outside the imperfection, {m} {lev}: spread (max - min) "
                     + ", ".join(f"{x['eps_out_spread']:.4f} about {x['eps_out_mean']:.4f} at {x['elongation']:g}"
                                 for _, x in g.iterrows()) + ".")
    return lines


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS_QUICK if quick else LEVELS
    meshes = FE_MESHES_QUICK if quick else FE_MESHES
    begin_study(STUDY, quick, f"spg {', '.join(f'{h:g}' for h in levels)} mm (critical plastic strain {CRITICAL:g}; "
                f"{', '.join(f'{c:g}' for c in CRITICALS)} at {levels[0]:g} mm); FE "
                + ", ".join(f"{n}x{4 * n}" for n in meshes))
    df, recs = compute(quick, progress)
    cmp_ = comparison(df, recs)
    uni = uniformity(recs)
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
    write_csv(cmp_, STUDY, "comparison.csv", index=False)
    write_csv(uni, STUDY, "uniformity.csv", index=False)
    plots = _plots(recs)
    body = [
        "A round J2 steel bar (E 200 GPa, nu 0.3, rho 7850 kg/m3, sigma_y 400 MPa, linear hardening 600 MPa; "
        "Considere's necking strain 1/3, elongation 39.6 %), 5 mm diameter x 20 mm, its ends pulled apart at "
        f"{V_END:g} m/s each (frictionless grips), a 1 % radius reduction at mid-length over one diameter, started "
        "with the homogeneous stretching velocity. The pull to 50 % elongation lasts 126 transits of the bar wave over "
        "the length (no mass scaling). spg: the scene `verification/scenes/tension.toml` (a quarter bar, full "
        "length, symmetry planes x = 0, y = 0; `velocity` ends; `integration = \"spg\"` with GMF; the failure "
        f"effect, `plastic_strain` criterion {CRITICAL:g}, and {', '.join(f'{c:g}' for c in CRITICALS if c != CRITICAL)}"
        f" at {levels[0]:g} mm), the imperfection mapped onto its particles by the study. FE: the axisymmetric Q1 "
        "F-bar explicit reference `references/tension_fe.py` (half length, end nodes driven at the same velocity, no "
        "failure model) on nr x 4 nr meshes (element size R0 / nr), to 60 % elongation. See "
        "`verification/tension.py` for the definitions.",
        "The cases are cached as they finish (`reports/.cache/tension`); each case's `wall_s` (set-up and run) and "
        f"`threads` are in the table: all spg cases {df.loc[df['method'] == 'spg', 'wall_s'].sum() / 60:.1f} min, "
        f"all FE runs {df.loc[df['method'] == 'FE', 'wall_s'].sum() / 60:.1f} min, one thread each, one case at a "
        "time on a 2-core machine with the other core busy.",
        "Force on the full bar, kN, the mean over the elongation window (e - 1 %, e] (`F30_kN`: 29-30 %); spg's "
        "forces are given up to its first broken bond (NaN after). `e_first_broken`: elongation at the first broken "
        "bond; `e_separated`: at which the particles of the two ends first lie in different connected components of "
        "the approximation's pair graph; `others`: particles in neither end's piece at the end (free mass points, "
        "fragments); `finite`: positions and stresses finite at the end; `pieces_apart_mm`: the axial gap between "
        f"the pieces at the end ({100 * AFTER:g} % elongation after separation).",
        markdown_table(df[SCALARS], index=False, floatfmt=".4g"),
        "## Findings (measured; the tables below hold every number)",
        *_findings(df, cmp_, uni),
        "## What the numbers say",
        "Up to the force maximum (the FE's at 39.5 % elongation) spg's force is below the FE's by the area that the "
        "polygonal O-grid cross section misses (1.14 / 0.41 / 0.29 % at 0.625 / 0.4167 / 0.3125 mm, the `volume_ratio` "
        "of the mass); divided by that area ratio it is within 0.1 % of the finest FE at every level: the issue's 3 % "
        "holds there with a wide margin. After the maximum spg necks later than the FE: its force maximum lies at 41.5-"
        "43.5 % elongation, its mid-length radius lags (already 1.3-2.2 % above the FE's at 30 %), and its force is "
        "2-2.5 % above the finest FE at 45 % and 9-10 % at 50 %, above every FE mesh (the FE itself is not converged "
        "there: its meshes spread by 4.8 % at 50 %, the finer the lower). Refinement moves spg towards the FE slowly "
        "(the neck radius at 50 %: 1.81 / 1.75 / 1.69 mm against the finest FE's 1.40 mm). Failure onset at the "
        "critical plastic strain 0.8 lies at 50.8-55.9 % elongation, so from the force maximum to failure onset spg "
        "is not within 3 %. The probe without the stabilization (`beta0`, 0.625 mm) is no explanation: its force falls "
        "by a third at 39 % elongation within 3 % of elongation with no matching neck (a mechanism of the unstabilized "
        "point rule), it does not fail and the run goes on to the end at a plateau of about 6.4 kN.",
        "Failure: with 0.8 the first bond breaks at 55.9 / 52.8 / 50.8 % elongation and the bar separates at 56.6 / "
        "53.5 / 51.2 % (0.625 / 0.4167 / 0.3125 mm): earlier with each refinement (the neck's peak strain grows as it "
        "is resolved), not converged. At 0.625 mm the critical value moves the separation from 45.5 % (0.5) to 56.6 % "
        "(0.8); with 1.0 the bar does not separate: bonds break from 61.7 % and at 63.4 % a point inverts (J <= 0) "
        "and the run stops. Where it separates, the two pieces hold one end each, every other particle is a free "
        "mass point of the crack (one layer of particles), no pair of the approximation joins them, and the values "
        "stay finite (J_min >= 0.98).",
        "Limitations found (the failure effect and the reference reset): (1) at 0.625 mm with 0.8 the reset that the "
        "failure effect requests after the bonds broke at t = 566.36 us fails: the source-mesh hex cell 309 next to "
        "the crack (its nodes in the reference layers 0.625 and 1.25 mm below mid-length) is inverted at a corner "
        "in the current configuration (Jacobian between -6.9e-12 and 2.5e-10 m3; two of its nodes have "
        "become free mass points), and `Body.reset` builds the nodal domains of the new reference from the source "
        "mesh; the effect then rebuilds the shape functions without the broken pairs in the old reference, which moves "
        "the particles, and the energy balance error jumps from 4e-9 to 2.2 % in one step and to 16.4 % four steps "
        "later, where the run stops (the bar had separated 0.12 us before; the stop is after separation). At 0.3125 mm "
        "57 failure resets fail the same way but the run completes (energy error 4e-4). Reproduce: `python -m "
        "verification.tension --case 0.625` (about 80 s, one thread). (2) At 0.625 mm with 1.0 a stress point inverts "
        "(J = -0.83 at integration point 5008 of particle 502, t = 633.6 us) after the bonds of the neck began to "
        "break: `python -m verification.tension --case 0.625:1.0`.",
        "Uniformity (no tensile instability): before the force maximum the strain outside the imperfection (|Z| > "
        "2.5 mm) has the mean of the FE's within 0.002 at 10 and 20 % elongation and within 0.005-0.009 at 30 % "
        "(spg higher: less of the elongation has gone into its slower neck), and a spread (max - min over the layers) "
        "of 0.013-0.016 / 0.026 / 0.034-0.046 at 10 / 20 / 30 % (three levels) against the FE's 0.014-0.017 / "
        "0.018-0.023 / 0.038-0.049 (four meshes): the same band, with no clustering or localisation away from the "
        "imperfection (the profiles in strain.png are smooth and symmetric). At the imperfection spg's strain peak "
        "is lower than the FE's (0.108 / 0.111 / 0.113 against 0.118 at 10 %) and rises towards it with "
        "refinement: the approximation smooths the 1 % notch over its support, which is also why its neck starts "
        "later. (`r_min<e>_mm`, the smallest layer radius, equals the mid-length radius of the default runs: "
        "their neck is at mid-length.)",
        "## spg against the FE (signed %, neck radius in mm)",
        "`matched`: the FE mesh of the spg spacing's size (R0 / nr); `finest`: the finest FE mesh of the run. "
        "`r_neck<e>_mm`: the mean radius of the mid-length layer's lateral particles at elongation e (spg) and the "
        "finest FE's lateral node on the mid-length section.",
        markdown_table(cmp_, index=False, floatfmt=".3f"),
        "## Uniformity before the force maximum",
        "`eps(Z) = 2 ln(R(Z) / r(Z))` of the lateral surface (R the imperfect reference radius, r the current one): "
        "`eps_mid` on the mid-length section, `eps_out_mean` and `eps_out_spread` (max - min) over the layers "
        "outside the imperfection (|Z| > 2.5 mm); `eps_nominal = ln(1 + e)`.",
        markdown_table(uni, index=False, floatfmt=".4g"),
        "## Plots",
        *[f"![{p}]({p})" for p in plots],
    ]
    write_markdown(STUDY, "Tension of a round bar to fracture", body)
    return df


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verification.tension", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--case", metavar="SPACING_MM[:CRITICAL]", help="run one spg case (cached) and print it")
    a = ap.parse_args(argv)
    set_command(command_line(argv, module="verification.tension"))
    progress = lambda m: print(time.strftime("%H:%M:%S"), m, flush=True)  # noqa: E731
    if a.case:
        h, _, c = a.case.partition(":")
        r = case(float(h), float(c) if c else CRITICAL)
        print({k: r.get(k) for k in SCALARS if k in r})
        return 0
    run(quick=a.quick, progress=progress)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
