"""Ablation of the SPG options and the evidence for the library defaults (docs/method.md sections 4, 6, 10).

The options of :class:`spg.LinearModel` that the method leaves open are varied one factor at a
time around the library defaults (read at run time from :class:`spg.Options`),
plus three interaction grids:

* ``beta`` x ``dilation`` x ``stabilization`` (docs/method.md section 10: at D = 2.0, beta = 1/2 lets a
  weakly stabilized pair of modes intrude into the low spectrum);
* ``vci`` x ``stabilization`` x ``nodal_points`` (docs/method.md section 6: VCI is needed on irregular
  particles but interacts with near incompressibility);
* ``stress_points`` x ``beta`` x ``stabilization``.

Metrics of every variant, each against a reference that does not come from spg:

1. **Cantilever** (Timoshenko & Goodier; Belytschko, Lu & Gu 1994; docs/method.md section 10; plane stress, exact displacement on the boundary
   particles of x = 0, exact parabolic traction on x = L): relative L2 and energy errors
   (:func:`references.errors.relative_errors` on a 256 x 64 cell, 4 x 4 Gauss background grid) and
   the tip deflection at h = 1.5 and 0.75, regular and 30 %-jittered particles (seed 0); yardstick:
   Q1 FE on the same nodes (the jittered grid's own quadrilateral mesh).
2. **Free-square spectrum**: 12 x 12 particles (11 x 11 cells) on the unit square, E = 1,
   nu = 0.3, rho = 1, plane stress, lumped mass, all generalized eigenvalues of (K, M) (dense);
   intruders below cuts between converged scikit-fem P2 eigenvalues
   (:func:`references.modal.cut_between`, :func:`references.modal.intruder_count`), and the number
   of spurious modes among the first 20 (Q1 Rayleigh quotient of the mode / its eigenvalue > 5).
3. **Critical time step** ``dt = 2 / omega_max`` on the same square, relative to fully integrated
   Q1 FE with lumped mass on the same grid (:func:`references.rayleigh.q1_matrices`), and as the
   Courant number ``dt c_d / h``.
4. **Graded, curved boundary**: Lame thick cylinder (:class:`references.cylinder.ThickCylinder`,
   plane strain, nu = 0.3, quarter annulus a = 1, b = 2) on ``annulus_mesh(10, 20, grading)`` with
   grading 1 and 4, particles = mesh nodes, symmetry conditions on the hull faces x = 0 and y = 0,
   pressure as a traction on r = 1; errors with the polar Gauss rule ``exact.quadrature(40, 80, 4)``;
   yardstick: Q1 FE on the same mesh.
5. **Near incompressibility**: the same cylinder at nu = 0.4999: L2 error and the radial
   displacement error at r = 1.5 judge locking (the energy norm is dominated by the pressure and is
   reported only); fully integrated Q1 FE locks there.

The report ends with a "defaults" section: the library's accuracy requirements evaluated for the current
library defaults, for the recommended set :data:`RECOMMENDED` and for every variant, with the
measured numbers; where no variant meets every requirement it says so.

Run: ``python -m verification --study ablation [--quick]`` (writes ``reports/ablation/``).
"""
from __future__ import annotations

import time
from pathlib import Path
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pandas as pd
import scipy.linalg as sla
from scipy.spatial import cKDTree

import spg
from references.cantilever import TimoshenkoBeam
from references.cylinder import ThickCylinder, annulus_mesh
from references.errors import background_quadrature, relative_errors
from references.fem import solve_cantilever_fe, solve_elasticity_fe
from references.modal import cut_between, fe_free_spectrum, intruder_count
from references.rayleigh import q1_matrices

from .common import (begin_study, cached, code_state, log_axis, markdown_table, new_figure, package_hash,
                     pairwise_rates, save_figure, write_csv, write_markdown)

STUDY = "ablation"

#: option -> levels studied around the point-rule base :data:`POINT_BASE` (multiple nodal stress points)
FACTORS = {
    "beta": (0.5, 1.0),
    "stress_points": ("axis", "corner"),
    "stabilization": ("full", "deviatoric"),
    "vci": (False, True),
    "dilation": (1.2, 1.5, 1.8, 2.0, 2.5),
    "nodal_points": ("particle", "centroid"),
    "integration": ("spg", "dni"),
}
#: option -> levels studied around the library defaults (stabilized conforming nodal integration)
SCNI_FACTORS = {
    "beta": (0.0, 0.5, 1.0, 2.0),
    "stabilization": ("full", "deviatoric"),
    "dilation": (1.2, 1.5, 1.8, 2.0, 2.5),
    "nodal_points": ("particle", "centroid"),
    "integration": ("scni", "spg", "dni", "gauss"),
}
#: short names used in the variant labels
SHORT = {"beta": "beta", "stress_points": "sp", "stabilization": "stab", "vci": "vci", "dilation": "D",
         "nodal_points": "np", "integration": "int", "approximation": "approx", "support": "support"}

#: The point-rule configuration that was the library default before stabilized conforming nodal
#: integration replaced it (chosen by the previous version of this study); the point-rule factors
#: are varied around it so that their comparison stays as it was.
POINT_BASE = {"integration": "spg", "beta": 1.0, "stress_points": "corner", "stabilization": "deviatoric",
              "vci": False, "dilation": 1.5, "nodal_points": "particle"}

#: The defaults this study recommends (only the options that the study varies), chosen from the
#: measured tables of the report (its "defaults" section re-checks them at run time):
#: ``integration="scni"`` because it is the only scheme of the study that converges on jittered
#: particles without locking (the point rules need VCI there, and VCI brings the locking back);
#: ``stabilization="deviatoric"`` because the full-C stabilization locks at nu = 0.4999;
#: ``beta=1`` because beta = 0 (plain SCNI) lets low-energy modes into the spectrum;
#: ``dilation=1.5`` because D = 1.2 fails on the curved graded set and larger supports cost time.
RECOMMENDED = {"integration": "scni", "beta": 1.0, "stabilization": "deviatoric", "dilation": 1.5,
               "nodal_points": "particle"}

#: LinearModel keywords that a variant may set
MODEL_KEYS = ("approximation", "dilation", "integration", "vci", "beta", "stress_points", "stabilization",
              "support", "nodal_points")

# -- problem data -------------------------------------------------------------------------------
BEAM = TimoshenkoBeam()  # L = 48, D = 12, E = 3e7, nu = 0.3, P = 1000, plane stress
CANTILEVER_H = (1.5, 0.75)
CANTILEVER_JITTER = (0.0, 0.3)
CANTILEVER_SEED = 0
#: background rule of the cantilever errors: 256 x 64 cells (cell 0.1875 = h/4 at h = 0.75), 4 x 4 Gauss
CANTILEVER_BG = ((0.0, -6.0), (48.0, 6.0), (256, 64), 4)

E_SQ, NU_SQ, RHO_SQ = 1.0, 0.3, 1.0
SQUARE_POINTS = 12  # particles per side (11 x 11 cells), as in the spectra of docs/method.md section 10
FE_REF_N = 32       # P2 reference grid (n = 16 and 32 agree to ~1e-4, references/modal tests)
FE_REF_COUNT = 20
#: cuts k | k+1 between P2 eigenvalues. The natural choice 7|8 and 10|11 fails: the square's symmetry
#: makes FE eigenvalues 7 = 8 and 10 = 11 exact pairs (15.23, 27.13), so no cut exists there; the
#: nearest well separated cuts are used instead (relative gaps 26 %, 25 %, 25 %).
CUTS = (4, 8, 9)
SPURIOUS_RATIO = 5.0  # Q1 Rayleigh quotient / own eigenvalue above which a mode counts as spurious
SPURIOUS_COUNT = 20   # first non-rigid modes classified

CYL_A, CYL_B, CYL_P, CYL_E = 1.0, 2.0, 1.0, 1.0
CYL_MESH = (10, 20)
CYL_GRADINGS = (1.0, 4.0)
CYL_NUS = (0.3, 0.4999)
CYL_QUAD = (40, 80, 4)
CYL_R_PROBE = 1.5
CYL_PROBE_ANGLES = 33
#: refinement check of the cylinder (grading 4): meshes nr x nt. 5 x 10 is not usable: the outermost
#: points of exact.quadrature(40, 80, 4) then lie outside the polygonal hull of the particles, where
#: the convex approximation is undefined.
CYL_REFINE = ((10, 20), (20, 40))

