"""Upsetting: a cylinder compressed to 50 % height between rigid platens with Coulomb friction.

Problem (``verification/scenes/upsetting.toml``): the J2 copper of the Taylor case A (E 117 GPa,
nu 0.35, sigma_y 400 MPa, linear hardening 100 MPa, rho 8930 kg/m3), D0 = H0 = 10 mm, platens
moving at 10 m/s each towards the mid-plane (closing at 20 m/s) to half the height (250 us), friction
mu = 0 / 0.1 / 0.3. The compression takes c0 t / H0 = 90 transits of the bar wave over the full
height (c0 = sqrt(E / rho)); no mass scaling. spg runs one eighth (a quarter cylinder of the half
height: symmetry planes x = 0, y = 0, z = 0; the platen a moving ``rigid_wall`` with ``velocity``
and ``friction``) with the library defaults (no method keys); the body starts with the homogeneous
compression velocity (``references.upsetting_fe.initial_velocity``, the same as the FE), replacing
the scene's (rest), so that the platen does not strike the body.

Reference: the axisymmetric explicit FE of ``references/upsetting_fe.py`` (Q1 F-bar, the half
height, kinematic platen with Coulomb stick / slip, independent of spg) on nr x nr meshes; for
mu = 0 the homogeneous closed form ``F = (sigma_y + H eps) / (1 + H / E) pi R0^2 H0 / H``, and
with friction Siebel's estimate (a sanity band, not a reference).

Measured: the press force on the full cylinder (the platen's normal impulses over a window of
reduction, ``(r - 0.02, r]`` for the reductions of :data:`REDUCTIONS`: spg's ``rigid_wall.force``
times 4 for the quarter; the FE's rings are full); the barrel profile at the end (radius against
height of the reference lateral surface: spg per layer of particles of the same reference height,
the mean radius over the arc), ``R_max`` (largest radius), ``R_top`` (radius of the layer or node
at the platen corner), ``R_mid`` (on the mid-plane), ``barrel = R_max - R_top``, ``R_contact``
(largest radius on the platen: the free surface folds onto it).

Run: ``python -m verification --study upsetting [--quick]`` (quick: the coarsest spg level and the
FE meshes 4 and 8, written to ``reports/quick/``), or ``python -m verification.upsetting
[--quick]``.
"""
from __future__ import annotations

import argparse
import copy
import time
import tomllib

import numpy as np
import pandas as pd

from .common import (ROOT, begin_study, cached, command_line, markdown_table, new_figure, richardson,
                     run_job, save_figure, set_command, write_csv, write_markdown)

STUDY = "upsetting"
SCENE = ROOT / "verification" / "scenes" / "upsetting.toml"
R0, H0, V_P = 5e-3, 10e-3, 10.0
FRICTIONS = (0.0, 0.1, 0.3)
#: [discretization] table of each spg scheme: ``default`` the library defaults (what the scene file
#: runs); ``beta0`` the default without the stabilization (the probe of the Taylor study: its stress
#: stiffens the plastic zone, verification/taylor.py), run to show where the difference to the FE
#: comes from, not as a recommendation (it fails hard cases of reports/stability)
SCHEMES = {"default": {}, "beta0": {"beta": 0.0}}
#: spg particle spacings (mm): R0 / 4, R0 / 6, R0 / 8, R0 / 12
LEVELS = (1.25, 0.833, 0.625, 0.4167)
LEVELS_QUICK = (1.25,)
#: FE meshes nr x nr of the half cylinder (element size R0 / nr); the spg level of the same size
FE_MESHES = (4, 6, 8, 12, 16, 32)
FE_MESHES_QUICK = (4, 8)
FE_MATCH = {1.25: 4, 0.833: 6, 0.625: 8, 0.4167: 12}
#: reductions of the height at which the press force is compared (mean over (r - WINDOW, r])
REDUCTIONS = (0.1, 0.2, 0.3, 0.4, 0.5)
WINDOW = 0.02


