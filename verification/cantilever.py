"""Convergence of SPG on the Timoshenko cantilever (2D) and its plane-strain slab (3D).

Problem (Timoshenko & Goodier; data set of Belytschko, Lu & Gu 1994; docs/method.md section 10): L = 48, D = 12, E = 3e7, nu = 0.3, P = 1000, plane stress.
The exact displacement is prescribed on the boundary particles of the whole edge x = 0 (GMF:
the edge is a face of the convex hull, so the weak Kronecker property makes the boundary
coefficients the boundary displacement), the exact parabolic traction ``beam.traction(x, n)``
is applied on x = L with :class:`spg.Traction`, top and bottom are free.

Cases
-----
* Levels ``h = 6, 3, 1.5, 0.75, 0.375, 0.1875`` (full run; quick run: 3, 1.5, 0.75) on
  ``nx : ny = 4 : 1`` particle grids ``ParticleCloud.grid((0, -6), (48, 6), (48/h, 12/h))``.
* Particle sets: ``regular`` and ``jitter0.3`` (interior particles moved by up to 0.3 h per
  axis, fixed seed :data:`JITTER_SEED`; boundary particles stay on the boundary).
* SPG schemes (GMF, dilation 1.5, beta 0.5, library defaults otherwise): ``dni``, ``spg``
  (multiple nodal stress points), ``spg+vci`` (the same with the variationally consistent
  correction of the nodal test gradients).
* FE references P1, Q1, P2 (:func:`references.fem.solve_cantilever_fe`) at the same h.

Every case is measured with ONE background Gauss rule shared by all methods
(:func:`references.errors.cantilever_quadrature`, 4 x 4 Gauss points on cells 4 times finer
than the finest level), never with the method's own quadrature: relative L2 and energy
errors, tip deflection ``u_y(48, 0)`` (exact 0.0089000), DOFs and wall times split into set-up
(cloud + neighbours + shape functions; FE: mesh and basis), assembly (stiffness, including the
VCI correction vectors) and solve (loads, boundary conditions, linear solve).

The 3D slab (:class:`references.cantilever.TimoshenkoSlab`, W = 3): ``u_z = 0`` on both z faces
(Dirichlet ``components=[2]``, hull faces), exact displacement on x = 0, exact traction on x = L,
at h = 1.5, 1.0, 0.75 (and 0.5 in the full run) for spg, spg+vci and FE Q1 / P1.

Run:  python -m verification --study cantilever [--quick]     (writes reports/cantilever/)
"""
from __future__ import annotations

import os
import time
from functools import lru_cache

import numpy as np
import pandas as pd

from .common import (begin_study, cached, code_state, environment, fitted_rate, log_axis, markdown_table, new_figure,
                     package_hash, pairwise_rates, save_figure, slope_triangle, write_csv, write_markdown)

STUDY = "cantilever"

#: mesh-size levels of the report job and of the quick run (2D)
LEVELS_FULL = (6.0, 3.0, 1.5, 0.75, 0.375, 0.1875)
LEVELS_QUICK = (3.0, 1.5, 0.75)
#: slab levels (h must divide L = 48, D = 12 and W = 3)
SLAB_LEVELS_FULL = (1.5, 1.0, 0.75, 0.5)
SLAB_LEVELS_QUICK = (1.5, 1.0, 0.75)

#: particle set name -> jitter fraction of h
PARTICLE_SETS = {"regular": 0.0, "jitter0.3": 0.3}
JITTER_SEED = 1

#: SPG scheme name -> LinearModel keyword arguments (library defaults otherwise). ``scni`` is the
#: library default (stabilized conforming nodal integration, beta 1); the point rules are pinned to
#: the seed paper's configuration (axis layout, beta 0.5 below) so that their numbers do not move
#: with the library defaults; the ablation study compares the options.
SPG_SCHEMES = {
    "scni": {"integration": "scni", "beta": 1.0},
    "dni": {"integration": "dni", "vci": False},
    "spg": {"integration": "spg", "vci": False, "stress_points": "axis"},
    "spg+vci": {"integration": "spg", "vci": True, "stress_points": "axis"},
}
FE_ELEMENTS = ("P1", "Q1", "P2")
SLAB_SPG = ("scni", "spg", "spg+vci")
SLAB_FE = ("Q1", "P1")
DILATION = 1.5
BETA = 0.5