#: no-locking criterion of the requirements / tests: L2 displacement error below 5 % at nu = 0.4999
LOCKING_L2 = 0.05


# ============================================================================ options, variants
def library_defaults() -> dict:
    """The library defaults of the options a variant may set (read from :class:`spg.Options`)."""
    o = spg.Options()
    return {k: getattr(o, k) for k in MODEL_KEYS}


def _norm(options: dict) -> dict:
    """JSON-stable option dict (floats for numbers, sorted keys)."""
    out = {}
    for k in sorted(options):
        v = options[k]
        if isinstance(v, (bool, np.bool_)):
            v = bool(v)
        elif isinstance(v, (int, float, np.floating, np.integer)):
            v = float(v)
        elif isinstance(v, (tuple, list, np.ndarray)):
            v = [float(x) for x in v]
        out[k] = v
    return out


def full_options(changes: dict | None = None, base: dict | None = None) -> dict:
    """The complete option set of a variant: ``base`` (default: library defaults) updated by ``changes``."""
    opts = dict(library_defaults() if base is None else base)
    opts.update(changes or {})
    return _norm(opts)


def label(options: dict, base: dict | None = None) -> str:
    """Short label: the options that differ from ``base`` (library defaults), e.g. ``"D=2 beta=1"``."""
    base = _norm(library_defaults() if base is None else base)
    opts = _norm(options)
    ignore = {"dni": {"beta", "stress_points", "stabilization"}, "scni": {"stress_points", "vci"},
              "gauss": {"beta", "stress_points", "stabilization", "vci", "nodal_points"}}.get(opts.get("integration"),
                                                                                            set())
    parts = []
    for k in ("integration", "stabilization", "vci", "beta", "dilation", "stress_points", "nodal_points",
              "approximation", "support"):
        if k in opts and k not in ignore and opts[k] != base.get(k):
            v = opts[k]
            if isinstance(v, bool):
                v = "on" if v else "off"
            elif isinstance(v, float):
                v = f"{v:g}"
            elif k == "stabilization":
                v = {"deviatoric": "dev"}.get(v, v)
            parts.append(f"{SHORT[k]}={v}")
    return " ".join(parts) if parts else "defaults"


def variants(quick: bool = False) -> list[tuple[str, str, dict]]:
    """(group, label, full options) of every variant, duplicates removed (first group wins).

    Groups: ``defaults``, ``recommended``, ``one factor`` (each factor level around the defaults),
    and, unless ``quick``, ``around recommended`` (each factor level around :data:`RECOMMENDED`),
    ``beta x D x stab``, ``vci x stab x nodal``, ``sp x beta x stab``.
    """
    base = library_defaults()
    out: list[tuple[str, str, dict]] = []
    seen = set()

    def add(group, changes, around=None):
        # the label identifies a variant (options that a scheme ignores are left out of it)
        opts = full_options({**(around or {}), **changes}, base)
        if opts["integration"] in ("scni", "gauss"):
            opts["vci"] = False
        lbl = label(opts, base)
        if lbl in seen:
            return
        seen.add(lbl)
        out.append((group, lbl, opts))

    add("defaults", {})
    add("recommended", RECOMMENDED)
    for k, levels in SCNI_FACTORS.items():
        for v in levels:
            add("one factor", {k: v})
    add("point rules", POINT_BASE)
    for k, levels in FACTORS.items():
        for v in levels:
            add("point rules", {k: v}, POINT_BASE)
    if quick:
        return out
    for stab in SCNI_FACTORS["stabilization"]:
        for beta in SCNI_FACTORS["beta"]:
            for D in (1.5, 2.0):
                add("scni beta x D x stab", {"stabilization": stab, "beta": beta, "dilation": D})
    for stab in FACTORS["stabilization"]:
        for beta in FACTORS["beta"]:
            for D in FACTORS["dilation"]:
                add("beta x D x stab", {"stabilization": stab, "beta": beta, "dilation": D}, POINT_BASE)
    for vci in FACTORS["vci"]:
        for stab in FACTORS["stabilization"]:
            for npt in FACTORS["nodal_points"]:
                add("vci x stab x nodal", {"vci": vci, "stabilization": stab, "nodal_points": npt}, POINT_BASE)
    for sp in FACTORS["stress_points"]:
        for beta in FACTORS["beta"]:
            for stab in FACTORS["stabilization"]:
                add("sp x beta x stab", {"stress_points": sp, "beta": beta, "stabilization": stab}, POINT_BASE)
    return out


def _model(cloud: spg.ParticleCloud, material: spg.LinearElastic, options: dict) -> spg.LinearModel:
    kw = dict(options)
    if isinstance(kw.get("dilation"), list):
        kw["dilation"] = tuple(kw["dilation"])
    return spg.LinearModel(cloud, material, **kw)


#: fingerprint of the spg sources loaded by this process: cached spg cases are keyed by it, so a
#: change of the library recomputes them (the library is under development while the study runs)
SPG_CODE = package_hash("spg")


def _case(params: dict, compute: Callable[[], dict], use_cache: bool, spg_case: bool = True) -> dict:
    """:func:`verification.common.cached` when ``use_cache``; otherwise compute (same JSON round trip).

    spg cases carry the source fingerprint :data:`SPG_CODE` in their key. A case whose computation
    raises ``spg.ShapeFunctionError`` (e.g. too small a support on a graded set) is recorded with
    ``status = "failed: ..."`` and NaN metrics instead of aborting the study.
    """
    if spg_case:
        params = {**params, "spg_code": SPG_CODE}

    def safe():
        try:
            return {"status": "ok", **compute()}
        except spg.ShapeFunctionError as exc:
            return {"status": f"failed: {str(exc)[:160]}"}

    return cached(STUDY, params, safe, use_cache=use_cache, write=use_cache)


def _provenance() -> str:
    """Where the spg sources of this run come from: path, fingerprint and matching git commit."""
    return f"`{Path(spg.__file__).parent}`, {code_state('spg')}"


def _get(rec: dict, key: str) -> float:
    """Metric ``key`` of a case record, NaN for a failed case."""
    return float(rec.get(key, float("nan")))


# ==================================================================================== cantilever
def cantilever_cloud(h: float, jitter: float, seed: int = CANTILEVER_SEED) -> spg.ParticleCloud:
    """Particles of the 48 x 12 beam at spacing ``h`` (interior nodes jittered by up to ``jitter h``)."""
    L, D = BEAM.L, BEAM.D
    return spg.ParticleCloud.grid((0.0, -D / 2), (L, D / 2), (int(round(L / h)), int(round(D / h))),
                                  jitter=jitter, seed=seed)


def _cantilever_quadrature():
    lower, upper, cells, order = CANTILEVER_BG
    return background_quadrature(lower, upper, cells, order)


def cantilever_case(options: dict, h: float, jitter: float, use_cache: bool = True) -> dict:
    """SPG cantilever errors of one variant.

    Parameters
    ----------
    options : dict
        Complete :class:`spg.LinearModel` keyword arguments (:func:`full_options`).
    h : float
        Particle spacing (1.5 -> 33 x 9 particles).
    jitter : float
        Interior jitter fraction (0 = regular grid).

    Returns
    -------
    dict
        ``l2``, ``energy`` (relative errors), ``tip`` (``u_y^h(L, 0) / u_y(L, 0) - 1``), ``n``, ``seconds``.
    """
    params = dict(kind="cantilever", h=h, jitter=jitter, seed=CANTILEVER_SEED, bg=CANTILEVER_BG, **options)

    def compute():
        t0 = time.perf_counter()
        cloud = cantilever_cloud(h, jitter)
        mat = spg.LinearElastic(BEAM.E, BEAM.nu, plane=BEAM.plane)
        model = _model(cloud, mat, options)
        L = BEAM.L
        sol = model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0.0, BEAM.displacement)],
                          traction=[spg.Traction(lambda x: np.abs(x[:, 0] - L) < 1e-9 * L, BEAM.traction)])
        pts, w = _cantilever_quadrature()
        err = relative_errors(sol.displacement, sol.strain, BEAM, BEAM.elasticity(), pts, w)
        tip = float(sol.displacement(np.array([[L, 0.0]]))[0, 1] / BEAM.tip_deflection - 1.0)
        return {"l2": err["l2"], "energy": err["energy"], "tip": tip, "n": cloud.n,
                "seconds": time.perf_counter() - t0}

    return _case(params, compute, use_cache)


