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

* ``taylor-1.5x`` / ``taylor-2x``: the Taylor bar of ``verification/scenes/taylor_a.toml``
  (case A, quarter model, J2, rigid frictionless wall) at 1.5 and 2 times the case-A velocity
  (227 m/s); resets are allowed and counted;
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
CASES = ("taylor-1.5x", "taylor-2x", "taylor-jitter0.45", "bar-nu0.499", "vibration-1e5", "thin-bending")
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
        if case == "taylor-1.5x":
            d["initial"]["velocity"] = [0.0, 0.0, -1.5 * TAYLOR_V]
        elif case == "taylor-2x":
            d["initial"]["velocity"] = [0.0, 0.0, -2.0 * TAYLOR_V]
        else:
            d["geometry"]["jitter"] = 0.45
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


def case_result(case: str, scheme: str, quick: bool) -> dict:
    return cached(STUDY, {"study": STUDY, "case": case, "scheme": scheme, "quick": bool(quick)},
                  lambda: run_case(case, scheme, quick))


def case_calls(quick: bool = False) -> list:
    """Every case as a call for verification.parallel."""
    return [(case_result, (c, s, quick), {}) for c in CASES for s in SCHEMES]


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
    begin_study(STUDY, quick, f"Taylor spacing {SPACING[mode] * 1e3:g} mm; vibration {VIBRATION_STEPS[mode]} steps")
    df = table(quick, progress)
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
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
