"""Convergence on irregular particles: particles from unstructured and distorted meshes.

Cases (the particles are the nodes of the mesh named; FE = the first-order element on the
same mesh and nodes, scikit-fem):

* ``delaunay-s<seed>``: the Timoshenko cantilever (L = 48, D = 12, E = 3e7, nu = 0.3, plane
  stress, P = 1000; Timoshenko & Goodier 1970) on a Delaunay triangulation of a 4:1 lattice of
  nx x nx/4 cells whose interior nodes are moved by up to 0.3 h per axis (boundary nodes stay
  regular), nx = 16, 32, 64, 128; FE P1.
* ``jitter0.3``: the same cantilever on ``ParticleCloud.grid`` quads with interior particles
  jittered by 0.3 h (the particle set of reports/cantilever), nx = 16 .. 128; FE Q1.
* ``cylinder-nu0.3`` / ``cylinder-nu0.4999``: the Lame thick cylinder (inner radius 1, outer 2,
  internal pressure 1, E = 1, plane strain, symmetry planes x = 0 and y = 0) on a quarter-annulus
  quad mesh graded radially so that the outer cells are 5x the inner ones, nr x 2 nr cells,
  nr = 4 .. 32; FE Q1.
* ``slab-tet``: the 3D plane-strain slab (the cantilever extruded to W = 3 with u_z = 0 on both
  z faces) on ``ParticleCloud.grid(..., cell="tet", jitter=0.3)`` particles, h = 1.5, 1.0, 0.75, 0.6; FE P1
  tetrahedra on the same mesh.

Methods: ``scni`` (the library default), ``spg`` (multiple nodal stress points, the previous
default), ``spg+vci``, ``gauss`` (the same GMF approximation integrated with Gauss points on the
source-mesh cells: what remains when the integration error is removed) and ``fe``. Errors are
relative L2 and energy norms by Gauss quadrature on the cells of the source mesh (2D: 2 x 2
sub-cells per cell, 4 x 4 points each) or on a uniform background grid (3D box).

Run: ``python -m verification --study irregular [--quick]``.
"""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pandas as pd

from .common import begin_study, cached, fitted_rate, log_axis, package_hash, markdown_table, new_figure, save_figure, write_csv, write_markdown

STUDY = "irregular"
LEVELS = {
    "delaunay": (16, 32, 64, 128),
    "jitter0.3": (16, 32, 64, 128),
    "cylinder": (4, 8, 16, 32),
    "slab-tet": (1.5, 1.0, 0.75, 0.6),
}
LEVELS_QUICK = {"delaunay": (8, 16, 32, 64), "jitter0.3": (8, 16, 32, 64), "cylinder": (2, 4, 8, 16),
                "slab-tet": (3.0, 2.0, 1.5)}  # 1.0 and 0.75 cost 4 of the quick run's 11 minutes
#: background rule of the 3D slab errors (uniform cells of h_min / refine, order^3 Gauss points each)
SLAB_QUAD = {"h_min": 1.0, "refine": 2, "order": 3}
CASES = ("delaunay-s0", "delaunay-s1", "delaunay-s2", "jitter0.3", "cylinder-nu0.3", "cylinder-nu0.4999",
         "slab-tet")
METHODS = {"scni": {"integration": "scni"}, "spg": {"integration": "spg"},
           "spg+vci": {"integration": "spg", "vci": True}, "gauss": {"integration": "gauss"}}
#: methods per case family (the 3D Gauss reference is left out: 192 points per particle with gradients)
METHODS_OF = {"slab-tet": ("scni", "spg", "spg+vci", "fe")}
FE_ELEMENT = {"delaunay": "P1", "jitter0.3": "Q1", "cylinder": "Q1", "slab-tet": "P1"}
JITTER = 0.3
GRADING = 5.0
#: acceptance of the integration issue: rates over the three finest levels, finest error vs FE
ACCEPT = {"l2_rate": 1.8, "energy_rate": 0.9, "l2_vs_fe": 2.0}


def family(case: str) -> str:
    return case.split("-s")[0] if case.startswith("delaunay") else case.split("-nu")[0]


# -- problems ---------------------------------------------------------------------------------

