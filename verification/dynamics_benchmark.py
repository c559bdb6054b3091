"""Speed of the explicit engine against an optimized explicit hex8, with bandwidth floors and
thread scaling (issue 17), and the step loop per variant.

``python -m verification.dynamics_benchmark [--quick] [--threads 1] [--all]`` writes
``reports/dynamics_benchmark/`` (``--quick``: ``reports/quick/dynamics_benchmark/``, small sizes).
Run it with the machine to itself: every number is a wall time.

Sections, in the order they run (each written to the page as soon as it is measured):

1. memory bandwidth: a streaming copy on 1 and on all of numba's threads
   (:func:`verification.bandwidth.stream_bandwidth`);
2. internal force per node (:func:`force_comparison`): spg's default scheme with J2 (elastic
   range) on jittered hexahedral and tetrahedral particle boxes of about 1e4 particles against
   the optimized J2 + F-bar hex8 of :mod:`references.hex8_fast` (and its elastic twin) on the
   quarter-cylinder O-grid with the closest node count, alternated in one process, on 1 and 2
   threads, each beside its bandwidth floor (bytes read and written once / the bandwidth);
3. the whole run of the shipped Taylor scene (resets amortized) per particle-step on 1 and 2
   threads, and its build time (:func:`taylor_step`);
4. the 3D body build against statics from the same cloud to its integration points
   (:func:`build_times`, 1e4 and 1e5 particles);
5. the step loop per variant (2D/3D, scheme, stabilization reading, J2 falling onto a wall or a
   free elastic body; :func:`run_variant`) with the split of the step into kinematics, material,
   force, contact and the rest, and the earlier force-cost ratio against the Taylor reference's
   own FE force (:func:`force_cost_ratio`).

Step-loop details: set-up time (discretization and lumped mass), particle-steps per second over
``steps`` steps of :meth:`spg.explicit.job.Job.run` after one warm-up step (numba compilation
cached); the stable step is estimated once with 10 power iterations (``t_dt_s``).
"""
from __future__ import annotations

import argparse
import functools
import os
import time

import numpy as np
import pandas as pd

import spg
from spg.explicit.body import Body
from spg.explicit.conditions import RigidWall
from spg.explicit.job import Job

from .common import begin_study, command_line, provenance, set_command, study_dir

STUDY = "dynamics_benchmark"

#: (dim, integration, stabilization reading, material) of the step-loop table
VARIANTS = [
    (2, "scni", "material", "j2"), (2, "scni", "elastic", "j2"), (2, "spg", "elastic", "j2"),
    (2, "dni", "elastic", "j2"), (3, "scni", "material", "j2"), (3, "scni", "elastic", "j2"),
    (3, "spg", "elastic", "j2"), (3, "dni", "elastic", "j2"), (3, "scni", "elastic", "elastic"),
    (3, "scni", "material", "elastic"),
]
#: 3D J2 variants of the step loop: only with ``--all`` (each costs minutes of set-up on a busy machine)
VARIANTS_3D_J2 = [v for v in VARIANTS if v[0] == 3 and v[3] == "j2"]
#: the 3D elastic cases also carry the force-cost ratio against the FE reference
FULL = dict(n=10_000, steps=20, large=[], reps=5)
QUICK = dict(n=2_000, steps=10, large=[], reps=3)
#: the default scheme on a tetrahedral particle set (6 tetrahedra per grid cell), with the force-cost ratio
TET_VARIANT = (3, "scni", "elastic", "elastic")


def _box(dim: int, n: int, cell: str | None = None):
    k = int(round(n ** (1.0 / dim)))
    return spg.ParticleCloud.grid([0.0] * dim, [1.0] * dim, (k - 1,) * dim, jitter=0.2, seed=1,
                                  cell=cell or ("quad" if dim == 2 else "hex"))


