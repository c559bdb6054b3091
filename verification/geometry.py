"""Real geometry: non-convex bodies, a slit, a gap, against finite elements on the same nodes.

Every case is a linear elastic body (E = 1, nu = 0.3, plane strain in 2D) whose particles are
the nodes of a mesh; the same mesh is solved by scikit-fem with the first-order element
(P1 / Q1, "fe"), and a reference by scikit-fem P2 on the mesh refined once more than the
finest level ("ref"; 3D: P2 on the refined mesh of the level). Measured: the relative
discrete L2 error of the displacement at the particles,
``sqrt(sum_I |u_h(X_I) - u_ref(X_I)|^2 / sum_I |u_ref(X_I)|^2)``, for spg and for FE.

Cases:

* ``lshape``: [0, 2]^2 minus (1, 2]^2, n cells per unit length (quads, or each quad split in
  two triangles), clamped (u = 0) on the two re-entrant faces x = 1 and y = 1 (concave: the
  convex approximation does not interpolate there, so the data is imposed by Nitsche's method,
  :mod:`spg.statics.nitsche`), traction (0, -0.1) on the left edge x = 0.
* ``slit``: the unit square with a slot of width 1e-3 from x = 0 to the tip (0.5, 0.5) (the
  nodes of the slot's lower face are duplicated 1e-3 below the upper ones; the last cell
  tapers to the tip), clamped on y = 0, traction (0, 0.1) on y = 1 (the slot opens). Kernel
  supports reach across the slot unless ``visibility=True``.
* ``gap``: two unit squares 1e-3 apart along x, each clamped on its own left edge and loaded
  by the traction (0.1, 0.03) on its own right edge.
* ``beams``: scikit-fem's ``beams.msh`` (a portal frame, 289 nodes, tetrahedra; BSD-3-Clause,
  tests/data/meshes), clamped on the legs' bottom z = 0, pressure 0.01 on the top z = 1;
  ``beams-inner``: clamped instead on the legs' inner faces y = 0.2 and y = 2.2 below the lower
  cross beam (z <= 0.3; concave faces), the same load. One level: the P2 reference of a refined
  level (twice-refined mesh, about 4e5 DOFs) would not fit the report job.

spg methods: ``scni`` (the library default), ``scni+vis`` (with ``visibility=True``) and
``spg+vci+vis`` (multiple nodal stress points with VCI and visibility).

Run: ``python -m verification --study geometry [--quick]``.
"""
from __future__ import annotations

import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from .common import (begin_study, cached, fitted_rate, log_axis, markdown_table, new_figure, save_figure, write_csv,
                     write_markdown)

STUDY = "geometry"
E, NU = 1.0, 0.3
SLOT = 1e-3
GAP = 1e-3
BEAMS = Path(__file__).resolve().parents[1] / "tests" / "data" / "meshes" / "beams.msh"
LEVELS = {"lshape": (4, 8, 16, 32), "slit": (8, 16, 32, 64), "gap": (4, 8, 16, 32), "beams": (0,)}
LEVELS_QUICK = {"lshape": (4, 8), "slit": (8, 16), "gap": (4, 8), "beams": (0,)}
CASES = {"lshape-quad": "lshape", "lshape-tri": "lshape", "slit": "slit", "gap": "gap", "beams": "beams",
         "beams-inner": "beams"}
METHODS = {"scni": {}, "scni+vis": {"visibility": True},
           "spg+vci+vis": {"integration": "spg", "vci": True, "visibility": True}}


# -- meshes (node arrays + cells, shared by spg and scikit-fem) --------------------------------

def _grid(lo, hi, n):
    """Nodes (P, 2) and quad cells (C, 4) (counter-clockwise) of an n[0] x n[1] grid."""
    xs, ys = np.linspace(lo[0], hi[0], n[0] + 1), np.linspace(lo[1], hi[1], n[1] + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    p = np.stack([X.ravel(), Y.ravel()], axis=1)
    idx = np.arange(p.shape[0]).reshape(n[0] + 1, n[1] + 1)
    q = np.stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()], axis=1)
    return p, q


def _compact(p, cells):
    used = np.unique(cells)
    remap = np.full(p.shape[0], -1)
    remap[used] = np.arange(used.size)
    return p[used], remap[cells]


def _split(q):
    """Quads -> two counter-clockwise triangles each (diagonal 0-2)."""
    return np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])


