"""Taylor bar impact, case A: spg against the explicit FE reference and the published values.

Problem (``verification/scenes/taylor_a.toml``; Taylor 1948, Proc. R. Soc. A 194:289;
the copper bar of Wilkins & Guinan 1973, J. Appl. Phys. 44:1200): L0 = 32.4 mm, R0 = 3.2 mm,
v0 = 227 m/s onto a rigid frictionless wall, 80 us; J2 with linear hardening (E = 117 GPa,
nu = 0.35, sigma_y = 400 MPa, H = 100 MPa, rho = 8930 kg/m3). 3D quarter bar with the symmetry
planes x = 0 and y = 0; particles from the scene's hexahedral O-grid at ``spacing``.

Measured (the definitions of ``references/explicit_fe.py``, so that spg and FE are compared on
the same quantities): ``L_f`` the largest axial coordinate of the current particle positions
``x = X + u^h(X)``; ``R_f`` the largest radial coordinate of the particles whose reference
position lies on the impact face z = 0 (``R_f_plane``: those on the symmetry plane y = 0); the
lip height of the particle that defines R_f; the peak effective plastic strain (particle
averages); the final outer profile (radius against height of the particles of the reference
lateral surface); L_f(t), R_f(t) and the energy history with the balance error.

Schemes (:data:`SCHEMES`): ``spg`` the scene's default (multiple nodal stress points,
co-rotational deviatoric stabilization with the anchor's elastic-plastic tangent, reference
resets), ``spg-elastic`` the same with the elastic stabilization modulus throughout (the
reading that gave a footprint 9 % too small), ``dni`` direct nodal integration for contrast
(no stabilization; it is expected to fail: a failed case is a row with its error message).

References: the explicit FE of ``references/explicit_fe.py`` (axisymmetric Q1 F-bar, meshes
4x40 .. 16x160, and the F-bar quarter-bar hexahedra; ``references/data/taylor_fe_caseA*.csv``),
its Richardson extrapolation (L_f 21.470 mm, R_f 7.375 mm from 4x40 / 8x80 / 16x160) and the
published converged values R_f = 7.22 mm (Q1/P0 hexahedra, Foulk et al. 2021) and L_f =
21.42 mm (TET15-P1), both as collected in the Carina.jl benchmark README.

Run: ``python -m verification --study taylor [--quick]`` (quick: the 0.8 mm level and the
coarsest FE meshes, a few minutes, written to ``reports/quick/``; full: spg at 0.8, 0.53 and
0.4 mm (1230, 3596 and 7216 particles), the other schemes at 0.8 mm (dni also at 0.53 mm), the
FE meshes of :data:`FE_CASES`: about two hours of one core, most of it the 0.4 mm case; cached
per case in ``reports/.cache/taylor`` so the report can be built up over several runs). The
finer spacings 0.27 and 0.2 mm (23595 and 58354 particles) are not run: at the measured cost
(scaled as particles x steps from 0.53 to 0.4 mm) they would take about 7 and 33 hours here.
"""
from __future__ import annotations

import copy
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

from .common import (ROOT, begin_study, cached, fitted_rate, log_axis, markdown_table, new_figure, package_hash,
                     save_figure, write_csv, write_markdown)

STUDY = "taylor"
SCENE = ROOT / "verification" / "scenes" / "taylor_a.toml"
DATA = ROOT / "references" / "data"
#: discretization keys per scheme, on top of the scene file's [discretization] table
SCHEMES = {
    "spg": {"integration": "spg", "stabilization_stress": "elastic", "stabilization_modulus": "tangent"},
    "spg-elastic": {"integration": "spg", "stabilization_stress": "elastic", "stabilization_modulus": "elastic"},
    "spg-material": {"integration": "spg", "stabilization_stress": "material", "stabilization_modulus": "elastic"},
    "dni": {"integration": "dni", "stabilization_stress": "elastic", "stabilization_modulus": "elastic"},
}
#: particle spacings (mm) per scheme
LEVELS = {"spg": (0.8, 0.53, 0.4), "spg-elastic": (0.8,), "spg-material": (0.8,), "dni": (0.8, 0.53)}
LEVELS_QUICK = {"spg": (0.8,), "spg-elastic": (0.8,), "spg-material": (0.8,), "dni": (0.8,)}
#: FE reference (references/explicit_fe.py): Richardson extrapolation of 4x40 / 8x80 / 16x160 (mm)
FE_EXTRAPOLATED = {"L_f": 21.470, "R_f": 7.375}
#: published converged values (mm), see the module docstring
PUBLISHED = {"L_f": 21.42, "R_f": 7.22}
#: axisymmetric FE mesh with the same radial element size as a spg spacing (mm)
FE_MATCH = {0.8: "4x40", 0.53: "6x60", 0.4: "8x80", 0.2: "16x160"}
R0, L0 = 3.2e-3, 32.4e-3
#: time between recorded L_f(t), R_f(t) samples (s)
SAMPLE = 1e-6