def run_variant(dim: int, integration: str, reading: str, material: str = "j2", n: int = 10_000, steps: int = 50,
                threads: int = 1, reps: int = 0, cell: str | None = None) -> dict:
    """Time one variant of the step loop; returns a dict of the figures (times in s). With
    ``reps`` > 0 (3D elastic cases) also the internal-force cost ratio against the FE reference
    on the same body (:func:`force_cost_ratio`), under ``ratio``."""
    import spg.explicit.job as sj

    cloud = _box(dim, n, cell)
    t0 = time.perf_counter()
    if material == "j2":
        mat = spg.J2Plasticity(200e9, 0.3, 300e6, 1e9)
        body = Body(cloud, mat, 8000.0, spg.Options(integration=integration), effects={"plasticity"},
                    stabilization_stress=reading)
    else:
        mat = spg.LinearElastic(200e9, 0.3, plane="strain" if dim == 2 else None)
        body = Body(cloud, mat, 8000.0, spg.Options(integration=integration), stabilization_stress=reading)
    setup = time.perf_counter() - t0
    v0 = np.zeros((cloud.n, dim))
    conds = []
    if material == "j2":
        normal = np.zeros(dim)
        normal[-1] = 1.0
        v0[:, -1] = -50.0
        conds = [RigidWall(np.zeros(dim), normal)]
    else:
        v0[:] = 2.0 * np.sin(np.pi * cloud.X)
    job = Job(body, v0, end_time=1.0, conditions=conds, output_every=1e30, dt_every=0, threads=threads,
              energy_limit=1.0)
    orig = sj.stable_step
    sj.stable_step = functools.partial(orig, iterations=10, min_iterations=3)
    try:
        t1 = time.perf_counter()
        job.start()
        t_dt = time.perf_counter() - t1
    finally:
        sj.stable_step = orig
    job.end_time = job.dt * 0.999
    job.run(progress=False)  # warm-up step
    for key in body.timings:
        body.timings[key] = 0.0
    job.end_time = job.dt * (steps + 1) * 0.999
    t1 = time.perf_counter()
    job.run(progress=False)
    wall = time.perf_counter() - t1
    tm = body.timings
    split = {k: tm.get(k, 0.0) / wall for k in ("kinematics", "material", "force", "contact")}
    split["other"] = 1.0 - sum(split.values())
    out = dict(dim=dim, cell=cloud.cell_type, integration=integration, stabilization=reading,
               modulus=body.stabilization_modulus if reading == "elastic" else "-", material=material,
               particles=cloud.n,
               points=body.points.n_points, nnz=int(body.points.indices.shape[0]), setup_s=setup, t_dt_s=t_dt,
               steps=steps, step_ms=1e3 * wall / steps, particle_steps_per_s=cloud.n * steps / wall,
               **{f"frac_{k}": v for k, v in split.items()})
    if reps:
        out["ratio"] = force_cost_ratio(body, setup, reps, threads)
    return out


