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
spg.approximation.frames), and once more with ``kernel = "axes"`` and ``beta = 0`` (``axes-beta0``:
no stabilization, a probe of where a difference to the FE comes from). The table says whether
each run reached the end, where it stopped and why, its resets and its energy balance.

Beside each spg run, the same block in the explicit FE of ``references/block_fe.py`` (plane strain
as one layer of F-bar hexahedra, n x n elements: the same nodes as the spg particles; its own stops
on J <= 0 and on a stable step below 1e-3 of the first): where it stops, and the platen force of
both while both run. The platen force (N per metre of thickness) is the internal force on the
driven top face along its motion, the same definition in both codes (spg: the coefficients of the
top particles); it is compared at the nominal reductions of :data:`FORCE_AT` (compression) and
shears (shear), as a mean over the records within +-0.01 of each.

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
#: the spg variants: the two kernels with the library's stabilization, and the axis-aligned kernel
#: without it (beta = 0): the probe of the Taylor and upsetting studies for the stiffening of plastic
#: zones by the stabilization stress, run to show where a difference to the FE comes from, not as a
#: recommendation (beta = 0 fails hard cases of reports/stability)
VARIANTS = {"axes": {"kernel": "axes"}, "adaptive": {"kernel": "adaptive"}, "axes-beta0": {"kernel": "axes", "beta": 0.0}}
KERNELS = tuple(VARIANTS)
#: nominal height reductions (compression) and shears gamma (shear) at which the platen forces are compared
FORCE_AT = {"compression": (0.2, 0.4, 0.6, 0.7, 0.8), "shear": (1.0, 2.0, 3.0, 4.0, 5.0)}
#: half width of the window of each comparison (in the nominal reduction or gamma)
FORCE_WINDOW = 0.01
#: steps between the force records of a run
RECORD_EVERY = 10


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
    body = Body(cloud, mat, 7800.0, spg.Options(**VARIANTS[kernel]), effects=frozenset({"plasticity"}))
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
    axis = 1 if case == "compression" else 0
    sign = -1.0 if case == "compression" else 1.0
    hist = {"reached": [], "F": []}

    def cb(j):
        track["J_min"] = min(track["J_min"], float(np.min(j.integ.rec["J"])))
        if j.integ.step % RECORD_EVERY == 0:  # the platen force (read only: no number of the run changes)
            hist["reached"].append(j.integ.time * speed / SIZE)
            hist["F"].append(sign * float(j.integ.f_int[top, axis].sum()))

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
                particles=int(cloud.n), wall_s=time.perf_counter() - t0, history=hist)


def fe_case(case: str, n: int, speed: float) -> dict:
    """The FE run of one block (``references/block_fe.py``, one numba thread)."""
    import numba

    from references.block_fe import run_block

    numba.set_num_threads(1)
    r = run_block(case, n, speed, record_every=RECORD_EVERY)
    return dict(case=case, n=n, speed=speed, status=r.status, completed=r.status == "completed",
                reached=r.reached, time_us=r.time * 1e6, steps=r.steps, J_min=r.J_min,
                energy_error=r.energy_error, max_energy_error=r.max_energy_error, peak_eps=r.peak_eps,
                nodes=r.nodes, wall_s=r.wall_time,
                history={k: v.tolist() for k, v in r.history.items()})


def spg_result(case: str, kernel: str, n: int, speed: float) -> dict:
    """:func:`run_case` through the case cache (key: the parameters and the spg sources)."""
    params = dict(case=case, kernel=kernel, n=n, speed=speed)
    return cached(STUDY, params, lambda: run_case(case, kernel, n, speed), sources=("spg",))


def fe_result(case: str, n: int, speed: float) -> dict:
    """:func:`fe_case` through the case cache (key: the parameters and the references sources)."""
    return cached(STUDY + "-fe", dict(case=case, n=n, speed=speed), lambda: fe_case(case, n, speed),
                  sources=("references",))


def force_at(history: dict, at: float) -> float:
    """Mean platen force of the records within :data:`FORCE_WINDOW` of ``at`` (NaN: none)."""
    r = np.asarray(history["reached"], float)
    F = np.asarray(history["F"], float)
    sel = np.abs(r - at) <= FORCE_WINDOW
    return float(F[sel].mean()) if sel.any() else float("nan")