#: expected asymptotic rates of a stable, linearly consistent method (docs/method.md section 10)
EXPECTED = {"l2": 2.0, "energy": 1.0}
#: accepted band below the expected rate (10 %)
RATE_BAND = 0.1
TIP_EXACT = 0.0089000  # docs/method.md section 10; re-derived by TimoshenkoBeam.tip_deflection

#: background quadrature specs: cells of size h_min / refine, order^d Gauss points per cell
QUAD_FULL = {"h_min": 0.1875, "refine": 2, "order": 4}
QUAD_QUICK = {"h_min": 0.75, "refine": 4, "order": 4}
SLAB_QUAD_FULL = {"h_min": 0.5, "refine": 2, "order": 3}
SLAB_QUAD_QUICK = {"h_min": 0.75, "refine": 2, "order": 3}


# -- problem data -----------------------------------------------------------------------------

def beam():
    """The standard Timoshenko cantilever (plane stress)."""
    from references.cantilever import TimoshenkoBeam

    return TimoshenkoBeam()


def slab():
    """The 3D plane-strain slab of thickness W = 3 built from the standard beam."""
    from references.cantilever import TimoshenkoSlab

    return TimoshenkoSlab()


@lru_cache(maxsize=4)
def _quadrature(kind: str, h_min: float, refine: int, order: int):
    from references.errors import cantilever_quadrature

    exact = beam() if kind == "beam" else slab()
    return cantilever_quadrature(exact, h_min=h_min, refine=refine, order=order)


def quadrature(spec: dict, kind: str = "beam"):
    """Background Gauss rule ``(points, weights)`` of a spec (cached in memory)."""
    return _quadrature(kind, float(spec["h_min"]), int(spec["refine"]), int(spec["order"]))


def quadrature_size(spec: dict, kind: str = "beam") -> int:
    """Number of points of a background rule (without building it)."""
    ex = beam() if kind == "beam" else slab()
    ext = np.asarray(ex.upper) - np.asarray(ex.lower)
    cells = np.maximum(1, np.ceil(ext * spec["refine"] / spec["h_min"] - 1e-9)).astype(int)
    return int(np.prod(cells)) * int(spec["order"]) ** len(ext)


# -- error evaluation -------------------------------------------------------------------------

class _SPGField:
    """Displacement and strain of an SPG solution at arbitrary interior points.

    One shape-function evaluation (with gradients) per point set serves both the displacement
    and the strain call that :func:`references.errors.relative_errors` makes for each chunk.
    Background Gauss points are strictly interior, so no boundary normals are needed.
    """

    def __init__(self, model, coefficients):
        self.model = model
        self.c = np.asarray(coefficients, float)
        self._x = None
        self._sf = None

    def _shape(self, x):
        if self._x is not x:
            self._sf = self.model.evaluate(x, gradients=True)
            self._x = x
        return self._sf

    def displacement(self, x):
        return self._shape(x).interpolate(self.c)

    def strain(self, x):
        G = self._shape(x).gradient(self.c)
        return 0.5 * (G + np.swapaxes(G, 1, 2))


def _load() -> float:
    try:
        return float(os.getloadavg()[0])
    except OSError:  # pragma: no cover
        return float("nan")


# -- one case ---------------------------------------------------------------------------------

def _spg_cantilever(scheme: str, h: float, particles: str, quad: dict) -> dict:
    import spg

    b = beam()
    jitter = PARTICLE_SETS[particles]
    load0 = _load()
    t0 = time.perf_counter()
    cloud = spg.ParticleCloud.grid((0.0, -0.5 * b.D), (b.L, 0.5 * b.D),
                                   (int(round(b.L / h)), int(round(b.D / h))), jitter=jitter, seed=JITTER_SEED)
    model = spg.LinearModel(cloud, spg.LinearElastic(b.E, b.nu, plane=b.plane), dilation=DILATION,
                            **{"beta": BETA, **SPG_SCHEMES[scheme]})
    model.shape_functions
    t1 = time.perf_counter()
    model.stiffness()
    t2 = time.perf_counter()
    tol = 1e-9 * b.L
    sol = model.solve(dirichlet=[spg.Dirichlet(lambda X: np.abs(X[:, 0]) < tol, b.displacement)],
                      traction=[spg.Traction(lambda x: np.abs(x[:, 0] - b.L) < tol, b.traction)])
    t3 = time.perf_counter()
    tip = float(sol.displacement(np.array([[b.L, 0.0]]))[0, 1])
    pts, w = quadrature(quad, "beam")
    f = _SPGField(model, sol.coefficients)
    from references.errors import relative_errors

    err = relative_errors(f.displacement, f.strain, b, b.elasticity(), pts, w)
    t4 = time.perf_counter()
    return {"kind": "spg", "particles_n": int(cloud.n), "dofs": int(2 * cloud.n), "l2": float(err["l2"]),
            "energy": float(err["energy"]), "tip": tip, "t_setup": t1 - t0, "t_assembly": t2 - t1,
            "t_solve": t3 - t2, "t_total": t3 - t0, "t_errors": t4 - t3,
            "t_neighbors": model.timings.get("neighbors"), "t_shape": model.timings.get("shape_functions"),
            "t_linsolve": model.timings.get("solve"), "solver": str(sol.info.get("method", "")),
            "nodal_points": str(getattr(model, "nodal_points", "centroid")),
            "stabilization": str(getattr(model, "stabilization", "full")), "load_avg": load0,
            "computed": time.strftime("%Y-%m-%d %H:%M:%S")}