def _best(fn, reps: int) -> float:
    fn()  # warm-up (compilation, first-touch)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def force_cost_ratio(body, setup: float, reps: int = 5, threads: int = 1) -> dict:
    """Internal-force time per node of an spg body (3D, elastic) and of the hex8 FE references
    (8 Gauss points: ``explicit_fe`` with and without F-bar, and the optimized
    :class:`references.hex8_fast.Hex8Force`) with the closest node count, measured side by side
    in this process."""
    import numba

    from references import explicit_fe as fe
    from references.hex8_fast import Hex8Force

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    cloud = body.cloud
    for key in body.timings:
        body.timings[key] = 0.0
    X = cloud.X
    d = 1e-4 * np.sin(np.pi * X) * np.cos(2.0 * X[:, ::-1])  # small smooth deformation (elastic)
    t_spg = _best(lambda: body.internal_force(d, 1e-7), reps)
    tm = {k: body.timings[k] for k in ("kinematics", "material", "force")}
    tot = sum(tm.values())
    model = fe.quarter_model(*fe.quarter_dims_for_nodes(cloud.n))
    xfe = model.X + 1e-4 * model.R0 * np.sin(model.X / model.R0)
    out = dict(cell=cloud.cell_type, stabilization=body.stabilization_stress, particles=cloud.n,
               spg_points=body.points.n_points, spg_nnz=int(body.points.indices.shape[0]),
               spg_streamed_nnz=body.streamed_entries,
               spg_setup_s=setup, spg_force_s=t_spg, spg_ns_per_node=1e9 * t_spg / cloud.n,
               spg_frac_kinematics=tm["kinematics"] / tot, spg_frac_material=tm["material"] / tot,
               spg_frac_force=tm["force"] / tot, fe_nodes=model.nodes, fe_elements=model.elements)
    for fbar in (True, False):
        forces = fe.Forces(model, fbar=fbar)

        def step(forces=forces):
            forces.step(xfe)

        t_fe = _best(step, reps)
        tag = "fbar" if fbar else "hex8"
        out[f"fe_{tag}_force_s"] = t_fe
        out[f"fe_{tag}_ns_per_node"] = 1e9 * t_fe / model.nodes
        out[f"ratio_vs_{tag}"] = out["spg_ns_per_node"] / out[f"fe_{tag}_ns_per_node"]
    fast = Hex8Force.from_model(model)
    t_fast = _best(lambda: fast(xfe), reps)
    out["fe_fast_force_s"] = t_fast
    out["fe_fast_ns_per_node"] = 1e9 * t_fast / model.nodes
    out["ratio_vs_fast"] = out["spg_ns_per_node"] / out["fe_fast_ns_per_node"]
    # thread scaling: the same two forces on every thread numba has (2 here), alternated
    nt = numba.config.NUMBA_NUM_THREADS
    if nt > 1 and threads == 1:
        numba.set_num_threads(nt)
        try:
            t_s = _best(lambda: body.internal_force(d, 1e-7), reps)
            t_f = _best(lambda: fast(xfe), reps)
        finally:
            numba.set_num_threads(1)
        out["threads_max"] = nt
        out["spg_speedup_max_threads"] = t_spg / t_s
        out["fast_speedup_max_threads"] = t_fast / t_f
        out["ratio_vs_fast_max_threads"] = (t_s / cloud.n) / (t_f / model.nodes)
    return out


# -- issue 17: force per node against the optimized hex8 with the same material, floors, threads -----

#: particle sets of the force comparison (cell, particles), hexahedral and tetrahedral
FORCE_SETS = {"full": (("hex", 10_000), ("tet", 10_000)), "quick": (("hex", 2_000),)}
#: Taylor-scene levels (mm) of the whole-step measurement, full run of the shipped scene
TAYLOR_STEP = {"full": (0.53,), "quick": (0.8,)}
#: particle counts of the body-build measurement (3D hexahedral boxes)
BUILD_SIZES = {"full": (10_000, 100_000), "quick": (2_000,)}
#: J2 material of the comparisons (elastic range at the small deformation used)
J2 = dict(E=200e9, nu=0.3, yield_stress=300e6, hardening=1e9, density=8000.0)


def _timed(fn, reps: int, threads: int) -> float:
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    try:
        return _best(fn, reps)
    finally:
        numba.set_num_threads(old)


