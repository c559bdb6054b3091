"""Taylor bar impact, two materials: spg against the explicit FE reference at five resolutions.

Problems (3D quarter bars with the symmetry planes x = 0 and y = 0, L0 = 32.4 mm, R0 = 3.2 mm,
onto a rigid frictionless wall, 80 us; particles from the scene's hexahedral O-grid at
``spacing``):

* ``A`` (``verification/scenes/taylor_a.toml``; Taylor 1948, Proc. R. Soc. A 194:289; the copper
  bar of Wilkins & Guinan 1973, J. Appl. Phys. 44:1200): J2 with linear hardening (E = 117 GPa,
  nu = 0.35, sigma_y = 400 MPa, H = 100 MPa, rho = 8930 kg/m3), 227 m/s;
* ``steel`` (``verification/scenes/taylor_steel.toml``): 42CrMo4 steel, Johnson-Cook with rate
  dependence and adiabatic heating (rho 7830, E 206.9 GPa, nu 0.3, A 806 MPa, B 614 MPa,
  n 0.168, C 0.0089, eps_dot0 1/s, m 1.1, T_room 293.15 K, T_melt 1813.15 K, heat capacity
  460 J/kg/K, Taylor-Quinney 0.9), 287 m/s.

Measured (the definitions of ``references/explicit_fe.py``, so that spg and FE are compared on
the same quantities): ``L_f`` the largest axial coordinate of the current particle positions
``x = X + u^h(X)``; ``R_f`` the largest radial coordinate of the particles whose reference
position lies on the impact face z = 0 (``R_f_plane``: those on the symmetry plane y = 0), the
footprint diameter ``D_f = 2 R_f``; the lip height of the particle that defines R_f; the peak
effective plastic strain and the largest temperature (particle values); the final outer
profile (radius against height of the particles of the reference lateral surface) and its
radial offset from the profile of the finest FE mesh between z = 8 and 15 mm
(:data:`PROFILE_BAND`); L_f(t), R_f(t) and the energy history with the balance error.

Schemes (:data:`SCHEMES`): ``default`` the library defaults (the scene files carry no method
keys: SCNI over the median-dual sub-cells, the co-rotational deviatoric stabilization with the
anchor's elastic-plastic tangent, reference resets); ``spg`` the multiple-nodal-stress-point rule
with the same stabilization; ``spg-elastic`` the point rule with the elastic stabilization modulus
throughout; ``dni`` direct nodal integration for contrast (expected to fail: a failed case is a row
with its error message); ``beta0.5`` / ``beta0.25`` / ``beta0`` the default with the stabilization
weight at 1/2, 1/4, off (the probe of what the stabilization does to the footprint and the outer
profile); ``adaptive`` the default with the adaptive anisotropic kernel (``kernel = "adaptive"``,
supports turned with the material at every reset: spg.approximation.frames).

References: the explicit FE of ``references/explicit_fe.py`` (axisymmetric Q1 F-bar, meshes
4x40 .. 16x160, and F-bar quarter-bar hexahedra; ``references/data/taylor_fe_caseA*.csv`` and
``taylor_fe_steel*.csv``, rerun and timed in the report), its Richardson extrapolation from
4x40 / 8x80 / 16x160 (computed here, :func:`fe_extrapolated`), and for case A the published
converged values R_f = 7.22 mm (Q1/P0 hexahedra, Foulk et al. 2021) and L_f = 21.42 mm
(TET15-P1), both as collected in the Carina.jl benchmark README.

Run: ``python -m verification --study taylor [--quick]`` (quick: the 0.8 mm level of each
material, a few minutes, written to ``reports/quick/``). Single cases into the cache, for a long
level computed on its own (it keeps a checkpoint beside its cache entry and resumes from it when
started again)::

    SPG_THREADS=1 python -m verification.taylor --case A:default:0.27 --case steel:default:0.27

and the page from what is cached, the cases not yet computed listed as such::

    python -m verification.taylor --cached-only

Cost (2 idle cores, one thread per case, the default scheme): 0.8 / 0.53 / 0.4 mm about 0.5 / 5
/ 12 minutes, 0.27 mm about an hour, 0.2 mm (58 354 particles, about 27 000 steps) about 2.5
hours; cached per case in ``reports/.cache/taylor``.
"""
from __future__ import annotations

import argparse
import copy
import json
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

from .common import (ROOT, begin_study, cache_path, cached, command_line, log_axis, markdown_table,
                     new_figure, richardson, save_figure, set_command, write_csv, write_markdown)

STUDY = "taylor"
SCENES = {"A": ROOT / "verification" / "scenes" / "taylor_a.toml",
          "steel": ROOT / "verification" / "scenes" / "taylor_steel.toml"}
#: the case-A scene (used by the benchmarks and the stability study)
SCENE = SCENES["A"]
MATERIAL_TITLES = {"A": "case A (copper, J2 with linear hardening, 227 m/s)",
                   "steel": "42CrMo4 steel (Johnson-Cook, rate dependence and adiabatic heating, 287 m/s)"}