# -- the force and the profile ------------------------------------------------------------------

def mean_force(t, impulse, r0: float, r1: float, v_p: float = V_P) -> float:
    """Mean press force (N) over the reduction window ``(r0, r1]`` (the height reduction ``2 s /
    H0``, ``s = v_p t``): the impulses of the steps ending in it over the time they cover."""
    t = np.asarray(t, float)
    imp = np.asarray(impulse, float)
    t0, t1 = r0 * H0 / (2 * v_p), r1 * H0 / (2 * v_p)
    k = np.flatnonzero((t > t0 * (1 + 1e-12)) & (t <= t1 * (1 + 1e-12)))
    if k.size < 2:
        return float("nan")
    start = t[k[0] - 1] if k[0] > 0 else 0.0
    return float(imp[k].sum() / (t[k[-1]] - start))


def force_curve(t, impulse, step: float = 0.01) -> dict:
    """Mean force (kN) in windows of ``step`` reduction from 0 to 50 %, at the windows' middles."""
    edges = np.arange(0.0, 0.5 + 1e-9, step)
    return {"reduction": (0.5 * (edges[:-1] + edges[1:])).tolist(),
            "F_kN": [mean_force(t, impulse, a, b) / 1e3 for a, b in zip(edges[:-1], edges[1:])]}


def forces_at(t, impulse) -> dict:
    return {f"F{int(round(100 * r))}_kN": mean_force(t, impulse, r - WINDOW, r) / 1e3 for r in REDUCTIONS}


def closed_forms(friction: float) -> dict:
    """Frictionless closed form and Siebel's estimate (kN) at the middles of the windows."""
    from references.upsetting_fe import frictionless_force, siebel_force

    out = {}
    for r in REDUCTIONS:
        s = (r - 0.5 * WINDOW) * H0 / 2
        out[f"F{int(round(100 * r))}_kN"] = float((siebel_force(s, friction) if friction else frictionless_force(s)) / 1e3)
    return out


# -- spg ----------------------------------------------------------------------------------------

def scene_dict(spacing_mm: float, friction: float, scheme: str = "default") -> dict:
    """The scene file with the spacing, the platen's friction (the effect ``friction`` only
    when it is used) and the scheme's ``[discretization]`` table; no output folder."""
    with open(SCENE, "rb") as fh:
        d = copy.deepcopy(tomllib.load(fh))
    d["geometry"]["spacing"] = float(spacing_mm) * 1e-3
    if SCHEMES[scheme]:
        d["discretization"] = copy.deepcopy(SCHEMES[scheme])
    wall = [b for b in d["boundary"] if b["type"] == "rigid_wall"][0]
    wall["friction"] = float(friction)
    if friction == 0.0:
        d["scene"]["effects"] = [e for e in d["scene"]["effects"] if e != "friction"]
    d.get("output", {}).pop("dir", None)
    return d


def _layers(X, x, top: float):
    """Profile of the reference lateral surface: per layer of particles of one reference height,
    the mean current height and the mean radius over the arc (sorted by height)."""
    Rref = np.hypot(X[:, 0], X[:, 1])
    outer = np.flatnonzero(np.abs(Rref - R0) < 1e-6 * R0)
    zr = np.round(X[outer, 2] / (1e-6 * H0)).astype(np.int64)
    rows = []
    for key in np.unique(zr):
        k = outer[zr == key]
        rows.append((float(X[k[0], 2]), float(x[k, 2].mean()), float(np.hypot(x[k, 0], x[k, 1]).mean())))
    rows.sort()
    Z0, z, r = (np.array(c) for c in zip(*rows))
    return Z0, z, r