def force_comparison(cell: str, n: int, reps: int, bandwidth: dict, thread_counts=(1, 2)) -> dict:
    """Internal force per node of the default spg scheme (J2 material, elastic range) on a jittered
    ``cell`` particle box and of the optimized hex8 forces of :mod:`references.hex8_fast` (J2 with
    F-bar: :class:`~references.hex8_fast.Hex8J2FbarForce`; Hencky elastic:
    :class:`~references.hex8_fast.Hex8Force`) on the quarter-cylinder O-grid with the closest
    node count, alternated in this process, on every thread count; with each force's bandwidth
    floor (:mod:`verification.bandwidth`)."""
    from references import explicit_fe as fe
    from references.hex8_fast import Hex8Force, Hex8J2FbarForce

    from .bandwidth import hex8_force_bytes, spg_force_bytes

    cloud = _box(3, n, cell)
    mat = spg.J2Plasticity(J2["E"], J2["nu"], J2["yield_stress"], J2["hardening"])
    t0 = time.perf_counter()
    body = Body(cloud, mat, J2["density"], spg.Options(), effects={"plasticity"})
    setup = time.perf_counter() - t0
    d = 1e-4 * np.sin(np.pi * cloud.X) * np.cos(2.0 * cloud.X[:, ::-1])
    fmat = fe.Material(rho=J2["density"], E=J2["E"], nu=J2["nu"], A=J2["yield_stress"], B=J2["hardening"], n=1.0)
    model = fe.quarter_model(*fe.quarter_dims_for_nodes(cloud.n), material=fmat)
    xfe = model.X + 1e-4 * model.R0 * np.sin(model.X / model.R0)
    j2f = Hex8J2FbarForce.from_model(model)
    ela = Hex8Force.from_model(model)
    b_spg, b_j2, b_el = spg_force_bytes(body), hex8_force_bytes(j2f), hex8_force_bytes(ela)
    out = dict(cell=cloud.cell_type, particles=cloud.n, points=body.points.n_points,
               streamed_entries=body.streamed_entries, spg_setup_s=setup, fe_nodes=model.nodes,
               fe_elements=model.elements, spg_bytes_per_node=b_spg / cloud.n, j2fbar_bytes_per_node=b_j2 / model.nodes,
               hex8_bytes_per_node=b_el / model.nodes)
    for th in thread_counts:
        bw = bandwidth[th]
        t_s = _timed(lambda: body.internal_force(d, 1e-7), reps, th)
        t_j = _timed(lambda: j2f(xfe), reps, th)
        t_e = _timed(lambda: ela(xfe), reps, th)
        out[f"spg_us_per_node_{th}t"] = 1e6 * t_s / cloud.n
        out[f"j2fbar_us_per_node_{th}t"] = 1e6 * t_j / model.nodes
        out[f"hex8_us_per_node_{th}t"] = 1e6 * t_e / model.nodes
        out[f"ratio_vs_j2fbar_{th}t"] = out[f"spg_us_per_node_{th}t"] / out[f"j2fbar_us_per_node_{th}t"]
        out[f"spg_floor_us_{th}t"] = 1e6 * b_spg / bw / cloud.n
        out[f"j2fbar_floor_us_{th}t"] = 1e6 * b_j2 / bw / model.nodes
        out[f"spg_time_over_floor_{th}t"] = t_s / (b_spg / bw)
        out[f"j2fbar_time_over_floor_{th}t"] = t_j / (b_j2 / bw)
    if len(thread_counts) > 1:
        a, b = thread_counts[0], thread_counts[-1]
        out["spg_speedup"] = out[f"spg_us_per_node_{a}t"] / out[f"spg_us_per_node_{b}t"]
        out["j2fbar_speedup"] = out[f"j2fbar_us_per_node_{a}t"] / out[f"j2fbar_us_per_node_{b}t"]
    return out


def taylor_step(spacing_mm: float, threads: int) -> dict:
    """The whole run of the shipped Taylor scene (``verification/scenes/taylor_a.toml``: 3D quarter
    bar, J2, wall, two symmetry planes, resets) at ``spacing_mm`` on ``threads`` threads: build time
    (everything before the first step) and run time per particle-step (resets amortized)."""
    import tomllib

    from .taylor import SCENE

    with open(SCENE, "rb") as fh:
        d = tomllib.load(fh)
    d["geometry"]["spacing"] = float(spacing_mm) * 1e-3
    d.get("output", {}).pop("dir", None)
    d.setdefault("control", {})["threads"] = int(threads)
    t0 = time.perf_counter()
    job = spg.Scene.from_dict(d).build()
    job.start()
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = job.run(progress=False)
    wall = time.perf_counter() - t1
    n = job.body.n_particles
    return dict(spacing_mm=spacing_mm, threads=threads, particles=n, steps=res.steps, resets=res.resets,
                build_s=build, run_s=wall, us_per_particle_step=1e6 * wall / (n * res.steps),
                total_s=build + wall)