def fe_cantilever_case(h: float, jitter: float, use_cache: bool = True) -> dict:
    """Q1 FE on the same nodes: the structured mesh (jitter 0) or the jittered grid's quadrilaterals."""
    params = dict(kind="fe_cantilever", element="Q1", h=h, jitter=jitter, seed=CANTILEVER_SEED, bg=CANTILEVER_BG)

    def compute():
        t0 = time.perf_counter()
        if jitter == 0.0:
            fe = solve_cantilever_fe(BEAM, "Q1", h)
        else:
            L = BEAM.L
            tol = 1e-9 * L
            fe = solve_elasticity_fe(cantilever_cloud(h, jitter).to_skfem(), "Q1", BEAM.E, BEAM.nu, BEAM.plane,
                                     dirichlet=lambda x: np.abs(x[0]) < tol, displacement=BEAM.displacement,
                                     traction_facets=lambda x: np.abs(x[0] - L) < tol, traction=BEAM.traction,
                                     exact=BEAM, h=h)
        pts, w = _cantilever_quadrature()
        err = fe.errors(pts, w)
        return {"l2": err["l2"], "energy": err["energy"], "tip": fe.tip_deflection / BEAM.tip_deflection - 1.0,
                "n": fe.nnodes, "seconds": time.perf_counter() - t0}

    return _case(params, compute, use_cache, spg_case=False)


# ==================================================================================== spectrum
def square_cloud(points: int = SQUARE_POINTS) -> spg.ParticleCloud:
    """``points`` x ``points`` particles on the unit square."""
    return spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (points - 1, points - 1))


def fe_reference(n: int = FE_REF_N, count: int = FE_REF_COUNT, use_cache: bool = True) -> np.ndarray:
    """Converged scikit-fem P2 free-square spectrum (consistent mass), first ``count`` non-rigid omega^2."""
    params = dict(kind="fe_free", n=n, count=count, E=E_SQ, nu=NU_SQ, rho=RHO_SQ)

    def compute():
        s = fe_free_spectrum((0.0, 0.0), (1.0, 1.0), E_SQ, NU_SQ, RHO_SQ, "stress", "P2", n, count)
        return {"eigenvalues": s.eigenvalues.tolist(), "seconds": s.seconds}

    return np.asarray(_case(params, compute, use_cache, spg_case=False)["eigenvalues"])


def _q1_square(points: int):
    """Dense Q1 (2x2 Gauss) stiffness and lumped mass diagonal on the square grid, and the map
    from the Q1 node order to the particle order of :func:`square_cloud`."""
    K, M, basis = q1_matrices((0.0, 0.0), (1.0, 1.0), (points - 1, points - 1), E_SQ, NU_SQ, "stress", RHO_SQ,
                              "lumped")
    X = square_cloud(points).X
    dist, perm = cKDTree(X).query(basis.mesh.p.T)  # perm[q1 node] = particle index
    if dist.max() > 1e-12:
        raise RuntimeError("Q1 grid and particles do not coincide")
    return K, M, basis, perm


def q1_spectrum_case(points: int = SQUARE_POINTS, use_cache: bool = True) -> dict:
    """All generalized eigenvalues of the free Q1 square with lumped mass (dense ``eigh``)."""
    params = dict(kind="q1_square", points=points, E=E_SQ, nu=NU_SQ, rho=RHO_SQ)

    def compute():
        K, M, _, _ = _q1_square(points)
        w = sla.eigh(K.toarray(), M.toarray(), eigvals_only=True)
        return {"eigenvalues": w[3:].tolist(), "rigid": w[:3].tolist(), "omega2_max": float(w[-1])}

    return _case(params, compute, use_cache, spg_case=False)


def spectrum_case(options: dict, points: int = SQUARE_POINTS, use_cache: bool = True) -> dict:
    """Free-square generalized spectrum of one variant (dense; general ``eig`` when VCI makes K non-symmetric).

    Returns
    -------
    dict
        ``eigenvalues`` (non-rigid omega^2, ascending real parts), ``rigid`` (3 smallest),
        ``omega2_max``, ``max_imag`` (largest |Im| / largest |Re|; 0 for symmetric K),
        ``asymmetry`` (``||K - K^T|| / ||K||``), ``spurious_index`` (first
        :data:`SPURIOUS_COUNT` modes: Q1 Rayleigh quotient of the mode / its eigenvalue).
    """
    params = dict(kind="square", points=points, E=E_SQ, nu=NU_SQ, rho=RHO_SQ, **options)

    def compute():
        t0 = time.perf_counter()
        cloud = square_cloud(points)
        model = _model(cloud, spg.LinearElastic(E_SQ, NU_SQ, plane="stress"), options)
        K = model.stiffness().toarray()
        m = model.lumped_mass(RHO_SQ)
        asym = float(np.linalg.norm(K - K.T) / np.linalg.norm(K))
        s = 1.0 / np.sqrt(m)
        A = s[:, None] * K * s[None, :]
        if asym < 1e-12:
            w, Y = sla.eigh(0.5 * (A + A.T))
            max_imag = 0.0
        else:
            wc, Yc = sla.eig(A)
            order = np.argsort(wc.real)
            wc, Yc = wc[order], Yc[:, order]
            max_imag = float(np.max(np.abs(wc.imag)) / np.max(np.abs(wc.real)))
            w, Y = wc.real, Yc.real
        V = s[:, None] * Y  # generalized eigenvectors (coefficients)
        Kq, Mq, basis, perm = _q1_square(points)
        idx = []
        for j in range(3, 3 + SPURIOUS_COUNT):
            U = V[:, j].reshape(cloud.n, 2)[perm]
            u = np.zeros(basis.N)
            u[basis.nodal_dofs] = U.T
            idx.append(float(u @ (Kq @ u)) / float(u @ (Mq @ u)) / w[j])
        return {"eigenvalues": w[3:].tolist(), "rigid": w[:3].tolist(), "omega2_max": float(w[-1]),
                "max_imag": max_imag, "asymmetry": asym, "spurious_index": idx,
                "seconds": time.perf_counter() - t0}

    return _case(params, compute, use_cache)


def spectrum_metrics(rec: dict, reference: np.ndarray, q1: dict, points: int = SQUARE_POINTS) -> dict:
    """Intruders below :data:`CUTS`, spurious modes, critical time step of one spectrum record."""
    out = {}
    if rec.get("status", "ok") != "ok":
        keys = [f"intr {k}|{k + 1}" for k in CUTS] + ["spurious", "w1", "w1/fe", "w9/fe", "dt/dt_Q1", "dt c_d/h"]
        return {k: float("nan") for k in keys}
    w = np.asarray(rec["eigenvalues"])
    for k in CUTS:
        out[f"intr {k}|{k + 1}"] = intruder_count(w, reference, cut_between(reference, k))
    if "spurious_index" in rec:
        out["spurious"] = int(np.sum(np.asarray(rec["spurious_index"]) > SPURIOUS_RATIO))
    out["w1"] = float(w[0])
    out["w1/fe"] = float(w[0] / reference[0])
    out["w9/fe"] = float(w[8] / reference[8])
    dt = 2.0 / np.sqrt(rec["omega2_max"])
    dt_q1 = 2.0 / np.sqrt(q1["omega2_max"])
    h = 1.0 / (points - 1)
    c_d = np.sqrt(E_SQ / ((1.0 - NU_SQ ** 2) * RHO_SQ))  # plane-stress dilatational wave speed
    out["dt/dt_Q1"] = float(dt / dt_q1)
    out["dt c_d/h"] = float(dt * c_d / h)
    return out