# -- the FE reference ---------------------------------------------------------------------------

def fe_table() -> pd.DataFrame:
    return pd.read_csv(DATA / "taylor_fe_caseA.csv")


def fe_history() -> pd.DataFrame:
    return pd.read_csv(DATA / "taylor_fe_caseA_history.csv")


def fe_profile() -> pd.DataFrame:
    return pd.read_csv(DATA / "taylor_fe_caseA_profile.csv")


#: FE runs of this study (timed in the same report run as spg): axisymmetric nr x nz, quarter-bar
#: hexahedra core x ring x layers (references/explicit_fe.py; F-bar, single numba thread)
FE_CASES = {"axi": ("4x40", "6x60", "8x80", "16x160"), "hex": ("2x2x40", "3x3x60")}
FE_CASES_QUICK = {"axi": ("4x40",), "hex": ("2x2x40",)}


def fe_simulate(kind: str, spec: str) -> dict:
    """One FE run of case A (``references.explicit_fe``), timed here: wall and CPU seconds of
    the whole run (stepping, stable-step estimates), the internal-force seconds per node and
    step, the final numbers (mm) and, for the picture, the effective plastic strain at the Gauss
    points (axisymmetric: all; hexahedra: the Gauss points next to the plane y = 0)."""
    import numba

    from references import explicit_fe as fe

    numba.set_num_threads(1)
    model = fe.mesh_model(kind, spec)
    warm = fe.taylor_run(fe.mesh_model(kind, FE_CASES_QUICK[kind][0]), label="warm-up", t_end=2e-7)
    warm.advance()  # compile the kernels outside the timed run
    t0, c0 = time.perf_counter(), time.process_time()
    res = fe.run_taylor(model, label=spec)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    q = res.eps_field
    if kind == "hex":
        near = _gauss_points_at_plane(model)
        pic = dict(r_mm=(np.hypot(q[near, 0], q[near, 1]) * 1e3).tolist(), z_mm=(q[near, 2] * 1e3).tolist(),
                   eps=q[near, 3].tolist())
    else:
        pic = dict(r_mm=(q[:, 0] * 1e3).tolist(), z_mm=(q[:, 1] * 1e3).tolist(), eps=q[:, 2].tolist())
    h = res.history
    return dict(model=kind, mesh=spec, nodes=res.nodes, elements=res.elements, status="completed",
                L_f_mm=res.L_f * 1e3, R_f_mm=res.R_f * 1e3, R_f_plane_mm=res.R_f_plane * 1e3, lip_mm=res.lip * 1e3,
                peak_eps=res.peak_eps, energy_error=res.energy_error, max_energy_error=res.max_energy_error,
                steps=res.steps, wall_s=wall, cpu_s=cpu, threads=1,
                force_us_per_node_step=res.cost_per_node_step * 1e6, plane=pic,
                history={"t_us": (np.asarray(h["t"]) * 1e6)[::10].tolist(),
                         "L_f_mm": (np.asarray(h["L_f"]) * 1e3)[::10].tolist(),
                         "R_f_mm": (np.asarray(h["R_f"]) * 1e3)[::10].tolist()})