def build_times(n: int, threads: int) -> dict:
    """3D hexahedral particle box of about ``n`` particles: the explicit body build (J2, default
    options; everything before the first step but the stable step) against statics from the same
    cloud to its integration points (:class:`spg.integration.discretization.Discretization`:
    neighbours, shape functions, smoothing), on ``threads`` threads."""
    import numba

    from spg.integration.discretization import Discretization

    cloud = _box(3, n)
    mat = spg.J2Plasticity(J2["E"], J2["nu"], J2["yield_stress"], J2["hardening"])
    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    try:
        t0 = time.perf_counter()
        Discretization(cloud, spg.Options()).points  # lazy: the points are built on first access
        t_st = time.perf_counter() - t0
        t0 = time.perf_counter()
        Body(cloud, mat, J2["density"], spg.Options(), effects={"plasticity"})
        t_body = time.perf_counter() - t0
    finally:
        numba.set_num_threads(old)
    return dict(particles=cloud.n, threads=threads, statics_points_s=t_st, body_build_s=t_body,
                ratio=t_body / t_st)


def write_report(table: pd.DataFrame, ratio: pd.DataFrame, threads: int, extra: dict | None = None) -> None:
    out = study_dir(STUDY)
    extra = extra or {}
    table.to_csv(out / "dynamics_benchmark.csv", index=False)
    if len(ratio):
        ratio.to_csv(out / "force_cost_ratio.csv", index=False)
    for name, df in extra.items():
        if len(df):
            df.to_csv(out / f"{name}.csv", index=False)
    nt = _thread_counts()
    lines = [provenance(STUDY), "", "# Explicit dynamics: speed of the engine against an optimized explicit hex8", "",
             f"One process, warm numba cache, thread counts {', '.join(map(str, nt))} (this machine: "
             f"{os.cpu_count()} cores). Every comparison alternates spg and the FE reference in the same process "
             "(best of 3 repetitions). See the docstring of `verification/dynamics_benchmark.py` for what is timed "
             "and `verification/bandwidth.py` for the floors.", ""]
    if "bandwidth" in extra and len(extra["bandwidth"]):
        lines += ["## Memory bandwidth (streaming copy, measured in this run)", "",
                  extra["bandwidth"].to_markdown(index=False, floatfmt=".3g"), ""]
    if "force" in extra and len(extra["force"]):
        f = extra["force"]
        lines += ["## Internal force per node: spg against the optimized hex8 with the same material", "",
                  "spg: `Body.internal_force` of the default scheme (`spg.Options()`) with J2 (E 200 GPa, nu 0.3, "
                  "sigma_y 300 MPa, H 1 GPa; elastic range at the small smooth deformation used) on a jittered "
                  "hexahedral (`hex`) or tetrahedral (`tet`, 6 per grid cell) particle box. FE: "
                  "`references.hex8_fast.Hex8J2FbarForce` (trilinear hexahedra, 2x2x2 Gauss points, the same J2 "
                  "Hencky return map, F-bar; one fused parallel kernel, no allocation) and the elastic "
                  "`Hex8Force` on the quarter-cylinder O-grid with the closest node count. `*_floor_us`: the bytes "
                  "the force must read and write once divided by the streaming bandwidth of the same thread "
                  "count (`*_bytes_per_node`); `*_time_over_floor`: measured time / floor. Issue 17 targets: "
                  "spg at most 1.5x `j2fbar` on hexahedral particles, at most 3x on tetrahedral ones.", "",
                  f.to_markdown(index=False, floatfmt=".3g"), ""]
    if "taylor_step" in extra and len(extra["taylor_step"]):
        lines += ["## Whole step of the Taylor scene", "",
                  "The shipped scene `verification/scenes/taylor_a.toml` (3D quarter bar, J2, rigid wall, two "
                  "symmetry planes, reference resets) run to its end time (80 us) on each thread count: "
                  "`build_s` everything before the first step (particles, body, mass, stable step), `run_s` the "
                  "steps with their resets. Issue 17 targets: at most 2 us per particle-step on one thread, at "
                  "least 1.8x faster on two.", "",
                  extra["taylor_step"].to_markdown(index=False, floatfmt=".3g"), ""]
    if "build" in extra and len(extra["build"]):
        lines += ["## Body build against statics to its integration points (same cloud)", "",
                  "Jittered hexahedral particle box; `statics_points_s`: `Discretization(cloud, Options())` "
                  "(neighbours, shape functions, smoothed integration points); `body_build_s`: the explicit "
                  "`Body` (the same discretization plus the force gather, the particle values and the lumped "
                  "mass). Issue 17 target: ratio at most 1.5.", "",
                  extra["build"].to_markdown(index=False, floatfmt=".3g"), ""]
    lines += ["## Step loop (particle-steps per second)", "",
              f"numba threads: {threads}. `material`: j2 = J2 plasticity falling at 50 m/s onto a rigid wall (return "
              "map and contact search run); elastic = free Hencky body, nothing else built. `stabilization` "
              "elastic = reading (b), co-rotational, with `modulus` tangent: the default; material = reading (a), "
              "the material at every stress point. `frac_*`: share of the step time.", "",
              table[["dim", "cell", "integration", "stabilization", "modulus", "material", "particles", "points", "nnz",
                     "setup_s", "t_dt_s", "steps", "step_ms", "particle_steps_per_s", "frac_kinematics", "frac_material",
                     "frac_force", "frac_contact", "frac_other"]].to_markdown(index=False, floatfmt=".3g")
              if len(table) else "(not measured)", "",
              "## Internal force per node against the Taylor reference's own FE force (references/explicit_fe.py)", "",
              "As in the earlier benchmark (issue 7): the elastic default scheme against the force kernel of the "
              "explicit FE reference with F-bar (`fbar`) and without (`hex8`) and the elastic optimized hex8 "
              "(`fast`); `*_max_threads`: the same on every numba thread.", "",
              ratio.to_markdown(index=False, floatfmt=".3g") if len(ratio) else "(not measured)", ""]
    (out / "dynamics_benchmark.md").write_text("\n".join(lines) + "\n")