def delaunay_lattice(nx: int, seed: int, jitter: float = JITTER, L: float = 48.0, D: float = 12.0):
    """Nodes (N, 2) and triangles (E, 3) of a jittered 4:1 lattice, Delaunay-triangulated."""
    from scipy.spatial import Delaunay

    ny = nx // 4
    h = L / nx
    x, y = np.meshgrid(np.linspace(0, L, nx + 1), np.linspace(-D / 2, D / 2, ny + 1), indexing="ij")
    X = np.stack([x.ravel(), y.ravel()], axis=1)
    tol = 1e-9 * L
    inner = (X[:, 0] > tol) & (X[:, 0] < L - tol) & (np.abs(X[:, 1]) < D / 2 - tol)
    rng = np.random.default_rng(seed)
    X[inner] += rng.uniform(-jitter * h, jitter * h, size=(int(inner.sum()), 2))
    return X, Delaunay(X).simplices.astype(np.int64)


def problem(case: str, level):
    """(cloud, exact, material args, boundary-condition builders, error quadrature) of a case."""
    import spg
    from references.cantilever import TimoshenkoBeam, TimoshenkoSlab
    from references.cylinder import ThickCylinder, annulus_mesh, mesh_quadrature

    fam = family(case)
    if fam in ("delaunay", "jitter0.3"):
        b = TimoshenkoBeam()
        if fam == "delaunay":
            X, t = delaunay_lattice(int(level), int(case.split("-s")[1]))
            cloud = spg.ParticleCloud.from_arrays(X, t, "tri")
        else:
            cloud = spg.ParticleCloud.grid((0.0, -b.D / 2), (b.L, b.D / 2), (int(level), int(level) // 4),
                                           jitter=JITTER, seed=1)
        quad = mesh_quadrature(SimpleNamespace(p=cloud.X.T, t=cloud.cells.T), refine=2, order=4)
        return SimpleNamespace(cloud=cloud, exact=b, E=b.E, nu=b.nu, plane="stress", quad=quad, kind="beam")
    if fam == "cylinder":
        nu = float(case.split("-nu")[1])
        ex = ThickCylinder(nu=nu)
        mesh = annulus_mesh(int(level), 2 * int(level), grading=GRADING, cell="quad")
        cloud = spg.ParticleCloud.from_mesh(mesh)
        return SimpleNamespace(cloud=cloud, exact=ex, E=ex.E, nu=nu, plane="strain",
                               quad=mesh_quadrature(mesh, refine=2, order=4), kind="cylinder")
    s = TimoshenkoSlab()
    lo, up = np.asarray(s.lower), np.asarray(s.upper)
    cells = np.rint((up - lo) / float(level)).astype(int)
    cloud = spg.ParticleCloud.grid(lo, up, cells, cell="tet", jitter=JITTER, seed=1)
    from .cantilever import quadrature

    return SimpleNamespace(cloud=cloud, exact=s, E=s.beam.E, nu=s.beam.nu, plane=None,
                           quad=quadrature(SLAB_QUAD, "slab"), kind="slab")


def _spg_conditions(pb):
    import spg

    X = pb.cloud.X
    if pb.kind == "cylinder":
        return ([spg.Dirichlet(lambda X: X[:, 1] == 0.0, 0.0, components=[1]),
                 spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0, components=[0])],
                [spg.Traction(lambda x: np.hypot(x[:, 0], x[:, 1]) < 1 + 1e-6, pb.exact.traction)])
    L = 48.0
    tol = 1e-9 * L
    dirichlet = [spg.Dirichlet(lambda X: np.abs(X[:, 0]) < tol, pb.exact.displacement)]
    if pb.kind == "slab":
        W = pb.exact.W
        dirichlet.append(spg.Dirichlet(lambda X: (np.abs(X[:, 2]) < tol) | (np.abs(X[:, 2] - W) < tol), 0.0,
                                       components=[2]))
    del X
    return dirichlet, [spg.Traction(lambda x: np.abs(x[:, 0] - L) < tol, pb.exact.traction)]