# ==================================================================================== cylinder
def cylinder_problem(nu: float, grading: float, nr: int = CYL_MESH[0], nt: int = CYL_MESH[1]):
    """Exact solution and the skfem quad mesh of the quarter annulus."""
    exact = ThickCylinder(a=CYL_A, b=CYL_B, p=CYL_P, E=CYL_E, nu=nu)
    return exact, annulus_mesh(nr, nt, CYL_A, CYL_B, grading=grading, cell="quad")


def _probe_points() -> np.ndarray:
    t = np.linspace(0.0, np.pi / 2, CYL_PROBE_ANGLES)
    return np.stack([CYL_R_PROBE * np.cos(t), CYL_R_PROBE * np.sin(t)], axis=1)


def _radial_error(displacement: Callable, exact: ThickCylinder) -> float:
    """max over the probe angles of |u_r^h(1.5, theta) - u_r(1.5)| / u_r(1.5)."""
    x = _probe_points()
    u = displacement(x)
    ur = np.einsum("pi,pi->p", u, x / CYL_R_PROBE)
    ex = exact.radial_displacement(CYL_R_PROBE)
    return float(np.max(np.abs(ur - ex)) / abs(ex))


def cylinder_case(options: dict, nu: float, grading: float, nr: int = CYL_MESH[0], nt: int = CYL_MESH[1],
                  use_cache: bool = True) -> dict:
    """SPG thick cylinder (plane strain) of one variant.

    Particles are the nodes of ``annulus_mesh(nr, nt, grading=grading)``; u_y = 0 on y = 0 and
    u_x = 0 on x = 0 (faces of the convex hull, so the GMF Dirichlet data is exact there); the
    internal pressure is the exact traction on the facets of r = 1.

    Returns
    -------
    dict
        ``l2``, ``energy`` (relative, polar Gauss rule ``exact.quadrature(40, 80, 4)``), ``ur``
        (max relative radial displacement error at r = 1.5), ``n``, ``seconds``.
    """
    params = dict(kind="cylinder", nu=nu, grading=grading, nr=nr, nt=nt, quad=CYL_QUAD, **options)

    def compute():
        t0 = time.perf_counter()
        exact, mesh = cylinder_problem(nu, grading, nr, nt)
        cloud = spg.ParticleCloud.from_mesh(mesh)
        mat = spg.LinearElastic(CYL_E, nu, plane="strain")
        model = _model(cloud, mat, options)
        inner = CYL_A * (1 + 1e-6)
        sol = model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 1] == 0.0, 0.0, components=[1]),
                                     spg.Dirichlet(lambda X: X[:, 0] == 0.0, 0.0, components=[0])],
                          traction=[spg.Traction(lambda x: np.hypot(x[:, 0], x[:, 1]) < inner, exact.traction)])
        pts, w = exact.quadrature(*CYL_QUAD)
        err = relative_errors(sol.displacement, sol.strain, exact, mat.elasticity(2), pts, w)
        return {"l2": err["l2"], "energy": err["energy"], "ur": _radial_error(sol.displacement, exact),
                "n": cloud.n, "seconds": time.perf_counter() - t0}

    return _case(params, compute, use_cache)


def fe_cylinder_case(nu: float, grading: float, nr: int = CYL_MESH[0], nt: int = CYL_MESH[1],
                     element: str = "Q1", use_cache: bool = True) -> dict:
    """Fully integrated FE (default Q1) on the same mesh and with the same conditions."""
    params = dict(kind="fe_cylinder", element=element, nu=nu, grading=grading, nr=nr, nt=nt, quad=CYL_QUAD)

    def compute():
        t0 = time.perf_counter()
        exact, mesh = cylinder_problem(nu, grading, nr, nt)
        inner = CYL_A * (1 + 1e-6)
        fe = solve_elasticity_fe(mesh, element, CYL_E, nu, "strain",
                                 traction_facets=lambda m: np.hypot(m[0], m[1]) < inner, traction=exact.traction,
                                 zero_components=[(lambda m: np.abs(m[1]) < 1e-12, 1),
                                                  (lambda m: np.abs(m[0]) < 1e-12, 0)],
                                 exact=exact)
        pts, w = exact.quadrature(*CYL_QUAD)
        err = fe.errors(pts, w)
        return {"l2": err["l2"], "energy": err["energy"], "ur": _radial_error(fe.displacement, exact),
                "n": fe.nnodes, "seconds": time.perf_counter() - t0}

    return _case(params, compute, use_cache, spg_case=False)


# ==================================================================================== table
def _cant_key(h, jitter, what):
    return f"cant {'jit' if jitter else 'reg'} h={h:g} {what}"


def _cyl_key(nu, grading, what):
    return f"cyl nu={nu:g} g={grading:g} {what}"


def variant_row(options: dict, hs: Sequence[float], reference: np.ndarray, q1: dict,
                cyl_mesh=CYL_MESH, progress=print, name: str = "", use_cache: bool = True) -> dict:
    """All metrics of one variant (one table row)."""
    row = {}
    failed = []
    for jitter in CANTILEVER_JITTER:
        for h in hs:
            progress(f"{STUDY}: [{name}] cantilever h={h:g} jitter={jitter:g}")
            r = cantilever_case(options, h, jitter, use_cache)
            if r["status"] != "ok":
                failed.append(f"cantilever h={h:g} jitter={jitter:g}: {r['status']}")
            for what in ("energy", "l2", "tip"):
                row[_cant_key(h, jitter, what)] = _get(r, what)
    progress(f"{STUDY}: [{name}] free square {SQUARE_POINTS}x{SQUARE_POINTS}")
    rec = spectrum_case(options, SQUARE_POINTS, use_cache)
    if rec["status"] != "ok":
        failed.append(f"square: {rec['status']}")
    row.update(spectrum_metrics(rec, reference, q1))
    row["max Im/Re"] = _get(rec, "max_imag")
    for nu in CYL_NUS:
        for g in CYL_GRADINGS:
            progress(f"{STUDY}: [{name}] cylinder nu={nu:g} grading={g:g}")
            r = cylinder_case(options, nu, g, *cyl_mesh, use_cache=use_cache)
            if r["status"] != "ok":
                failed.append(f"cylinder nu={nu:g} grading={g:g}: {r['status']}")
            for what in ("energy", "l2", "ur"):
                row[_cyl_key(nu, g, what)] = _get(r, what)
    row["failures"] = "; ".join(failed)
    return row


def fe_row(hs: Sequence[float], reference: np.ndarray, q1: dict, cyl_mesh=CYL_MESH, progress=print,
           use_cache: bool = True) -> dict:
    """The Q1 FE yardstick in the same columns (dt/dt_Q1 = 1 by definition)."""
    row = {}
    for jitter in CANTILEVER_JITTER:
        for h in hs:
            progress(f"{STUDY}: [Q1 FE] cantilever h={h:g} jitter={jitter:g}")
            r = fe_cantilever_case(h, jitter, use_cache)
            for what in ("energy", "l2", "tip"):
                row[_cant_key(h, jitter, what)] = r[what]
    row.update(spectrum_metrics(q1, reference, q1))
    row["max Im/Re"] = 0.0
    for nu in CYL_NUS:
        for g in CYL_GRADINGS:
            progress(f"{STUDY}: [Q1 FE] cylinder nu={nu:g} grading={g:g}")
            r = fe_cylinder_case(nu, g, *cyl_mesh, use_cache=use_cache)
            for what in ("energy", "l2", "ur"):
                row[_cyl_key(nu, g, what)] = r[what]
    row["failures"] = ""
    return row