def lshape_mesh(n: int, cell: str = "quad"):
    p, q = _grid((0, 0), (2, 2), (2 * n, 2 * n))
    c = p[q].mean(axis=1)
    p, q = _compact(p, q[~((c[:, 0] > 1) & (c[:, 1] > 1))])
    return p, (q if cell == "quad" else _split(q)), cell


def slit_mesh(n: int):
    """Unit square, n x n quads (n divisible by 2), slot from x = 0 to the tip (0.5, 0.5)."""
    if n % 2:
        raise ValueError("slit_mesh needs an even n")
    p, q = _grid((0, 0), (1, 1), (n, n))
    m = n // 2
    idx = np.arange(p.shape[0]).reshape(n + 1, n + 1)
    lower = idx[:m, m]  # slot nodes on y = 0.5 with x < 0.5 (the tip node at x = 0.5 is shared)
    dup = p.shape[0] + np.arange(lower.size)
    p = np.concatenate([p, p[lower] - [0.0, SLOT]])
    cells_below = np.flatnonzero(p[q].mean(axis=1)[:, 1] < 0.5)
    sub = q[cells_below]
    for a, b in zip(lower, dup):
        sub[sub == a] = b
    q = q.copy()
    q[cells_below] = sub
    return p, q, "quad"


def gap_mesh(n: int):
    p, q = _grid((0, 0), (1, 1), (n, n))
    return np.concatenate([p, p + [1.0 + GAP, 0.0]]), np.concatenate([q, q + p.shape[0]]), "quad"


def beams_mesh(refine: int):
    import meshio

    m = meshio.read(BEAMS)
    tets = np.concatenate([c.data for c in m.cells if c.type == "tetra"])
    p, t = _compact(m.points[:, :3].astype(float), tets)
    if refine:
        import skfem

        mesh = skfem.MeshTet(p.T, t.T).refined(refine)
        p, t = mesh.p.T.copy(), mesh.t.T.copy()
    return p, t, "tet"


def skfem_mesh(p, cells, cell):
    import skfem

    cls = {"quad": skfem.MeshQuad, "tri": skfem.MeshTri, "tet": skfem.MeshTet}[cell]
    return cls(np.ascontiguousarray(p.T), np.ascontiguousarray(cells.T))


# -- the problems: particle predicates for spg, facet-midpoint predicates for scikit-fem ------

def problem(case: str):
    """``(clamp(X) -> bool, loaded(x) -> bool, traction (d,))``; X and x are (P, d) arrays."""
    tol = 1e-9
    if case.startswith("lshape"):
        def clamp(X):
            return ((np.abs(X[:, 0] - 1) < tol) & (X[:, 1] >= 1 - tol)) | ((np.abs(X[:, 1] - 1) < tol) & (X[:, 0] >= 1 - tol))
        return clamp, lambda x: np.abs(x[:, 0]) < tol, np.array([0.0, -0.1])
    if case == "slit":
        return lambda X: np.abs(X[:, 1]) < tol, lambda x: np.abs(x[:, 1] - 1) < tol, np.array([0.0, 0.1])
    if case == "gap":
        xb = 1.0 + GAP
        return (lambda X: (np.abs(X[:, 0]) < tol) | (np.abs(X[:, 0] - xb) < tol),
                lambda x: (np.abs(x[:, 0] - 1) < tol) | (np.abs(x[:, 0] - xb - 1) < tol), np.array([0.1, 0.03]))
    if case == "beams":
        return lambda X: np.abs(X[:, 2]) < tol, lambda x: np.abs(x[:, 2] - 1) < tol, np.array([0.0, 0.0, -0.01])
    if case == "beams-inner":
        return ((lambda X: ((np.abs(X[:, 1] - 0.2) < tol) | (np.abs(X[:, 1] - 2.2) < tol)) & (X[:, 2] <= 0.3 + tol)),
                lambda x: np.abs(x[:, 2] - 1) < tol, np.array([0.0, 0.0, -0.01]))
    raise ValueError(f"unknown case {case!r}")


def mesh_of(case: str, level):
    if case.startswith("lshape"):
        return lshape_mesh(level, case.split("-")[1])
    if case == "slit":
        return slit_mesh(level)
    if case == "gap":
        return gap_mesh(level)
    return beams_mesh(level)


def _facet_pred(pred):
    return lambda x: pred(np.asarray(x).T)  # scikit-fem passes facet midpoints as (d, F)