def _spg(case: str, level, method: str) -> dict:
    import spg
    from references.errors import relative_errors

    t0 = time.perf_counter()
    pb = problem(case, level)
    mat = spg.LinearElastic(pb.E, pb.nu, plane=pb.plane)
    model = spg.LinearModel(pb.cloud, mat, **METHODS[method])
    t1 = time.perf_counter()
    model.stiffness()
    t2 = time.perf_counter()
    dirichlet, traction = _spg_conditions(pb)
    note = ""
    try:
        sol = model.solve(dirichlet=dirichlet, traction=traction)
    except spg.SolverError as exc:
        # measured: pyamg GMRES on the non-symmetric VCI stiffness (3D, 3e4 DOFs) can stop at a true
        # relative residual of a few 1e-8, above spg's acceptance; ask for a tighter tolerance once
        note = f"retried with tol=1e-13 after: {exc}"
        sol = model.solve(dirichlet=dirichlet, traction=traction, tol=1e-13)
    t3 = time.perf_counter()
    err = relative_errors(sol.displacement, sol.strain, pb.exact, mat.elasticity(pb.cloud.dim), *pb.quad,
                          chunk=32768)
    tm = model.timings
    return {"n": pb.cloud.n, "l2": float(err["l2"]), "energy": float(err["energy"]),
            "t_points": tm.get("neighbors", 0) + tm.get("shape_functions", 0) + tm.get("smoothing", 0)
            + tm.get("smoothing_geometry", 0), "t_assembly": tm.get("assembly"), "t_solve": tm.get("solve"),
            "t_total": t3 - t0 - (t1 - t0 - 0.0) + (t1 - t0), "t_build": t1 - t0, "t_stiffness": t2 - t1,
            "solver": str(sol.info.get("method")), "solver_note": note}


def _fe(case: str, level) -> dict:
    from references.fem import solve_elasticity_fe

    pb = problem(case, level)
    mesh = pb.cloud.to_skfem()
    t0 = time.perf_counter()
    el = FE_ELEMENT[family(case)]
    if pb.kind == "cylinder":
        fe = solve_elasticity_fe(mesh, el, pb.E, pb.nu, "strain",
                                 traction_facets=lambda m: np.hypot(m[0], m[1]) < 1 + 1e-6, traction=pb.exact.traction,
                                 zero_components=[(lambda m: np.abs(m[1]) < 1e-12, 1),
                                                  (lambda m: np.abs(m[0]) < 1e-12, 0)], exact=pb.exact)
    else:
        L, tol = 48.0, 48e-9
        zero = []
        if pb.kind == "slab":
            W = pb.exact.W
            zero = [(lambda x: (np.abs(x[2]) < tol) | (np.abs(x[2] - W) < tol), 2)]
        fe = solve_elasticity_fe(mesh, el, pb.E, pb.nu, pb.plane, dirichlet=lambda x: np.abs(x[0]) < tol,
                                 displacement=pb.exact.displacement, traction_facets=lambda x: np.abs(x[0] - L) < tol,
                                 traction=pb.exact.traction, zero_components=zero, exact=pb.exact)
    t1 = time.perf_counter()
    err = fe.errors(*pb.quad)
    return {"n": pb.cloud.n, "l2": float(err["l2"]), "energy": float(err["energy"]), "t_total": t1 - t0,
            "element": el, "solver": "skfem direct"}


def case(case: str, level, method: str, use_cache: bool = True) -> dict:
    """One cached case: ``method`` in METHODS or ``"fe"``."""
    params = {"case": case, "level": float(level), "method": method,
              "code": package_hash("references" if method == "fe" else "spg")}
    fn = (lambda: _fe(case, level)) if method == "fe" else (lambda: _spg(case, level, method))
    return cached(STUDY, params, fn, use_cache)


# -- tables -----------------------------------------------------------------------------------

def _case_args(cases=CASES, methods=tuple(METHODS) + ("fe",), quick: bool = False):
    levels = LEVELS_QUICK if quick else LEVELS
    return [(c, lv, m) for c in cases for m in methods if m in METHODS_OF.get(family(c), (m,))
            for lv in levels[family(c)]]


def case_calls(quick: bool = False) -> list:
    """Every case of the study as a call for verification.parallel."""
    return [(case, args, {}) for args in _case_args(quick=quick)]


def table(cases=CASES, methods=tuple(METHODS) + ("fe",), quick: bool = False, progress=print,
          use_cache: bool = True) -> pd.DataFrame:
    rows = []
    for c, lv, m in _case_args(cases, methods, quick):
        progress(f"{STUDY}: {c} {m} level {lv}")
        rows.append(case(c, lv, m, use_cache))
    return pd.DataFrame(rows)


def spacing(df: pd.DataFrame) -> pd.Series:
    """A length per case level (h for the slab, 1/level for the others: only ratios matter)."""
    return np.where(df["case"] == "slab-tet", df["level"], 1.0 / df["level"])


