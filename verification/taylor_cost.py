"""What accuracy costs in the Taylor bar: error against run time for spg and the FE references,
the time each method needs to reach a target error in R_f, and the cost per node and step.

Used by :mod:`verification.taylor`. Errors are relative to the Richardson extrapolation of the
axisymmetric FE reference (the converged value of the same mathematical model: J2 with linear
hardening, frictionless wall), see ``verification/taylor.py``.

Cost of a case: the CPU seconds of the whole run in its process (spg: building the
discretization, stable-step estimates, stepping, reference resets; FE: stable-step estimates and
stepping, numba compilation excluded), and its wall-clock seconds. The machine is shared (2
cores), so other work beside a report run stretches the wall time much more than the CPU time;
the CPU seconds are what the plot and the time-to-target table use.

The time to reach a target error is read off the piecewise log-log interpolation between the
cheapest case from which on every costlier case stays at or below the target, and the case before
it. A method whose errors dip below the target at one level and rise above it at a costlier one
has not reached it (no time given); a method whose cases all miss the target gets its best error
and, if its errors fall with cost, the cost extrapolated along the least-squares power law
``err = a * time^-s`` through its cases.
"""
from __future__ import annotations

import time

import numpy as np
import pandas as pd


def cost_rows(spg_df: pd.DataFrame, fe_recs: list[dict], extrapolated: dict) -> pd.DataFrame:
    """One row per completed case: method, level, nodes, steps, run and CPU seconds, relative
    errors (%) of L_f and R_f against ``extrapolated`` (mm)."""
    rows = []
    for r in spg_df.itertuples(index=False):
        if r.status != "completed":
            continue
        rows.append(dict(method=r.scheme, level=f"{r.spacing_mm:g} mm", nodes=int(r.particles), steps=int(r.steps),
                         run_s=float(r.wall_s), cpu_s=float(r.cpu_s), L_f_mm=r.L_f_mm, R_f_mm=r.R_f_mm,
                         force_us_per_node_step=1e6 * r.force_s / (r.steps * r.particles)))
    for r in fe_recs:
        rows.append(dict(method="FE " + ("axisymmetric" if r["model"] == "axi" else "hexahedra"), level=r["mesh"],
                         nodes=int(r["nodes"]), steps=int(r["steps"]), run_s=float(r["wall_s"]), cpu_s=float(r["cpu_s"]),
                         L_f_mm=r["L_f_mm"], R_f_mm=r["R_f_mm"], force_us_per_node_step=r["force_us_per_node_step"]))
    df = pd.DataFrame(rows)
    for q in ("L_f", "R_f"):
        df[f"{q}_err_%"] = 100.0 * np.abs(df[f"{q}_mm"] / extrapolated[q] - 1.0)
    df["run_us_per_node_step"] = 1e6 * df["run_s"] / (df["steps"] * df["nodes"])
    return df


def time_to_target(g: pd.DataFrame, err_col: str, target: float, time_col: str = "cpu_s") -> dict:
    """Time one method (rows ``g``) needs for ``err_col`` <= ``target`` (same units).

    Returns ``reached`` (bool), ``time_s`` (interpolated if reached, extrapolated or NaN if not),
    ``best_err`` and ``how`` (a few words on where the number comes from)."""
    g = g.sort_values(time_col)
    t = g[time_col].to_numpy(float)
    e = g[err_col].to_numpy(float)
    best = float(np.min(e)) if e.size else float("nan")
    # reached from case k on: k and every costlier case at or below the target (an error that
    # dips below it at one level and rises above it at the next has not converged there)
    inside = e <= target
    stays = np.flatnonzero([bool(np.all(inside[k:])) for k in range(e.size)])
    if stays.size:
        k = int(stays[0])
        if k == 0:
            return dict(reached=True, time_s=float(t[0]), best_err=best,
                        how=f"cheapest case ({g['level'].iloc[0]}) already below the target")
        # log-log interpolation between the cases k-1 (above) and k (at or below)
        s = np.log(e[k] / e[k - 1]) / np.log(t[k] / t[k - 1])
        tt = float(t[k - 1] * (target / e[k - 1]) ** (1.0 / s)) if s < 0 else float(t[k])
        return dict(reached=True, time_s=tt, best_err=best,
                    how=f"interpolated between {g['level'].iloc[k - 1]} and {g['level'].iloc[k]}")
    ok = (t > 0) & (e > 0)
    if inside.any():
        return dict(reached=False, time_s=float("nan"), best_err=best,
                    how=f"below the target at {', '.join(g['level'][inside])} but above it at a costlier case "
                        f"({g['level'].iloc[-1]}: {e[-1]:.3g}); errors not monotone, no extrapolation")
    if ok.sum() >= 2:
        slope, icpt = np.polyfit(np.log(t[ok]), np.log(e[ok]), 1)
        if slope < 0:
            tt = float(np.exp((np.log(target) - icpt) / slope))
            return dict(reached=False, time_s=tt, best_err=best,
                        how=f"not reached; extrapolated along err ~ time^{slope:.2f} through {int(ok.sum())} cases")
        return dict(reached=False, time_s=float("nan"), best_err=best,
                    how=f"not reached; the error does not fall with cost (slope {slope:.2f})")
    return dict(reached=False, time_s=float("nan"), best_err=best, how="not reached; one case only")


