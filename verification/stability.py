"""Hard cases that must stay numerically stable (explicit dynamics).

Each case is run with the library defaults of the shipped scenes (``default``: SCNI, the
co-rotational stabilization with beta = 1 and the elastic-plastic tangent, reference resets where
the scene has them), the same without stabilization (``beta0``), the multiple-nodal-stress-point
rule (``spg``) and, for contrast, direct nodal integration (``dni``, no stabilization), which may
fail. A run
*passes* when it reaches the end time with finite values, ``J > 0`` at every integration point
in every step (the engine stops a run otherwise, naming the point) and an energy balance error
(``history.energy_error``, see spg.explicit.integrator.EnergyMonitor) below :data:`ENERGY_BOUND` at every
output step.

Cases:

* ``taylor-1.5x`` / ``taylor-2x`` / ``taylor-3x``: the Taylor bar of
  ``verification/scenes/taylor_a.toml`` (case A, quarter model, J2, rigid frictionless wall) at
  1.5, 2 and 3 times the case-A velocity (227 m/s); resets are allowed and counted;
* ``taylor-jitter0.45``: case A with the interior particles moved by up to 0.45 h per axis;
* ``bar-nu0.499``: the elastic bar of ``elastic_bar_wall.toml`` (plane strain, 10 m/s onto a
  rigid wall) with nu = 0.499;
* ``vibration-1e5``: a free, coarse elastic square (6 x 6 cells, plane strain) vibrating for
  1e5 steps from a smooth velocity field (a bending-like shape, 1 m/s) plus 1e-3 m/s in the
  pattern c = the softest non-rigid mode of direct nodal integration on these particles (its
  zero-energy checkerboard, :func:`spurious_pattern`, scaled to max |c| = 1). Measured: the
  modal amplitude ``a(t) = c^T M d / c^T M c`` (m) of the pattern, its maximum in the first
  tenth of the run and over the whole run, the pattern's stiffness ``c^T K c / c^T M c`` for
  the scheme, and its largest elastic energy ``0.5 a^2 c^T K c`` against the initial kinetic
  energy;
* ``thin-bending``: a plate 1 m x 0.05 m with 2 particles through the thickness (one cell),
  free, bending under its own inertia from the velocity v_y = 1 m/s sin(pi x / L) for 5 periods
  of the lowest transverse frequency estimate.

Side by side with FE (issue 19, "Hard cases side by side with FE"): the Taylor cases are also
run with the explicit FE reference of ``references/explicit_fe.py`` (independent of spg) on the
same problem (case-A bar and material, velocity, wall, end time 80 us): the axisymmetric Q1
F-bar mesh with the radial element size of the spg spacing h (``R0 / h`` elements radially,
rounded, and square elements: :func:`fe_meshes`) and the 3D hexahedral F-bar quarter bar
(O-grid) of about the same radial size. The FE run stops at ``J <= 0`` (or not finite) at a
Gauss point, at a non-finite force or energy, or at a stable step below 1e-3 of its first
(``references.explicit_fe.Run``); spg stops at ``J <= 0`` at an integration point (the
engine). The tables give where each stops (time and reason) or that it completed, and, for
each spg scheme and FE model, ``L_f`` (largest axial coordinate) and ``R_f`` (largest radius
of the points of the reference impact face) of both at the last time both have a record
(linear interpolation in each history) and their relative difference. The jittered bar is
compared with FE on the regular axisymmetric mesh (the same physical problem) and on that mesh
with its interior nodes moved by up to 0.45 h per axis (the jitter of the spg case; seed 0,
not the same random numbers as spg's particles); a jittered hexahedral mesh is left out (the
O-grid has almost no interior nodes at these sizes).

Run: ``python -m verification --study stability [--quick]``.
"""
from __future__ import annotations

import copy
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

from .common import begin_study, cached, markdown_table, write_csv, write_markdown

