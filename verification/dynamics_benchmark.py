"""Speed of the explicit engine: particle-steps per second per variant, and the internal-force
cost per node next to the hexahedral finite-element step of :mod:`references.explicit_fe`.

``python -m verification.dynamics_benchmark [--quick] [--threads 1]`` writes
``reports/dynamics_benchmark/`` (``--quick``: ``reports/quick/dynamics_benchmark/``, small sizes).

Step-loop variants: a jittered box of about ``n`` particles in 2D (plane strain) and 3D (hexahedral
particle sets; the default scheme also on a tetrahedral set), either a J2 material falling onto a rigid wall (so the return map and the contact
search run) or a free elastic body (the default scheme, nothing else built), timed over
``steps`` steps of :meth:`spg.explicit.job.Job.run` after one warm-up step (numba compilation cached).
Reported: set-up time (discretization and lumped mass), particle-steps per second of the step loop,
and the split of the step time into kinematics (F at all points), material (return map + first
Piola), force (stabilization + per-point loads + gather), contact (all kinematic conditions) and
the rest (energy book, checks, reset trigger). The stable step is estimated once with 10 power
iterations (its value does not change the cost of a step; ``t_dt_s`` is that estimate's time).

Internal-force cost per node (issue 7 target: at most 3x a hexahedral FE step with 8 Gauss
points): in one process, with the same numba thread count, the spg internal force
(:meth:`spg.explicit.body.Body.internal_force`: F at all points, Hencky update, stabilization, gather) of
the default scheme on a jittered hexahedral (and a tetrahedral) particle box, and the hexahedral FE internal force of
:mod:`references.explicit_fe` (trilinear hex8, 2x2x2 Gauss points, Hencky/J2 return map in the
elastic range, scatter) on the quarter-cylinder O-grid mesh with the closest node count, with
F-bar and without, and the optimized hex8 force of :mod:`references.hex8_fast` on the same mesh
(one fused parallel kernel, no allocation, Hencky elastic; the same forces as the F-bar-free
``explicit_fe`` force): the issue's yardstick. All at a small smooth deformation, best of 3
repetitions of ``reps`` calls.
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
FULL = dict(n=10_000, steps=20, large=[(3, "scni", "elastic", "elastic", 100_000, 10)], reps=5)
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


def write_report(table: pd.DataFrame, ratio: pd.DataFrame, threads: int) -> None:
    out = study_dir(STUDY)
    table.to_csv(out / "dynamics_benchmark.csv", index=False)
    if len(ratio):
        ratio.to_csv(out / "force_cost_ratio.csv", index=False)
    lines = [provenance(STUDY), "", "# Explicit dynamics: speed of the step loop and the internal-force cost per node", "",
             f"numba threads: {threads}; warm numba cache; one process (this machine: 2 cores shared with other work, "
             "so expect a spread of 10-20 % between runs). See the docstring of `verification/dynamics_benchmark.py` "
             "for what is timed.", "",
             "## Step loop (particle-steps per second)", "",
             "`material`: j2 = J2 plasticity falling at 50 m/s onto a rigid wall (return map and contact search "
             "run); elastic = free Hencky body, nothing else built. `stabilization` elastic = reading (b), "
             "co-rotational, with `modulus` tangent: the default scheme with scni; material = reading (a), the "
             "material at every stress point. `frac_*`: share of the step time.", "",
             table[["dim", "cell", "integration", "stabilization", "modulus", "material", "particles", "points", "nnz", "setup_s",
                    "t_dt_s", "steps", "step_ms", "particle_steps_per_s", "frac_kinematics", "frac_material",
                    "frac_force", "frac_contact", "frac_other"]].to_markdown(index=False, floatfmt=".3g"), "",
             "## Internal force per node: spg (default scheme) vs hexahedral FE (references/explicit_fe.py, references/hex8_fast.py)", "",
             "spg: `Body.internal_force` of a jittered hexahedral (`cell` hex) or tetrahedral (`tet`, 6 per grid cell) "
             "particle box (scni, GMF, dilation 1.5, deviatoric stabilization, reading `stabilization`: elastic = "
             "the default, reading (b) with the tangent modulus; material = reading (a); Hencky). `spg_streamed_nnz`: "
             "gradient entries the kinematics and the gather stream (the sub-cell rows; the nodal rows of scni are "
             "their weighted means, docs/method.md section 11). FE: the Taylor-bar reference's force kernel on its quarter-cylinder "
             "O-grid with the closest node count, trilinear hexahedra with 2x2x2 Gauss points, with F-bar (`fbar`) "
             "and without (`hex8`); `fast`: the optimized hex8 force of references/hex8_fast.py on the same mesh "
             "(one fused parallel numba kernel, no allocation; Hencky elastic, the same forces as `hex8`). "
             "`ratio_vs_*` = spg ns per node / FE ns per node (issue 7 target: <= 3 against the optimized "
             "8-Gauss-point hexahedron, `ratio_vs_fast`). `*_max_threads`: speed-up of each force and their "
             "ratio on `threads_max` numba threads, measured right after in the same process.", "",
             ratio.to_markdown(index=False, floatfmt=".3g") if len(ratio) else "(not measured yet)", ""]
    (out / "dynamics_benchmark.md").write_text("\n".join(lines) + "\n")


def run(quick: bool = False, threads: int = 1, progress=print, all_variants: bool = False):
    cfg = QUICK if quick else FULL
    variants = [v for v in VARIANTS if all_variants or v not in VARIANTS_3D_J2]
    levels = (f"variants at n = {cfg['n']} x {cfg['steps']} steps{'' if all_variants else ' (3D J2 variants skipped)'}"
              + "".join(f"; {d}D {i} {m} at n = {n} x {s} steps" for d, i, r, m, n, s in cfg["large"])
              + "; force-cost ratio on every 3D elastic case")
    begin_study(STUDY, quick, levels)
    rows = []
    cases = [(d, i, r, m, cfg["n"], cfg["steps"], None) for d, i, r, m in variants] + \
        [(*TET_VARIANT, cfg["n"], cfg["steps"], "tet")] + [(*c, None) for c in cfg["large"]]
    ratios = []
    for dim, integ, reading, mat, n, steps, cell in cases:
        r = run_variant(dim, integ, reading, mat, n, steps, threads, cfg["reps"] if (dim, mat) == (3, "elastic") else 0,
                        cell=cell)
        rows.append(r)
        progress(f"{dim}D {integ:5s} {reading:8s} {mat:7s} N={r['particles']:6d} P={r['points']:7d} setup "
                 f"{r['setup_s']:6.1f} s  {r['step_ms']:8.1f} ms/step  {r['particle_steps_per_s']:9.0f} particle-steps/s  "
                 f"kin {r['frac_kinematics']:.0%} mat {r['frac_material']:.0%} force {r['frac_force']:.0%} "
                 f"contact {r['frac_contact']:.0%} other {r['frac_other']:.0%}")
        if "ratio" not in r:
            continue
        r = r.pop("ratio")
        ratios.append(r)
        progress(f"force cost N={r['particles']}: spg {r['spg_ns_per_node']:.0f} ns/node, FE F-bar "
                 f"{r['fe_fbar_ns_per_node']:.0f} ns/node ({r['fe_nodes']} nodes), hex8 {r['fe_hex8_ns_per_node']:.0f}, "
                 f"fast hex8 {r['fe_fast_ns_per_node']:.0f}: ratio {r['ratio_vs_fbar']:.2f} / {r['ratio_vs_hex8']:.2f} / "
                 f"{r['ratio_vs_fast']:.2f}")
        write_report(pd.DataFrame(rows), pd.DataFrame(ratios), threads)  # after every case: partial results survive
    table, ratio = pd.DataFrame(rows), pd.DataFrame(ratios)
    write_report(table, ratio, threads)
    return table, ratio


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, written to reports/quick/")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--all", action="store_true", help="also the 3D J2 variants of the step loop")
    args = ap.parse_args(argv)
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    set_command(command_line(argv, module="verification.dynamics_benchmark"))
    return run(args.quick, args.threads, progress=lambda m: print(m, flush=True), all_variants=args.all)


if __name__ == "__main__":
    main()