def _fe_cantilever(element: str, h: float, quad: dict) -> dict:
    from references.fem import solve_cantilever_fe

    b = beam()
    load0 = _load()
    t0 = time.perf_counter()
    fe = solve_cantilever_fe(b, element, h)
    t1 = time.perf_counter()
    pts, w = quadrature(quad, "beam")
    err = fe.errors(pts, w)
    t2 = time.perf_counter()
    tm = fe.timings
    return {"kind": "fe", "particles_n": int(fe.nnodes), "dofs": int(fe.ndofs), "l2": float(err["l2"]),
            "energy": float(err["energy"]), "tip": float(fe.tip_deflection), "t_setup": tm["setup"],
            "t_assembly": tm["assembly"], "t_solve": tm["solve"],
            "t_total": tm["setup"] + tm["assembly"] + tm["solve"], "t_call": t1 - t0, "t_errors": t2 - t1,
            "solver": "skfem direct", "load_avg": load0, "computed": time.strftime("%Y-%m-%d %H:%M:%S")}


def cantilever_case(method: str, h: float, particles: str = "regular", quad: dict = QUAD_FULL,
                    use_cache: bool = True) -> dict:
    """Solve and measure one 2D cantilever case (cached per parameter set).

    Parameters
    ----------
    method : str
        An SPG scheme (:data:`SPG_SCHEMES`) or an FE element (:data:`FE_ELEMENTS`).
    h : float
        Particle / element spacing [length]; 48/h and 12/h must be integers.
    particles : str
        Particle set (:data:`PARTICLE_SETS`); FE always uses the regular mesh.
    quad : dict
        Background quadrature spec (``h_min``, ``refine``, ``order``).
    use_cache : bool
        Read a cached result if present (it is always written).

    Returns
    -------
    dict
        The parameters plus ``l2``, ``energy`` (relative errors), ``tip`` (u_y(L, 0)), ``dofs``,
        wall times ``t_setup``, ``t_assembly``, ``t_solve``, ``t_total`` [s] and diagnostics.
    """
    if method in SPG_SCHEMES:
        params = {"case": "cantilever2d", "method": method, "h": float(h), "particles": particles,
                  "jitter_seed": JITTER_SEED, "dilation": DILATION, "beta": BETA, "quad": dict(quad),
                  "code": package_hash("spg")}
        return cached(STUDY, params, lambda: _spg_cantilever(method, h, particles, quad), use_cache)
    if method in FE_ELEMENTS:
        params = {"case": "cantilever2d", "method": method, "h": float(h), "particles": "regular",
                  "quad": dict(quad), "code": package_hash("references")}
        out = cached(STUDY, params, lambda: _fe_cantilever(method, h, quad), use_cache)
        return {**out, "particles": particles}
    raise ValueError(f"unknown method {method!r}")