def fe_table(quick: bool, progress=print) -> pd.DataFrame:
    rows = []
    for n, speed in LEVELS["quick" if quick else "full"]:
        for case in CASES:
            progress(f"flows: FE {case} n = {n} v = {speed:g} m/s")
            rows.append(fe_result(case, n, speed))
    return pd.DataFrame(rows)


def side_by_side(df: pd.DataFrame, fe: pd.DataFrame) -> pd.DataFrame:
    """Per case and level: where spg (each kernel) and the FE stop, and the platen forces of spg
    relative to the FE (%) at :data:`FORCE_AT` while both run."""
    rows = []
    for _, f in fe.iterrows():
        row = dict(case=f["case"], n=f["n"], speed=f["speed"], FE=_where(f))
        for kernel in KERNELS:
            s = df[(df["case"] == f["case"]) & (df["n"] == f["n"]) & (df["speed"] == f["speed"])
                   & (df["kernel"] == kernel)].iloc[0]
            row[f"spg {kernel}"] = _where(s)
        for at in FORCE_AT[f["case"]]:
            F_fe = force_at(f["history"], at)
            row[f"FE F @{at:g} (kN/mm)"] = F_fe * 1e-6
            for kernel in KERNELS:
                s = df[(df["case"] == f["case"]) & (df["n"] == f["n"]) & (df["speed"] == f["speed"])
                       & (df["kernel"] == kernel)].iloc[0]
                F_s = force_at(s["history"], at)
                row[f"{kernel} @{at:g} %"] = 100.0 * (F_s / F_fe - 1.0) if np.isfinite(F_s * F_fe) else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def _where(r) -> str:
    """'completed' or where and why a run stopped (the nominal reduction or gamma reached)."""
    if bool(r["completed"]):
        return "completed"
    msg = str(r["status"])
    why = ("J <= 0" if "J =" in msg and "<= 0" in msg else "step rule" if "stable step" in msg
           else "non-finite" if "non-finite" in msg else msg[:40])
    return f"{why} at {float(r['reached']):.3g}"


def table(quick: bool, progress=print) -> pd.DataFrame:
    rows = []
    for n, speed in LEVELS["quick" if quick else "full"]:
        for case in CASES:
            for kernel in KERNELS:
                progress(f"flows: {case} {kernel} n = {n} v = {speed:g} m/s")
                rows.append(spg_result(case, kernel, n, speed))
    return pd.DataFrame(rows)


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS["quick" if quick else "full"]
    begin_study(STUDY, quick, "; ".join(f"n = {n}, v = {v:g} m/s" for n, v in levels))
    df = table(quick, progress)
    fe = fe_table(quick, progress)
    both = side_by_side(df, fe)
    df["reached"] = df["reached"].round(3)
    write_csv(df.drop(columns=["history"]), STUDY, f"{STUDY}.csv", index=False)
    write_csv(fe.drop(columns=["history"]), STUDY, f"{STUDY}_fe.csv", index=False)
    write_csv(both, STUDY, f"{STUDY}_side_by_side.csv", index=False)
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
        "## Side by side with the FE",
        "Where each run stops (the nominal reduction or gamma reached, and why: `J <= 0` at a point, `step "
        "rule` a stable step below 1e-3 of the first), the FE platen force (kN per mm of thickness) and the "
        "spg forces relative to it (%) at the reductions or shears of the column, while both run (blank: one "
        "of them had stopped). The FE is `references/block_fe.py` on n x n F-bar hexahedra in one layer (the "
        "same nodes as the spg particles); its energy book (stored Hencky energy, return-map plastic work, "
        "platen work) has a start-up error of first order in the step (measured on shear n = 8: 2.8 / 1.5 / "
        "0.77 % largest error at the step times 1 / 0.5 / 0.25, final error below 1e-4, the final force the "
        "same to 2e-5), so it is listed, not judged.",
        *[part for case in CASES for part in (
            f"### {case}", markdown_table(both[both["case"] == case].dropna(axis=1, how="all"), index=False,
                                          floatfmt=".3g"))],
        "### The FE runs",
        markdown_table(fe.drop(columns=["history", "completed"]), index=False, floatfmt=".3g"),
    ]
    write_markdown(STUDY, "Inhomogeneous flows: axis-aligned and adaptive kernels", body)
    return df


def case_calls(quick: bool = False) -> list:
    lv = LEVELS["quick" if quick else "full"]
    return ([(spg_result, (c, k, n, v), {}) for n, v in lv for c in CASES for k in KERNELS]
            + [(fe_result, (c, n, v), {}) for n, v in lv for c in CASES])