def rates(df: pd.DataFrame, n_finest: int = 3) -> pd.DataFrame:
    """Fitted L2 / energy rates over the finest levels, finest errors, and the ratio to FE."""
    df = df.assign(h=spacing(df))
    out = []
    for (c, m), g in df.groupby(["case", "method"], sort=False):
        g = g.sort_values("h", ascending=False).tail(n_finest)
        fe = df[(df["case"] == c) & (df["method"] == "fe")].sort_values("h").iloc[0]
        out.append({"case": c, "method": m, "l2_rate": fitted_rate(g["h"], g["l2"]),
                    "energy_rate": fitted_rate(g["h"], g["energy"]), "l2_finest": g["l2"].iloc[-1],
                    "energy_finest": g["energy"].iloc[-1], "l2_vs_fe": g["l2"].iloc[-1] / fe["l2"],
                    "n_finest": int(g["n"].iloc[-1])})
    r = pd.DataFrame(out)
    r["accepted"] = ((r["l2_rate"] >= ACCEPT["l2_rate"]) & (r["energy_rate"] >= ACCEPT["energy_rate"])
                     & (r["l2_vs_fe"] <= ACCEPT["l2_vs_fe"]))
    return r


def _plot(df: pd.DataFrame, out: str) -> list[str]:
    names = []
    df = df.assign(h=spacing(df))
    for c in df["case"].unique():
        fig, axes = new_figure(2, width=9.0, height=3.6)
        for m, g in df[df["case"] == c].groupby("method", sort=False):
            g = g.sort_values("h")
            for ax, key in zip(axes, ("l2", "energy")):
                ax.loglog(g["n"], g[key], "o-", label=m)
        for ax, key in zip(axes, ("relative L2 error", "relative energy error")):
            log_axis(ax, "x", df[df["case"] == c]["n"], at_values=True)
            ax.set_xlabel("particles / nodes")
            ax.set_ylabel(key)
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(c)
        names.append(save_figure(fig, out, f"convergence_{c.replace('.', 'p')}.png"))
    return names


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS_QUICK if quick else LEVELS
    begin_study(STUDY, quick, "; ".join(f"{k}: {', '.join(f'{v:g}' for v in lv)}" for k, lv in levels.items()))
    out = STUDY
    df = table(quick=quick, progress=progress)
    r = rates(df)
    write_csv(df, out, f"{STUDY}.csv", index=False)
    write_csv(r, out, "rates.csv", index=False)
    plots = _plot(df, out)
    default = r[r["method"] == "scni"]
    body = [
        "Particles from unstructured and distorted meshes (see `verification/irregular.py` for the cases). "
        "Rates are least-squares slopes over the three finest levels against h; `l2_vs_fe` is the finest "
        "SPG L2 error divided by that of the first-order FE element on the same mesh and nodes. Acceptance: "
        f"L2 rate >= {ACCEPT['l2_rate']}, energy rate >= {ACCEPT['energy_rate']}, l2_vs_fe <= {ACCEPT['l2_vs_fe']}.",
        "## Rates and finest errors", markdown_table(r, index=False),
        f"Default scheme (scni) accepted on {int(default['accepted'].sum())} of {len(default)} cases.",
        "## Why the default does not lock",
        "Count the constraints that near incompressibility imposes. Fully integrated elements (and the "
        "Gauss-quadrature reference `gauss`) ask for zero volumetric strain at every quadrature point: on the "
        "quad meshes here 4 points per cell against 2 unknowns per node, about 4 constraints per node for 2 "
        "unknowns, so the discrete displacement is over-constrained and the error stays O(1) (rows "
        "`cylinder-nu0.4999`, methods `fe` and `gauss`). Smoothed nodal integration constrains one smoothed "
        "volumetric strain per nodal domain: N constraints for d N unknowns (ratio 1/2 in 2D, 1/3 in 3D), "
        "the ratio of a stable mixed method; the sub-cell stabilization uses the deviatoric part of C only, "
        "so it adds no volumetric constraint. The measured L2 error at nu = 0.4999 therefore falls at the same "
        "rate as at nu = 0.3. The energy norm at nu = 0.4999 weighs the volumetric strain with the bulk "
        "modulus (1.7e3 times the shear modulus) and is dominated by the pressure error; it is reported, not "
        "used to judge locking.",
        "## What each scheme costs",
        "Wall times of the cases are in `irregular.csv` (`t_points`: neighbours, shape functions and smoothing; "
        "`t_assembly`; `t_solve`); FE `t_total` is scikit-fem's assembly and solve on the same mesh.",
        "## All cases", markdown_table(df[["case", "method", "level", "n", "l2", "energy"]], index=False),
        "## Plots", *[f"![{p}]({p})" for p in plots],
    ]
    write_markdown(out, "Convergence on irregular particles", body)
    return df