def solve_fe(case: str, p, cells, cell, element: str):
    from references.fem import solve_elasticity_fe

    clamp, loaded, t = problem(case)
    mesh = skfem_mesh(p, cells, cell)
    d = p.shape[1]
    return solve_elasticity_fe(mesh, element, E, NU, plane="strain" if d == 2 else None,
                               dirichlet=_facet_pred(clamp), displacement=lambda x: np.zeros((len(x), d)),
                               traction_facets=_facet_pred(loaded), traction=lambda x, n: np.tile(t, (len(x), 1)))


@lru_cache(maxsize=8)
def reference(case: str, levels: tuple) -> "object":
    """scikit-fem P2 (Q2 on quads) on the finest 2D mesh refined once (3D: beams.msh refined
    once more than the finest level)."""
    if CASES[case] == "beams":
        p, c, cell = beams_mesh(max(levels) + 1)
    else:
        p, c, cell = mesh_of(case, max(levels))
        m = skfem_mesh(p, c, cell).refined(1)
        p, c = m.p.T.copy(), m.t.T.copy()
    return solve_fe(case, p, c, cell, "P2" if cell in ("tri", "tet") else "Q2")


def solve_spg(case: str, p, cells, cell, method: str):
    import spg

    clamp, loaded, t = problem(case)
    d = p.shape[1]
    cloud = spg.ParticleCloud.from_arrays(p, cells, cell)
    mat = spg.LinearElastic(E, NU, plane="strain" if d == 2 else None)
    model = spg.LinearModel(cloud, mat, **METHODS[method])
    sol = model.solve(dirichlet=[spg.Dirichlet(clamp, 0.0)], traction=[spg.Traction(loaded, t)])
    return sol.nodal_displacement, model


def _err(u, ref):
    return float(np.sqrt(np.sum((u - ref) ** 2) / np.sum(ref ** 2)))


def run_case(case: str, level, levels) -> dict:
    """Errors of every method and of FE for one case and level (see the module docstring)."""
    p, cells, cell = mesh_of(case, level)
    t0 = time.perf_counter()
    ref = reference(case, tuple(levels))
    uref = ref.displacement(p)
    out = {"particles": int(p.shape[0]), "t_ref": time.perf_counter() - t0}
    fe = solve_fe(case, p, cells, cell, "P1" if cell in ("tri", "tet") else "Q1")
    out["fe"] = _err(fe.displacement(p), uref)
    for method in METHODS:
        t0 = time.perf_counter()
        u, model = solve_spg(case, p, cells, cell, method)
        out[method] = _err(u, uref)
        out[f"t_{method}"] = time.perf_counter() - t0
        out[f"nitsche_{method}"] = int(model.counts.get("nitsche_points", 0))
    return out


def case_result(case: str, level, levels) -> dict:
    """One cached case."""
    key = {"study": STUDY, "case": case, "level": level, "levels": list(levels)}
    return cached(STUDY, key, lambda: run_case(case, level, levels))


def case_calls(quick: bool = False) -> list:
    """Every case as a call for verification.parallel."""
    levels = LEVELS_QUICK if quick else LEVELS
    return [(case_result, (case, lv, tuple(levels[fam])), {}) for case, fam in CASES.items() for lv in levels[fam]]