# ==================================================================================== requirements
def requirements(row: dict, fe: dict, hs: Sequence[float]) -> dict:
    """The issue's requirements for one row, as ``{name: (measured text, met?)}``.

    * cantilever / cylinder nu = 0.3: energy error at most that of Q1 FE on the same nodes
      (ratio <= 1; the ratio is reported), and the same for L2;
    * no locking: L2 error at nu = 0.4999 below :data:`LOCKING_L2` on both gradings;
    * spectrum: no spurious mode among the first 20 (Q1 index) and no intruder below the lowest cut.
      The intruder counts at the higher cuts are reported but not required: at 12 x 12 particles
      the physical modes 9-11 of SPG lie 15-20 % below the converged P2 values (their Q1 index is
      ~1.1, i.e. smooth modes), which already puts them under cuts placed in 25 % gaps.
    """
    out = {}

    def ratio_req(name, keys):
        r = np.array([row[k] / fe[k] for k in keys], dtype=float)
        if not np.all(np.isfinite(r)):
            out[name] = ("case failed", False)
            return
        worst = keys[int(np.argmax(r))]
        out[name] = (f"max ratio {r.max():.3g} ({worst.replace(' energy', '').replace(' l2', '')})",
                     bool(r.max() <= 1.0))

    for what in ("energy", "l2"):
        ratio_req(f"cantilever regular {what} <= Q1",
                  [_cant_key(h, 0.0, what) for h in hs])
        ratio_req(f"cantilever jittered {what} <= Q1",
                  [_cant_key(h, 0.3, what) for h in hs])
        ratio_req(f"cylinder nu=0.3 (graded, curved) {what} <= Q1",
                  [_cyl_key(0.3, g, what) for g in CYL_GRADINGS])
    l2 = [row[_cyl_key(0.4999, g, "l2")] for g in CYL_GRADINGS]
    if np.all(np.isfinite(l2)):
        out["no locking (cylinder nu=0.4999 L2 < 5 %)"] = (f"max L2 {max(l2):.3g}", bool(max(l2) < LOCKING_L2))
    else:
        out["no locking (cylinder nu=0.4999 L2 < 5 %)"] = ("case failed", False)
    intr = [row[f"intr {k}|{k + 1}"] for k in CUTS]
    spur = row.get("spurious", float("nan"))
    if np.all(np.isfinite(intr + [spur])):
        out["no spurious modes"] = (f"spurious {int(spur)}, intruders {[int(i) for i in intr]}",
                                    bool(intr[0] <= 0 and spur == 0))
    else:
        out["no spurious modes"] = ("case failed", False)
    return out


def _score(row: dict, fe: dict, hs: Sequence[float]) -> float:
    """Geometric mean of the energy-error ratios to Q1 over the cantilever (4 cases) and the
    cylinder at nu = 0.3 (2 cases): the accuracy ranking of variants that pass the hard filters."""
    keys = [_cant_key(h, j, "energy") for h in hs for j in CANTILEVER_JITTER]
    keys += [_cyl_key(0.3, g, "energy") for g in CYL_GRADINGS]
    return float(np.exp(np.mean([np.log(row[k] / fe[k]) for k in keys])))


# ==================================================================================== plots
def _plot_interactions(df: pd.DataFrame, hs) -> list[str]:
    names = []
    # the point-rule variants over D: the full grid ("beta x D x stab") and, in a quick run that has
    # no grid, the one-factor variations around the point-rule base ("point rules")
    grid = df[df["group"].isin(["beta x D x stab", "point rules", "one factor", "defaults", "recommended"])]
    base = _norm(library_defaults())
    sel = grid[(grid["vci"] == base["vci"]) & (grid["stress_points"] == base["stress_points"])
               & (grid["nodal_points"] == base["nodal_points"]) & (grid["integration"] == "spg")]
    sel = sel.drop_duplicates(subset=["stabilization", "beta", "dilation"])
    hmin = min(hs)
    panels = [
        (f"cant reg h={hmin:g} energy", "cantilever, regular, h = %g: energy error" % hmin, True, "Q1"),
        (f"cant jit h={hmin:g} energy", "cantilever, 30 %% jitter, h = %g: energy error" % hmin, True, "Q1"),
        ("cyl nu=0.3 g=4 energy", "cylinder nu = 0.3, grading 4: energy error", True, "Q1"),
        ("cyl nu=0.4999 g=4 l2", "cylinder nu = 0.4999, grading 4: L2 error", True, "Q1"),
        ("spurious", f"free square: spurious modes among the first {SPURIOUS_COUNT}", False, None),
        (f"intr {CUTS[0]}|{CUTS[0] + 1}", f"free square: intruders below cut {CUTS[0]}|{CUTS[0] + 1}", False, None),
        ("dt/dt_Q1", "free square: dt_crit / dt_crit(Q1)", False, "Q1"),
    ]
    fe = df[df["group"] == "FE"].iloc[0]
    for part, chunk in (("accuracy", panels[:4]), ("spectrum", panels[4:])):
        fig, axes = new_figure(len(chunk), 4.6, 3.8)
        for ax, (col, title, logy, ref) in zip(axes, chunk):
            for stab, ls in (("full", "-"), ("deviatoric", "--")):
                for beta, mk in ((0.5, "o"), (1.0, "s")):
                    s = sel[(sel["stabilization"] == stab) & (sel["beta"] == beta)].sort_values("dilation")
                    if len(s) < 2:
                        continue
                    ax.plot(s["dilation"], s[col], ls=ls, marker=mk, ms=4, label=f"{stab}, beta={beta:g}")
            if ref is not None:
                ax.axhline(fe[col], color="k", lw=0.9, ls=":", label="Q1 FE, same nodes")
            if logy:
                log_axis(ax, "y", list(sel[col]) + ([fe[col]] if ref is not None else []))
            ax.set_xlabel("dilation D")
            ax.set_title(title, fontsize=9)
            ax.legend(fontsize=7)
        names.append(save_figure(fig, STUDY, f"dilation_{part}.png"))
    return names


def _plot_cantilever_convergence(df: pd.DataFrame, hs) -> str | None:
    if len(hs) < 2:
        return None
    from .common import fitted_rate, slope_triangle

    fig, axes = new_figure(2, 5.0, 4.0)
    extra = [label(full_options(c)) for c in ({"vci": True}, {"integration": "dni"},
                                               {"vci": True, "nodal_points": "centroid"},
                                               {**POINT_BASE, "vci": True})]
    show = df[df["group"].isin(["FE", "defaults", "recommended"]) | df["label"].isin(extra)]
    for ax, jitter in zip(axes, CANTILEVER_JITTER):
        for _, r in show.iterrows():
            e = [r[_cant_key(h, jitter, "energy")] for h in hs]
            rate = fitted_rate(hs, e)
            ax.loglog(hs, e, marker="o", ms=4, ls="-" if r["group"] != "FE" else ":",
                      label=f"{r['label']} (rate {rate:.2f})")
        slope_triangle(ax, hs[-1] * 1.05, min(ax.get_ylim()[0] * 1.3, 0.02), 1.0, width=0.2)
        log_axis(ax, "x", hs, at_values=True)
        log_axis(ax, "y", [r[_cant_key(h, jitter, "energy")] for _, r in show.iterrows() for h in hs])
        ax.set_xlabel("h")
        ax.set_ylabel("relative energy error")
        ax.set_title(f"cantilever, {'30 % jitter' if jitter else 'regular'} particles", fontsize=9)
        ax.legend(fontsize=7)
    return save_figure(fig, STUDY, "cantilever_convergence.png")


# ==================================================================================== run
def _params(quick: bool) -> dict:
    return dict(hs=(1.5,) if quick else CANTILEVER_H, variants=variants(quick),
                refine=CYL_REFINE[:1] if quick else CYL_REFINE)


def level_summary(quick: bool = False) -> str:
    """The case sizes of a run, for the provenance line of the report."""
    P = _params(quick)
    return (f"{len(P['variants'])} variants ({'one factor at a time only' if quick else 'one factor at a time, grids'}); "
            f"cantilever h = {', '.join(f'{h:g}' for h in P['hs'])}; cylinder meshes "
            f"{', '.join(f'{nr}x{nt}' for nr, nt in P['refine'])}; free square {SQUARE_POINTS} particles per side, "
            f"FE P2 reference n = {FE_REF_N}")