def _spg_slab(scheme: str, h: float, quad: dict) -> dict:
    import spg

    s = slab()
    lo, up = np.asarray(s.lower), np.asarray(s.upper)
    load0 = _load()
    t0 = time.perf_counter()
    cells = np.rint((up - lo) / h).astype(int)
    cloud = spg.ParticleCloud.grid(lo, up, cells, cell="hex")
    model = spg.LinearModel(cloud, spg.LinearElastic(s.beam.E, s.beam.nu, plane=None), dilation=DILATION,
                            **{"beta": BETA, **SPG_SCHEMES[scheme]})
    model.shape_functions
    t1 = time.perf_counter()
    model.stiffness()
    t2 = time.perf_counter()
    tol = 1e-9 * s.beam.L
    L, W = s.beam.L, s.W
    dirichlet = [spg.Dirichlet(lambda X: np.abs(X[:, 0]) < tol, s.displacement),
                 spg.Dirichlet(lambda X: (np.abs(X[:, 2]) < tol) | (np.abs(X[:, 2] - W) < tol), 0.0,
                               components=[2])]
    traction = [spg.Traction(lambda x: np.abs(x[:, 0] - L) < tol, s.traction)]
    note = ""
    try:
        sol = model.solve(dirichlet=dirichlet, traction=traction)
    except np.linalg.LinAlgError as exc:
        # workaround (measured at 1ee33c9): pyamg GMRES (VCI, non-symmetric, 5e4 DOFs) stops at
        # a true relative residual ~6e-8 > spg's 1e-8 acceptance; ask for a tighter tolerance
        note = f"retried with tol=1e-13 after: {exc}"
        sol = model.solve(dirichlet=dirichlet, traction=traction, tol=1e-13)
    t3 = time.perf_counter()
    tip = float(sol.displacement(np.array([[L, 0.0, 0.5 * W]]))[0, 1])
    pts, w = quadrature(quad, "slab")
    f = _SPGField(model, sol.coefficients)
    from references.errors import relative_errors

    err = relative_errors(f.displacement, f.strain, s, s.elasticity(), pts, w, chunk=32768)
    t4 = time.perf_counter()
    return {"kind": "spg", "particles_n": int(cloud.n), "dofs": int(3 * cloud.n), "l2": float(err["l2"]),
            "energy": float(err["energy"]), "tip": tip, "t_setup": t1 - t0, "t_assembly": t2 - t1,
            "t_solve": t3 - t2, "t_total": t3 - t0, "t_errors": t4 - t3,
            "solver": str(sol.info.get("method", "")), "iterations": sol.info.get("iterations"),
            "residual": sol.info.get("residual"), "solver_note": note,
            "nodal_points": str(getattr(model, "nodal_points", "centroid")),
            "stabilization": str(getattr(model, "stabilization", "full")), "load_avg": load0,
            "computed": time.strftime("%Y-%m-%d %H:%M:%S")}


def _fe_slab(element: str, h: float, quad: dict) -> dict:
    from references.fem import solve_slab_fe

    s = slab()
    load0 = _load()
    fe = solve_slab_fe(s, element, h)
    t1 = time.perf_counter()
    pts, w = quadrature(quad, "slab")
    err = fe.errors(pts, w)
    t2 = time.perf_counter()
    tm = fe.timings
    return {"kind": "fe", "particles_n": int(fe.nnodes), "dofs": int(fe.ndofs), "l2": float(err["l2"]),
            "energy": float(err["energy"]), "tip": float(fe.tip_deflection), "t_setup": tm["setup"],
            "t_assembly": tm["assembly"], "t_solve": tm["solve"],
            "t_total": tm["setup"] + tm["assembly"] + tm["solve"], "t_errors": t2 - t1,
            "solver": "skfem direct", "load_avg": load0, "computed": time.strftime("%Y-%m-%d %H:%M:%S")}


def slab_case(method: str, h: float, quad: dict = SLAB_QUAD_FULL, use_cache: bool = True) -> dict:
    """Solve and measure one 3D slab case (cached); same outputs as :func:`cantilever_case`.

    ``method`` is an SPG scheme (``"spg"``, ``"spg+vci"``, ...) or an FE element of
    :func:`references.fem.solve_slab_fe` (``"Q1"``, ``"P1"``, ...); ``tip`` is
    ``u_y(L, 0, W/2)`` (exact 0.008138, plane strain).
    """
    if method in SPG_SCHEMES:
        params = {"case": "slab3d", "method": method, "h": float(h), "dilation": DILATION, "beta": BETA,
                  "quad": dict(quad), "code": package_hash("spg")}
        return cached(STUDY, params, lambda: _spg_slab(method, h, quad), use_cache)
    params = {"case": "slab3d", "method": method, "h": float(h), "quad": dict(quad),
              "code": package_hash("references")}
    return cached(STUDY, params, lambda: _fe_slab(method, h, quad), use_cache)


def warm_up(progress=print) -> None:
    """Run tiny uncached cases once so that numba compilation is not in any timed case."""
    tiny = {"h_min": 6.0, "refine": 1, "order": 2}
    t0 = time.perf_counter()
    for particles in PARTICLE_SETS:
        for scheme in SPG_SCHEMES:
            _spg_cantilever(scheme, 6.0, particles, tiny)
    _fe_cantilever("Q1", 6.0, tiny)
    for scheme in SLAB_SPG:
        _spg_slab(scheme, 3.0, {"h_min": 3.0, "refine": 1, "order": 2})
    progress(f"{STUDY}: warm-up (numba compilation / disk cache load) {time.perf_counter() - t0:.1f} s")