STUDY = "stability"
SCENES = Path(__file__).resolve().parent / "scenes"
#: the bound on the energy balance error of a passing run (the engine's warning level)
ENERGY_BOUND = 0.02
TAYLOR_V = 227.0
SPACING = {"full": 1.2e-3, "quick": 1.6e-3}  # Taylor bar particle spacing (m); 0.8 mm: ~1 h per case here
VIBRATION_STEPS = {"full": 100_000, "quick": 20_000}
CASES = ("taylor-1.5x", "taylor-2x", "taylor-3x", "taylor-jitter0.45", "bar-nu0.499", "vibration-1e5",
         "thin-bending")
#: the Taylor cases: velocity as a multiple of the case-A velocity
TAYLOR_FACTOR = {"taylor-1.5x": 1.5, "taylor-2x": 2.0, "taylor-3x": 3.0, "taylor-jitter0.45": 1.0}
JITTER = 0.45
#: the FE models of the side-by-side comparison per Taylor case (references/explicit_fe.py):
#: "axi" axisymmetric Q1 F-bar, "hex" the hexahedral F-bar quarter bar, "axi-jitter" the axi mesh
#: with its interior nodes jittered by up to JITTER h per axis
FE_MODELS = {"taylor-1.5x": ("axi", "hex"), "taylor-2x": ("axi", "hex"), "taylor-3x": ("axi", "hex"),
             "taylor-jitter0.45": ("axi", "axi-jitter")}
#: spg samples of L_f, R_f every this many steps (and the last state)
SAMPLE_EVERY = 5
#: [discretization] keys per scheme (on top of the scene's, which have none): the library default
#: (SCNI, beta = 1), the default without stabilization (beta = 0), the multiple-stress-point rule, DNI
SCHEMES = {"default": {}, "beta0": {"beta": 0.0}, "spg": {"integration": "spg"}, "dni": {"integration": "dni"}}