def refinement_table(meshes=CYL_REFINE, grading: float = 4.0, progress=print, use_cache: bool = True) -> pd.DataFrame:
    """Cylinder errors under mesh refinement for the library defaults, :data:`RECOMMENDED` (and with
    VCI / the full-C stabilization) and Q1 FE, at nu = 0.3 and 0.4999, with observed rates.

    A locking-free discretization keeps its nu = 0.4999 displacement error of the order of the
    nu = 0.3 one and reduces it under refinement.
    """
    cases = [("defaults", full_options({})), (label(full_options(RECOMMENDED)), full_options(RECOMMENDED)),
             (label(full_options({**POINT_BASE, "vci": True})), full_options({**POINT_BASE, "vci": True})),
             (label(full_options({**RECOMMENDED, "stabilization": "full"})),
              full_options({**RECOMMENDED, "stabilization": "full"}))]
    seen, rows = set(), []
    for name, opts in cases + [("Q1 FE", None)]:
        if name in seen:
            continue
        seen.add(name)
        for nu in CYL_NUS:
            for nr, nt in meshes:
                progress(f"{STUDY}: refinement [{name}] cylinder nu={nu:g} {nr}x{nt}")
                if opts is None:
                    r = fe_cylinder_case(nu, grading, nr, nt, use_cache=use_cache)
                else:
                    r = cylinder_case(opts, nu, grading, nr, nt, use_cache=use_cache)
                rows.append({"variant": name, "nu": nu, "mesh": f"{nr}x{nt}", "h_rel": 1.0 / nr,
                             "l2": _get(r, "l2"), "ur": _get(r, "ur"), "energy": _get(r, "energy")})
    df = pd.DataFrame(rows)
    for what in ("l2", "energy"):
        df[f"rate {what}"] = np.nan
        for (_, _), g in df.groupby(["variant", "nu"], sort=False):
            df.loc[g.index, f"rate {what}"] = pairwise_rates(g["h_rel"].to_numpy(), g[what].to_numpy())
    return df


def build_table(quick: bool = False, progress: Callable[[str], None] = print, use_cache: bool = True) -> pd.DataFrame:
    """One row per variant (plus the Q1 FE row, group ``FE``) with every metric."""
    P = _params(quick)
    hs = P["hs"]
    progress(f"{STUDY}: FE P2 reference spectrum n={FE_REF_N}")
    reference = fe_reference(use_cache=use_cache)
    q1 = q1_spectrum_case(use_cache=use_cache)
    rows = [{"group": "FE", "label": "Q1 FE (same nodes)", **{k: None for k in FACTORS},
             **fe_row(hs, reference, q1, progress=progress, use_cache=use_cache)}]
    for i, (group, name, opts) in enumerate(P["variants"]):
        progress(f"{STUDY}: variant {i + 1}/{len(P['variants'])}: {name} ({group})")
        rows.append({"group": group, "label": name, **{k: opts.get(k) for k in FACTORS},
                     **variant_row(opts, hs, reference, q1, progress=progress, name=name, use_cache=use_cache)})
    return pd.DataFrame(rows)


def _fmt(x, f="{:.3g}"):
    return "n/a" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f.format(x)


@dataclass
class AblationResults:
    """What the ablation study computes (see :func:`compute`)."""

    P: dict
    df: pd.DataFrame  # one row per variant and the Q1 FE row, every metric
    reference: np.ndarray  # scikit-fem P2 spectrum of the free square
    ref_tab: pd.DataFrame  # cylinder refinement table


@dataclass
class AblationChecks:
    """The requirements evaluated for every variant (see :func:`checks`)."""

    var: pd.DataFrame  # the variant rows with score, passes hard, requirements met, all met
    req: dict  # label -> {requirement: (measured text, met?)}
    names: list  # requirement names, in order


def compute(quick: bool = False, progress: Callable[[str], None] = print,
            use_cache: bool = True) -> AblationResults:
    """Run (or read from the cache) every variant, the FE yardsticks and the cylinder refinement."""
    P = _params(quick)
    hs = P["hs"]
    df = build_table(quick, progress, use_cache)
    if len(hs) >= 2:
        for j in CANTILEVER_JITTER:
            e = np.stack([df[_cant_key(h, j, "energy")].to_numpy(float) for h in hs], axis=1)
            df[f"cant {'jit' if j else 'reg'} energy rate"] = [pairwise_rates(hs, ei)[-1] for ei in e]
    reference = fe_reference(use_cache=use_cache)
    ref_tab = refinement_table(P["refine"], progress=progress, use_cache=use_cache)
    return AblationResults(P=P, df=df, reference=reference, ref_tab=ref_tab)


def checks(R: AblationResults) -> AblationChecks:
    """Evaluate the library's requirements (:func:`requirements`) and the score of every variant."""
    df, hs = R.df, R.P["hs"]
    fe = df[df["group"] == "FE"].iloc[0].to_dict()
    var = df[df["group"] != "FE"].copy()
    req = {r["label"]: requirements(r.to_dict(), fe, hs) for _, r in var.iterrows()}
    var["score"] = [_score(r.to_dict(), fe, hs) for _, r in var.iterrows()]
    hard = ["no locking (cylinder nu=0.4999 L2 < 5 %)", "no spurious modes"]
    var["passes hard"] = [all(req[l][n][1] for n in hard) for l in var["label"]]
    var["requirements met"] = [sum(v[1] for v in req[l].values()) for l in var["label"]]
    var["all met"] = [all(v[1] for v in req[l].values()) for l in var["label"]]
    names = list(next(iter(req.values())).keys())
    return AblationChecks(var=var, req=req, names=names)