# -- tables -----------------------------------------------------------------------------------

def cantilever_table(levels=LEVELS_FULL, quad: dict = QUAD_FULL, methods=None, particle_sets=None,
                     progress=print, use_cache: bool = True) -> pd.DataFrame:
    """All 2D cases of the given levels, with pairwise rates per (particle set, method).

    FE rows are repeated under every particle set (the FE mesh is always regular) so that each
    set's table and plot carry the FE references.
    """
    methods = list(SPG_SCHEMES) + list(FE_ELEMENTS) if methods is None else list(methods)
    particle_sets = list(PARTICLE_SETS) if particle_sets is None else list(particle_sets)
    rows = []
    for particles in particle_sets:
        for method in methods:
            for h in levels:
                r = cantilever_case(method, h, particles, quad, use_cache)
                progress(f"{STUDY}: {particles:9s} {method:8s} h={h:<7g} dofs={r['dofs']:7d} "
                         f"L2={r['l2']:.3e} energy={r['energy']:.3e} tip={r['tip']:.5e} t={r['t_total']:.2f} s")
                rows.append(r)
    return add_rates(pd.DataFrame(rows))


def slab_table(levels=SLAB_LEVELS_FULL, quad: dict = SLAB_QUAD_FULL, methods=None, progress=print,
               use_cache: bool = True) -> pd.DataFrame:
    """All slab cases of the given levels with pairwise rates per method."""
    methods = list(SLAB_SPG) + list(SLAB_FE) if methods is None else list(methods)
    rows = []
    for method in methods:
        for h in levels:
            r = slab_case(method, h, quad, use_cache)
            r["particles"] = "regular"
            progress(f"{STUDY}: slab {method:8s} h={h:<7g} dofs={r['dofs']:7d} L2={r['l2']:.3e} "
                     f"energy={r['energy']:.3e} tip={r['tip']:.5e} t={r['t_total']:.2f} s")
            rows.append(r)
    return add_rates(pd.DataFrame(rows))


def add_rates(df: pd.DataFrame) -> pd.DataFrame:
    """Add pairwise observed orders ``rate_l2`` / ``rate_energy`` (coarse to fine) per series."""
    df = df.sort_values(["particles", "method", "h"], ascending=[True, True, False]).reset_index(drop=True)
    df["rate_l2"] = np.nan
    df["rate_energy"] = np.nan
    for _, g in df.groupby(["particles", "method"], sort=False):
        df.loc[g.index, "rate_l2"] = pairwise_rates(g["h"], g["l2"])
        df.loc[g.index, "rate_energy"] = pairwise_rates(g["h"], g["energy"])
    df["tip_rel_err"] = df["tip"] / TIP_EXACT - 1.0 if "tip" in df else np.nan
    return df


SCHEME_ORDER = list(SPG_SCHEMES) + list(FE_ELEMENTS) + [m for m in SLAB_FE if m not in FE_ELEMENTS]


def _display(df: pd.DataFrame) -> pd.DataFrame:
    """Rows to show: FE only once (under ``regular``), methods in a fixed order."""
    keep = df[(df["kind"] == "spg") | (df["particles"] == "regular")] if "kind" in df else df
    order = {m: i for i, m in enumerate(SCHEME_ORDER)}
    keys = [k for k in ("_o", "particles", "h") if k == "_o" or k in keep]
    return keep.assign(_o=keep["method"].map(order)).sort_values(
        keys, ascending=[True, False, False][: len(keys)], kind="stable").drop(columns="_o")


def fitted_rates(df: pd.DataFrame, n_finest: int = 3) -> pd.DataFrame:
    """Least-squares rates over the ``n_finest`` finest levels of every (particles, method) series."""
    out = []
    for (particles, method), g in df.groupby(["particles", "method"], sort=False):
        g = g.sort_values("h").head(n_finest)
        out.append({"particles": particles, "method": method, "kind": g["kind"].iloc[0],
                    "levels": ", ".join(f"{h:g}" for h in g["h"]),
                    "rate_l2": fitted_rate(g["h"], g["l2"]), "rate_energy": fitted_rate(g["h"], g["energy"]),
                    "l2_finest": float(g["l2"].iloc[0]), "energy_finest": float(g["energy"].iloc[0]),
                    "tip_finest": float(g["tip"].iloc[0])})
    return pd.DataFrame(out)