DATA = ROOT / "references" / "data"
FE_STEMS = {"A": "taylor_fe_caseA", "steel": "taylor_fe_steel"}
#: [discretization] table of each scheme (the scene files have none: {} is the library default)
SCHEMES = {
    "default": {},
    "spg": {"integration": "spg"},
    "spg-elastic": {"integration": "spg", "stabilization_modulus": "elastic"},
    "dni": {"integration": "dni", "stabilization_modulus": "elastic"},
    "beta0.5": {"beta": 0.5},
    "beta0.25": {"beta": 0.25},
    "beta0": {"beta": 0.0},
    "adaptive": {"kernel": "adaptive"},
}
#: the five levels of the default (mm): R0 / 4, R0 / 6, R0 / 8, R0 / 12, R0 / 16
LEVELS_DEFAULT = (0.8, 0.53, 0.4, 0.27, 0.2)
#: (material, scheme) -> particle spacings (mm)
LEVELS = {("A", "default"): LEVELS_DEFAULT, ("steel", "default"): LEVELS_DEFAULT,
          ("A", "spg"): (0.8, 0.53, 0.4), ("steel", "spg"): (0.8, 0.53),
          ("A", "spg-elastic"): (0.8,), ("A", "dni"): (0.8,), ("A", "beta0.5"): (0.8, 0.53), ("A", "beta0.25"): (0.8,),
          ("A", "beta0"): (0.8, 0.53, 0.4), ("steel", "beta0"): (0.8, 0.53, 0.4), ("A", "adaptive"): (0.8, 0.53)}
LEVELS_QUICK = {("A", "default"): (0.8,), ("steel", "default"): (0.8,), ("A", "dni"): (0.8,)}
#: published converged values of case A (mm), see the module docstring
PUBLISHED = {"L_f": 21.42, "R_f": 7.22}
#: axisymmetric FE mesh with the radial element size of a spg spacing (mm): nr = R0 / h
FE_MATCH = {0.8: "4x40", 0.53: "6x60", 0.4: "8x80", 0.27: "12x120", 0.2: "16x160"}
#: the axisymmetric meshes of the Richardson extrapolation (element sizes in ratio 2) and the finest
FE_EXTRAP_MESHES = ("4x40", "8x80", "16x160")
FE_FINEST = "16x160"
R0, L0 = 3.2e-3, 32.4e-3
#: time between recorded L_f(t), R_f(t) samples (s)
SAMPLE = 1e-6
#: heights (mm) between which the outer profile is compared with the finest FE profile
PROFILE_BAND = (8.0, 15.0)
#: quantities compared with the Richardson value of the FE meshes; the pointwise maxima (peak
#: plastic strain, T_max) converge at observed orders near 0.3 on the FE meshes (a corner of the
#: impact face), so they are compared with the finest mesh only
EXTRAPOLATED = ("L_f", "R_f", "D_f")
#: quantities per material compared with FE: (column of the spg table, column of the FE table)
QUANTITIES = {"A": (("L_f", "L_f_mm"), ("R_f", "R_f_mm"), ("peak_eps", "peak_eps")),
              "steel": (("L_f", "L_f_mm"), ("D_f", "D_f_mm"), ("T_max", "T_max_K"), ("peak_eps", "peak_eps"))}


# -- the FE reference ---------------------------------------------------------------------------

def fe_table(material: str = "A") -> pd.DataFrame:
    return pd.read_csv(DATA / f"{FE_STEMS[material]}.csv")


def fe_history(material: str = "A") -> pd.DataFrame:
    return pd.read_csv(DATA / f"{FE_STEMS[material]}_history.csv")


def fe_profile(material: str = "A") -> pd.DataFrame:
    return pd.read_csv(DATA / f"{FE_STEMS[material]}_profile.csv")


def fe_extrapolated(material: str = "A") -> dict:
    """Richardson extrapolation ``(value, observed order)`` of every compared quantity from the
    committed axisymmetric FE meshes :data:`FE_EXTRAP_MESHES` (element sizes R0/4, R0/8, R0/16);
    ``R_f`` also for the steel case (``D_f / 2``). NaN where the three are not monotone."""
    axi = fe_table(material)
    axi = axi[axi["model"] == "axisymmetric"].set_index("mesh")
    h = [R0 * 1e3 / float(m.split("x")[0]) for m in FE_EXTRAP_MESHES]
    out = {}
    cols = dict(QUANTITIES[material])
    cols.setdefault("R_f", "R_f_mm")
    for q, col in cols.items():
        if col in axi.columns:
            out[q] = richardson(h, [float(axi.loc[m, col]) for m in FE_EXTRAP_MESHES])
    return out


def fe_finest(material: str = "A") -> dict:
    axi = fe_table(material)
    row = axi[(axi["model"] == "axisymmetric") & (axi["mesh"] == FE_FINEST)].iloc[0]
    return {q: float(row[col]) for q, col in QUANTITIES[material] + (("R_f", "R_f_mm"),) if col in row.index}


#: FE runs of this study (timed in the same report run as spg): axisymmetric nr x nz, quarter-bar
#: hexahedra core x ring x layers (references/explicit_fe.py; F-bar, single numba thread)
FE_CASES = {"axi": ("4x40", "6x60", "8x80", "12x120", "16x160"), "hex": ("2x2x40", "3x3x60")}
FE_CASES_QUICK = {"axi": ("4x40",), "hex": ("2x2x40",)}