def write_report(R: AblationResults, C: AblationChecks, quick: bool = False) -> None:
    """Write ``ablation.csv``, ``cylinder_refinement.csv``, the plots and ``ablation.md``."""
    P, df, reference, ref_tab = R.P, R.df, R.reference, R.ref_tab
    hs = P["hs"]
    var, req, names = C.var, C.req, C.names
    fe = df[df["group"] == "FE"].iloc[0].to_dict()
    write_csv(df, STUDY, "ablation.csv", index=False)
    write_csv(ref_tab, STUDY, "cylinder_refinement.csv", index=False)
    body: list[str] = []

    # ---------------------------------------------------------------- setup
    dtxt = ", ".join(f"`{k}={v!r}`" for k, v in library_defaults().items())
    body += ["## Setup",
             f"Library defaults at run time (`spg.Options()`): {dtxt}. "
             f"spg sources: {_provenance()}.",
             "Variants: every level of " + ", ".join(f"`{k}` {list(v)}" for k, v in SCNI_FACTORS.items())
             + " one at a time around the defaults (group *one factor*); the point rules (multiple nodal stress "
             "points, dni) with every level of " + ", ".join(f"`{k}` {list(v)}" for k, v in FACTORS.items())
             + " one at a time around the previous default point rule `"
             + ", ".join(f"{k}={v!r}" for k, v in POINT_BASE.items()) + "` (group *point rules*)"
             + ("" if quick else "; the grids scni beta x D x stabilization, and for the point rules beta x D x "
                "stabilization, vci x stabilization x nodal_points, stress_points x beta x stabilization")
             + f"; the set recommended by this study (`RECOMMENDED` in `verification/ablation.py`: "
             + ", ".join(f"`{k}={v!r}`" for k, v in RECOMMENDED.items()) + "). A label lists the options that "
             "differ from the library defaults (`D` dilation, `sp` stress points, `stab` stabilization, `np` "
             "nodal points, `int` integration).",
             "Problems and references: (1) Timoshenko cantilever (Belytschko, Lu & Gu 1994; docs/method.md section 10: L = 48, D = 12, E = 3e7, "
             "nu = 0.3, plane stress; exact displacement on the boundary particles of x = 0, exact traction on "
             f"x = L), h = {', '.join(f'{h:g}' for h in hs)}, regular and 30 % jittered interior particles "
             "(seed 0); errors on a 256 x 64 cell background grid with 4 x 4 Gauss points (cell = h/4 at "
             "h = 0.75); yardstick Q1 FE on the same nodes (structured mesh, resp. the jittered grid's own "
             "quadrilaterals). (2)-(3) Free unit square, 12 x 12 particles, E = 1, nu = 0.3, rho = 1, plane "
             f"stress, lumped mass, dense generalized eigenvalues; reference: scikit-fem P2, n = {FE_REF_N}, "
             "consistent mass. (4)-(5) Lame thick cylinder, plane strain, quarter annulus a = 1, b = 2, p = 1, "
             f"E = 1, `annulus_mesh({CYL_MESH[0]}, {CYL_MESH[1]}, grading)` nodes as particles, "
             "u_y = 0 on y = 0 and u_x = 0 on x = 0 (hull faces), pressure as traction on r = 1, errors with "
             "`exact.quadrature(40, 80, 4)`; yardstick Q1 FE on the same mesh and conditions.",
             f"Spectrum cuts: cuts between FE eigenvalues 7|8 and 10|11 would be the natural choice, but on the square "
             f"these are exact symmetry pairs (P2: {reference[6]:.4f} = {reference[7]:.4f} and "
             f"{reference[9]:.4f} = {reference[10]:.4f}), so `cut_between` has no cut there; the table uses the "
             f"well separated cuts {', '.join(f'{k}|{k + 1}' for k in CUTS)} (cut = geometric mean of the pair). "
             f"`intr k|k+1` = (# discrete eigenvalues below the cut) - k: > 0 spurious modes intrude, < 0 the "
             f"discrete spectrum is too stiff there. `spurious` = modes among the first {SPURIOUS_COUNT} whose "
             f"Q1 Rayleigh quotient (same nodes) exceeds {SPURIOUS_RATIO:g} x their own eigenvalue "
             "(checkerboard-like content; a smooth mode has ~1). `dt/dt_Q1` = (2/omega_max) / (2/omega_max of "
             "fully integrated Q1 with lumped mass on the same grid): > 1 means a larger stable step; "
             "`dt c_d/h` is the same step as a Courant number (c_d = plane-stress dilatational speed, h = 1/11). "
             "`max Im/Re`: VCI makes K non-symmetric; largest imaginary part of the eigenvalues relative to the "
             "largest real part (real parts are used)."]

    # ---------------------------------------------------------------- tables
    def table(cols, rows=None, fmt=".3g"):
        sub = df if rows is None else df[rows]
        t = sub[["group", "label"] + cols].set_index(["group", "label"])
        return markdown_table(t, floatfmt=fmt)

    cant_cols = [_cant_key(h, j, w) for j in CANTILEVER_JITTER for h in hs for w in ("energy", "l2", "tip")]
    spec_cols = [f"intr {k}|{k + 1}" for k in CUTS] + ["spurious", "w1/fe", "w9/fe", "dt/dt_Q1", "dt c_d/h",
                                                        "max Im/Re"]
    cyl_cols = [_cyl_key(0.3, g, w) for g in CYL_GRADINGS for w in ("energy", "l2", "ur")]
    inc_cols = [_cyl_key(0.4999, g, w) for g in CYL_GRADINGS for w in ("l2", "ur", "energy")]
    if len(hs) >= 2:
        cant_cols += ["cant reg energy rate", "cant jit energy rate"]
    body += ["## 1. Cantilever: relative energy / L2 errors and tip-deflection error",
             "`tip` = u_y^h(L, 0) / u_y(L, 0) - 1. Energy rates between the two spacings (expected 1 for a "
             "consistent linear method).", table(cant_cols)]
    plot = _plot_cantilever_convergence(df, hs)
    if plot:
        body.append(f"![cantilever convergence]({plot})")
    body += ["## 2-3. Free-square spectrum and critical time step",
             "`w1/fe`, `w9/fe`: first and ninth non-rigid eigenvalue over the P2 value. Positive intruder counts "
             "at the cuts 8|9 and 9|10 together with `spurious` = 0 are physical modes that are too soft at this "
             "resolution (mode 9 about 20 % below P2), not spurious modes; the requirement below therefore uses "
             f"`spurious` and the lowest cut {CUTS[0]}|{CUTS[0] + 1}.", table(spec_cols)]
    body += ["## 4. Thick cylinder, nu = 0.3 (curved boundary; grading 1 and 4)",
             "`ur` = max over 33 angles of |u_r^h - u_r| / u_r at r = 1.5.", table(cyl_cols)]
    body += ["## 5. Thick cylinder, nu = 0.4999 (near incompressibility)",
             "Locking is judged by the displacement (L2 and u_r at r = 1.5); the energy norm is dominated by "
             "the pressure (bulk modulus 5000 E) and is listed only.", table(inc_cols)]
    body += ["## 6. Thick cylinder under refinement (grading 4)",
             "Same problem on `annulus_mesh(nr, nt, grading=4)`; rates against 1/nr. A discretization that "
             "does not lock keeps the nu = 0.4999 displacement error of the order of the nu = 0.3 one and "
             "reduces it under refinement.",
             markdown_table(ref_tab.drop(columns=["h_rel"]).set_index(["variant", "nu", "mesh"]), floatfmt=".3g")]
    if len(P["refine"]) >= 2:
        inc = ref_tab[ref_tab["nu"] == 0.4999]
        parts = []
        for name, g in inc.groupby("variant", sort=False):
            parts.append(f"`{name}` {g['l2'].iloc[0]:.3g} -> {g['l2'].iloc[-1]:.3g} (rate {g['rate l2'].iloc[-1]:.2f})")
        rec_name = label(full_options(RECOMMENDED))
        rec_l2 = inc[inc["variant"] == rec_name].set_index("mesh")["l2"]
        ratios = []
        for name in (label(full_options({**POINT_BASE, "vci": True})),
                     label(full_options({**RECOMMENDED, "stabilization": "full"}))):
            g = inc[inc["variant"] == name].set_index("mesh")["l2"]
            ratios += list((g / rec_l2).dropna())
        txt = (f" at these resolutions they stay {min(ratios):.0f}-{max(ratios):.0f} times the error of the "
               f"recommended set `{rec_name}`" if ratios else "")
        body.append("L2 error at nu = 0.4999 from the coarse to the fine mesh: " + "; ".join(parts) + ". The large "
                    "errors of the full-C stabilization and of VCI are not a complete lock (they decrease under "
                    "refinement), but" + txt + ".")
    body += ["## Plots"] + [f"![{n}]({n})" for n in _plot_interactions(df, hs)]
    fails = df[df["failures"].astype(str) != ""]
    if len(fails):
        body += ["## Failed cases",
                 "A failed case has NaN metrics in the tables and misses every requirement it enters.",
                 "\n".join(f"- `{r['label']}`: {r['failures']}" for _, r in fails.iterrows())]

    # ---------------------------------------------------------------- defaults
    def req_table(labels):
        rows = []
        for n in names:
            rows.append({"requirement": n, **{l: f"{req[l][n][0]}: {'met' if req[l][n][1] else 'MISSED'}"
                                              for l in labels}})
        return pd.DataFrame(rows).set_index("requirement")

    def_label = "defaults"
    rec_label = var[var["group"] == "recommended"]["label"].iloc[0] if (var["group"] == "recommended").any() \
        else def_label
    shown = [def_label] + ([rec_label] if rec_label != def_label else [])
    ranking = var.sort_values(["passes hard", "score"], ascending=[False, True])
    ranking_tab = ranking[["label", "group", "passes hard", "requirements met", "all met", "score"]].head(15)
    n_all = int(var["all met"].sum())
    best = ranking.iloc[0]
    defaults_row = var[var["label"] == def_label].iloc[0]
    rec_row = var[var["label"] == rec_label].iloc[0]

    def best_of(col, mask=None):
        s = var if mask is None else var[mask]
        r = s.loc[s[col].idxmin()]
        return f"`{r['label']}` ({r[col]:.3g}; Q1 {fe[col]:.3g})"

    hmin = min(hs)
    lines = [
        "## Defaults: choice and evidence",
        f"Requirement check (the library's targets: with its defaults it must be at least as accurate as Q1 FE on the "
        f"same nodes, also on graded and curved-boundary particle sets, and must not lock at nu = 0.4999). "
        f"'<= Q1' means error ratio spg / Q1 <= 1 in every case of the row.",
        markdown_table(req_table(shown)),
        f"Variants meeting every requirement: **{n_all}** of {len(var)}."
        + ("" if n_all else " **No variant satisfies every requirement**; the ranking below filters by the "
           "hard requirements (no locking, no spurious modes) and sorts by the geometric mean of the energy-error "
           "ratios to Q1 over the cantilever cases and the nu = 0.3 cylinder (`score`, < 1 = more accurate than "
           "Q1 on average)."),
        markdown_table(ranking_tab.set_index("label"), floatfmt=".3g"),
        "Which variant wins on which metric (smallest value among all variants):\n\n"
        f"- cantilever regular h = {hmin:g}, energy: {best_of(_cant_key(hmin, 0.0, 'energy'))}\n"
        f"- cantilever jittered h = {hmin:g}, energy: {best_of(_cant_key(hmin, 0.3, 'energy'))}\n"
        f"- cantilever jittered h = {hmin:g}, L2: {best_of(_cant_key(hmin, 0.3, 'l2'))}\n"
        f"- cylinder nu = 0.3 grading 4, energy: {best_of(_cyl_key(0.3, 4.0, 'energy'))}\n"
        f"- cylinder nu = 0.3 grading 4, L2: {best_of(_cyl_key(0.3, 4.0, 'l2'))}\n"
        f"- cylinder nu = 0.4999 grading 4, L2: {best_of(_cyl_key(0.4999, 4.0, 'l2'))}\n"
        f"- cylinder nu = 0.4999 grading 1, L2: {best_of(_cyl_key(0.4999, 1.0, 'l2'))}\n"
        f"- largest stable step: `{var.loc[var['dt/dt_Q1'].idxmax(), 'label']}` "
        f"(dt/dt_Q1 = {var['dt/dt_Q1'].max():.3g}); defaults {defaults_row['dt/dt_Q1']:.3g}, "
        f"recommended {rec_row['dt/dt_Q1']:.3g}",
        f"Top of the ranking: `{best['label']}` (score {best['score']:.3g}, hard requirements "
        f"{'met' if best['passes hard'] else 'missed'}). Recommended set `{rec_label}`: score "
        f"{rec_row['score']:.3g}, hard requirements {'met' if rec_row['passes hard'] else 'missed'}, "
        f"{int(rec_row['requirements met'])} of {len(names)} requirements met. Current defaults: score "
        f"{defaults_row['score']:.3g}, hard requirements {'met' if defaults_row['passes hard'] else 'missed'}, "
        f"{int(defaults_row['requirements met'])} of {len(names)} met.",
    ]
    lines += _discussion(var, fe, hs, rec_label)
    body += lines
    write_markdown(STUDY, "Ablation of the SPG options and choice of the defaults", body)


