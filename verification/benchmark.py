"""Wall-time benchmark of the SPG pipeline next to scikit-fem's P1 elasticity assembly.

Each case runs in its own subprocess so that its peak resident memory is its own. Stages
timed (warm numba cache, one warm-up run on a small case first): cloud construction,
neighbour search, shape functions (all integration points), stiffness assembly, solve (a
cantilever-like problem: x = 0 fixed, shear traction on x = L), and for the same node count
scikit-fem's P1 ``linear_elasticity`` assembly. Throughput = assembled nonzeros per second.

Run:  python -m verification.benchmark [--quick]     (writes reports/benchmark/, with --quick
reports/quick/benchmark/)
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from .common import (begin_study, command_line, log_axis, new_figure, provenance, save_figure, set_command,
                     study_dir, write_index)

STUDY = "benchmark"

# (name, dim, cells per axis): node counts ~1e4 and ~1e5 (and 1e6 in 2D for the scaling slope)
CASES = [
    ("2d-1e4", 2, 99), ("2d-1e5", 2, 316), ("3d-1e4", 3, 21), ("3d-1e5", 3, 45),
]
SCALING = [("2d-scale-1e4", 2, 99), ("2d-scale-1e5", 2, 316), ("2d-scale-1e6", 2, 999)]
QUICK = [("2d-1e4", 2, 99), ("3d-1e4", 3, 21)]
#: integration schemes timed per case: the default (stabilized conforming nodal integration) and the
#: previous default point rule (multiple nodal stress points), so that the cost of the new one is visible
INTEGRATIONS = ("scni", "spg")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _warm_up(dim: int) -> None:
    """Run every stage once on a tiny model so that the timed run excludes loading the numba
    cache and first-call dispatch (both are per process)."""
    import spg

    cloud = spg.ParticleCloud.grid((0.0,) * dim, (1.0,) * dim, (4,) * dim, cell="quad" if dim == 2 else "hex")
    model = spg.LinearModel(cloud, spg.LinearElastic(1.0, 0.3, plane="stress" if dim == 2 else None))
    model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0)],
                traction=[spg.Traction(lambda x: np.isclose(x[:, 0], 1.0), (0.0,) * (dim - 1) + (1e-3,))])


def run_spg(dim: int, n: int, solve: bool = True, assemble: bool = True, integration: str | None = None) -> dict:
    """Time the SPG stages for a unit box with ``n`` cells per axis (in this process); ``integration``
    None is the library default."""
    import spg

    _warm_up(dim)
    out: dict = {"dim": dim, "cells": n}
    t0 = time.perf_counter()
    cloud = spg.ParticleCloud.grid((0.0,) * dim, (1.0,) * dim, (n,) * dim, cell="quad" if dim == 2 else "hex")
    out["particles"] = cloud.n
    out["t_cloud"] = time.perf_counter() - t0
    mat = spg.LinearElastic(1.0, 0.3, plane="stress" if dim == 2 else None)
    model = spg.LinearModel(cloud, mat, **({} if integration is None else {"integration": integration}))
    out["integration"] = model.options.integration
    sf = model.shape_functions
    out["points"] = sf.n_points
    out["eval_points"] = int(model.counts.get("face_points", 0) + cloud.n) if model.options.integration == "scni" \
        else sf.n_points
    out["t_neighbors"] = model.timings["neighbors"]
    out["t_shape"] = model.timings["shape_functions"]
    out["t_smoothing"] = model.timings.get("smoothing", 0.0) + model.timings.get("smoothing_geometry", 0.0)
    if assemble:
        t0 = time.perf_counter()
        K = model.stiffness()
        out["t_stencil_assembly"] = time.perf_counter() - t0
        out["t_assembly"] = model.timings["assembly"]
        out["nnz"] = int(K.nnz)
        out["dofs"] = int(K.shape[0])
        out["nnz_per_s"] = K.nnz / out["t_assembly"]
    if solve and assemble:
        fixed = spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0)
        load = spg.Traction(lambda x: np.isclose(x[:, 0], 1.0), (0.0, 1e-3) if dim == 2 else (0.0, 1e-3, 0.0))
        sol = model.solve(dirichlet=[fixed], traction=[load])
        out["t_solve"] = model.timings["solve"]
        out["solver"] = sol.info["method"]
        out["iterations"] = sol.info["iterations"]
    out["peak_mb"] = _peak_mb()
    return out


def run_skfem(dim: int, n: int) -> dict:
    """Time scikit-fem's P1 linear elasticity assembly on a mesh with (n+1)^d nodes."""
    import skfem
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    t0 = time.perf_counter()
    if dim == 2:
        mesh = skfem.MeshTri.init_tensor(*(np.linspace(0, 1, n + 1),) * 2)
        elem = skfem.ElementVector(skfem.ElementTriP1())
    else:
        mesh = skfem.MeshTet.init_tensor(*(np.linspace(0, 1, n + 1),) * 3)
        elem = skfem.ElementVector(skfem.ElementTetP1())
    basis = skfem.Basis(mesh, elem)
    t1 = time.perf_counter()
    K = skfem.asm(linear_elasticity(*lame_parameters(1.0, 0.3)), basis)
    t2 = time.perf_counter()
    return {"fe_nodes": mesh.p.shape[1], "fe_t_setup": t1 - t0, "fe_t_assembly": t2 - t1,
            "fe_nnz": int(K.nnz), "fe_nnz_per_s": K.nnz / (t2 - t1), "fe_peak_mb": _peak_mb()}