def _scene(name: str) -> dict:
    with open(SCENES / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def scene_of(case: str, scheme: str, quick: bool) -> dict:
    """The scene dictionary of one case and scheme."""
    mode = "quick" if quick else "full"
    if case.startswith("taylor"):
        d = _scene("taylor_a")
        d["geometry"]["spacing"] = SPACING[mode]
        if case not in TAYLOR_FACTOR:
            raise ValueError(f"unknown case {case!r}")
        d["initial"]["velocity"] = [0.0, 0.0, -TAYLOR_FACTOR[case] * TAYLOR_V]
        if case == "taylor-jitter0.45":
            d["geometry"]["jitter"] = JITTER
            d["geometry"]["seed"] = 0
    elif case == "bar-nu0.499":
        d = _scene("elastic_bar_wall")
        d["material"]["nu"] = 0.499
    elif case == "vibration-1e5":
        d = {"scene": {"name": case, "dim": 2, "end_time": 1.0, "effects": []},
             "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.3, 0.3], "spacing": 0.05},
             "material": {"model": "elastic", "density": 8000.0, "E": 200e9, "nu": 0.3},
             "initial": {"velocity": [0.0, 0.0]}}
    elif case == "thin-bending":
        d = {"scene": {"name": case, "dim": 2, "end_time": 1.0, "effects": []},
             "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [1.0, 0.05], "spacing": 0.05},
             "material": {"model": "elastic", "density": 8000.0, "E": 200e9, "nu": 0.3},
             "initial": {"velocity": [0.0, 0.0]}}
    else:
        raise ValueError(f"unknown case {case!r}")
    d = copy.deepcopy(d)
    d["scene"]["name"] = f"{case}-{scheme}"
    d.setdefault("discretization", {}).update(SCHEMES[scheme])
    d.setdefault("control", {})["energy_limit"] = 0.5  # record the error; the bound is judged here
    return d


def spurious_pattern(cloud, mass: np.ndarray, E: float, nu: float) -> np.ndarray:
    """The softest non-rigid mode of direct nodal integration on ``cloud`` (N, 2), mass-normalized:
    the eigenvector of ``K_dni v = omega^2 M v`` (lumped M) after the three rigid modes. On a
    particle grid it is a checkerboard-like zero-energy (or nearly zero-energy) pattern of nodal
    integration (reports/modes)."""
    import scipy.linalg as sla
    import spg
    from spg.statics.solution import stiffness

    disc = spg.Discretization(cloud, spg.Options(integration="dni"))
    K = stiffness(disc, spg.LinearElastic(E, nu, plane="strain")).toarray()
    M = np.repeat(mass, 2)
    w, V = sla.eigh(0.5 * (K + K.T), np.diag(M))
    return V[:, 3].reshape(-1, 2)


def run_case(case: str, scheme: str, quick: bool) -> dict:
    """Run one case; returns the measured quantities (see the module docstring)."""
    import spg
    from spg.explicit.job import RunError

    d = scene_of(case, scheme, quick)
    scene = spg.Scene.from_dict(d)
    job = scene.build()
    X = job.body.X0
    m = job.body.mass
    track = {"J_min": np.inf}
    extra = {}
    if case == "vibration-1e5":
        c = spurious_pattern(job.body.cloud, m, d["material"]["E"], d["material"]["nu"])
        c = c / np.abs(c).max()
        L = 0.3
        v0 = np.zeros_like(X)
        v0[:, 1] = np.sin(np.pi * X[:, 0] / L)  # the first bending-like shape, 1 m/s peak
        job.initial_velocity = v0 + 1e-3 * c
        cMc = float(np.sum(m[:, None] * c * c))
        track["a"] = []

        def cb(j):
            track["J_min"] = min(track["J_min"], float(np.min(j.integ.rec["J"])))
            if j.integ.step % 50 == 0:
                track["a"].append(float(np.sum(m[:, None] * c * (j.integ.d)) / cMc))
    elif case.startswith("taylor"):
        face = np.flatnonzero(np.abs(X[:, 2]) < 1e-9 * d["geometry"]["length"])
        track["samples"] = {"t_us": [], "L_f_mm": [], "R_f_mm": []}

        def sample(j):
            x = j.body.positions(j.integ.d)
            return (float(j.integ.time) * 1e6, float(x[:, 2].max()) * 1e3,
                    float(np.hypot(x[face, 0], x[face, 1]).max()) * 1e3)

        def keep(rec):
            for k, val in zip(("t_us", "L_f_mm", "R_f_mm"), rec):
                track["samples"][k].append(val)

        keep((0.0, float(X[:, 2].max()) * 1e3, float(np.hypot(X[face, 0], X[face, 1]).max()) * 1e3))

        def cb(j):
            # called after every completed step (not after a step that fails its checks)
            track["J_min"] = min(track["J_min"], float(np.min(j.integ.rec["J"])))
            track["last"] = sample(j)
            if j.integ.step % SAMPLE_EVERY == 0:
                keep(track["last"])
        track["keep"] = keep
    else:
        def cb(j):
            track["J_min"] = min(track["J_min"], float(np.min(j.integ.rec["J"])))
    if case == "thin-bending":
        v0 = np.zeros_like(X)
        v0[:, 1] = np.sin(np.pi * X[:, 0] / 1.0)
        job.initial_velocity = v0
        # Euler-Bernoulli free-free first mode: omega = 22.37 sqrt(E I / (rho A L^4))
        E, rho, t = 200e9 / (1 - 0.3 ** 2), 8000.0, 0.05
        omega = 22.37 * np.sqrt(E * t ** 2 / 12.0 / rho) / 1.0 ** 2
        job.end_time = 5 * 2 * np.pi / omega
        job.output_every = job.end_time / 200
        extra["period"] = 2 * np.pi / omega
    job.callback = cb
    t0 = time.perf_counter()
    status, message = "completed", ""
    try:
        if case == "vibration-1e5":
            job.end_time = 1e9  # run by step count
            res = job.run(max_steps=VIBRATION_STEPS["quick" if quick else "full"])
        else:
            res = job.run()
        hist = res.history
        steps, resets = res.steps, res.resets
    except RunError as exc:
        status, message = "stopped", str(exc)[:400]
        hist = pd.DataFrame(job.rows) if getattr(job, "rows", None) else pd.DataFrame({"energy_error": [np.nan]})
        steps, resets = job.integ.step, job.resets
    wall = time.perf_counter() - t0
    if "samples" in track:
        smp = track["samples"]
        last = track.get("last")
        if last is not None and last[0] > smp["t_us"][-1]:
            track["keep"](last)  # the last completed step
        extra["samples"] = smp
        # a stopped run: the time of its last completed step
        extra["stop_time_us"] = np.nan if status == "completed" else smp["t_us"][-1]
    err = hist["energy_error"].to_numpy(float)
    out = {"case": case, "scheme": scheme, "particles": int(X.shape[0]), "status": status, "message": message,
           "steps": int(steps), "resets": int(resets), "energy_error_max": float(np.nanmax(err)) if err.size else np.nan,
           "energy_error_end": float(err[-1]) if err.size else np.nan, "J_min": track["J_min"], "wall": wall, **extra}
    if case == "vibration-1e5":
        a = np.abs(np.asarray(track["a"]))
        body = job.body
        d0 = np.zeros_like(X)
        eps = 1e-9
        Kc = (body.elastic_force(d0 + eps * c) - body.elastic_force(d0 - eps * c)) / (2 * eps)
        cKc = float(np.sum(c * Kc))
        E0 = 0.5 * float(np.sum(m[:, None] * job.initial_velocity ** 2))
        out.update({"cb_amplitude_max": float(a.max()) if a.size else np.nan,
                    "cb_amplitude_end": float(a[-1]) if a.size else np.nan,
                    "cb_amplitude_first_tenth": float(a[: max(1, a.size // 10)].max()) if a.size else np.nan,
                    "cb_stiffness": cKc / cMc,
                    "cb_energy_max_rel": 0.5 * float(a.max()) ** 2 * cKc / E0 if a.size else np.nan})
    out["passes"] = bool(status == "completed" and np.isfinite(out["energy_error_max"])
                         and out["energy_error_max"] <= ENERGY_BOUND and out["J_min"] > 0)
    return out


# -- the FE reference on the Taylor cases ---------------------------------------------------------

def fe_meshes(quick: bool) -> dict:
    """The FE meshes of the spg spacing ``h`` of the mode: axisymmetric ``nr x nz`` with ``nr =
    round(R0 / h)`` and ``nz = round(L0 / h)``; the quarter-bar O-grid ``(nc, nring, nz)`` with
    ``nc + nring = nr`` elements along a symmetry plane (``nc = nr // 2``) and the core square
    of side ``nc / nr R0``, so that the radial element size along the planes is ``R0 / nr``."""
    from references.explicit_fe import CASE_A

    h = SPACING["quick" if quick else "full"]
    nr = max(1, int(round(CASE_A["R0"] / h)))
    nz = max(1, int(round(CASE_A["L0"] / h)))
    nc = max(1, nr // 2)
    return {"axi": (nr, nz), "hex": (nc, nr - nc, nz, nc / nr)}


def _fe_label(model: str, quick: bool) -> str:
    m = fe_meshes(quick)
    if model == "hex":
        nc, nring, nz, core = m["hex"]
        return f"hex {nc}x{nring}x{nz} (core {core:.3g} R0)"
    nr, nz = m["axi"]
    return f"{model} {nr}x{nz}"


def fe_model_of(model: str, quick: bool):
    """The FE model (``references.explicit_fe.Model``) of ``model`` ("axi", "hex",
    "axi-jitter") at the spg spacing of the mode; the case-A bar and material."""
    import skfem

    from references import explicit_fe as fe

    c = fe.CASE_A
    m = fe_meshes(quick)
    if model == "hex":
        nc, nring, nz, core = m["hex"]
        return fe.quarter_model(nc, nring, nz, R0=c["R0"], L0=c["L0"], material=c["material"], core=core)
    nr, nz = m["axi"]
    if model == "axi":
        return fe.axisymmetric_model(nr, nz, R0=c["R0"], L0=c["L0"], material=c["material"])
    if model != "axi-jitter":
        raise ValueError(f"unknown FE model {model!r}")
    mesh = fe.axisymmetric_mesh(nr, nz, c["R0"], c["L0"])
    p = mesh.p.copy()
    tol = 1e-9 * c["R0"]
    inner = ((p[0] > tol) & (p[0] < c["R0"] - tol) & (p[1] > 1e-9 * c["L0"]) & (p[1] < c["L0"] * (1 - 1e-9)))
    rng = np.random.default_rng(0)
    size = np.array([c["R0"] / nr, c["L0"] / nz])[:, None]
    p[:, inner] += JITTER * size * rng.uniform(-1.0, 1.0, (2, int(inner.sum())))
    return fe.fe_model("axisymmetric", skfem.MeshQuad(p, mesh.t), skfem.ElementQuad1(), c["material"],
                       c["R0"], c["L0"], 1.0)


def fe_simulate(case: str, model: str, quick: bool) -> dict:
    """One FE run of a Taylor case: where it stops (``references.explicit_fe.Run``), its
    histories of L_f and R_f (mm, every 10 steps up to the stop) and its energy balance."""
    import numba

    from references import explicit_fe as fe

    numba.set_num_threads(1)
    d = _scene("taylor_a")
    v0 = TAYLOR_FACTOR[case] * TAYLOR_V
    try:
        m = fe_model_of(model, quick)
    except ValueError as exc:  # a jittered mesh with an inverted element
        return {"fe": _fe_label(model, quick), "status": "not run", "stop_reason": str(exc)}
    t0 = time.perf_counter()
    run = fe.taylor_run(m, v0=v0, t_end=float(d["scene"]["end_time"]), label=_fe_label(model, quick))
    run.advance()
    res = run.result()
    h = res.history
    err = np.abs(np.asarray(h["err"]))
    over = np.flatnonzero(err > ENERGY_BOUND)
    return {"fe": _fe_label(model, quick), "nodes": res.nodes, "elements": res.elements,
            "energy_bound_time_us": float(h["t"][over[0]]) * 1e6 if over.size else np.nan,
            "status": res.status, "stop_time_us": res.stop_time * 1e6, "stop_step": res.stop_step,
            "stop_reason": res.stop_reason, "steps": res.steps, "energy_error_max": res.max_energy_error,
            "wall": time.perf_counter() - t0,
            "history": {"t_us": (np.asarray(h["t"]) * 1e6).tolist(), "L_f_mm": (np.asarray(h["L_f"]) * 1e3).tolist(),
                        "R_f_mm": (np.asarray(h["R_f"]) * 1e3).tolist(), "err": err.tolist()}}


def fe_result(case: str, model: str, quick: bool) -> dict:
    return cached(STUDY, {"study": STUDY, "fe_case": case, "fe_model": model, "quick": bool(quick)},
                  lambda: fe_simulate(case, model, quick), sources=("references",))


def fe_calls(quick: bool = False) -> list:
    return [(fe_result, (c, m, quick), {}) for c, models in FE_MODELS.items() for m in models]


def agreement(spg_row: dict, fe_row: dict) -> dict:
    """L_f and R_f (mm) of an spg run and an FE run at the last time both have a valid record
    (linear interpolation in each history) and their relative differences (spg - FE) / FE. An FE
    record is valid up to its stop and while its energy balance error is at most ENERGY_BOUND
    (the bound of a passing spg run): an FE run can go unstable some steps before it meets a
    stop condition."""
    s, f = spg_row.get("samples"), fe_row.get("history")
    if not s or not f or not s["t_us"] or not f["t_us"]:
        return {"t_common_us": np.nan}
    n = len(f["t_us"])
    over = np.flatnonzero(np.asarray(f["err"]) > ENERGY_BOUND)
    if over.size:
        n = int(over[0])  # the records before the first one above the bound
    if n == 0:
        return {"t_common_us": np.nan}
    f = {k: v[:n] for k, v in f.items()}
    tc = min(s["t_us"][-1], f["t_us"][-1])
    out = {"t_common_us": tc}
    for q in ("L_f", "R_f"):
        a = float(np.interp(tc, s["t_us"], s[f"{q}_mm"]))
        b = float(np.interp(tc, f["t_us"], f[f"{q}_mm"]))
        out.update({f"{q}_spg_mm": a, f"{q}_fe_mm": b, f"{q}_rel_diff": (a - b) / b})
    return out


def _short(msg: str) -> str:
    """The reason of a stopped spg run without its case name and step."""
    if "J = " in msg:
        k = msg.index("J = ")
        return msg[k:].split(" at t =")[0].split(" (step")[0]
    return msg.split(": ", 1)[-1][:120]


def side_by_side(df: pd.DataFrame, quick: bool, progress=print) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(where each run stops, agreement while both run) of the Taylor cases."""
    stops, agree = [], []
    for case, models in FE_MODELS.items():
        sub = df[df.case == case]
        for r in sub.itertuples():
            stops.append({"case": case, "run": f"spg {r.scheme}", "size": f"{r.particles} particles",
                          "status": r.status, "stop_time_us": getattr(r, "stop_time_us", np.nan),
                          "reason": "" if r.status == "completed" else _short(r.message),
                          "energy_error_max": r.energy_error_max})
        for model in models:
            f = fe_result(case, model, quick)
            progress(f"stability FE {case} {f['fe']}: {f['status']} {f.get('stop_reason', '')} "
                     f"(t = {f.get('stop_time_us', np.nan):.4g} us, {f.get('wall', np.nan):.1f} s)")
            stops.append({"case": case, "run": f"FE {f['fe']}", "size": f"{f.get('nodes', 0)} nodes",
                          "status": f["status"], "stop_time_us": f.get("stop_time_us", np.nan),
                          "reason": f.get("stop_reason", ""), "energy_error_max": f.get("energy_error_max", np.nan),
                          "energy_bound_time_us": f.get("energy_bound_time_us", np.nan)})
            for r in sub.to_dict("records"):
                agree.append({"case": case, "scheme": r["scheme"], "fe": f["fe"], **agreement(r, f)})
    return pd.DataFrame(stops), pd.DataFrame(agree)


def case_result(case: str, scheme: str, quick: bool) -> dict:
    return cached(STUDY, {"study": STUDY, "case": case, "scheme": scheme, "quick": bool(quick)},
                  lambda: run_case(case, scheme, quick))


def case_calls(quick: bool = False) -> list:
    """Every case as a call for verification.parallel."""
    return [(case_result, (c, s, quick), {}) for c in CASES for s in SCHEMES] + fe_calls(quick)


def table(quick: bool = False, progress=print) -> pd.DataFrame:
    rows = []
    for c in CASES:
        for s in SCHEMES:
            r = case_result(c, s, quick)
            progress(f"stability {c} {s}: {r['status']} steps {r['steps']} resets {r['resets']} "
                     f"energy error max {r['energy_error_max']:.3g} J_min {r['J_min']:.3g} ({r['wall']:.1f} s)")
            rows.append(r)
    return pd.DataFrame(rows)


def _summary(df: pd.DataFrame) -> str:
    out = []
    for scheme in SCHEMES:
        sub = df[df.scheme == scheme]
        bad = sub[~sub.passes]
        out.append(f"- {scheme}: {int(sub.passes.sum())} of {len(sub)} cases pass"
                   + (f"; failing: {', '.join(bad.case)}" if len(bad) else "") + ".")
    return "\n".join(out)


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    mode = "quick" if quick else "full"
    begin_study(STUDY, quick, f"Taylor spacing {SPACING[mode] * 1e3:g} mm; FE {_fe_label('axi', quick)}, "
                f"{_fe_label('hex', quick)}; vibration {VIBRATION_STEPS[mode]} steps")
    df = table(quick, progress)
    write_csv(df.drop(columns=["samples"], errors="ignore"), STUDY, f"{STUDY}.csv", index=False)
    stops, agree = side_by_side(df, quick, progress)
    write_csv(stops, STUDY, f"{STUDY}_fe_stops.csv", index=False)
    write_csv(agree, STUDY, f"{STUDY}_fe_agreement.csv", index=False)
    cols = ["case", "scheme", "particles", "status", "passes", "steps", "resets", "energy_error_max", "J_min", "wall"]
    vib = df[df.case == "vibration-1e5"]
    body = [
        "Hard cases of explicit dynamics (see `verification/stability.py`). A run passes when it reaches the end "
        f"time with finite values, J > 0 at every integration point in every step, and an energy balance error "
        f"<= {ENERGY_BOUND:g} at every output step. `default`: the library defaults of the shipped scenes (SCNI, "
        "co-rotational stabilization with beta = 1 and the elastic-plastic tangent modulus, resets where the "
        "scene has them); `beta0`: the same without stabilization (beta = 0); `spg`: the multiple-nodal-stress-"
        "point rule; `dni`: direct nodal integration, for contrast (it may fail; its failure is recorded, not "
        "hidden). A case that fails for the default is a failure of the method and is listed as such.",
        "## Results", markdown_table(df[cols], index=False, floatfmt=".3g"),
        _summary(df),
    ]
    body.append(
        "## Side by side with FE (Taylor cases)\n\n"
        "The same problems with the explicit FE reference of `references/explicit_fe.py` (independent of spg; "
        f"case-A bar and material, the case's velocity, rigid frictionless wall, end time 80 us): "
        f"`{_fe_label('axi', quick)}` the axisymmetric Q1 F-bar mesh with R0 / h elements radially (h = "
        f"{SPACING[mode] * 1e3:g} mm, the spg spacing, rounded), `{_fe_label('hex', quick)}` the hexahedral F-bar "
        "quarter bar of the same radial element size along the symmetry planes, `axi-jitter` the axisymmetric mesh "
        f"with its interior nodes moved by up to {JITTER:g} h per axis (seed 0; the jittered bar is also compared "
        "with the regular mesh, the same physical problem; a jittered hexahedral mesh is left out: the O-grid has "
        "almost no interior nodes at this size). The FE run stops at J <= 0 (or not finite) at a Gauss point, at a "
        "non-finite force or energy, or at a stable step below 1e-3 of its first (the flattening of an element); "
        "spg stops at J <= 0 at an integration point. Stop time: the FE state that failed; spg: its last completed "
        "step. `energy_bound_time_us`: the first FE record whose energy balance error exceeds "
        f"{ENERGY_BOUND:g} (an FE run can go unstable before it meets a stop condition).\n\n"
        "### Where each run stops\n\n"
        + markdown_table(stops, index=False, floatfmt=".4g")
        + "\n\n### Agreement while both run\n\n"
        "L_f (largest axial coordinate) and R_f (largest radius of the points of the reference impact face) of "
        "both at `t_common_us`, the last time both have a valid record (linear interpolation in each history; an "
        f"FE record is valid before its stop and before its energy balance error first exceeds {ENERGY_BOUND:g}), "
        "and the "
        "relative difference (spg - FE) / FE. The FE meshes are as coarse as the spg spacing: they are the FE "
        "of the same resolution, not a converged reference (reports/taylor has the converged case A).\n\n"
        + markdown_table(agree, index=False, floatfmt=".4g"))
    stopped = df[df.status != "completed"]
    if len(stopped):
        body.append("## Runs that stopped\n\n" + "\n".join(f"- {r.case} / {r.scheme}: {r.message}"
                                                         for r in stopped.itertuples()))
    if len(vib):
        body.append("## The soft pattern in a long free vibration\n\n"
                    "Pattern: the softest non-rigid mode of DNI on these particles (a checkerboard-like "
                    "pattern), given 1e-3 m/s. Modal amplitude a(t) (m), its stiffness c^T K c / c^T M c "
                    "(1/s^2; zero for a zero-energy mode) and its largest elastic energy relative to the "
                    "initial kinetic energy. On this free GMF square (D = 1.5) DNI has no zero-energy mode: "
                    "its softest non-rigid mode has a finite stiffness, so the pattern stays bounded for both "
                    "schemes; the zero-energy growth of DNI is that of the periodic setting (reports/modes).\n\n"
                    + markdown_table(vib[["scheme", "steps", "cb_amplitude_first_tenth", "cb_amplitude_max",
                                          "cb_amplitude_end", "cb_stiffness", "cb_energy_max_rel"]],
                                     index=False, floatfmt=".3g"))
    write_markdown(STUDY, "Stability of hard cases (explicit dynamics)", body)
    return df


if __name__ == "__main__":  # pragma: no cover
    from .common import Progress

    run(progress=Progress())