def run(quick: bool = False, progress: Callable[[str], None] = print, use_cache: bool = True) -> pd.DataFrame:
    """Run the ablation study and write ``reports/ablation/`` (``reports/quick/ablation/`` if ``quick``;
    markdown, CSV, PNG): :func:`compute`, then :func:`checks`, then :func:`write_report`.

    Parameters
    ----------
    quick : bool
        One-factor-at-a-time variants only and the cantilever at h = 1.5 only.
    progress : callable
        Receives one line per case.
    use_cache : bool
        Reuse cached cases from ``reports/.cache/ablation``.

    Returns
    -------
    pandas.DataFrame
        One row per variant (and the Q1 FE row) with every metric.
    """
    begin_study(STUDY, quick, level_summary(quick))
    results = compute(quick, progress, use_cache)
    write_report(results, checks(results), quick)
    return results.df


def _discussion(var: pd.DataFrame, fe: dict, hs, rec_label: str) -> list[str]:
    """Measured statements behind :data:`RECOMMENDED`, every number read from the table of this run."""
    def get(changes: dict, col: str, base: dict = RECOMMENDED) -> float:
        opts = full_options({**base, **changes})
        if opts["integration"] in ("scni", "gauss"):
            opts["vci"] = False
        s = var[var["label"] == label(opts)]
        return float(s[col].iloc[0]) if len(s) else float("nan")

    def f(x, fmt="{:.3g}"):
        return _fmt(x, fmt)

    hmin = min(hs)
    g1, g4 = 1.0, 4.0
    P = POINT_BASE
    lock = lambda c, b=RECOMMENDED: f"{f(get(c, _cyl_key(0.4999, g1, 'l2'), b))} / {f(get(c, _cyl_key(0.4999, g4, 'l2'), b))}"
    cyl = lambda c, b=RECOMMENDED: f"{f(get(c, _cyl_key(0.3, g1, 'energy'), b))} / {f(get(c, _cyl_key(0.3, g4, 'energy'), b))}"
    jit = lambda c, b=RECOMMENDED: (f"{f(get(c, _cant_key(hs[0], 0.3, 'energy'), b))} -> "
                                    f"{f(get(c, _cant_key(hmin, 0.3, 'energy'), b))}")
    fe_cyl = f"{f(fe[_cyl_key(0.3, g1, 'energy')])} / {f(fe[_cyl_key(0.3, g4, 'energy')])}"
    spur = lambda c, b=RECOMMENDED: f(get(c, "spurious", b), "{:.0f}")
    rec = full_options(RECOMMENDED)
    out = ["### Reasons, with the numbers of this run",
           "Each comparison changes one option of the recommended set `" + rec_label + "`. Cylinder pairs are "
           "grading 1 / grading 4; 'locking L2' is the cylinder L2 error at nu = 0.4999 (Q1 FE: "
           f"{f(fe[_cyl_key(0.4999, g1, 'l2')])} / {f(fe[_cyl_key(0.4999, g4, 'l2')])}); Q1 energy errors of the "
           f"cylinder at nu = 0.3: {fe_cyl}; 'jittered energy' is the 30 %-jittered cantilever's energy error from "
           f"h = {hs[0]:g} to {hmin:g} (Q1 {f(fe[_cant_key(hs[0], 0.3, 'energy')])} -> {f(fe[_cant_key(hmin, 0.3, 'energy')])})."]
    out.append(
        f"- **integration = scni** (vs the point rules): jittered energy {jit({})} against spg {jit({}, P)}, "
        f"spg+vci {jit({'vci': True}, P)} and dni {jit({'integration': 'dni'}, P)}; locking L2 {lock({})} against "
        f"spg {lock({}, P)} and spg+vci {lock({'vci': True}, P)}; spurious modes {spur({})} (spg {spur({}, P)}, dni "
        f"{spur({'integration': 'dni'}, P)}). Gauss quadrature on the source cells (the same approximation without "
        f"integration error): jittered energy {jit({'integration': 'gauss'})}, locking L2 {lock({'integration': 'gauss'})} "
        f"(it locks like Q1: every Gauss point constrains the volume).")
    out.append(
        f"- **stabilization = deviatoric**: locking L2 {lock({})} vs {lock({'stabilization': 'full'})} with the full C; "
        f"at nu = 0.3 cylinder energy {cyl({})} vs {cyl({'stabilization': 'full'})}.")
    out.append(
        f"- **beta = {rec['beta']:g}**: spurious modes for beta = "
        + ", ".join(f"{b:g}: {spur({'beta': b})}" for b in SCNI_FACTORS['beta'])
        + f"; regular cantilever L2 at h = {hmin:g}: "
        + ", ".join(f"{b:g}: {f(get({'beta': b}, _cant_key(hmin, 0.0, 'l2')))}" for b in SCNI_FACTORS['beta'])
        + f" (Q1 {f(fe[_cant_key(hmin, 0.0, 'l2')])}); stable step dt/dt_Q1 "
        + ", ".join(f"{b:g}: {f(get({'beta': b}, 'dt/dt_Q1'))}" for b in SCNI_FACTORS['beta']) + ".")
    out.append(
        f"- **dilation = {rec['dilation']:g}**: spurious modes for D = "
        + ", ".join(f"{D:g}: {spur({'dilation': D})}" for D in SCNI_FACTORS["dilation"])
        + f"; regular cantilever energy at h = {hmin:g}: "
        + ", ".join(f"D = {D:g}: {f(get({'dilation': D}, _cant_key(hmin, 0.0, 'energy')))}" for D in SCNI_FACTORS["dilation"])
        + "; neighbours (and so cost) grow like D^d.")
    out.append(
        f"- **point rules** (around `{label(full_options(P))}`, the previous default): VCI makes them consistent on "
        f"jittered particles (energy {jit({'vci': True}, P)}) but brings the locking back (locking L2 "
        f"{lock({'vci': True}, P)} vs {lock({}, P)}); stress points axis vs corner: cylinder energy "
        f"{cyl({'stress_points': 'axis'}, P)} vs {cyl({}, P)}, spurious modes {spur({'stress_points': 'axis'}, P)} vs "
        f"{spur({}, P)}.")
    return out
