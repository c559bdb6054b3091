"""Speed of the explicit engine: particle-steps per second per variant.

``python -m verification.dynamics_benchmark [--n 10000] [--steps 50]`` builds a jittered box
of about ``n`` particles in 2D (plane strain) and 3D, a J2 material (so the return map runs),
a rigid wall under the body (so the contact search runs) and an initial velocity towards it,
and times ``steps`` steps per variant after one warm-up step (numba compilation is cached).
Reported: set-up time (discretization), particle-steps per second of the step loop, and the
split of the step time into kinematics (F at all points), material (return map + first
Piola), force (stabilization + per-point loads + gather) and contact (all kinematic
conditions), plus the rest (energy book, checks, reset trigger).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import spg
from spg.body import Body
from spg.contact import RigidWall
from spg.job import Job

VARIANTS = [
    (2, "scni", "material"), (2, "scni", "elastic"), (2, "spg", "elastic"), (2, "dni", "elastic"),
    (3, "scni", "elastic"), (3, "spg", "elastic"), (3, "dni", "elastic"),
]


def run_variant(dim: int, integration: str, reading: str, n: int = 10_000, steps: int = 50, threads: int = 1) -> dict:
    """Time one variant; returns a dict of the figures (times in s)."""
    k = int(round(n ** (1.0 / dim)))
    shape = (k - 1,) * dim
    cloud = spg.ParticleCloud.grid([0.0] * dim, [1.0] * dim, shape, jitter=0.2, seed=1,
                                   cell="quad" if dim == 2 else "hex")
    mat = spg.J2Plasticity(200e9, 0.3, 300e6, 1e9)
    t0 = time.perf_counter()
    body = Body(cloud, mat, 8000.0, spg.Options(integration=integration), effects={"plasticity"},
                stabilization_stress=reading)
    _ = body.points
    setup = time.perf_counter() - t0
    normal = np.zeros(dim)
    normal[-1] = 1.0
    v0 = np.zeros((cloud.n, dim))
    v0[:, -1] = -50.0
    job = Job(body, v0, end_time=1.0, conditions=[RigidWall(np.zeros(dim), normal)], output_every=1e30,
              dt_every=0, threads=threads, energy_limit=1.0)
    job._start()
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
    return dict(dim=dim, integration=integration, stabilization=reading, particles=cloud.n,
                points=body.points.n_points, setup_s=setup, steps=steps, step_ms=1e3 * wall / steps,
                particle_steps_per_s=cloud.n * steps / wall, **{f"frac_{k}": v for k, v in split.items()})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    rows = []
    for dim, integ, reading in VARIANTS:
        r = run_variant(dim, integ, reading, args.n, args.steps, args.threads)
        rows.append(r)
        print(f"{dim}D {integ:5s} {reading:8s} N={r['particles']:6d} P={r['points']:7d} setup {r['setup_s']:6.1f} s  "
              f"{r['step_ms']:7.1f} ms/step  {r['particle_steps_per_s']:9.0f} particle-steps/s  "
              f"kin {r['frac_kinematics']:.0%} mat {r['frac_material']:.0%} force {r['frac_force']:.0%} "
              f"contact {r['frac_contact']:.0%} other {r['frac_other']:.0%}", flush=True)
    return rows


if __name__ == "__main__":
    main()
