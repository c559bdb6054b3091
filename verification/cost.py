"""Cost of accuracy: error against wall time for SPG variants and FE elements.

Reuses the cases of the cantilever study (:func:`verification.cantilever.cantilever_case` and
:func:`verification.cantilever.slab_case`, same parameters, so a run after ``cantilever`` reads
them from the case cache). Total wall time = set-up + assembly + solve of one case (error
measurement excluded). Work-precision plots show the relative energy and L2 errors against the
total time on log-log axes; the table gives the time each method needs to reach a relative
energy error of 1 %, interpolated log-log between the two levels that bracket it.

Run:  python -m verification --study cost [--quick]     (writes reports/cost/)
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from . import cantilever as cant
from .common import (begin_study, code_state, environment, fitted_rate, log_axis, markdown_table, new_figure, save_figure, slope_triangle,
                     write_csv, write_markdown)

STUDY = "cost"
#: relative energy-error target of the time-to-accuracy table
TARGET = 0.01


def time_to_target(t, err, target: float = TARGET) -> dict:
    """Wall time at which a refinement series first reaches ``target``.

    The levels are taken in the given order (coarse to fine); the first level with
    ``err <= target`` and the level before it bracket the target, and ``log t`` is interpolated
    linearly in ``log err`` between them (exact for a power law ``err = c t^p``).

    Parameters
    ----------
    t : array_like, shape (n,)
        Wall times [s] of the levels, coarse to fine (positive).
    err : array_like, shape (n,)
        Errors of the levels, same order (positive).
    target : float
        Error to reach.

    Returns
    -------
    dict
        ``time`` [s] (NaN if never reached), ``status`` ("interpolated", "at the coarsest
        level" (the first level already reaches it: ``time`` is an upper bound) or "not
        reached"), ``best_error`` and its time
        ``best_time``, ``miss_factor`` = best error / target (> 1 when not reached),
        ``bracket`` (the two bracketing times, or the nearest one).
    """
    t = np.asarray(t, float)
    e = np.asarray(err, float)
    if t.shape != e.shape or t.size == 0:
        raise ValueError("t and err must be non-empty and of equal length")
    j = int(np.argmin(e))
    out = {"best_error": float(e[j]), "best_time": float(t[j]), "miss_factor": float(e[j] / target)}
    below = np.flatnonzero(e <= target)
    if below.size == 0:
        return {**out, "time": float("nan"), "status": "not reached", "bracket": (float(t[j]),)}
    k = int(below[0])
    if k == 0:
        return {**out, "time": float(t[0]), "status": "at the coarsest level", "bracket": (float(t[0]),)}
    la, lb = np.log(e[k - 1]), np.log(e[k])
    s = (np.log(target) - la) / (lb - la)
    time = float(np.exp(np.log(t[k - 1]) + s * (np.log(t[k]) - np.log(t[k - 1]))))
    return {**out, "time": time, "status": "interpolated", "bracket": (float(t[k - 1]), float(t[k]))}


def target_table(df: pd.DataFrame, key: str = "energy", target: float = TARGET) -> pd.DataFrame:
    """Time to reach ``target`` for every (problem, particles, method) series of ``df``."""
    rows = []
    for (problem, particles, method), g in df.groupby(["problem", "particles", "method"], sort=False):
        g = g.sort_values("h", ascending=False)
        r = time_to_target(g["t_total"], g[key], target)
        if r["status"] == "not reached":
            note = (f"not reached: best {r['best_error']:.3g} at {r['best_time']:.3g} s, "
                    f"{r['miss_factor']:.2f}x the target")
        elif r["status"] == "interpolated":
            note = f"between {r['bracket'][0]:.3g} s and {r['bracket'][1]:.3g} s"
        else:
            note = f"already at the coarsest level ({r['bracket'][0]:.3g} s; upper bound)"
        rows.append({"problem": problem, "particles": particles, "method": method,
                     f"time to {100 * target:g} % [s]": r["time"], "status": r["status"], "detail": note,
                     "best error": r["best_error"], "miss factor": r["miss_factor"]})
    return pd.DataFrame(rows)


def _slopes(g: pd.DataFrame, key: str, n: int = 3) -> float:
    g = g.sort_values("h").head(n)
    return fitted_rate(g["t_total"], g[key])


def plot_work_precision(df: pd.DataFrame, problem: str, particles: str, name: str, title: str) -> str:
    """Energy and L2 error vs total wall time, one line per method, with cost-model triangles."""
    sub = df[(df["problem"] == problem) & (df["particles"] == particles)]
    dim = 3 if problem == "slab3d" else 2
    fig, axes = new_figure(2, width=5.2, height=4.2)
    for ax, key, ideal in ((axes[0], "energy", -1.0 / dim), (axes[1], "l2", -2.0 / dim)):
        for method, g in sub.groupby("method", sort=False):
            g = g.sort_values("h", ascending=False)
            c, m, ls = cant.line_style(method)
            ax.loglog(g["t_total"], g[key], ls, color=c, marker=m, ms=5,
                      label=f"{method} (slope {_slopes(g, key):.2f})")
        if key == "energy":
            ax.axhline(TARGET, color="0.5", lw=0.8, ls=":")
            ax.text(sub["t_total"].min(), TARGET * 1.1, "1 %", fontsize=7, color="0.4")
        tmin = sub["t_total"].min()
        ymin = sub[key][sub[key] > 0].min()
        slope_triangle(ax, tmin * 2.0, ymin * 2.0, ideal, width=0.5)
        ax.set_xlabel("wall time, set-up + assembly + solve [s]")
        ax.set_ylabel(f"relative {'energy' if key == 'energy' else 'L2'} error")
        ax.set_title(f"{title}: {'energy' if key == 'energy' else 'L2'}", fontsize=10)
        log_axis(ax, "x", sub["t_total"])
        log_axis(ax, "y", sub[key])
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
        ax.legend(fontsize=7, title="slope over 3 finest levels", title_fontsize=7)
    return save_figure(fig, STUDY, name)


def cost_table(quick: bool = False, progress=print) -> pd.DataFrame:
    """The cantilever study's 2D and slab cases (from the case cache when available).

    FE rows of the 2D problem appear under every particle set (the FE mesh is always regular).
    """
    levels = cant.LEVELS_QUICK if quick else cant.LEVELS_FULL
    quad = cant.QUAD_QUICK if quick else cant.QUAD_FULL
    slab_levels = cant.SLAB_LEVELS_QUICK if quick else cant.SLAB_LEVELS_FULL
    slab_quad = cant.SLAB_QUAD_QUICK if quick else cant.SLAB_QUAD_FULL
    df = cant.cantilever_table(levels, quad, progress=progress).assign(problem="cantilever2d")
    sdf = cant.slab_table(slab_levels, slab_quad, progress=progress).assign(problem="slab3d")
    return pd.concat([df, sdf], ignore_index=True)


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    """Write ``reports/cost/`` (``reports/quick/cost/`` if ``quick``: cost.md, cost.csv, work-precision
    PNGs) and return the case table."""
    out = begin_study(STUDY, quick, cant.level_summary(quick) + " (the cantilever study's cases)")
    cant.warm_up(progress)
    df_all = cost_table(quick, progress)
    cols = ["problem", "particles", "method", "h", "dofs", "l2", "energy", "t_setup", "t_assembly", "t_solve",
            "t_total", "solver", "load_avg", "computed"]
    df_all = df_all[cols]
    df = df_all[(df_all["method"].isin(cant.SPG_SCHEMES)) | (df_all["particles"] == "regular")]
    tt = target_table(df)
    write_csv(df, STUDY, "cost.csv", index=False)
    write_csv(tt, STUDY, "time_to_target.csv", index=False)
    figs = [plot_work_precision(df_all, "cantilever2d", p, f"work_precision_{p}.png", f"cantilever, {p}")
            for p in cant.PARTICLE_SETS]
    figs.append(plot_work_precision(df_all, "slab3d", "regular", "work_precision_slab.png", "slab 3D"))

    env = environment()
    env_rows = "\n".join(f"| {k} | {v} |" for k, v in env.items())
    body = [
        "Work-precision of the SPG variants and the FE elements on the Timoshenko cantilever (2D, regular "
        "and 30 %-jittered particles; FE on the regular mesh) and on the 3D plane-strain slab. The cases, "
        "their boundary conditions and the error measurement are those of the cantilever study "
        "([../cantilever/cantilever.md](../cantilever/cantilever.md)); this study reuses its cached cases.",
        "**Timing.** Total wall time of a case = set-up (cloud, integration rule, neighbours, shape "
        "functions; FE: mesh, bases, DOF sets) + assembly (stiffness incl. VCI vectors; FE: stiffness and "
        "load) + solve (loads and boundary conditions, linear solve); the error measurement on the "
        "background rule is not included. numba compilation time is excluded: a warm cache is ensured by "
        "running one tiny case of every scheme first (`warm_up`). Times are single measurements of one "
        "process; the machine has 2 cores and may have been shared with other jobs (the 1-min load average "
        "at the start of each case is in cost.csv), so differences below a factor ~1.5 are not significant. "
        "SPG runs numba-compiled kernels, FE runs scikit-fem's vectorised Python assembly; both use "
        "scipy's sparse direct solver at these sizes unless the solver column says otherwise.",
        f"**Code state:** {code_state()}.",
        "## Machine", "| item | value |\n|---|---|\n" + env_rows,
        f"## Time to reach {100 * TARGET:g} % relative energy error",
        "Log-log interpolation of (time, error) between the two consecutive refinement levels that "
        "bracket the target; "
        "'not reached' gives the best error and how far it is from the target.",
        markdown_table(tt.drop(columns=["status"]), index=False, floatfmt=".3g"),
        "## Work-precision plots",
        "Triangles: the slope of an ideal linear method with O(N) cost, energy ~ t^(-1/d), "
        "L2 ~ t^(-2/d); the legend gives the fitted slope over the three finest levels.",
    ]
    body += [f"![work precision]({f})" for f in figs]
    body += ["## Cases", markdown_table(df.drop(columns=["computed"]), index=False, floatfmt=".4g")]
    write_markdown(STUDY, "Cost of accuracy (work-precision)", body)
    progress(f"{STUDY}: wrote {out}")
    return df