def _subprocess(kind: str, dim: int, n: int, timeout: float = 3000.0) -> dict:
    cmd = [sys.executable, "-m", "verification.benchmark", "--child", kind, str(dim), str(n)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                         cwd=str(Path(__file__).resolve().parent.parent))
    if res.returncode != 0:
        return {"error": res.stderr.strip().splitlines()[-1] if res.stderr.strip() else f"exit {res.returncode}"}
    return json.loads(res.stdout.strip().splitlines()[-1])


def level_summary(quick: bool = False) -> str:
    """The cases of a run, for the provenance line of the report."""
    cases = ", ".join(name for name, _, _ in (QUICK if quick else CASES + SCALING))
    return f"cases {cases}"


def run(quick: bool = False, progress=print):
    """Run every case (each in a subprocess) and write CSV, markdown and a plot (study interface)
    to ``reports/benchmark/`` (``reports/quick/benchmark/`` if ``quick``)."""
    import pandas as pd

    begin_study(STUDY, quick, level_summary(quick))
    progress("benchmark: warming the numba cache")
    _subprocess("spg", 2, 10)
    _subprocess("spg", 3, 4)
    rows = []
    for name, dim, n in (QUICK if quick else CASES):
        progress(f"benchmark: {name} scikit-fem P1 ...")
        fe = _subprocess("skfem", dim, n)
        for integration in INTEGRATIONS:
            progress(f"benchmark: {name} spg integration={integration} ...")
            r = _subprocess(f"spg:{integration}", dim, n)
            r.update(fe)
            r["case"] = f"{name} {integration}"
            rows.append(r)
        progress(f"benchmark: {name} done: {json.dumps({k: v for k, v in r.items() if k.startswith(('t_', 'nnz_', 'fe_nnz_'))}, default=float)}")
    table = pd.DataFrame(rows).set_index("case")
    table["speedup_vs_skfem"] = table["nnz_per_s"] / table["fe_nnz_per_s"]
    scaling = []
    if not quick:
        for name, dim, n in SCALING:
            progress(f"benchmark: scaling {name} ...")
            r = _subprocess("spg-noassembly", dim, n)
            r["case"] = name
            scaling.append(r)
    scale = pd.DataFrame(scaling).set_index("case") if scaling else None
    write_report(table, scale)
    return table, scale


def write_report(table, scale) -> None:
    out = study_dir(STUDY)
    table.to_csv(out / "benchmark.csv")
    lines = [provenance(STUDY), "", "# Benchmark: SPG pipeline vs scikit-fem P1 assembly", "",
             "Wall times in seconds on this machine (see [../index.md](../index.md) for CPU, threads and "
             "versions); "
             "warm numba cache; each case in its own process (peak RSS in MB). Throughput = assembled "
             "stiffness nonzeros per second of assembly wall time (SPG: triplet kernel + COO->CSR, after a "
             "warm-up run of every stage on a tiny model in the same process; "
             "scikit-fem: `asm(linear_elasticity, basis)` on a P1 mesh with the same node count). `points`: "
             "integration points of the seam; `eval_points`: points where shape functions are evaluated (scni: "
             "face points, values only, and nodal points; spg: nodal and stress points, with gradients).", ""]
    cols = [c for c in ["integration", "particles", "points", "eval_points", "t_cloud", "t_neighbors", "t_shape",
                        "t_smoothing", "t_assembly", "nnz",
                        "nnz_per_s", "t_solve", "solver", "iterations", "peak_mb", "fe_nodes", "fe_t_assembly",
                        "fe_nnz", "fe_nnz_per_s", "speedup_vs_skfem"] if c in table.columns]
    lines.append(table[cols].to_markdown(floatfmt=".3g"))
    if scale is not None and len(scale):
        s = scale.copy()
        s["t_nb_shape"] = s["t_neighbors"] + s["t_shape"]
        N = s["particles"].to_numpy(float)
        t = s["t_nb_shape"].to_numpy(float)
        slope = float(np.polyfit(np.log(N), np.log(t), 1)[0])
        s.to_csv(out / "scaling.csv")
        lines += ["", "## Scaling of neighbour search + shape functions (2D, the library default integration)",
                  "", s[["particles", "points", "t_neighbors", "t_shape", "t_nb_shape"]].to_markdown(floatfmt=".3g"),
                  "", f"Fitted log-log slope of (neighbours + shape functions) time against N: **{slope:.3f}** "
                  "(target <= 1.1).", ""]
        fig, axes = new_figure(1, 5.0, 4.0)
        ax = axes[0]
        ax.loglog(N, t, "o-", label=f"neighbours + shape functions (slope {slope:.2f})")
        ax.loglog(N, t[0] * N / N[0], "k--", lw=0.8, label="slope 1")
        log_axis(ax, "x", N)
        log_axis(ax, "y", np.concatenate([t, t[0] * N / N[0]]))
        ax.set_xlabel("particles N")
        ax.set_ylabel("wall time [s]")
        ax.legend()
        lines.append(f"![scaling]({save_figure(fig, STUDY, 'scaling.png', dpi=120)})")
    (out / "benchmark.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="only the 1e4 cases")
    p.add_argument("--child", nargs=3, metavar=("KIND", "DIM", "N"), help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        kind, dim, n = a.child[0], int(a.child[1]), int(a.child[2])
        if kind == "spg":
            r = run_spg(dim, n)
        elif kind.startswith("spg:"):
            r = run_spg(dim, n, integration=kind.split(":", 1)[1])
        elif kind == "spg-noassembly":
            r = run_spg(dim, n, solve=False, assemble=False)
        else:
            r = run_skfem(dim, n)
        print(json.dumps(r, default=float))
        return
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    set_command(command_line(argv, module="verification.benchmark"))
    table, _ = run(quick=a.quick)
    write_index(quick=a.quick)
    print(table.to_string())


if __name__ == "__main__":
    main()