def _thread_counts() -> tuple:
    import numba

    nt = int(numba.config.NUMBA_NUM_THREADS)
    return (1, nt) if nt > 1 else (1,)


SECTIONS = ("bandwidth", "force", "taylor_step", "build", "variants")


def run(quick: bool = False, threads: int = 1, progress=print, all_variants: bool = False, only=None):
    """All sections, or with ``only`` those named (the others are read back from the CSV files
    an earlier run of this mode wrote, and the page says which sections were rerun)."""
    if only:
        return _rerun(quick, threads, progress, all_variants, tuple(only))
    mode = "quick" if quick else "full"
    cfg = QUICK if quick else FULL
    variants = [v for v in VARIANTS if all_variants or v not in VARIANTS_3D_J2]
    nt = _thread_counts()
    levels = (f"bandwidth and force comparison on {', '.join(f'{c} {n}' for c, n in FORCE_SETS[mode])} particles "
              f"at {', '.join(map(str, nt))} threads; Taylor scene at {', '.join(f'{h:g}' for h in TAYLOR_STEP[mode])} mm; "
              f"body build at {', '.join(map(str, BUILD_SIZES[mode]))} particles; step-loop variants at n = {cfg['n']} x "
              f"{cfg['steps']} steps{'' if all_variants else ' (3D J2 variants skipped)'}"
              + "".join(f"; {d}D {i} {m} at n = {n} x {s} steps" for d, i, r, m, n, s in cfg["large"]))
    begin_study(STUDY, quick, levels)
    from .bandwidth import stream_bandwidth

    extra = {}
    bw = {th: stream_bandwidth(th) for th in nt}
    extra["bandwidth"] = pd.DataFrame([dict(threads=th, GB_per_s=bw[th] / 1e9) for th in nt])
    progress("bandwidth: " + ", ".join(f"{th} threads {bw[th] / 1e9:.1f} GB/s" for th in nt))
    rows_f = []
    for cell, n in FORCE_SETS[mode]:
        r = force_comparison(cell, n, cfg["reps"], bw, nt)
        rows_f.append(r)
        progress(f"force {cell} N={r['particles']}: " + ", ".join(
            f"{th}t spg {r[f'spg_us_per_node_{th}t']:.2f} us/node vs J2 F-bar hex8 {r[f'j2fbar_us_per_node_{th}t']:.2f} "
            f"(ratio {r[f'ratio_vs_j2fbar_{th}t']:.2f})" for th in nt))
        extra["force"] = pd.DataFrame(rows_f)
        write_report(pd.DataFrame(), pd.DataFrame(), threads, extra)
    rows_t = []
    for h in TAYLOR_STEP[mode]:
        for th in nt:
            r = taylor_step(h, th)
            rows_t.append(r)
            progress(f"taylor {h} mm {th} threads: {r['us_per_particle_step']:.2f} us/particle-step, build "
                     f"{r['build_s']:.1f} s, run {r['run_s']:.1f} s")
            extra["taylor_step"] = pd.DataFrame(rows_t)
            write_report(pd.DataFrame(), pd.DataFrame(), threads, extra)
    _build_section(mode, nt, progress, extra, lambda: write_report(pd.DataFrame(), pd.DataFrame(), threads, extra))
    rows = []
    cases = [(d, i, r, m, cfg["n"], cfg["steps"], None) for d, i, r, m in variants] + \
        [(*TET_VARIANT, cfg["n"], cfg["steps"], "tet")] + [(*c, None) for c in cfg["large"]]
    ratios = []
    for dim, integ, reading, mat, n, steps, cell in cases:
        r = run_variant(dim, integ, reading, mat, n, steps, threads, cfg["reps"] if (dim, mat) == (3, "elastic") else 0,
                        cell=cell)
        rows.append(r)
        progress(f"{dim}D {integ:5s} {reading:8s} {mat:7s} N={r['particles']:6d} P={r['points']:7d} setup "
                 f"{r['setup_s']:6.1f} s  {r['step_ms']:8.1f} ms/step  {r['particle_steps_per_s']:9.0f} particle-steps/s")
        if "ratio" in r:
            ratios.append(r.pop("ratio"))
        write_report(pd.DataFrame(rows), pd.DataFrame(ratios), threads, extra)  # partial results survive
    table, ratio = pd.DataFrame(rows), pd.DataFrame(ratios)
    write_report(table, ratio, threads, extra)
    return table, ratio