# -- plots ------------------------------------------------------------------------------------

_STYLE = {"scni": ("C1", "*", "-"), "dni": ("C3", "v", "-"), "spg": ("C0", "o", "-"), "spg+vci": ("C2", "s", "-"),
          "P1": ("0.45", "^", "--"), "Q1": ("k", "D", "--"), "P2": ("C5", "x", ":")}


def line_style(method):
    return _STYLE.get(method, ("C1", "o", "-"))


def plot_convergence(df: pd.DataFrame, rates: pd.DataFrame, particles: str, name: str, title: str) -> str:
    """L2 and energy error vs h (log-log), one line per method, slope triangles 2 and 1."""
    fig, axes = new_figure(2, width=5.2, height=4.2)
    sub = df[df["particles"] == particles]
    for ax, key, slope in ((axes[0], "l2", 2.0), (axes[1], "energy", 1.0)):
        for method, g in sub.groupby("method", sort=False):
            g = g.sort_values("h")
            r = rates[(rates["particles"] == particles) & (rates["method"] == method)][f"rate_{key}"].iloc[0]
            c, m, ls = line_style(method)
            ax.loglog(g["h"], g[key], ls, color=c, marker=m, ms=5, label=f"{method} (rate {r:.2f})")
        hmin, hmax = sub["h"].min(), sub["h"].max()
        ymin = sub[key][sub[key] > 0].min()
        # a triangle about a fifth of the h range wide (at most 0.3 decades)
        slope_triangle(ax, hmin * 1.3, ymin * 1.6, slope, width=min(0.3, 0.2 * np.log10(hmax / hmin)))
        ax.set_xlabel("h")
        ax.set_ylabel("relative L2 error" if key == "l2" else "relative energy error")
        ax.set_title(f"{title}: {'L2' if key == 'l2' else 'energy'}", fontsize=10)
        ax.set_xlim(hmin / 1.5, hmax * 1.5)
        log_axis(ax, "x", sub["h"], at_values=True)
        log_axis(ax, "y", sub[key])
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
        ax.legend(fontsize=7, title="fitted over 3 finest", title_fontsize=7)
    return save_figure(fig, STUDY, name)


# -- report -----------------------------------------------------------------------------------

def _verdict(rate: float, key: str) -> str:
    target = EXPECTED[key]
    if not np.isfinite(rate):
        return "n/a"
    return "meets" if rate >= (1.0 - RATE_BAND) * target else "misses"


def _sentences(rates: pd.DataFrame, label: str) -> list[str]:
    lines = []
    for _, r in _display(rates).iterrows():
        vl, ve = _verdict(r["rate_l2"], "l2"), _verdict(r["rate_energy"], "energy")
        lines.append(f"- **{r['method']}** ({label} {r['particles']}, h = {r['levels']}): observed L2 rate "
                     f"{r['rate_l2']:.2f} ({vl} the expected 2 within 10 %, i.e. >= 1.8), energy rate "
                     f"{r['rate_energy']:.2f} ({ve} the expected 1, i.e. >= 0.9); finest-level errors "
                     f"{r['l2_finest']:.3e} (L2), {r['energy_finest']:.3e} (energy).")
    return lines


def _case_table(sub: pd.DataFrame, tip_exact: float) -> str:
    t = sub[["method", "h", "dofs", "l2", "rate_l2", "energy", "rate_energy", "tip", "t_setup", "t_assembly",
             "t_solve", "t_total"]].copy()
    t["tip err %"] = 100.0 * (t["tip"] / tip_exact - 1.0)
    t = t[["method", "h", "dofs", "l2", "rate_l2", "energy", "rate_energy", "tip", "tip err %", "t_setup",
           "t_assembly", "t_solve", "t_total"]]
    return markdown_table(t, index=False)