def simulate(spacing_mm: float, friction: float, scheme: str = "default") -> dict:
    import spg
    from references.upsetting_fe import initial_velocity
    from spg.explicit.conditions import RigidWall

    t0, c0 = time.perf_counter(), time.process_time()
    sc = spg.Scene.from_dict(scene_dict(spacing_mm, friction, scheme))
    job = sc.build()
    X = job.body.X0
    job.initial_velocity = initial_velocity(X, V_P, H0)
    wall = [c for c in job.conditions if isinstance(c, RigidWall)][0]
    ts, imp = [], []

    def record(j):
        ts.append(j.integ.time)
        imp.append(4.0 * wall.impulse)  # the quarter cylinder: times 4 for the full one

    job.callback = record
    setup = time.perf_counter() - t0
    status, hist, steps, resets = run_job(job)
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    x = job.body.positions(job.integ.d)
    Z0, z, r = _layers(X, x, H0 / 2)
    zp = H0 / 2 - V_P * job.integ.time
    xc = job.body.cloud.X + job.integ.d
    on = xc[:, 2] >= zp - 1e-9 * H0
    fields = job.fields()
    eps = fields.get("plastic_strain", np.zeros(1))
    rho = float(scene_dict(spacing_mm, friction, scheme)["material"]["density"])
    volume_ratio = float(job.body.mass.sum() / (rho * np.pi * R0 ** 2 * H0 / 8.0))
    return dict(status=status, particles=int(X.shape[0]), time_us=float(job.integ.time * 1e6),
                volume_ratio=volume_ratio,
                R_max_mm=float(r.max() * 1e3), R_top_mm=float(r[-1] * 1e3), R_mid_mm=float(r[0] * 1e3),
                barrel_mm=float((r.max() - r[-1]) * 1e3),
                R_contact_mm=float(np.hypot(xc[on, 0], xc[on, 1]).max() * 1e3) if on.any() else float("nan"),
                peak_eps=float(np.max(eps)), J_min=float(np.min(fields["J"])),
                energy_error=float(hist["energy_error"].iloc[-1]) if len(hist) else float("nan"),
                max_energy_error=float(hist["energy_error"].max()) if len(hist) else float("nan"),
                platen_work_J=4.0 * float(hist["contact_work"].iloc[-1]) if len(hist) else float("nan"),
                plastic_work_J=4.0 * float(hist["plastic_work"].iloc[-1]) if len(hist) else float("nan"),
                steps=int(steps), resets=int(resets), setup_s=setup, wall_s=wall_s, cpu_s=cpu_s,
                threads=int(job.threads), **forces_at(ts, imp), curve=force_curve(ts, imp),
                profile={"z_mm": (z * 1e3).tolist(), "r_mm": (r * 1e3).tolist()})


def case(spacing_mm: float, friction: float, scheme: str = "default", use_cache: bool = True) -> dict:
    params = {"method": "spg", "spacing_mm": float(spacing_mm), "friction": float(friction), "scheme": scheme,
              "scene": SCENE.read_text()}
    return cached(STUDY, params, lambda: simulate(spacing_mm, friction, scheme), use_cache)


# -- FE -----------------------------------------------------------------------------------------

def fe_simulate(nr: int, friction: float) -> dict:
    import numba

    from references import upsetting_fe as fe

    numba.set_num_threads(1)
    fe.run_upsetting(2, friction=friction, reduction=0.01)  # compile outside the timed run
    t0, c0 = time.perf_counter(), time.process_time()
    res = fe.run_upsetting(nr, friction=friction, v_p=V_P)
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    h = res.history
    return dict(status="completed", nodes=res.nodes, R_max_mm=res.R_max * 1e3, R_top_mm=res.R_top * 1e3,
                R_mid_mm=res.R_mid * 1e3, barrel_mm=res.barrel * 1e3, R_contact_mm=res.R_contact * 1e3,
                peak_eps=res.peak_eps, energy_error=res.energy_error, max_energy_error=res.max_energy_error,
                platen_work_J=res.W_c, plastic_work_J=res.W_p, steps=res.steps, wall_s=wall_s, cpu_s=cpu_s,
                threads=1, **forces_at(h["t"], h["impulse"]), curve=force_curve(h["t"], h["impulse"]),
                profile={"z_mm": (res.profile[:, 0] * 1e3).tolist(), "r_mm": (res.profile[:, 1] * 1e3).tolist()})