def _build_section(mode, nt, progress, extra, save=None):
    """The body-build rows into ``extra["build"]`` (``save()`` after each, so partial results survive)."""
    rows = []
    for n in BUILD_SIZES[mode]:
        r = build_times(n, nt[-1])
        rows.append(r)
        progress(f"build N={r['particles']}: statics to points {r['statics_points_s']:.1f} s, body "
                 f"{r['body_build_s']:.1f} s (ratio {r['ratio']:.2f})")
        extra["build"] = pd.DataFrame(rows)
        if save is not None:
            save()


def _rerun(quick, threads, progress, all_variants, only):
    from .bandwidth import stream_bandwidth

    mode = "quick" if quick else "full"
    begin_study(STUDY, quick, f"sections {', '.join(only)} rerun; the others read back from the earlier run's CSV files")
    out = study_dir(STUDY)
    extra = {name: pd.read_csv(out / f"{name}.csv") for name in ("bandwidth", "force", "taylor_step", "build")
             if (out / f"{name}.csv").exists()}
    table = pd.read_csv(out / "dynamics_benchmark.csv") if (out / "dynamics_benchmark.csv").exists() else pd.DataFrame()
    ratio = pd.read_csv(out / "force_cost_ratio.csv") if (out / "force_cost_ratio.csv").exists() else pd.DataFrame()
    nt = _thread_counts()
    if "build" in only:
        _build_section(mode, nt, progress, extra)
    if "bandwidth" in only:
        extra["bandwidth"] = pd.DataFrame([dict(threads=th, GB_per_s=stream_bandwidth(th) / 1e9) for th in nt])
    unknown = set(only) - {"build", "bandwidth"}
    if unknown:
        raise SystemExit(f"--only reruns the sections build and bandwidth; run the whole benchmark for {sorted(unknown)}")
    write_report(table, ratio, threads, extra)
    return table, ratio


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, written to reports/quick/")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--all", action="store_true", help="also the 3D J2 variants of the step loop")
    ap.add_argument("--only", action="append", choices=("build", "bandwidth"),
                    help="rerun only this section (repeatable); the others are read back from the earlier run")
    args = ap.parse_args(argv)
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    set_command(command_line(argv, module="verification.dynamics_benchmark"))
    return run(args.quick, args.threads, progress=lambda m: print(m, flush=True), all_variants=args.all,
               only=args.only)


if __name__ == "__main__":
    main()