def _gauss_points_at_plane(model) -> np.ndarray:
    """Indices (into the element-major Gauss point list) of the 4 Gauss points nearest the plane
    Y = 0 of every hexahedron with a face on that plane (reference positions)."""
    Xq = np.einsum("eqa,eai->eqi", model.N, model.X[model.conn])
    on_plane = (np.abs(model.X[model.conn, 1]) < 1e-9 * R0).sum(axis=1) >= 4
    nq = Xq.shape[1]
    order = np.argsort(np.abs(Xq[:, :, 1]), axis=1)[:, : nq // 2]
    idx = np.arange(Xq.shape[0])[:, None] * nq + order
    return np.sort(idx[on_plane].ravel())


def fe_case(kind: str, spec: str, use_cache: bool = True) -> dict:
    params = {"fe_model": kind, "fe_mesh": spec, "code": package_hash("references")}
    return cached(STUDY, params, lambda: fe_simulate(kind, spec), use_cache)


# -- one spg case -------------------------------------------------------------------------------

def scene_dict(spacing_mm: float, scheme: str, end_time: float | None = None) -> dict:
    """The scene file's tables with the spacing, the scheme's keys and (optionally) the end time."""
    with open(SCENE, "rb") as fh:
        d = tomllib.load(fh)
    d = copy.deepcopy(d)
    d["geometry"]["spacing"] = float(spacing_mm) * 1e-3
    d["discretization"].update(SCHEMES[scheme])
    if end_time is not None:
        d["scene"]["end_time"] = float(end_time)
    d.get("output", {}).pop("dir", None)
    return d


def measure(X, x, face=None):
    """L_f, R_f, R_f on the plane y = 0, lip height (m) of current positions ``x``."""
    if face is None:
        face = np.flatnonzero(np.abs(X[:, 2]) < 1e-9 * L0)
    r = np.hypot(x[face, 0], x[face, 1])
    plane = np.abs(X[face, 1]) < 1e-9 * R0
    k = int(np.argmax(r))
    return dict(L_f=float(x[:, 2].max()), R_f=float(r.max()), R_f_plane=float(r[plane].max()),
                lip=float(x[face[k], 2]))


#: particle-steps between checkpoints of a long case (about 10 minutes of one core at 3 us each)
CHECKPOINT_PARTICLE_STEPS = 2e8
#: cases with at least this many particles keep a checkpoint, so that a run interrupted (or a
#: session that ends) resumes where it stopped instead of starting over
CHECKPOINT_MIN_PARTICLES = 20_000
SAMPLES_NAME = "samples.json"


def simulate(spacing_mm: float, scheme: str, end_time: float | None = None, checkpoint=None,
             progress=None) -> dict:
    """Run one case; returns numbers (mm, J, s), the histories and the final outer profile.

    A run that stops (J <= 0, non-finite values, energy limit) is returned with
    ``status = "failed: <message>"`` and the quantities at the last completed step.

    ``checkpoint``: a folder for a long case. The job writes a checkpoint there every
    :data:`CHECKPOINT_PARTICLE_STEPS` / particles steps, and the sampled histories and the
    CPU seconds so far beside it (:data:`SAMPLES_NAME`); a checkpoint found there is resumed
    (the samples taken after it are dropped) and the folder is removed when the case is done.
    Wall and CPU seconds are those of all the segments together."""
    import json
    import shutil

    import spg
    from spg.explicit.job import CHECKPOINT_NAME

    t0, c0 = time.perf_counter(), time.process_time()
    sc = spg.Scene.from_dict(scene_dict(spacing_mm, scheme, end_time))
    job = sc.build()
    setup = time.perf_counter() - t0
    X = job.body.X0
    face = np.flatnonzero(np.abs(X[:, 2]) < 1e-9 * L0)
    samples = {"t_us": [], "L_f_mm": [], "R_f_mm": []}
    nxt = [0.0]
    before = {"wall": 0.0, "cpu": 0.0, "setup": setup}
    side = None
    if checkpoint is not None:
        ck = Path(checkpoint)
        ck.mkdir(parents=True, exist_ok=True)
        side = ck / SAMPLES_NAME
        job.checkpoint_dir = str(ck)
        job.checkpoint_every = max(100, int(CHECKPOINT_PARTICLE_STEPS / X.shape[0]))
        if (ck / CHECKPOINT_NAME).exists() and side.exists():
            job.load_checkpoint()
            saved = json.loads(side.read_text())
            keep = [i for i, t in enumerate(saved["samples"]["t_us"]) if t <= job.integ.time * 1e6 + 1e-9]
            samples = {k: [v[i] for i in keep] for k, v in saved["samples"].items()}
            nxt[0] = saved["next_sample"] if keep else 0.0
            before = dict(wall=saved["wall"], cpu=saved["cpu"], setup=saved["setup"])
            if progress:
                progress(f"{STUDY}: resuming {spacing_mm:g} mm {scheme} at t = {job.integ.time * 1e6:.2f} us "
                         f"(step {job.integ.step})")

    def record(j):
        t = j.integ.time
        if t + 1e-15 >= nxt[0]:
            m = measure(X, j.body.positions(j.integ.d), face)
            samples["t_us"].append(t * 1e6)
            samples["L_f_mm"].append(m["L_f"] * 1e3)
            samples["R_f_mm"].append(m["R_f"] * 1e3)
            nxt[0] = (np.floor(t / SAMPLE + 1e-9) + 1) * SAMPLE
        if side is not None and j.checkpoint_every and j.integ.step % j.checkpoint_every == 0:
            # written before the job's checkpoint of this step (the callback runs first)
            side.write_text(json.dumps(dict(samples=samples, next_sample=nxt[0], setup=before["setup"],
                                            wall=before["wall"] + time.perf_counter() - t0,
                                            cpu=before["cpu"] + time.process_time() - c0)))

    job.callback = record
    status = "completed"
    try:
        res = job.run(progress=False)
        hist, steps, resets, info = res.history, res.steps, res.resets, res.info
    except spg.RunError as exc:
        status = f"failed: {str(exc)[:300]}"
        import pandas as _pd

        from spg.explicit.job import HISTORY_COLUMNS

        hist = _pd.DataFrame(job.rows, columns=list(HISTORY_COLUMNS))
        steps, resets, info = job.integ.step, job.resets, {"reset_failures": job.reset_failures}
    wall, cpu = before["wall"] + time.perf_counter() - t0, before["cpu"] + time.process_time() - c0
    fields = job.fields()
    x = job.body.positions(job.integ.d)
    m = measure(X, x, face)
    Rref = np.hypot(X[:, 0], X[:, 1])
    outer = np.abs(Rref - R0) < 1e-6 * R0
    order = np.argsort(x[outer, 2])
    eps = fields.get("plastic_strain", np.zeros(1))
    temp = fields.get("temperature")
    J = fields["J"]
    out = dict(
        status=status, particles=int(X.shape[0]), time_us=float(job.integ.time * 1e6),
        L_f_mm=m["L_f"] * 1e3, R_f_mm=m["R_f"] * 1e3, R_f_plane_mm=m["R_f_plane"] * 1e3, lip_mm=m["lip"] * 1e3,
        peak_eps=float(np.max(eps)), T_max=float(np.max(temp)) if temp is not None else float("nan"),
        J_min=float(np.min(J)), J_max=float(np.max(J)),
        energy_error=float(hist["energy_error"].iloc[-1]) if len(hist) else float("nan"),
        max_energy_error=float(hist["energy_error"].max()) if len(hist) else float("nan"),
        steps=int(steps), resets=int(resets), reset_failures=int(info.get("reset_failures", 0)), wall_s=wall,
        cpu_s=cpu, setup_s=before["setup"], threads=int(job.threads),
        force_s=float(sum(job.body.timings.get(k, 0.0) for k in ("kinematics", "material", "force"))),
        history=samples, energy={c: hist[c].tolist() for c in hist.columns},
        plane=_plane_field(X, x, eps),
        profile={"z_mm": (x[outer, 2][order] * 1e3).tolist(),
                 "r_mm": (np.hypot(x[outer, 0], x[outer, 1])[order] * 1e3).tolist()})
    if checkpoint is not None:
        shutil.rmtree(checkpoint, ignore_errors=True)
    return out


def _plane_field(X, x, eps) -> dict:
    """Current (r, z) in mm and the effective plastic strain of the particles whose reference
    position lies on the symmetry plane y = 0 (for the picture of the plastic strain)."""
    on = np.abs(X[:, 1]) < 1e-9 * R0
    ep = np.broadcast_to(np.asarray(eps, float), (X.shape[0],))[on] if np.size(eps) > 1 else np.zeros(int(on.sum()))
    return {"r_mm": (np.hypot(x[on, 0], x[on, 1]) * 1e3).tolist(), "z_mm": (x[on, 2] * 1e3).tolist(),
            "eps": ep.tolist()}


def _threads() -> int:
    import numba

    return int(numba.get_num_threads())


def case(spacing_mm: float, scheme: str, use_cache: bool = True, end_time: float | None = None) -> dict:
    params = {"spacing_mm": float(spacing_mm), "scheme": scheme, "end_time": end_time,
              "scene": SCENE.read_text(), "code": package_hash("spg")}
    return cached(STUDY, params, lambda: simulate(spacing_mm, scheme, end_time), use_cache)


# -- tables -------------------------------------------------------------------------------------

SCALARS = ("scheme", "spacing_mm", "particles", "status", "time_us", "L_f_mm", "R_f_mm", "R_f_plane_mm", "lip_mm", "peak_eps",
           "J_min", "J_max", "energy_error", "max_energy_error", "steps", "resets", "reset_failures", "setup_s", "wall_s",
           "cpu_s", "force_s", "threads")


def table(levels: dict, progress=print, use_cache: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    recs = []
    for scheme, lv in levels.items():
        for h in lv:
            progress(f"{STUDY}: {scheme} spacing {h} mm")
            recs.append(case(h, scheme, use_cache))
    df = pd.DataFrame([{k: r[k] for k in SCALARS} for r in recs])
    return compare(df), recs


def compare(df: pd.DataFrame) -> pd.DataFrame:
    """Relative errors against the extrapolated FE, the published values and the matched FE mesh
    (NaN for a failed case: its L_f, R_f are those at the time it stopped, ``time_us``)."""
    fe = fe_table()
    axi = fe[fe["model"] == "axisymmetric"].set_index("mesh")
    out = df.copy()
    done = (out["status"] == "completed").to_numpy()
    for q in ("L_f", "R_f"):
        v = np.where(done, out[f"{q}_mm"].to_numpy(float), np.nan)
        out[f"{q}_vs_fe_extrap_%"] = 100.0 * (v / FE_EXTRAPOLATED[q] - 1.0)
        out[f"{q}_vs_published_%"] = 100.0 * (v / PUBLISHED[q] - 1.0)
        match = [axi.loc[FE_MATCH[h], f"{q}_mm"] if h in FE_MATCH else np.nan for h in out["spacing_mm"]]
        out[f"{q}_vs_fe_matched_%"] = 100.0 * (v / np.asarray(match, float) - 1.0)
    out["fe_matched_mesh"] = [FE_MATCH.get(h, "") for h in out["spacing_mm"]]
    return out


# -- plots --------------------------------------------------------------------------------------

def _label(r):
    return f"{r['scheme']} {r['spacing_mm']:g} mm" + ("" if r["status"] == "completed" else " (failed)")


def _plots(recs: list[dict], df: pd.DataFrame) -> list[str]:
    names = []
    prof = fe_profile()
    hist = fe_history()
    ok = [r for r in recs if r["status"] == "completed"]

    fig, axes = new_figure(1, width=5.5, height=6.0)
    ax = axes[0]
    for r in ok:
        ax.plot(r["profile"]["r_mm"], r["profile"]["z_mm"], ".", ms=2.5, label=_label(r))
    for mesh, st in (("4x40", ":"), ("16x160", "-")):
        g = prof[(prof["model"] == "axisymmetric") & (prof["mesh"] == mesh)].sort_values("z_mm")
        ax.plot(g["r_mm"], g["z_mm"], "k" + st, lw=1.0, label=f"FE axisymmetric {mesh}")
    ax.plot([PUBLISHED["R_f"]], [0.0], "r*", ms=10, label="published R_f")
    ax.axhline(PUBLISHED["L_f"], color="r", lw=0.6, ls="--", label="published L_f")
    ax.set_xlabel("radius (mm)")
    ax.set_ylabel("height above the wall (mm)")
    ax.set_xlim(0, 8.5)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("final outer profile (t = 80 us)")
    names.append(save_figure(fig, STUDY, "profiles.png"))

    fig, axes = new_figure(2, width=5.0, height=3.8)
    for r in recs:
        h = r["history"]
        for ax, key in zip(axes, ("L_f_mm", "R_f_mm")):
            ax.plot(h["t_us"], h[key], "-", lw=1.2, label=_label(r))
    for mesh, st in (("4x40", ":"), ("16x160", "-")):
        g = hist[(hist["model"] == "axisymmetric") & (hist["mesh"] == mesh)]
        for ax, key in zip(axes, ("L_f_mm", "R_f_mm")):
            ax.plot(g["t_us"], g[key], "k" + st, lw=0.9, label=f"FE {mesh}")
    for ax, key, title in zip(axes, ("L_f", "R_f"), ("length L_f(t)", "footprint radius R_f(t)")):
        ax.axhline(PUBLISHED[key], color="r", lw=0.6, ls="--", label="published")
        ax.set_xlabel("time (us)")
        ax.set_ylabel(f"{key} (mm)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    names.append(save_figure(fig, STUDY, "history.png"))

    shown = ok or recs  # the failed cases' energies are in the table (they stop within microseconds)
    fig, axes = new_figure(max(1, len(shown)), width=4.2, height=3.6)
    for ax, r in zip(axes, shown):
        e = r["energy"]
        t = np.asarray(e.get("time", []), float) * 1e6
        for key in ("kinetic", "internal", "plastic_work", "stabilization", "contact_work"):
            if key in e:
                ax.plot(t, e[key], lw=1.0, label=key)
        ax2 = ax.twinx()
        ax2.plot(t, 100 * np.asarray(e.get("energy_error", []), float), "k:", lw=0.9, label="balance error")
        ax2.set_ylabel("balance error (%)")
        ax.set_xlabel("time (us)")
        ax.set_ylabel("energy (J, quarter bar)")
        ax.set_title(_label(r), fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="center right")
    names.append(save_figure(fig, STUDY, "energy.png"))

    fig, axes = new_figure(2, width=4.6, height=3.8)
    c = df[df["status"] == "completed"]
    for ax, q in zip(axes, ("L_f", "R_f")):
        for scheme, g in c.groupby("scheme", sort=False):
            g = g.sort_values("spacing_mm")
            err = np.abs(g[f"{q}_mm"] - FE_EXTRAPOLATED[q]) / FE_EXTRAPOLATED[q]
            rate = fitted_rate(g["spacing_mm"], err)
            flips = np.unique(np.sign(g[f"{q}_mm"] - FE_EXTRAPOLATED[q])).size > 1
            note = f" (fitted rate {rate:.2f}{'; the error changes sign' if flips else ''})" if np.isfinite(rate) else ""
            ax.loglog(g["spacing_mm"], err, "o-", label=f"{scheme}{note}")
        fe = fe_table()
        axi = fe[fe["model"] == "axisymmetric"]
        hfe = R0 * 1e3 / axi["mesh"].str.split("x").str[0].astype(float)
        ax.loglog(hfe, np.abs(axi[f"{q}_mm"] - FE_EXTRAPOLATED[q]) / FE_EXTRAPOLATED[q], "ks--", ms=4,
                  label="FE axisymmetric")
        # tick labels at the spacings (FE sizes rounded like them: R0 / 6 = 0.533 sits on 0.53)
        log_axis(ax, "x", np.round(np.r_[c["spacing_mm"].to_numpy(float), hfe.to_numpy(float)], 2), at_values=True)
        ax.set_xlabel("spacing / radial element size (mm)")
        ax.set_ylabel(f"|{q} - FE extrapolated| / FE extrapolated")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    names.append(save_figure(fig, STUDY, "convergence.png"))
    return names


def _plastic_picture(recs: list[dict], fe_recs: list[dict]) -> str:
    """Effective plastic strain in the (r, z) half plane at the end: the spg particles of the
    symmetry plane y = 0 beside the FE Gauss points (axisymmetric: all; hexahedra: those next to
    the plane y = 0), one colour scale."""
    spg_pick = [r for r in recs if r["status"] == "completed" and r["scheme"] == "spg"]
    spg_pick = sorted(spg_pick, key=lambda r: r["spacing_mm"])[:1] + \
        [r for r in recs if r["status"] == "completed" and r["scheme"] == "spg-elastic"][:1]
    fe_pick = []
    for kind in ("axi", "hex"):
        g = [r for r in fe_recs if r["model"] == kind]
        if g:
            fe_pick.append(max(g, key=lambda r: r["nodes"]))
    panels = [(_label(r), r["plane"]) for r in spg_pick] + \
        [(f"FE {'axi' if r['model'] == 'axi' else 'hex'} {r['mesh']}", r["plane"]) for r in fe_pick]
    vmax = max(max(p["eps"]) for _, p in panels if p["eps"])
    fig, axes = new_figure(len(panels), width=2.4, height=4.2)
    for ax, (title, p) in zip(axes, panels):
        sc = ax.scatter(p["r_mm"], p["z_mm"], c=p["eps"], s=4, cmap="viridis", vmin=0.0, vmax=vmax)
        ax.set_aspect("equal")
        ax.set_xlim(0, 8.0)
        ax.set_ylim(0, 12.0)
        ax.set_xlabel("r (mm)")
        ax.set_title(title, fontsize=8)
    axes[0].set_ylabel("z (mm)")
    fig.subplots_adjust(left=0.07, right=0.86, bottom=0.12, top=0.92, wspace=0.25)
    fig.colorbar(sc, cax=fig.add_axes([0.89, 0.15, 0.015, 0.72]), label="effective plastic strain")
    return save_figure(fig, STUDY, "plastic_strain.png", tight_layout=False)


def _sign_notes(df: pd.DataFrame) -> list[str]:
    """One line per scheme with two or more completed levels: its signed errors, coarse to fine."""
    lines = []
    for scheme, g in df[df["status"] == "completed"].groupby("scheme", sort=False):
        if len(g) < 2:
            continue
        g = g.sort_values("spacing_mm", ascending=False)
        for q in ("R_f", "L_f"):
            v = ", ".join(f"{e:+.2f} % ({h:g} mm)" for h, e in zip(g["spacing_mm"], g[f"{q}_vs_fe_extrap_%"]))
            lines.append(f"- {scheme} {q} against the extrapolated FE, coarse to fine: {v}.")
    return lines


def fe_runs(cases: dict, progress=print, use_cache: bool = True) -> list[dict]:
    recs = []
    for kind, specs in cases.items():
        for spec in specs:
            progress(f"{STUDY}: FE {kind} {spec}")
            recs.append(fe_case(kind, spec, use_cache))
    return recs


#: spg spacing (mm) and FE hexahedral mesh of the side-by-side cost per node and step
STEP_COST = ((0.8, "2x2x40"), (0.53, "3x3x60"))
STEP_COST_QUICK = ((0.8, "2x2x40"),)


def step_costs(pairs, use_cache: bool = True) -> pd.DataFrame:
    from .taylor_cost import step_cost

    rows = []
    for h, spec in pairs:
        params = {"step_cost": [h, spec], "scene": SCENE.read_text(), "code": package_hash("spg"),
                  "references": package_hash("references")}
        rows.append(cached(STUDY, params, lambda: step_cost(h, spec, lambda hh: scene_dict(hh, "spg")), use_cache))
    return pd.DataFrame(rows)


# -- report -------------------------------------------------------------------------------------

def run(quick: bool = False, progress=print, levels: dict | None = None) -> pd.DataFrame:
    from .taylor_cost import cost_plot, cost_rows, target_table

    levels = levels or (LEVELS_QUICK if quick else LEVELS)
    fe_cases = FE_CASES_QUICK if quick else FE_CASES
    pairs = STEP_COST_QUICK if quick else STEP_COST
    begin_study(STUDY, quick, "; ".join(f"{k}: {', '.join(f'{v:g}' for v in lv)} mm" for k, lv in levels.items())
                + "; FE " + "; ".join(f"{k} {', '.join(v)}" for k, v in fe_cases.items()))
    df, recs = table(levels, progress=progress)
    fe_recs = fe_runs(fe_cases, progress=progress)
    progress(f"{STUDY}: cost per node and step, side by side")
    sc = step_costs(pairs)
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
    fe_df = pd.DataFrame([{k: v for k, v in r.items() if k not in ("plane", "history", "code", "fe_model", "fe_mesh")} for r in fe_recs])
    quiet = fe_table().assign(model=lambda t: t["model"].map({"axisymmetric": "axi", "3d": "hex"}))
    fe_df = fe_df.merge(quiet[["model", "mesh", "wall_time_s"]].rename(columns={"wall_time_s": "data_wall_s"}),
                        on=["model", "mesh"], how="left")
    write_csv(fe_df, STUDY, "fe_runs.csv", index=False)
    costs = cost_rows(df, fe_recs, FE_EXTRAPOLATED)
    write_csv(costs, STUDY, "cost.csv", index=False)
    targets = target_table(costs, 1.0)
    write_csv(targets, STUDY, "time_to_1pct.csv", index=False)
    sc = sc.drop(columns=[c for c in ("step_cost", "scene", "code", "references") if c in sc.columns])
    write_csv(sc, STUDY, "step_cost.csv", index=False)
    plots = _plots(recs, df) + [_plastic_picture(recs, fe_recs), cost_plot(costs, STUDY, 1.0)]
    cols = ["scheme", "spacing_mm", "particles", "status", "time_us", "L_f_mm", "R_f_mm", "R_f_plane_mm", "lip_mm", "peak_eps",
            "J_min", "energy_error", "max_energy_error", "steps", "resets", "setup_s", "wall_s"]
    errs = ["scheme", "spacing_mm", "fe_matched_mesh", "L_f_vs_fe_matched_%", "R_f_vs_fe_matched_%",
            "L_f_vs_fe_extrap_%", "R_f_vs_fe_extrap_%", "L_f_vs_published_%", "R_f_vs_published_%"]
    fe_cols = ["model", "mesh", "nodes", "L_f_mm", "R_f_mm", "R_f_plane_mm", "lip_mm", "peak_eps", "energy_error",
               "steps", "wall_s", "cpu_s", "data_wall_s", "force_us_per_node_step"]
    total = float(df["wall_s"].sum() + sum(r["wall_s"] for r in fe_recs))
    body = [
        f"The cases are cached as they finish (`reports/.cache/taylor`), so this page may be assembled after "
        f"they were computed; their own run times are in the tables below and add up to {total / 3600:.1f} hours "
        "of wall time on this machine.",
        "Taylor bar impact, case A (copper J2 bar, L0 = 32.4 mm, R0 = 3.2 mm, 227 m/s onto a rigid frictionless "
        "wall, 80 us), 3D quarter bar; see `verification/taylor.py` for the definitions. References: the explicit "
        "FE of `references/explicit_fe.py` (axisymmetric Q1 F-bar and F-bar hexahedra, run and timed in this "
        "report's process; the same numbers are committed in `references/data/taylor_fe_caseA*.csv`), its "
        f"Richardson extrapolation (L_f {FE_EXTRAPOLATED['L_f']} mm, R_f {FE_EXTRAPOLATED['R_f']} mm, from "
        "4x40 / 8x80 / 16x160) and the published converged values "
        f"(L_f {PUBLISHED['L_f']} mm, TET15-P1; R_f {PUBLISHED['R_f']} mm, Q1/P0 hexahedra, Foulk et al. 2021, "
        "as collected in the Carina.jl benchmark README). The finest FE mesh lies 1.6 % above the published R_f "
        "(the 1 % the reference should meet is missed; our FE is J2 with linear hardening and F-bar, the "
        "published hexahedra Q1/P0). The matched FE mesh has the radial element size of the spg spacing (R0 / nr).",
        "## Results",
        "A failed case (status `failed: ...`) lists its quantities at the time it stopped (`time_us`); its "
        "errors are left blank. `setup_s`: building the scene's discretization; `wall_s`: set-up and run.",
        markdown_table(df[cols], index=False),
        "## Errors (%)", markdown_table(df[errs], index=False, floatfmt=".2f"),
        "## FE reference, run in this report",
        "`data_wall_s`: the wall time of the same run in `references/data/taylor_fe_caseA.csv`, measured with "
        "the machine to itself; the ratio to `wall_s` shows how much the load of this report run stretched it.",
        markdown_table(fe_df[fe_cols], index=False),
        "## What accuracy costs",
        "Error of R_f and L_f against the CPU seconds of the run (spg: set-up and run; FE: the run), each "
        "relative to the extrapolated FE value; see `verification/taylor_cost.py` for how times are taken, "
        "interpolated and extrapolated. The machine is shared (2 cores): cases of one report run can see "
        "different loads (compare `run_s`, the wall time, with `cpu_s`), so read factors below 1.5 as equal.",
        markdown_table(costs[["method", "level", "nodes", "steps", "run_s", "cpu_s", "run_us_per_node_step",
                              "force_us_per_node_step", "R_f_err_%", "L_f_err_%"]], index=False, floatfmt=".3g"),
        *_sign_notes(df),
        "### CPU time to reach 1 % (against the extrapolated FE)",
        markdown_table(targets, index=False, floatfmt=".3g"),
        "### Cost per node and step, side by side in one process",
        "The spg Taylor scene (`spg`) and the FE quarter-bar hexahedra (F-bar, 8 Gauss points), one numba "
        "thread each, alternately advanced over the same window of steps at the start of the impact; best "
        "window of each (`verification/taylor_cost.py::step_cost`). Issue target: spg at most 3 x the FE "
        "hexahedra per node and step.",
        markdown_table(sc, index=False, floatfmt=".3g"),
        "## Stabilization modulus",
        "The stabilization of the stress points penalises the difference of the deformation between a stress "
        "point and its nodal point. For a smooth field that difference is the strain gradient times the "
        "stress-point offset, so the stabilization energy is about beta mu_stab h^2 |grad eps|^2 per volume: a "
        "consistent O(h^2) perturbation when mu_stab is the elastic shear modulus of an elastic body. In developed "
        "plastic flow the material resists further strain with its plastic tangent (H = 100 MPa here, 430 times "
        "less than mu), so the same elastic stabilization stiffens the impact zone by orders of magnitude relative "
        "to the material and the footprint comes out too small (`spg-elastic`, and it converges from below with "
        "h). The default `spg` applies the anchor's continuum elastic-plastic tangent "
        "2 mu (I_dev - 3 mu / (3 mu + H) n (x) n) to the stabilization strain increments (incremental, "
        "co-rotational, carried through reference resets): elastic and unchanged for the hourglass patterns "
        "orthogonal to the flow direction n, plastic along n. `spg-material` is the other reading of the "
        "stress-point stabilization (material stress evaluated at the stress points).",
        "## Plots", *[f"![{p}]({p})" for p in plots],
    ]
    write_markdown(STUDY, "Taylor bar impact (case A)", body)
    return df