def fe_case(nr: int, friction: float, use_cache: bool = True) -> dict:
    params = {"method": "fe", "mesh": int(nr), "friction": float(friction), "v_p": V_P}
    return cached(STUDY, params, lambda: fe_simulate(nr, friction), use_cache, sources=("references",))


# -- the study ----------------------------------------------------------------------------------

FORCE_COLS = [f"F{int(round(100 * r))}_kN" for r in REDUCTIONS]
SCALARS = ["method", "scheme", "friction", "level", "h_mm", "size", "status", "time_us", *FORCE_COLS, "R_max_mm", "R_top_mm",
           "R_mid_mm", "barrel_mm", "R_contact_mm", "volume_ratio", "peak_eps", "energy_error", "max_energy_error", "platen_work_J",
           "plastic_work_J", "steps", "resets", "wall_s", "cpu_s", "threads"]


def compute(quick: bool = False, progress=print, use_cache: bool = True):
    levels = LEVELS_QUICK if quick else LEVELS
    meshes = FE_MESHES_QUICK if quick else FE_MESHES
    recs = []
    for mu in FRICTIONS:
        for nr in meshes:
            progress(f"{STUDY}: FE {nr}x{nr} mu = {mu}")
            r = fe_case(nr, mu, use_cache)
            recs.append(dict(r, method="FE", scheme="Q1 F-bar", level=f"{nr}x{nr}", h_mm=R0 * 1e3 / nr,
                             size=r["nodes"], resets=0, volume_ratio=1.0, time_us=0.5 * H0 / 2 / V_P * 1e6))
        for scheme in SCHEMES:
            for h in levels:
                progress(f"{STUDY}: spg {scheme} {h} mm mu = {mu}")
                r = case(h, mu, scheme, use_cache)
                recs.append(dict(r, method="spg", scheme=scheme, level=f"{h:g} mm", h_mm=h, size=r["particles"]))
    df = pd.DataFrame([{k: r.get(k) for k in SCALARS} for r in recs])
    return df, recs


def comparison(df: pd.DataFrame) -> pd.DataFrame:
    """spg against the FE of the same element size and the finest FE: signed differences (%) of
    the forces, and of the barrel (mm)."""
    rows = []
    fe = df[df["method"] == "FE"]
    finest = fe["h_mm"].min()
    for _, r in df[df["method"] == "spg"].iterrows():
        g = fe[fe["friction"] == r["friction"]]
        match = g[np.isclose(g["h_mm"], R0 * 1e3 / FE_MATCH.get(r["h_mm"], np.nan))]
        fin = g[np.isclose(g["h_mm"], finest)]
        row = {"scheme": r["scheme"], "friction": r["friction"], "spg_level": r["level"]}
        for name, ref in (("matched", match), ("finest", fin)):
            if not len(ref):
                continue
            ref = ref.iloc[0]
            row[f"fe_{name}"] = ref["level"]
            for c in FORCE_COLS:
                row[f"{c[:-3]}_vs_{name}_%"] = 100 * (r[c] / ref[c] - 1)
            row[f"barrel_vs_{name}_mm"] = r["barrel_mm"] - ref["barrel_mm"]
        rows.append(row)
    return pd.DataFrame(rows)


def fe_extrapolation(df: pd.DataFrame) -> pd.DataFrame:
    """Richardson through the FE meshes 8, 16, 32 (element sizes in ratio 2) per friction."""
    rows = []
    for mu, g in df[df["method"] == "FE"].groupby("friction"):
        g = g.set_index("h_mm").sort_index(ascending=False)
        hs = [R0 * 1e3 / n for n in (8, 16, 32)]
        if not all(any(np.isclose(g.index, h)) for h in hs):
            continue
        row = {"friction": mu}
        for c in FORCE_COLS + ["barrel_mm", "R_max_mm"]:
            vals = [float(g.loc[g.index[np.isclose(g.index, h)][0], c]) for h in hs]
            row[c], row[f"{c}_order"] = richardson(hs, vals)
        rows.append(row)
    return pd.DataFrame(rows)