def _quadrature_check(df: pd.DataFrame, levels, quad: dict, progress) -> list[str]:
    """Re-measure two finest-level cases with a background rule half as fine (resolution check)."""
    h = min(levels)
    coarse = {**quad, "refine": max(1, quad["refine"] // 2)}
    rows = []
    for particles, method in (("regular", "spg"), ("jitter0.3", "spg+vci"), ("regular", "Q1")):
        fine = df[(df["particles"] == particles) & (df["method"] == method) & (df["h"] == h)].iloc[0]
        r = cantilever_case(method, h, particles, coarse)
        progress(f"{STUDY}: quadrature check {particles} {method} h={h:g}: L2 {r['l2']:.4e} vs {fine['l2']:.4e}")
        rows.append({"particles": particles, "method": method, "h": h, "l2 (rule)": fine["l2"],
                     "l2 (rule/2)": r["l2"], "energy (rule)": fine["energy"], "energy (rule/2)": r["energy"],
                     "rel. change l2": r["l2"] / fine["l2"] - 1.0,
                     "rel. change energy": r["energy"] / fine["energy"] - 1.0})
    return ["## Background-rule resolution check",
            f"The finest-level errors re-measured with a background rule of half the resolution (cells "
            f"{coarse['h_min'] / coarse['refine']:g} instead of {quad['h_min'] / quad['refine']:g}); small "
            "relative changes mean the reported errors do not depend on the measuring rule.",
            markdown_table(pd.DataFrame(rows), index=False, floatfmt=".4g")]


def level_summary(quick: bool = False) -> str:
    """The levels of a run (2D and slab h, background rules), for the provenance line."""
    lv, q = (LEVELS_QUICK, QUAD_QUICK) if quick else (LEVELS_FULL, QUAD_FULL)
    sl, sq = (SLAB_LEVELS_QUICK, SLAB_QUAD_QUICK) if quick else (SLAB_LEVELS_FULL, SLAB_QUAD_FULL)
    return (f"cantilever 2D h = {', '.join(f'{h:g}' for h in lv)} (background cells {q['h_min'] / q['refine']:g}); "
            f"slab 3D h = {', '.join(f'{h:g}' for h in sl)} (background cells {sq['h_min'] / sq['refine']:g})")


def run(quick: bool = False, progress=print) -> pd.DataFrame:
    """Run the cantilever and slab convergence studies and write ``reports/cantilever/``
    (``reports/quick/cantilever/`` if ``quick``).

    Parameters
    ----------
    quick : bool
        Small levels (2D: h = 3, 1.5, 0.75; slab: 1.5, 1.0, 0.75) and coarser background rules.
    progress : callable
        Receives one line per case.

    Returns
    -------
    pandas.DataFrame
        The 2D table (one row per particle set, method and level).
    """
    levels = LEVELS_QUICK if quick else LEVELS_FULL
    quad = QUAD_QUICK if quick else QUAD_FULL
    slab_levels = SLAB_LEVELS_QUICK if quick else SLAB_LEVELS_FULL
    slab_quad = SLAB_QUAD_QUICK if quick else SLAB_QUAD_FULL
    out = begin_study(STUDY, quick, level_summary(quick))
    state = code_state()
    warm_up(progress)
    df = cantilever_table(levels, quad, progress=progress)
    rates = fitted_rates(df)
    sdf = slab_table(slab_levels, slab_quad, progress=progress)
    srates = fitted_rates(sdf)

    write_csv(df, STUDY, "cantilever.csv", index=False)
    write_csv(sdf, STUDY, "slab.csv", index=False)
    write_csv(pd.concat([rates.assign(problem="cantilever2d"), srates.assign(problem="slab3d")]), STUDY,
              "rates.csv", index=False)
    figs = {p: plot_convergence(df, rates, p, f"convergence_{p}.png", f"cantilever, {p}") for p in PARTICLE_SETS}
    fig_slab = plot_convergence(sdf, srates, "regular", "convergence_slab.png", "slab 3D")

    b = beam()
    s = slab()
    env = environment()
    nq = quadrature_size(quad)
    nqs = quadrature_size(slab_quad, "slab")
    body = [
        "Timoshenko cantilever under end shear (Timoshenko & Goodier; Belytschko, Lu & Gu 1994; "
        "[docs/method.md](../../docs/method.md) section 10): L = 48, D = 12, E = 3e7, "
        "nu = 0.3, P = 1000, plane stress. Exact displacement on the boundary particles of the whole edge "
        "x = 0 (FE: at every DOF of x = 0), exact parabolic traction on x = L, top and bottom free. "
        f"Exact tip deflection u_y(48, 0) = {b.tip_deflection:.7f} (tabulated: 0.0089000), energy norm "
        f"{b.energy_norm:.5f}.",
        f"**Discretisations.** Particle grids nx:ny = 4:1, ParticleCloud.grid((0,-6),(48,6),(48/h,12/h)), "
        f"h = {', '.join(f'{h:g}' for h in levels)}; sets `regular` and `jitter0.3` (interior particles moved "
        f"by up to 0.3 h per axis, seed {JITTER_SEED}). SPG: GMF approximation, dilation {DILATION}, beta "
        f"{BETA}, library defaults otherwise (nodal points: `{df[df.kind == 'spg']['nodal_points'].iloc[0]}`, "
        f"stabilization: `{df[df.kind == 'spg'].get('stabilization', pd.Series(['full (default then)'])).fillna('full (default then)').iloc[0]}`); "
        "schemes `dni` (direct nodal integration), `spg` (multiple nodal stress points), `spg+vci` (with the "
        "variationally consistent correction of the test gradients). FE: scikit-fem P1, Q1, P2 on the regular "
        "mesh of the same h (the FE rows are repeated in the jittered table for comparison).",
        f"**Error measurement.** One background rule for every case: {quad['order']}x{quad['order']} "
        f"Gauss points on uniform cells of size {quad['h_min'] / quad['refine']:g} ({nq:,} points), i.e. "
        f"{quad['refine']} times finer than the finest level, never the method's own quadrature. Relative L2 "
        "error of the displacement and relative energy-norm error sqrt(int (e_h-e):C:(e_h-e)) / "
        "sqrt(int e:C:e). Rates: pairwise between consecutive levels and least-squares over the three "
        "finest levels. Expected for a stable, linearly consistent method: 2 (L2) and 1 (energy); "
        "'meets' below means within 10 % (>= 1.8 and >= 0.9).",
        "**Wall times** [s], single process on the machine below: set-up = cloud + integration rule + "
        "neighbours + shape functions (FE: mesh, bases, DOF sets); assembly = stiffness (SPG: stencils, "
        "VCI correction vectors and triplets); solve = loads, boundary conditions and the linear solve. "
        "numba compilation is excluded (a warm-up run of tiny cases precedes the study). "
        f"Code: {state}; case hashes {', '.join(sorted(set(df[df.kind == 'spg']['code'])))}. Machine: {env['cpu']}, {env['cores']} cores, numba threads "
        f"{env['numba_threads']}; other jobs may have shared the machine (the 1-min load average at the "
        "start of each case is in cantilever.csv, column load_avg).",
        "## Fitted rates over the three finest levels (2D)",
        markdown_table(_display(rates)[["particles", "method", "levels", "rate_l2", "rate_energy", "l2_finest",
                                        "energy_finest", "tip_finest"]], index=False, floatfmt=".4g"),
        "\n".join(_sentences(rates, "particles")),
        "FE rows are listed once (regular mesh); the FE mesh does not depend on the particle set.",
    ]
    for p in PARTICLE_SETS:
        body += [f"## Particle set `{p}`", f"![convergence {p}]({figs[p]})",
                 _case_table(_display(df[df["particles"] == p]), TIP_EXACT)]
    finest = _display(df[df["h"] == df["h"].min()])
    tip = finest[["particles", "method", "h", "tip"]].copy()
    tip["rel. error %"] = 100.0 * (tip["tip"] / TIP_EXACT - 1.0)
    body += ["## Tip deflection at the finest level",
             f"Exact u_y(48, 0) = {TIP_EXACT:.7f}. Target for the tests: within 0.5 %.",
             markdown_table(tip, index=False, floatfmt=".5g")]
    body += [
        "## 3D plane-strain slab",
        f"TimoshenkoSlab, W = {s.W:g}: u_z = 0 on z = 0 and z = W (SPG: Dirichlet components=[2] on the "
        "boundary particles of both z faces, which are hull faces), exact displacement on x = 0, exact "
        "traction on x = L, y faces free; plane-strain tip deflection "
        f"{s.tip_deflection:.6f} (tabulated: 0.008138). Regular hexahedral particle grids, "
        f"h = {', '.join(f'{h:g}' for h in slab_levels)}; FE Q1 (hexahedra) and P1 (tetrahedra) on the same "
        f"grids. Background rule: {slab_quad['order']}^3 Gauss points on cells of size "
        f"{slab_quad['h_min'] / slab_quad['refine']:g} ({nqs:,} points).",
        markdown_table(_display(srates)[["method", "levels", "rate_l2", "rate_energy", "l2_finest", "energy_finest",
                               "tip_finest"]], index=False, floatfmt=".4g"),
        "\n".join(_sentences(srates, "slab,")),
        f"![convergence slab]({fig_slab})",
        _case_table(_display(sdf), s.tip_deflection),
    ]
    body += _quadrature_check(df, levels, quad, progress)
    write_markdown(STUDY, "Cantilever convergence (2D) and plane-strain slab (3D)", body)
    progress(f"{STUDY}: wrote {out}")
    return df