def target_table(df: pd.DataFrame, target_pct: float = 1.0, time_col: str = "cpu_s") -> pd.DataFrame:
    rows = []
    for method, g in df.groupby("method", sort=False):
        for q in ("R_f", "L_f"):
            r = time_to_target(g, f"{q}_err_%", target_pct, time_col)
            rows.append(dict(method=method, quantity=q, cases=len(g), best_err_pct=r["best_err"],
                             reached=r["reached"], **{time_col: r["time_s"]}, how=r["how"]))
    return pd.DataFrame(rows)


def cost_plot(df: pd.DataFrame, study: str, target_pct: float = 1.0, time_col: str = "cpu_s",
              name: str = "cost.png") -> str:
    from .common import log_axis, new_figure, save_figure

    fig, axes = new_figure(2, width=5.0, height=4.0)
    styles = {"default": "o-", "spg": "P-", "spg-elastic": "v-", "spg-material": "^-", "dni": "x-",
              "FE axisymmetric": "ks--", "FE hexahedra": "kD-."}
    for ax, q in zip(axes, ("R_f", "L_f")):
        for method, g in df.groupby("method", sort=False):
            g = g.sort_values(time_col)
            ax.loglog(g[time_col], g[f"{q}_err_%"], styles.get(method, "o-"), ms=5, label=method)
            for lev, t, e in zip(g["level"], g[time_col], g[f"{q}_err_%"]):
                ax.annotate(lev, (t, e), fontsize=6, xytext=(3, 3), textcoords="offset points")
        ax.axhline(target_pct, color="r", lw=0.7, ls=":", label=f"{target_pct:g} %")
        log_axis(ax, "x", df[time_col].to_numpy(float))
        ax.set_xlabel("CPU time of the run (s)" if time_col == "cpu_s" else "wall time of the run (s)")
        ax.set_ylabel(f"|{q} - FE extrapolated| / FE extrapolated (%)")
        ax.set_title(f"{q}: error against cost")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    return save_figure(fig, study, name)


def step_cost(spacing_mm: float, fe_spec: str, scene_dict, steps: int = 20, repeats: int = 3) -> dict:
    """Seconds per node and step of spg (the Taylor scene at ``spacing_mm``) and of the FE
    quarter-bar hexahedra ``fe_spec``, measured side by side in this process, one numba thread:
    each is advanced ``steps`` steps from the start of the impact, ``repeats`` times alternately,
    and the best window of each is kept (whole step: forces, material, contact, energy book;
    spg also its reset check; no stable-step estimate inside the window)."""
    import numba

    import spg
    from references import explicit_fe as fe

    numba.set_num_threads(1)
    job = spg.Scene.from_dict(scene_dict(spacing_mm)).build()
    job.start()
    job.end_time = job.dt * 2.5  # warm-up: compiles every kernel of the step
    job.run(progress=False)
    model = fe.mesh_model("hex", fe_spec)
    best_spg = best_fe = np.inf
    for _ in range(repeats):
        t_now = job.integ.time
        job.end_time = t_now + job.dt * (steps + 0.5)
        s0 = job.integ.step
        t0 = time.perf_counter()
        job.run(progress=False)
        best_spg = min(best_spg, (time.perf_counter() - t0) / (job.integ.step - s0))
        vel = np.zeros_like(model.X)
        vel[:, -1] = -fe.CASE_A["v0"]
        run = fe.Run(model, vel, nsteps=steps + 1, wall=True, dt_every=10 ** 9)
        run.nsteps = 1
        run.advance()  # first step (compiles on the first repeat)
        run.nsteps = steps + 1
        t0 = time.perf_counter()
        run.advance()
        best_fe = min(best_fe, (time.perf_counter() - t0) / steps)
    n_spg, n_fe = job.body.n_particles, model.nodes
    return dict(spacing_mm=spacing_mm, particles=n_spg, points=int(job.body.points.n_points),
                fe_mesh=fe_spec, fe_nodes=n_fe, spg_us_per_node_step=1e6 * best_spg / n_spg,
                fe_us_per_node_step=1e6 * best_fe / n_fe,
                ratio=(best_spg / n_spg) / (best_fe / n_fe), steps=steps, repeats=repeats)