def _plots(recs) -> list[str]:
    from references.upsetting_fe import frictionless_force, siebel_force

    names = []
    # spg: every default level, and the finest completed level of the other schemes
    shown = set()
    for mu in FRICTIONS:
        for scheme in SCHEMES:
            g = [r for r in recs if r["method"] == "spg" and r["scheme"] == scheme and r["friction"] == mu
                 and (scheme == "default" or r["status"] == "completed")]
            for r in g if scheme == "default" else sorted(g, key=lambda r: r["h_mm"])[:1]:
                shown.add((scheme, mu, r["h_mm"]))
    show = lambda r: (r["scheme"], r["friction"], r["h_mm"]) in shown  # noqa: E731
    fig, axes = new_figure(len(FRICTIONS), width=4.0, height=3.6)
    s = np.linspace(0.0, 0.25 * H0, 100)
    for ax, mu in zip(axes, FRICTIONS):
        for r in recs:
            if r["friction"] != mu:
                continue
            c = r["curve"]
            if r["method"] == "spg" and show(r):
                ax.plot(100 * np.array(c["reduction"]), c["F_kN"], "-" if r["scheme"] == "default" else "-.",
                        lw=1.2, label=f"spg {r['scheme']} {r['level']}")
            elif r["level"] in ("8x8", "32x32"):
                ax.plot(100 * np.array(c["reduction"]), c["F_kN"], "k--" if r["level"] == "32x32" else "k:",
                        lw=1.0, label=f"FE {r['level']}")
        ref = frictionless_force(s) if mu == 0 else siebel_force(s, mu)
        ax.plot(200 * s / H0, ref / 1e3, color="0.6", lw=2, alpha=0.6,
                label="closed form" if mu == 0 else "Siebel estimate")
        ax.set_title(f"mu = {mu:g}", fontsize=9)
        ax.set_xlabel("height reduction (%)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("press force (kN)")
    names.append(save_figure(fig, STUDY, "force.png"))
    fig, axes = new_figure(len(FRICTIONS), width=3.2, height=3.6)
    for ax, mu in zip(axes, FRICTIONS):
        for r in recs:
            if r["friction"] != mu:
                continue
            p = r["profile"]
            if r["method"] == "spg" and show(r):
                ax.plot(p["r_mm"], p["z_mm"], "o-" if r["scheme"] == "default" else "s-.", ms=3, lw=1,
                        label=f"spg {r['scheme']} {r['level']}")
            elif r["level"] in ("8x8", "32x32"):
                ax.plot(p["r_mm"], p["z_mm"], "k--" if r["level"] == "32x32" else "k:", lw=1, label=f"FE {r['level']}")
        ax.axvline(R0 * 1e3 * np.sqrt(2), color="0.6", lw=1)
        ax.set_title(f"mu = {mu:g}", fontsize=9)
        ax.set_xlabel("r (mm)")
        ax.set_xlim(4.5, 8.0)
        ax.set_ylim(0, 2.6)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("z (mm) above the mid-plane")
    names.append(save_figure(fig, STUDY, "barrel.png"))
    return names


def _findings(df: pd.DataFrame, cmp_: pd.DataFrame) -> list[str]:
    """Lines of measured numbers: per scheme and friction, the force differences to the finest FE at
    30 and 50 % and the barrel, coarse to fine; the frictionless force over the cross-section area."""
    lines = []
    fe = df[df["method"] == "FE"]
    finest = fe["h_mm"].min()
    for (scheme, mu), g in cmp_.groupby(["scheme", "friction"], sort=False):
        if "F30_vs_finest_%" not in g:
            continue
        ref = fe[(fe["friction"] == mu) & np.isclose(fe["h_mm"], finest)].iloc[0]
        spg_rows = df[(df["method"] == "spg") & (df["scheme"] == scheme) & (df["friction"] == mu)]
        f30 = ", ".join(f"{v:+.1f}" for v in g["F30_vs_finest_%"])
        f50 = ", ".join(f"{v:+.1f}" for v in g["F50_vs_finest_%"])
        bar = ", ".join(f"{v:.2f}" for v in spg_rows["barrel_mm"])
        line = (f"- {scheme}, mu = {mu:g}, levels {', '.join(g['spg_level'])}: F30 {f30} %, F50 {f50} % against "
                f"the FE {ref['level']} ({ref['F30_kN']:.2f} / {ref['F50_kN']:.2f} kN); barrel {bar} mm (FE "
                f"{ref['barrel_mm']:.2f} mm)")
        if mu == 0.0:
            corr = ", ".join(f"{100 * (r['F30_kN'] / r['volume_ratio'] / ref['F30_kN'] - 1):+.2f}"
                             for _, r in spg_rows.iterrows())
            line += (f"; divided by the cross-section area ratio of the O-grid polygon "
                     f"({', '.join(f'{v:.4f}' for v in spg_rows['volume_ratio'])}): F30 {corr} %")
        failed = spg_rows[spg_rows["status"] != "completed"]
        for _, r in failed.iterrows():
            line += (f"; {r['level']} stopped at {100 * 2 * V_P * r['time_us'] * 1e-6 / H0:.1f} % reduction "
                     f"({r['status'][:120]}): its numbers after that are missing and its barrel is that of the stop")
        lines.append(line + ".")
    return lines


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS_QUICK if quick else LEVELS
    meshes = FE_MESHES_QUICK if quick else FE_MESHES
    begin_study(STUDY, quick, f"spg {', '.join(f'{h:g}' for h in levels)} mm; FE "
                + ", ".join(f"{n}x{n}" for n in meshes) + f"; friction {', '.join(f'{m:g}' for m in FRICTIONS)}")
    df, recs = compute(quick, progress)
    cmp_ = comparison(df)
    ext = fe_extrapolation(df)
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
    write_csv(cmp_, STUDY, "comparison.csv", index=False)
    closed = pd.DataFrame([{"friction": mu, "reference": "closed form" if mu == 0 else "Siebel estimate",
                            **closed_forms(mu)} for mu in FRICTIONS])
    plots = _plots(recs)
    body = [
        "A copper-like J2 cylinder (the Taylor case-A material: E 117 GPa, nu 0.35, sigma_y 400 MPa, linear "
        "hardening 100 MPa, rho 8930 kg/m3; D0 = H0 = 10 mm) compressed to 50 % of its height between rigid "
        f"platens, each moving at {V_P:g} m/s towards the mid-plane, with Coulomb friction "
        f"{', '.join(f'{m:g}' for m in FRICTIONS)}. The compression lasts 90 transits of the bar wave over the "
        "height (quasi-static; no mass scaling). spg: the scene `verification/scenes/upsetting.toml` (one eighth: "
        "a quarter cylinder of the half height with three symmetry planes; the platen a `rigid_wall` with "
        "`velocity` and `friction`), the library defaults (no method keys), the body started with the "
        "homogeneous compression velocity (as the FE). FE: the axisymmetric Q1 F-bar explicit reference "
        "`references/upsetting_fe.py` (half height, kinematic platen with Coulomb stick / slip, independent of "
        "spg) on nr x nr meshes (element size R0 / nr). See `verification/upsetting.py` for the definitions.",
        "The cases are cached as they finish (`reports/.cache/upsetting`), so this page may be assembled from "
        "cases computed by an earlier run of the same sources; each case's `wall_s` (set-up and run) and "
        f"`threads` are in the table: all spg cases {df.loc[df['method'] == 'spg', 'wall_s'].sum() / 60:.1f} min, "
        f"all FE runs {df.loc[df['method'] == 'FE', 'wall_s'].sum() / 60:.1f} min, one thread each, one case at "
        "a time on a 2-core machine with the other core busy.",
        "Press force on the full cylinder, kN, the mean over the reduction window (r - 2 %, r] (`F30_kN`: 28-30 %). "
        "`barrel_mm` = `R_max_mm` - `R_top_mm` (the largest radius of the reference lateral surface minus its "
        "radius at the platen corner); `R_contact_mm`: the largest radius on the platen (the free surface folds "
        "onto it). spg `energy_error`: the run's balance error (relative to the platen work); FE: its balance "
        "of stored elastic energy, plastic work and platen work. `wall_s`: set-up and run, one thread.",
        markdown_table(df[SCALARS], index=False, floatfmt=".4g"),
        "## Findings (measured; the tables below hold every number)",
        *_findings(df, cmp_),
        "Frictionless, both methods compress the cylinder homogeneously (no barrel) and give the closed-form "
        "force; spg's force is low by the area its polygonal O-grid cross section misses. With friction the "
        "default spg (SCNI with the co-rotational stabilization, beta = 1) is too stiff near the platen: the force "
        "is too high and grows more with the reduction than the FE's, the top face slides outwards instead of "
        "the free surface folding onto the platen (compare `R_top_mm`, `R_contact_mm`), and refining does not "
        "remove the force offset (the barrel grows slowly towards the FE's). Without the stabilization (`beta0`, "
        "the probe of the Taylor study) spg follows the FE within a few % at 0.1 and 0.3 (and at the finest level "
        "with mu = 0.3 it inverts a point, J <= 0, before the end, as listed above): the stabilization's stress, which carries the elastic shear modulus in "
        "the plastic zone (reports/taylor), is the cause. (The default's force at mu = 0.3 lies near Siebel's "
        "estimate, which assumes a homogeneous cylinder sliding on the platens: what a top face that slides "
        "instead of folding does.) beta = 0 is not a recommendation (it fails hard "
        "cases of reports/stability). The FE barrel at mu = 0.1 is not mesh-converged: the corner node at "
        "the platen edge (a singular point) moves inwards with refinement; at mu = 0.3 it converges.",
        "Quasi-static: the radial inertia of the homogeneous flow, a_r = 3/4 (v_p / h)^2 r with h the half "
        "height, adds a mean pressure rho 3/16 (v_p / h)^2 R^2: 0.1 % of the flow stress at 30 % and 0.3 % at "
        "50 % reduction. The force is the mean of the platen's normal impulses over each window (the "
        "kinematic contact makes it ring from step to step); at mu = 0.3 the FE force jumps as nodes of the "
        "folding free surface reach the platen one by one, which makes its F40 / F50 differ by a few % between "
        "meshes.",
        "## spg against the FE (signed %, barrel in mm)",
        "`matched`: the FE mesh of the spg spacing's size (R0 / nr); `finest`: the finest FE mesh of the run.",
        markdown_table(cmp_, index=False, floatfmt=".2f"),
        "## Closed forms",
        "Frictionless: homogeneous compression, `F = (sigma_y + H eps) / (1 + H / E) pi R0^2 H0 / H`, eps = "
        "ln(H0 / H), at the middle of each window. With friction: Siebel's estimate `F0 (1 + 2 mu R / (3 H))` "
        "(a sanity band for the order of the friction effect, not a reference).",
        markdown_table(closed, index=False, floatfmt=".4g"),
    ]
    if len(ext):
        body += ["## FE mesh convergence",
                 "Richardson extrapolation through the FE meshes 8x8, 16x16, 32x32 (`_order`: observed order; NaN "
                 "where the three are not monotone, the finest value then given).",
                 markdown_table(ext, index=False, floatfmt=".4g")]
    body += ["## Plots", *[f"![{p}]({p})" for p in plots]]
    write_markdown(STUDY, "Upsetting between platens with Coulomb friction", body)
    return df


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verification.upsetting", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    set_command(command_line(argv, module="verification.upsetting"))
    progress = lambda m: print(time.strftime("%H:%M:%S"), m, flush=True)  # noqa: E731
    run(quick=a.quick, progress=progress)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
