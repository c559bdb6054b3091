"""Inhomogeneous large-strain flows: the axis-aligned kernel against the adaptive kernel.

Two plane-strain J2 blocks (steel-like: E 200 GPa, nu 0.3, yield 400 MPa, linear hardening
1 GPa, density 7800; 10 x 10 mm, n x n quadrilateral cells, the library defaults otherwise:
SCNI, GMF, reference resets on the default trigger):

* ``compression``: compressed to 20 % of its height between sticking platens (the bottom face
  fixed, the top face moving down at v, all velocity components prescribed on both faces),
  initial velocity linear in the height;
* ``shear``: clamped at its base and sheared at its top (top face moving sideways at v) to
  gamma = 5, initial velocity linear in the height.

A homogeneous flow is reproduced exactly by any linear approximation and proves nothing; here
the platens' sticking and the clamped faces make the flows inhomogeneous (barrelling; the
shear band at the clamped faces). Each case is run with ``kernel = "axes"`` (supports aligned
with the coordinate axes, sized from the nodal spacing of each reference) and ``kernel =
"adaptive"`` (supports turned with the material's rotation and sized along the rotated axes:
spg.approximation.frames). The table says whether each run reached the end, where it stopped
and why, its resets and its energy balance.

Run: ``python -m verification --study flows [--quick]`` (writes ``reports/flows/``).
"""
from __future__ import annotations

import time

import numpy as np
import pandas as pd

from .common import begin_study, cached, markdown_table, write_csv, write_markdown

STUDY = "flows"
SIZE = 0.01  # block edge (m)
#: (cells per edge, platen speed m/s) of the full and the quick run
LEVELS = {"full": ((8, 50.0), (12, 50.0), (16, 50.0), (10, 20.0)), "quick": ((8, 50.0),)}
CASES = ("compression", "shear")
KERNELS = ("axes", "adaptive")


def run_case(case: str, kernel: str, n: int, speed: float) -> dict:
    """One flow; returns its status and measurements (see the module docstring)."""
    import spg
    from spg.explicit.body import Body
    from spg.explicit.conditions import Prescribed
    from spg.explicit.integrator import ResetTrigger
    from spg.explicit.job import Job, RunError

    cloud = spg.ParticleCloud.grid([0.0, 0.0], [SIZE, SIZE], (n, n), cell="quad")
    X = cloud.X
    mat = spg.J2Plasticity(200e9, 0.3, 400e6, 1e9)
    body = Body(cloud, mat, 7800.0, spg.Options(kernel=kernel), effects=frozenset({"plasticity"}))
    bottom = np.flatnonzero(X[:, 1] < 1e-9 * SIZE)
    top = np.flatnonzero(X[:, 1] > SIZE * (1 - 1e-9))
    v0 = np.zeros_like(X)
    if case == "compression":
        conds = [Prescribed(bottom, [0, 1], [0.0, 0.0]), Prescribed(top, [0, 1], [0.0, -speed])]
        end = 0.8 * SIZE / speed
        v0[:, 1] = -speed * X[:, 1] / SIZE
    else:
        conds = [Prescribed(bottom, [0, 1], [0.0, 0.0]), Prescribed(top, [0, 1], [speed, 0.0])]
        end = 5.0 * SIZE / speed
        v0[:, 0] = speed * X[:, 1] / SIZE
    track = {"J_min": np.inf}

    def cb(j):
        track["J_min"] = min(track["J_min"], float(np.min(j.integ.rec["J"])))

    job = Job(body, v0, end_time=end, conditions=conds, reset=ResetTrigger(), callback=cb,
              name=f"{case}-{kernel}-{n}", threads=1)
    t0 = time.perf_counter()
    status = "completed"
    try:
        job.run(progress=False)
    except RunError as exc:
        status = f"stopped: {str(exc)[:200]}"
    x = job.body.positions(job.integ.d)
    reached = job.integ.time * speed / SIZE  # the nominal height reduction, or the shear gamma
    return dict(status=status, completed=status == "completed", time_us=job.integ.time * 1e6,
                end_us=end * 1e6, reached=reached, steps=int(job.integ.step),
                resets=int(job.resets), reset_failures=int(job.reset_failures), J_min=track["J_min"],
                energy_error=float(job.monitor.error()), finite=bool(np.all(np.isfinite(x))),
                particles=int(cloud.n), wall_s=time.perf_counter() - t0)


def table(quick: bool, progress=print) -> pd.DataFrame:
    rows = []
    for n, speed in LEVELS["quick" if quick else "full"]:
        for case in CASES:
            for kernel in KERNELS:
                params = dict(case=case, kernel=kernel, n=n, speed=speed)
                progress(f"flows: {case} {kernel} n = {n} v = {speed:g} m/s")
                rows.append(cached(STUDY, params, lambda: run_case(case, kernel, n, speed), sources=("spg",)))
    return pd.DataFrame(rows)


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS["quick" if quick else "full"]
    begin_study(STUDY, quick, "; ".join(f"n = {n}, v = {v:g} m/s" for n, v in levels))
    df = table(quick, progress)
    df["reached"] = df["reached"].round(3)
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
    cols = ["case", "kernel", "n", "speed", "status", "reached", "steps", "resets", "reset_failures", "J_min",
            "energy_error", "wall_s"]
    done = df.groupby(["case", "kernel"])["completed"].agg(["sum", "count"]).reset_index()
    body = [
        __doc__.split("Run:")[0].strip(),
        "`reached`: the nominal height reduction (compression, target 0.8) or shear (target 5) at the end or "
        "at the stop. `resets`: reference resets done; `reset_failures`: resets the trigger asked for that could "
        "not be built, because a cell of the source mesh inverts on the moved particles (a reset rebuilds the "
        "nodal domains on the mesh connectivity); the run then goes on in the old reference and retries "
        "later. In the shear runs most resets fail this way, for both kernels: the kernel changes the supports, "
        "not the nodal domains, so the reset's dependence on a valid deformed mesh limits both. One thread "
        "per run.",
        "## Results", markdown_table(df[cols], index=False, floatfmt=".3g"),
        "## Completed runs per case and kernel", markdown_table(done.rename(columns={"sum": "completed",
                                                                                     "count": "runs"}),
                                                              index=False),
    ]
    write_markdown(STUDY, "Inhomogeneous flows: axis-aligned and adaptive kernels", body)
    return df


def case_calls(quick: bool = False) -> list:
    return [(run_case, (c, k, n, v), {}) for n, v in LEVELS["quick" if quick else "full"] for c in CASES
            for k in KERNELS]