def table(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS_QUICK if quick else LEVELS
    rows = []
    for case, family in CASES.items():
        for level in levels[family]:
            res = case_result(case, level, tuple(levels[family]))
            progress(f"geometry {case} level {level}: fe {res['fe']:.3g} "
                     + " ".join(f"{m} {res[m]:.3g}" for m in METHODS))
            rows.append(res)
    return pd.DataFrame(rows)


def _plot(df: pd.DataFrame) -> str:
    """Error against particle count per 2D case (beams has one level and is left to the table)."""
    cases = [c for c in CASES if CASES[c] != "beams"]
    fig, axes = new_figure(ncols=len(cases), width=3.6, height=3.4)
    for ax, case in zip(axes, cases):
        sub = df[df.case == case].sort_values("particles")
        for m, style in [("fe", "k-o"), ("scni", "C0--s"), ("scni+vis", "C1-^"), ("spg+vci+vis", "C2-v")]:
            ax.plot(sub.particles, sub[m], style, label=m, ms=4)
        log_axis(ax, "x", sub.particles, at_values=True)
        log_axis(ax, "y", sub[["fe", *METHODS]].to_numpy().ravel())
        ax.set_title(case, fontsize=9)
        ax.set_xlabel("particles (= FE nodes)", fontsize=8)
    axes[0].set_ylabel("relative L2 error at the particles", fontsize=8)
    axes[0].legend(fontsize=7)
    return save_figure(fig, STUDY, "geometry.png")


def rates(df: pd.DataFrame) -> pd.DataFrame:
    """Fitted rates against h ~ particles^(-1/d) over all levels of each 2D case."""
    rows = []
    for case in CASES:
        sub = df[df.case == case]
        if len(sub) < 2:
            continue
        h = sub.particles.to_numpy(float) ** -0.5
        rows.append({"case": case, **{m: fitted_rate(h, sub[m]) for m in ("fe", *METHODS)}})
    return pd.DataFrame(rows)


def _span(v) -> str:
    v = np.asarray(v, float)
    return f"{v.min():.3g}" if v.min() == v.max() else f"{v.min():.3g} .. {v.max():.3g}"


def _summary(df: pd.DataFrame) -> str:
    """Sentences generated from the measured numbers."""
    out = []
    for case in ("slit", "gap"):
        sub = df[df.case == case]
        if len(sub):
            out.append(f"- {case}: without visibility the kernels reach across the opening and the error is "
                       f"{_span(sub.scni)} at every level (FE on the same nodes: {_span(sub.fe)}); with "
                       f"visibility scni errs {_span(sub['scni+vis'])}, i.e. {_span(sub['scni+vis'] / sub.fe)} "
                       f"times FE, and spg+vci+vis {_span(sub['spg+vci+vis'] / sub.fe)} times FE.")
    for case in ("lshape-quad", "lshape-tri", "beams", "beams-inner"):
        sub = df[df.case == case]
        if len(sub):
            out.append(f"- {case}: scni / FE = {_span(sub.scni / sub.fe)}, scni+vis / FE = "
                       f"{_span(sub['scni+vis'] / sub.fe)} (Nitsche points with scni: "
                       f"{_span(sub.nitsche_scni)}).")
    ls = df[df.case.str.startswith("lshape")]
    if len(ls) and (ls["scni+vis"] > ls.scni).any():
        out.append("- On the L-shape visibility makes scni less accurate (the functions of particles that "
                   "lose sight of a point at the re-entrant corner drop to zero there: visibility cuts the "
                   "supports discontinuously, Organ et al. 1996); it is off by default and meant for openings "
                   "(slits, gaps) that kernels must not cross.")
    return "\n".join(out)


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    levels = LEVELS_QUICK if quick else LEVELS
    begin_study(STUDY, quick, "; ".join(f"{k}: {', '.join(str(v) for v in lv)}" for k, lv in levels.items()))
    df = table(quick, progress)
    write_csv(df, STUDY, f"{STUDY}.csv", index=False)
    show = df[["case", "level", "particles", "fe", *METHODS]].copy()
    for m in METHODS:
        show[f"{m}/fe"] = df[m] / df["fe"]
    body = [
        "Non-convex bodies, a slit and a gap, against scikit-fem on the same nodes (see "
        "`verification/geometry.py` for the cases). Errors: relative discrete L2 error of the displacement at "
        "the particles against scikit-fem P2 (Q2 on quads) on a once-refined finest mesh; `fe` is the "
        "first-order element (P1 / Q1) on the same mesh and nodes as the particles. Levels: cells per unit "
        "length (2D), uniform refinements of beams.msh (3D). `scni` is the library default; `+vis` adds "
        "`visibility=True` (supports do not cross the outside of the body); Dirichlet data on the concave "
        "faces (lshape, beams-inner) is imposed by Nitsche's method (spg.statics.nitsche), automatically.",
        "## Errors", markdown_table(show, index=False, floatfmt=".3g"),
        "## Fitted rates (L2 at the particles against h ~ particles^(-1/2), all levels)",
        markdown_table(rates(df), index=False, floatfmt=".2f"),
        f"![errors against particle count]({_plot(df)})",
        "## Reading the table", _summary(df),
    ]
    write_markdown(STUDY, "Real geometry: non-convex bodies, slits and gaps", body)
    return df


if __name__ == "__main__":  # pragma: no cover
    from .common import Progress

    run(progress=Progress())