def fe_simulate(kind: str, spec: str, material: str = "A") -> dict:
    """One FE run (``references.explicit_fe``), timed here: wall and CPU seconds of the whole run
    (stepping, stable-step estimates), the internal-force seconds per node and step, the final
    numbers (mm, K) and, for the picture, the effective plastic strain at the Gauss points
    (axisymmetric: all; hexahedra: the Gauss points next to the plane y = 0)."""
    import numba

    from references import explicit_fe as fe

    numba.set_num_threads(1)
    c = fe.CASES[material]
    model = fe.mesh_model(kind, spec, c)
    warm = fe.taylor_run(fe.mesh_model(kind, FE_CASES_QUICK[kind][0], c), label="warm-up", t_end=2e-7, v0=c["v0"])
    warm.advance()  # compile the kernels outside the timed run
    t0, c0 = time.perf_counter(), time.process_time()
    res = fe.run_taylor(model, v0=c["v0"], t_end=c["t_end"], label=spec)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    q = res.eps_field
    if kind == "hex":
        near = _gauss_points_at_plane(model)
        pic = dict(r_mm=(np.hypot(q[near, 0], q[near, 1]) * 1e3).tolist(), z_mm=(q[near, 2] * 1e3).tolist(),
                   eps=q[near, 3].tolist())
    else:
        pic = dict(r_mm=(q[:, 0] * 1e3).tolist(), z_mm=(q[:, 1] * 1e3).tolist(), eps=q[:, 2].tolist())
    h = res.history
    return dict(model=kind, mesh=spec, material=material, nodes=res.nodes, elements=res.elements,
                status="completed", L_f_mm=res.L_f * 1e3, R_f_mm=res.R_f * 1e3, D_f_mm=2e3 * res.R_f,
                R_f_plane_mm=res.R_f_plane * 1e3, lip_mm=res.lip * 1e3, peak_eps=res.peak_eps,
                T_max_K=float(res.T_max), energy_error=res.energy_error,
                max_energy_error=res.max_energy_error, steps=res.steps, wall_s=wall, cpu_s=cpu, threads=1,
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


def fe_case(kind: str, spec: str, material: str = "A", use_cache: bool = True) -> dict:
    params = {"fe_model": kind, "fe_mesh": spec, "material": material}
    return cached(STUDY, params, lambda: fe_simulate(kind, spec, material), use_cache, sources=("references",))


# -- one spg case -------------------------------------------------------------------------------

def scene_dict(spacing_mm: float, scheme: str = "default", end_time: float | None = None,
               material: str = "A") -> dict:
    """The scene file's tables with the spacing, the scheme's ``[discretization]`` table and
    (optionally) the end time; no output folder."""
    with open(SCENES[material], "rb") as fh:
        d = tomllib.load(fh)
    d = copy.deepcopy(d)
    d["geometry"]["spacing"] = float(spacing_mm) * 1e-3
    if SCHEMES[scheme]:
        d["discretization"] = copy.deepcopy(SCHEMES[scheme])
    else:
        d.pop("discretization", None)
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


def simulate(spacing_mm: float, scheme: str = "default", end_time: float | None = None, checkpoint=None,
             progress=None, material: str = "A") -> dict:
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
    sc = spg.Scene.from_dict(scene_dict(spacing_mm, scheme, end_time, material))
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
                progress(f"{STUDY}: resuming {material} {spacing_mm:g} mm {scheme} at t = {job.integ.time * 1e6:.2f} us "
                         f"(step {job.integ.step})")

    last = [time.perf_counter()]

    def record(j):
        t = j.integ.time
        if progress and time.perf_counter() - last[0] > 60.0:
            last[0] = time.perf_counter()
            progress(f"{STUDY}: {material} {spacing_mm:g} mm {scheme}: t = {t * 1e6:.2f} of "
                     f"{j.end_time * 1e6:g} us, step {j.integ.step}, {j.resets} resets, "
                     f"{before['wall'] + last[0] - t0:.0f} s")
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
        L_f_mm=m["L_f"] * 1e3, R_f_mm=m["R_f"] * 1e3, D_f_mm=2e3 * m["R_f"], R_f_plane_mm=m["R_f_plane"] * 1e3, lip_mm=m["lip"] * 1e3,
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


#: cases at or below this spacing (mm) keep a checkpoint beside their cache entry
CHECKPOINT_SPACING_MM = 0.3


def case_params(material: str, spacing_mm: float, scheme: str, end_time: float | None = None) -> dict:
    return {"material": material, "spacing_mm": float(spacing_mm), "scheme": scheme, "end_time": end_time,
            "scene": SCENES[material].read_text()}


def case_path(material: str, spacing_mm: float, scheme: str, end_time: float | None = None) -> Path:
    """The cache entry of a case (its checkpoint folder, for a long one, is the same path without
    ``.json``); the key carries the scene file and every source file of spg."""
    return cache_path(STUDY, case_params(material, spacing_mm, scheme, end_time), sources=("spg",))


def case(spacing_mm: float, scheme: str = "default", use_cache: bool = True, end_time: float | None = None,
         material: str = "A", progress=None, compute: bool = True) -> dict | None:
    """One spg case from the cache, or computed (and cached). ``compute=False``: None when not cached."""
    params = case_params(material, spacing_mm, scheme, end_time)
    path = case_path(material, spacing_mm, scheme, end_time)
    if not compute and not (use_cache and path.exists()):
        return None
    ck = path.with_suffix("") if spacing_mm <= CHECKPOINT_SPACING_MM else None
    return cached(STUDY, params, lambda: simulate(spacing_mm, scheme, end_time, checkpoint=ck, progress=progress,
                                                  material=material), use_cache, sources=("spg",))


def checkpoint_time_us(material: str, spacing_mm: float, scheme: str) -> float | None:
    """Simulated time (us) of the checkpoint a long case left behind, if any."""
    side = case_path(material, spacing_mm, scheme).with_suffix("") / SAMPLES_NAME
    if not side.exists():
        return None
    t = json.loads(side.read_text())["samples"]["t_us"]
    return float(t[-1]) if t else 0.0


# -- tables -------------------------------------------------------------------------------------

SCALARS = ("material", "scheme", "spacing_mm", "particles", "status", "time_us", "L_f_mm", "R_f_mm", "D_f_mm",
           "R_f_plane_mm", "lip_mm", "peak_eps", "T_max", "J_min", "J_max", "energy_error", "max_energy_error", "steps",
           "resets", "reset_failures", "setup_s", "wall_s", "cpu_s", "force_s", "threads")


def table(levels: dict, progress=print, use_cache: bool = True, compute: bool = True):
    """Rows of every (material, scheme, spacing) of ``levels``; a case not cached with
    ``compute=False`` is a row with status ``not run`` (and the time of its checkpoint, if any)."""
    recs, rows = [], []
    for (material, scheme), lv in levels.items():
        for h in lv:
            progress(f"{STUDY}: {material} {scheme} spacing {h} mm")
            r = case(h, scheme, use_cache, material=material, progress=progress, compute=compute)
            if r is None:
                t = checkpoint_time_us(material, h, scheme)
                rows.append(dict(material=material, scheme=scheme, spacing_mm=h,
                                 status="not run" + ("" if t is None else f" (checkpoint at {t:.1f} us)")))
                continue
            r.setdefault("D_f_mm", 2.0 * r["R_f_mm"])
            recs.append(r)
            rows.append({k: r.get(k, np.nan) for k in SCALARS})
    df = pd.DataFrame(rows, columns=list(SCALARS))
    return compare(df, recs), recs


def _column(q: str) -> str:
    """The spg table's column of a compared quantity (lengths in mm, T_max in K, strain bare)."""
    return q if q in ("T_max", "peak_eps") else f"{q}_mm"


def profile_offset(rec: dict, material: str) -> tuple[float, float]:
    """Mean and largest radial offset (mm, spg minus FE; positive: spg outside) of the outer
    profile of a case from the finest FE profile, over the heights of :data:`PROFILE_BAND`."""
    prof = fe_profile(material)
    g = prof[(prof["model"] == "axisymmetric") & (prof["mesh"] == FE_FINEST)].sort_values("z_mm")
    z = np.asarray(rec["profile"]["z_mm"], float)
    r = np.asarray(rec["profile"]["r_mm"], float)
    sel = (z >= PROFILE_BAND[0]) & (z <= PROFILE_BAND[1])
    if not sel.any():
        return float("nan"), float("nan")
    off = r[sel] - np.interp(z[sel], g["z_mm"].to_numpy(float), g["r_mm"].to_numpy(float))
    return float(off.mean()), float(off[np.argmax(np.abs(off))])


def compare(df: pd.DataFrame, recs: list[dict]) -> pd.DataFrame:
    """Signed relative errors (%) against the extrapolated FE (L_f, R_f / D_f), the finest FE mesh
    (every quantity), the matched FE mesh and, for case A, the published values; the outer
    profile's offset from the finest FE profile. NaN for a case that did not complete."""
    out = df.copy()
    done = (out["status"] == "completed").to_numpy()
    prof = {(r["material"], r["scheme"], r["spacing_mm"]): profile_offset(r, r["material"]) for r in recs
            if r["status"] == "completed"}
    out["profile_offset_mean_mm"] = [prof.get((m, s, h), (np.nan, np.nan))[0]
                                     for m, s, h in zip(out["material"], out["scheme"], out["spacing_mm"])]
    out["profile_offset_max_mm"] = [prof.get((m, s, h), (np.nan, np.nan))[1]
                                    for m, s, h in zip(out["material"], out["scheme"], out["spacing_mm"])]
    out["fe_matched_mesh"] = [FE_MATCH.get(h, "") for h in out["spacing_mm"]]
    for material in out["material"].unique():
        rows = (out["material"] == material).to_numpy()
        ext = fe_extrapolated(material)
        fin = fe_finest(material)
        fe = fe_table(material)
        axi = fe[fe["model"] == "axisymmetric"].set_index("mesh")
        for q, fcol in QUANTITIES[material]:
            scol = _column(q)
            v = np.where(done & rows, out[scol].to_numpy(float), np.nan)
            if q in EXTRAPOLATED and np.isfinite(ext[q][0]):
                out.loc[rows, f"{q}_vs_fe_extrap_%"] = (100.0 * (v / ext[q][0] - 1.0))[rows]
            out.loc[rows, f"{q}_vs_fe_finest_%"] = (100.0 * (v / fin[q] - 1.0))[rows]
            match = np.array([axi.loc[FE_MATCH[h], fcol] if h in FE_MATCH and FE_MATCH[h] in axi.index else np.nan
                              for h in out["spacing_mm"]], float)
            out.loc[rows, f"{q}_vs_fe_matched_%"] = (100.0 * (v / match - 1.0))[rows]
            if material == "A" and q in PUBLISHED:
                out.loc[rows, f"{q}_vs_published_%"] = (100.0 * (v / PUBLISHED[q] - 1.0))[rows]
    return out


def observed_orders(df: pd.DataFrame) -> pd.DataFrame:
    """Richardson extrapolation through the three finest completed levels of every (material,
    scheme) with at least three: per quantity the extrapolated value, the observed order, whether
    the three are monotone, and the finest level's difference from the extrapolated FE (%)."""
    rows = []
    c = df[df["status"] == "completed"]
    for (material, scheme), g in c.groupby(["material", "scheme"], sort=False):
        g = g.sort_values("spacing_mm")
        if len(g) < 3:
            continue
        g3 = g.iloc[:3]
        ext = fe_extrapolated(material)
        for q, _ in QUANTITIES[material]:
            scol = _column(q)
            f = g3[scol].to_numpy(float)
            f0, p = richardson(g3["spacing_mm"].to_numpy(float), f)
            d = np.diff(f[::-1])
            fe0 = ext[q] if q in EXTRAPOLATED else (np.nan, np.nan)
            rows.append(dict(material=material, scheme=scheme, quantity=q,
                             levels_mm=", ".join(f"{h:g}" for h in g3["spacing_mm"][::-1]),
                             values=", ".join(f"{v:.4g}" for v in f[::-1]), monotone=bool(np.all(d > 0) or np.all(d < 0)),
                             spg_extrapolated=f0, observed_order=p, fe_extrapolated=fe0[0], fe_order=fe0[1],
                             finest_vs_fe_extrap_pct=100.0 * (f[0] / fe0[0] - 1.0) if np.isfinite(fe0[0]) else np.nan))
    return pd.DataFrame(rows)


# -- plots --------------------------------------------------------------------------------------

def _label(r):
    return f"{r['scheme']} {r['spacing_mm']:g} mm" + ("" if r["status"] == "completed" else " (failed)")


def _plots(recs: list[dict], df: pd.DataFrame, material: str) -> list[str]:
    names = []
    prof = fe_profile(material)
    hist = fe_history(material)
    recs = [r for r in recs if r["material"] == material]
    ok = [r for r in recs if r["status"] == "completed"]
    ext = fe_extrapolated(material)

    fig, axes = new_figure(2, width=5.0, height=6.0)
    for ax, zoom in zip(axes, (False, True)):
        for r in ok:
            if zoom and r["scheme"] != "default":
                continue
            ax.plot(r["profile"]["r_mm"], r["profile"]["z_mm"], ".", ms=2.5, label=_label(r))
        for mesh, st in (("4x40", ":"), (FE_FINEST, "-")):
            g = prof[(prof["model"] == "axisymmetric") & (prof["mesh"] == mesh)].sort_values("z_mm")
            ax.plot(g["r_mm"], g["z_mm"], "k" + st, lw=1.0, label=f"FE axisymmetric {mesh}")
        if material == "A":
            ax.plot([PUBLISHED["R_f"]], [0.0], "r*", ms=10, label="published R_f")
        ax.set_xlabel("radius (mm)")
        ax.set_ylabel("height above the wall (mm)")
        ax.grid(alpha=0.3)
        if zoom:
            ax.set_ylim(*PROFILE_BAND)
            ax.set_xlim(3.0, 5.0)
            ax.set_title(f"default, z = {PROFILE_BAND[0]:g}..{PROFILE_BAND[1]:g} mm", fontsize=9)
        else:
            ax.set_xlim(0, 8.5)
            ax.legend(fontsize=6)
            ax.set_title("final outer profile (t = 80 us)", fontsize=9)
    names.append(save_figure(fig, STUDY, f"{material}_profiles.png"))

    fig, axes = new_figure(2, width=5.0, height=3.8)
    for r in recs:
        h = r["history"]
        for ax, key in zip(axes, ("L_f_mm", "R_f_mm")):
            ax.plot(h["t_us"], h[key], "-", lw=1.2, label=_label(r))
    for mesh, st in (("4x40", ":"), (FE_FINEST, "-")):
        g = hist[(hist["model"] == "axisymmetric") & (hist["mesh"] == mesh)]
        for ax, key in zip(axes, ("L_f_mm", "R_f_mm")):
            ax.plot(g["t_us"], g[key], "k" + st, lw=0.9, label=f"FE {mesh}")
    for ax, key, title in zip(axes, ("L_f", "R_f"), ("length L_f(t)", "footprint radius R_f(t)")):
        ax.set_xlabel("time (us)")
        ax.set_ylabel(f"{key} (mm)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=6)
    names.append(save_figure(fig, STUDY, f"{material}_history.png"))

    qs = QUANTITIES[material]
    fig, axes = new_figure(len(qs), width=4.2, height=3.8)
    c = df[(df["status"] == "completed") & (df["material"] == material)]
    fe = fe_table(material)
    axi = fe[fe["model"] == "axisymmetric"]
    hfe = R0 * 1e3 / axi["mesh"].str.split("x").str[0].astype(float)
    fin = fe_finest(material)
    for ax, (q, fcol) in zip(axes, qs):
        scol = _column(q)
        ref = ext[q][0] if q in EXTRAPOLATED and np.isfinite(ext[q][0]) else fin[q]
        what = "FE extrapolated" if ref != fin[q] else f"FE {FE_FINEST}"
        for scheme, g in c.groupby("scheme", sort=False):
            g = g.sort_values("spacing_mm")
            ax.plot(g["spacing_mm"], g[scol], "o-", label=scheme)
        ax.plot(hfe, axi[fcol], "ks--", ms=4, label="FE axisymmetric")
        ax.axhline(ref, color="r", lw=0.7, ls=":", label=what)
        ax.set_xscale("log")
        log_axis(ax, "x", np.round(np.r_[c["spacing_mm"].to_numpy(float), hfe.to_numpy(float)], 2), at_values=True)
        ax.set_xlabel("spacing / radial element size (mm)")
        ax.set_ylabel(q + {"T_max": " (K)", "peak_eps": ""}.get(q, " (mm)"))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    names.append(save_figure(fig, STUDY, f"{material}_convergence.png"))

    shown = [r for r in ok if r["scheme"] == "default"][-1:] or recs[:1]
    fig, axes = new_figure(max(1, len(shown)), width=4.6, height=3.6)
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
        ax.legend(fontsize=7, loc="center right")
    names.append(save_figure(fig, STUDY, f"{material}_energy.png"))
    return names


def _plastic_picture(recs: list[dict], fe_recs: list[dict], material: str) -> str:
    """Effective plastic strain in the (r, z) half plane at the end: the spg particles of the
    symmetry plane y = 0 (the finest default and beta0 cases) beside the FE Gauss points (axisymmetric: all;
    hexahedra: those next to the plane y = 0), one colour scale."""
    pick = []
    for scheme in ("default", "beta0"):
        g = [r for r in recs if r["status"] == "completed" and r["material"] == material and r["scheme"] == scheme]
        pick += sorted(g, key=lambda r: r["spacing_mm"])[:1]
    fe_pick = []
    for kind in ("axi", "hex"):
        g = [r for r in fe_recs if r["model"] == kind and r.get("material", "A") == material]
        if g:
            fe_pick.append(max(g, key=lambda r: r["nodes"]))
    panels = [(_label(r), r["plane"]) for r in pick] + \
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
    return save_figure(fig, STUDY, f"{material}_plastic_strain.png", tight_layout=False)


def _sign_notes(df: pd.DataFrame) -> list[str]:
    """One line per (material, scheme) with two or more completed levels: the signed errors of
    L_f and R_f against the extrapolated FE, coarse to fine."""
    lines = []
    for (material, scheme), g in df[df["status"] == "completed"].groupby(["material", "scheme"], sort=False):
        if len(g) < 2:
            continue
        g = g.sort_values("spacing_mm", ascending=False)
        for q in ("R_f" if material == "A" else "D_f", "L_f"):
            col = f"{q}_vs_fe_extrap_%"
            if col not in g:
                continue
            v = ", ".join(f"{e:+.2f} % ({h:g} mm)" for h, e in zip(g["spacing_mm"], g[col]))
            lines.append(f"- {material} {scheme} {q} against the extrapolated FE, coarse to fine: {v}.")
    return lines


def fe_runs(cases: dict, materials, progress=print, use_cache: bool = True) -> list[dict]:
    recs = []
    for material in materials:
        for kind, specs in cases.items():
            for spec in specs:
                progress(f"{STUDY}: FE {material} {kind} {spec}")
                recs.append(fe_case(kind, spec, material, use_cache))
    return recs


#: spg spacing (mm) and FE hexahedral mesh of the side-by-side cost per node and step
STEP_COST = ((0.8, "2x2x40"), (0.53, "3x3x60"))
STEP_COST_QUICK = ((0.8, "2x2x40"),)


def step_costs(pairs, use_cache: bool = True) -> pd.DataFrame:
    from .taylor_cost import step_cost

    rows = []
    for h, spec in pairs:
        params = {"step_cost": [h, spec], "scene": SCENE.read_text()}
        rows.append(cached(STUDY, params, lambda: step_cost(h, spec, lambda hh: scene_dict(hh, "default")),
                           use_cache))
    return pd.DataFrame(rows)


# -- report -------------------------------------------------------------------------------------

def _levels_text(levels: dict, fe_cases: dict) -> str:
    return "; ".join(f"{m} {k}: {', '.join(f'{v:g}' for v in lv)} mm" for (m, k), lv in levels.items()) \
        + "; FE " + "; ".join(f"{k} {', '.join(v)}" for k, v in fe_cases.items())


def run(quick: bool = False, progress=print, levels: dict | None = None, compute: bool = True,
        note: str | None = None) -> pd.DataFrame:
    """The study's page. ``compute=False``: the spg cases from the cache only (the others are
    rows ``not run``); the FE runs and the step costs are computed if not cached. ``note``: a
    paragraph on how the cases were computed (load, pauses), printed on the page as it is."""
    from .taylor_cost import cost_plot, cost_rows, target_table

    levels = levels or (LEVELS_QUICK if quick else LEVELS)
    fe_cases = FE_CASES_QUICK if quick else FE_CASES
    pairs = STEP_COST_QUICK if quick else STEP_COST
    materials = list(dict.fromkeys(m for m, _ in levels))
    begin_study(STUDY, quick, _levels_text(levels, fe_cases))
    df, recs = table(levels, progress=progress, compute=compute)
    fe_recs = fe_runs(fe_cases, materials, progress=progress)
    progress(f"{STUDY}: cost per node and step, side by side")
    sc = step_costs(pairs)
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
    orders = observed_orders(df)
    write_csv(orders, STUDY, "orders.csv", index=False)
    fe_df = pd.DataFrame([{k: v for k, v in r.items() if k not in ("plane", "history", "code", "fe_model", "fe_mesh")}
                          for r in fe_recs])
    quiet = pd.concat([fe_table(m).assign(material=m) for m in materials])
    quiet = quiet.assign(model=lambda t: t["model"].map({"axisymmetric": "axi", "3d": "hex"}))
    fe_df = fe_df.merge(quiet[["material", "model", "mesh", "wall_time_s"]].rename(columns={"wall_time_s": "data_wall_s"}),
                        on=["material", "model", "mesh"], how="left")
    write_csv(fe_df, STUDY, "fe_runs.csv", index=False)
    body = [
        "The cases are cached as they finish (`reports/.cache/taylor`), so this page may be assembled after they "
        "were computed, one case per process (`python -m verification.taylor --case ...`); each case's own run "
        f"time and thread count are in the tables. spg cases at or below {CHECKPOINT_SPACING_MM} mm keep a "
        "checkpoint while they run; a level listed as `not run` had not finished when the page was written "
        "(its checkpoint time is given).",
        "Two Taylor bars (L0 = 32.4 mm, R0 = 3.2 mm, rigid frictionless wall, 80 us, 3D quarter bar): "
        + "; ".join(f"`{m}`: {MATERIAL_TITLES[m]}" for m in materials) + ". See `verification/taylor.py` for the "
        "definitions. The scene files (`verification/scenes/taylor_a.toml`, `taylor_steel.toml`) carry no method "
        "keys: `default` is what a user gets. References: the explicit FE of `references/explicit_fe.py` "
        "(axisymmetric Q1 F-bar and F-bar hexahedra, the same Johnson-Cook law with its own return map; run and "
        "timed in this report's process, the same numbers committed in `references/data/`), its Richardson "
        "extrapolation from 4x40 / 8x80 / 16x160 and, for case A, the published converged values "
        f"(L_f {PUBLISHED['L_f']} mm, TET15-P1; R_f {PUBLISHED['R_f']} mm, Q1/P0 hexahedra, Foulk et al. 2021, as "
        "collected in the Carina.jl benchmark README). The matched FE mesh has the radial element size of the spg "
        "spacing (R0 / nr).",
    ]
    if note:
        body.append(f"**How the cases of this page were computed:** {note}")
    for material in materials:
        ext = fe_extrapolated(material)
        ext_txt = ", ".join(f"{q} {v:.4g} (order {p:.2f})" if np.isfinite(v) else f"{q}: not monotone"
                            for q, (v, p) in ext.items())
        fin = fe_finest(material)
        dm = df[df["material"] == material]
        qcols = [c for c in dm.columns if c.endswith("_%") and dm[c].notna().any()]
        cols = ["scheme", "spacing_mm", "particles", "status", "time_us", "L_f_mm", "R_f_mm", "D_f_mm", "lip_mm",
                "peak_eps", "T_max", "J_min", "energy_error", "steps", "resets", "setup_s", "wall_s", "threads"]
        if material == "A":
            cols.remove("T_max")
        body += [f"## {material}: {MATERIAL_TITLES[material]}",
                 f"FE extrapolated (axisymmetric 4x40 / 8x80 / 16x160): {ext_txt}; finest FE ({FE_FINEST}): "
                 + ", ".join(f"{q} {v:.4g}" for q, v in fin.items()) + ".",
                 "A failed case (`failed: ...`) lists its quantities at the time it stopped (`time_us`); its "
                 "errors are blank. `setup_s`: building the body; `wall_s`: set-up and run (all segments of a "
                 "resumed case).",
                 markdown_table(dm[cols], index=False),
                 "### Errors (%) and the outer profile",
                 "Signed differences in % (`vs_fe_extrap`: the Richardson value; `vs_fe_finest`: 16x160; "
                 "`vs_fe_matched`: the FE mesh of the same radial size). `profile_offset_*_mm`: the radial "
                 f"distance of the outer particles with {PROFILE_BAND[0]:g} <= z <= {PROFILE_BAND[1]:g} mm from "
                 f"the {FE_FINEST} profile (positive: spg outside), mean and the largest in size.",
                 markdown_table(dm[["scheme", "spacing_mm", "fe_matched_mesh", *qcols, "profile_offset_mean_mm",
                                    "profile_offset_max_mm"]], index=False, floatfmt=".2f")]
        om = orders[orders["material"] == material] if len(orders) else orders
        if len(om):
            body += ["### Observed order (Richardson, three finest completed levels)",
                     "`spg_extrapolated`, `observed_order`: through the three finest levels of the scheme "
                     "(`verification/common.py::richardson`, any level ratios; NaN when the three are not "
                     "monotone); `fe_*`: the same from the FE meshes.",
                     markdown_table(om.drop(columns=["material"]), index=False, floatfmt=".4g")]
        body += _sign_notes(dm)
    body += ["## FE reference, run in this report",
             "`data_wall_s`: the wall time of the same run in `references/data/` (measured with the machine to "
             "itself); the ratio to `wall_s` shows how much the load of this report run stretched it.",
             markdown_table(fe_df[[c for c in ("material", "model", "mesh", "nodes", "L_f_mm", "R_f_mm", "D_f_mm",
                                               "peak_eps", "T_max_K", "energy_error", "steps", "wall_s", "cpu_s",
                                               "data_wall_s", "force_us_per_node_step") if c in fe_df]], index=False)]
    plots = []
    body += ["## What accuracy costs",
             "Error of R_f and L_f against the CPU seconds of the run (spg: set-up and run; FE: the run, one "
             "thread, the fused kernels of `references/fe_fast.py`), each relative to the extrapolated FE value; "
             "see `verification/taylor_cost.py` for how times are taken, interpolated and extrapolated. Cases "
             "computed in parallel processes share the memory bus: compare `run_s` (wall) with `cpu_s`."]
    for material in materials:
        ext = {q: v for q, (v, _) in fe_extrapolated(material).items()}
        dm = df[(df["material"] == material) & (df["status"] == "completed")]
        if not len(dm):
            continue
        costs = cost_rows(dm, [r for r in fe_recs if r.get("material", "A") == material], ext)
        targets = target_table(costs, 1.0)
        write_csv(costs, STUDY, f"{material}_cost.csv", index=False)
        write_csv(targets, STUDY, f"{material}_time_to_1pct.csv", index=False)
        plots.append(cost_plot(costs, STUDY, 1.0, name=f"{material}_cost.png"))
        body += [f"### {material}", markdown_table(costs[["method", "level", "nodes", "steps", "run_s", "cpu_s",
                                                          "run_us_per_node_step", "force_us_per_node_step", "R_f_err_%",
                                                          "L_f_err_%"]], index=False, floatfmt=".3g"),
                 "CPU time to reach 1 % against the extrapolated FE:",
                 markdown_table(targets, index=False, floatfmt=".3g")]
    sc = sc.drop(columns=[c for c in ("step_cost", "scene", "code", "references") if c in sc.columns])
    write_csv(sc, STUDY, "step_cost.csv", index=False)
    body += ["### Cost per node and step, side by side in one process",
             "The case-A scene (`default`) and the FE quarter-bar hexahedra (F-bar, 8 Gauss points), one numba "
             "thread each, alternately advanced over the same window of steps at the start of the impact; best "
             "window of each (`verification/taylor_cost.py::step_cost`). The optimized J2 F-bar hex8 kernel and "
             "the bandwidth floors are in `reports/dynamics_benchmark`.",
             markdown_table(sc, index=False, floatfmt=".3g")]
    for material in materials:
        if any(r["material"] == material for r in recs):
            plots += _plots(recs, df, material) + [_plastic_picture(recs, fe_recs, material)]
    body += ["## Plots", *[f"![{p}]({p})" for p in plots]]
    write_markdown(STUDY, "Taylor bar impact (case A and steel)", body)
    return df


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verification.taylor", description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", default=[], metavar="MATERIAL:SCHEME:SPACING",
                    help="compute one case into the cache (repeatable; resumes a long case from its checkpoint); "
                         "no page is written")
    ap.add_argument("--cached-only", action="store_true",
                    help="write the page from the cached spg cases (the others listed as not run)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--note", default=None, help="a paragraph for the page on how its cases were computed")
    a = ap.parse_args(argv)
    progress = lambda m: print(time.strftime("%H:%M:%S"), m, flush=True)  # noqa: E731
    if a.case:
        failed = 0
        for spec in a.case:
            try:
                material, scheme, h = spec.split(":")
                h = float(h)
            except ValueError:
                ap.error(f"--case wants MATERIAL:SCHEME:SPACING (for example A:default:0.27), got {spec!r}")
            if material not in SCENES or scheme not in SCHEMES:
                ap.error(f"--case {spec!r}: material one of {list(SCENES)}, scheme one of {list(SCHEMES)}")
            try:
                r = case(h, scheme, material=material, progress=progress)
            except Exception:  # keep going: the next cases of the list do not depend on this one
                import traceback

                traceback.print_exc()
                failed += 1
                continue
            progress(f"{STUDY}: {material} {scheme} {h:g} mm: {r['status']}, L_f {r['L_f_mm']:.4f} R_f "
                     f"{r['R_f_mm']:.4f} mm, peak eps {r['peak_eps']:.3f}, T_max {r['T_max']:.1f}, "
                     f"{r['steps']} steps, {r['wall_s']:.0f} s")
        return 1 if failed else 0
    set_command(command_line(argv, module="verification.taylor"))
    run(quick=a.quick, progress=progress, compute=not a.cached_only, note=a.note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
