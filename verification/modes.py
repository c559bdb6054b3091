"""Zero-energy and spurious low-energy modes of nodal integration (docs/method.md sections 4, 10).

Four demonstrations, each against a reference that does not come from spg:

1. **Torus zero counts.** Eigenvalues of the stiffness ``K`` of a periodic uniform lattice below
   ``1e-10 lambda_max`` (dense ``eigvalsh``). Expected (the parity argument of docs/method.md
   section 4): DNI 2 + 6 in 2D, 3 + 21 in 3D (2^d parity classes x d components);
   MNSP ("spg") only the d translations.
2. **Free-body spectra.** The generalized eigenvalues ``omega^2`` of ``(K, M)`` (lumped ``M``) of a
   free unit square / cube against the converged scikit-fem P2 spectrum
   (:func:`references.modal.fe_free_spectrum`): intruder counts below cuts placed between
   well-separated FE eigenvalues (:func:`references.modal.cut_between`,
   :func:`references.modal.intruder_count`), and a mode-by-mode *spurious index*: the Rayleigh
   quotient of the discrete mode's coefficient field on the fully integrated Q1/H8 grid of the same
   nodes divided by its own eigenvalue. A smooth (physical) mode has index ``1 + O(h^2)``; a
   checkerboard-like mode has an ``O(1)`` eigenvalue but an ``O(E / (rho h^2))`` Q1 energy, so its
   index is large and grows like ``h^-2`` under refinement.
3. **Rayleigh quotients** of checkerboard and saw-tooth coefficient patterns relative to the fully
   integrated Q1/H8 value on the same grid (:mod:`references.rayleigh`).
4. **Explicit dynamics**: a plate kicked with a random velocity field, linear central differences on
   ``K`` and the lumped mass; total and modified energy, and the checkerboard / saw-tooth content of
   the displacement and velocity over time, on the free plate and on the torus.

Material everywhere: ``E = 1``, ``nu = 0.3``, ``rho = 1``, plane stress in 2D, unit box; eigenvalues
are ``omega^2`` in units of ``E / (rho L^2)``.

Run: ``python -m verification --study modes [--quick]`` (writes ``reports/modes/``).
"""
from __future__ import annotations

import inspect
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pandas as pd
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

import spg
from spg.statics.boundary import rigid_modes as spg_rigid_modes
from references.modal import cut_between, fe_free_spectrum, intruder_count
from references.rayleigh import checkerboard, q1_matrices, q1_rayleigh_quotient, sawtooth

from .common import (begin_study, cached, fitted_rate, log_axis, markdown_table, new_figure, save_figure,
                     slope_triangle, write_csv, write_markdown)

STUDY = "modes"
E, NU, RHO = 1.0, 0.3, 1.0
#: relative threshold of the torus zero count (docs/method.md section 10)
ZERO_TOL = 1e-10
#: a discrete mode is called spurious when its Q1/H8 Rayleigh quotient exceeds this multiple of
#: its own eigenvalue; physical modes have 1 + O(h^2) (measured <= 1.5 on 12x12 particles), the
#: checkerboard-like ones O(h^-2) (measured >= 20 on 12x12).
SPURIOUS_RATIO = 5.0
#: a cut between FE eigenvalues k and k+1 is used only if (w_{k+1} - w_k) / w_{k+1} exceeds this;
#: the 3D P2 reference on init_tensor tetrahedra splits exact cube multiplets by ~1e-3.
MIN_GAP = 0.02

def _spg_label(beta: float, dilation: float, layout: str, stabilization: str) -> str:
    return f"spg b={beta:g} D={dilation:.1f} {layout} {'dev' if stabilization == 'deviatoric' else 'full'}"


#: label -> LinearModel keyword arguments (every spg option spelled out, so that a change of the
#: library defaults cannot change a case silently)
SCHEMES = {"dni D=1.5": dict(integration="dni", dilation=1.5), "dni D=2.0": dict(integration="dni", dilation=2.0)}
for _stab in ("full", "deviatoric"):
    for _layout in ("axis", "corner"):
        for _D in (1.5, 2.0):
            for _b in (0.5, 1.0):
                SCHEMES[_spg_label(_b, _D, _layout, _stab)] = dict(integration="spg", beta=_b, dilation=_D,
                                                                   stress_points=_layout, stabilization=_stab)
DEFAULT_DNI = "dni D=1.5"
#: the configuration of the paper (Wu et al. 2018) and of the spectra table in docs/method.md
#: section 10: b = 1/2, D = 1.5, axis, full C
PAPER_SPG = "spg b=0.5 D=1.5 axis full"


def _library_default() -> str:
    """Label of the library's default configuration (read from :class:`spg.Options`)."""
    o = spg.Options()
    if o.integration == "scni":
        label = f"scni b={o.beta:g} D={float(np.max(o.dilation)):.1f} {'dev' if o.stabilization == 'deviatoric' else 'full'}"
        SCHEMES.setdefault(label, dict(integration="scni", beta=o.beta, dilation=float(np.max(o.dilation)),
                                       stabilization=o.stabilization))
        return label
    kw = {k: getattr(o, k) for k in ("integration", "beta", "dilation", "stress_points", "stabilization")}
    label = _spg_label(kw["beta"], float(np.max(kw["dilation"])), kw["stress_points"], kw["stabilization"])
    if kw["integration"] != "spg" or np.ndim(kw["dilation"]):
        raise RuntimeError(f"unexpected library defaults {kw}")
    SCHEMES.setdefault(label, {**kw, "dilation": float(kw["dilation"])})
    return label


#: spg.LinearModel's defaults (b = 0.5, D = 1.5, axis, deviatoric stabilization at the time of writing)
DEFAULT_SPG = _library_default()
#: the spg configurations every check is made for
MAIN_SPG = list(dict.fromkeys([DEFAULT_SPG, PAPER_SPG]))
#: the spg schemes once more with grid-aligned principal axes of the nodal second moments (see
#: :func:`align_principal_axes`): a workaround for round-off in spg's principal-axis choice.
ALIGNED = {f"{k} aligned": {**v, "aligned_axes": True} for k, v in SCHEMES.items() if k.startswith("spg")}
STABILIZED = ("spg", "scni")
SCHEMES.update(ALIGNED)


def _case(params: dict, compute: Callable[[], dict], use_cache: bool) -> dict:
    """:func:`verification.common.cached` when ``use_cache``, else compute without touching the cache."""
    return cached(STUDY, params, compute, use_cache=use_cache, write=use_cache)


def material(dim: int) -> spg.LinearElastic:
    """The study material: E = 1, nu = 0.3, plane stress in 2D, 3D elasticity otherwise."""
    return spg.LinearElastic(E, NU, plane="stress" if dim == 2 else None)


def align_principal_axes(cloud: spg.ParticleCloud, rtol: float = 1e-12) -> int:
    """Zero the round-off off-diagonal entries of the nodal second moments (in place).

    On a uniform grid the exact second moments ``M_I`` are diagonal, and isotropic for interior
    particles (``V h^2 / 12 I``). The computed ones carry ~1e-16 relative off-diagonal round-off;
    for a (partly) isotropic ``M_I`` that round-off alone decides the eigenvectors that spg takes as
    principal axes, so many particles get stress points rotated by up to 45 degrees and the grid
    symmetry is lost (measured: 44 of 144 particles of the 12x12 square). Zeroing entries below
    ``rtol * trace(M_I)`` restores exactly diagonal moments and hence grid-aligned axes.

    Returns
    -------
    int
        Number of entries set to zero.
    """
    M = cloud.second_moment
    tr = np.trace(M, axis1=1, axis2=2)
    small = (np.abs(M) < rtol * tr[:, None, None]) & (M != 0.0)
    M[small] = 0.0
    return int(small.sum())


def rotated_stress_points(cloud: spg.ParticleCloud, layout: str = "axis") -> int:
    """Number of particles whose spg stress points are not placed along the grid axes.

    Offsets ``o = stress point - centroid`` from :func:`spg.build_rule`. Axis layout: every offset
    has a single non-zero component (direction cosines 0 or +-1 to 1e-6). Corner layout
    (``sum_k +-a_k e_k``): with grid-aligned ``e_k`` every offset of a particle has the same
    ``|o_k|`` per axis k (to 1e-6 of the largest offset component).
    """
    rule = spg.build_rule(cloud, "spg", layout)
    o = rule.stress_points - cloud.centroid[:, None, :]
    if layout == "axis":
        u = np.abs(o / np.linalg.norm(o, axis=2, keepdims=True))
        dev = np.minimum(u, np.abs(1.0 - u)).max(axis=(1, 2))
    else:
        a = np.abs(o)  # (N, s, d)
        dev = ((a.max(axis=1) - a.min(axis=1)).max(axis=1)) / a.max(axis=(1, 2))
    return int(np.sum(dev > 1e-6))


def _model(cloud: spg.ParticleCloud, **kw) -> spg.LinearModel:
    if kw.pop("aligned_axes", False):
        align_principal_axes(cloud)
    return spg.LinearModel(cloud, material(cloud.dim), **kw)


# =========================================================================== 1. torus counts
def torus_zero_count(dim: int, n: int, integration: str, dilation: float, stress_points: str = "axis",
                     beta: float = 0.5, approximation: str = "gmf", tol: float = ZERO_TOL,
                     stabilization: str = "full") -> dict:
    """Number of (near-)zero stiffness eigenvalues of a periodic uniform lattice.

    Parameters
    ----------
    dim : int
        2 or 3.
    n : int
        Particles per axis of the torus ``[0, 1)^d`` (even, so that the parity patterns are periodic).
    integration : {"dni", "spg"}
    dilation : float
        Normalized support size D.
    stress_points : {"axis", "corner"}
        Stress-point layout of "spg".
    beta : float
        Stabilization weight of "spg".
    approximation : {"gmf", "rk"}
    tol : float
        Eigenvalues ``lambda < tol * lambda_max`` count as zero.
    stabilization : {"full", "deviatoric"}
        Elasticity of the "spg" stabilization term.

    Returns
    -------
    dict
        ``zeros`` (int, or -1 when spg rejects the support as larger than half the period),
        ``lambda_max``, ``largest_zero`` (largest counted eigenvalue / lambda_max) and
        ``next_gap`` (first eigenvalue above the threshold / lambda_max), ``dofs``, ``seconds``.
    """
    t0 = time.perf_counter()
    cloud = spg.ParticleCloud.grid((0.0,) * dim, (1.0,) * dim, (n,) * dim, periodic=True,
                                   cell="quad" if dim == 2 else "hex")
    try:
        model = _model(cloud, integration=integration, dilation=dilation, stress_points=stress_points,
                       beta=beta, approximation=approximation, stabilization=stabilization)
        K = model.stiffness().toarray()
    except spg.InputError as exc:  # support larger than half the period
        return {"zeros": -1, "lambda_max": float("nan"), "largest_zero": float("nan"),
                "next_gap": float("nan"), "dofs": dim * cloud.n, "skipped": str(exc)[:200],
                "seconds": time.perf_counter() - t0}
    w = np.linalg.eigvalsh(0.5 * (K + K.T))
    lmax = float(w[-1])
    rel = w / lmax
    zero = rel < tol
    nz = int(zero.sum())
    return {"zeros": nz, "lambda_max": lmax,
            "largest_zero": float(np.max(np.abs(rel[zero]))) if nz else float("nan"),
            "next_gap": float(rel[nz]) if nz < rel.size else float("nan"),
            "lowest_rel": rel[: min(rel.size, 3 * dim ** 3 + 6)].tolist(),
            "dofs": int(K.shape[0]), "skipped": "", "seconds": time.perf_counter() - t0}


def expected_torus_zeros(dim: int, integration: str) -> int:
    """Expected torus zero count (docs/method.md section 4; 3D from the same parity argument).

    DNI: the nodal derivative operator of a uniform lattice is antisymmetric, so every
    parity pattern ``(-1)^(sum of a subset of the grid indices)`` in any component has zero nodal
    strain: ``2^d`` classes (the empty subset is the translation) times ``d`` components, i.e.
    8 in 2D and 24 in 3D. MNSP samples strains away from the nodes and leaves the ``d``
    translations only.
    """
    return dim * 2 ** dim if integration == "dni" else dim


def torus_table(cases: Sequence[tuple], progress=print, use_cache: bool = True) -> pd.DataFrame:
    """:func:`torus_zero_count` for ``(dim, n, integration, dilation, stress_points, approximation,
    stabilization)`` tuples (``stress_points`` and ``stabilization`` are "-" for DNI)."""
    rows = []
    for dim, n, integ, D, layout, approx, stab in cases:
        params = dict(kind="torus", dim=dim, n=n, integration=integ, dilation=D,
                      stress_points=layout if integ == "spg" else "-", approximation=approx,
                      stabilization=stab if integ == "spg" else "-")
        progress(f"{STUDY}: torus {dim}D n={n} {integ} {params['stress_points']} {params['stabilization']} "
                 f"D={D} {approx}")
        r = _case(params, lambda: torus_zero_count(
            dim, n, integ, D, layout if integ == "spg" else "axis", approximation=approx,
            stabilization=stab if integ == "spg" else "full"), use_cache)
        r = {k: v for k, v in r.items() if k != "lowest_rel"}
        r["expected"] = expected_torus_zeros(dim, integ)
        rows.append(r)
    df = pd.DataFrame(rows)
    df["match"] = np.where(df["zeros"] < 0, "skipped", np.where(df["zeros"] == df["expected"], "yes", "NO"))
    return df[["dim", "n", "approximation", "integration", "stress_points", "stabilization", "dilation", "dofs", "zeros",
               "expected", "match", "largest_zero", "next_gap", "lambda_max", "seconds"]]


# ====================================================================== 2. free-body spectra
def fe_reference(dim: int, n: int, count: int = 20, use_cache: bool = True) -> np.ndarray:
    """Cached P2 free-body spectrum of the unit square (plane stress) / cube, consistent mass.

    Parameters
    ----------
    dim : int
        2 or 3.
    n : int
        FE grid cells per axis.
    count : int
        Non-rigid eigenvalues.

    Returns
    -------
    (count,) float64
        ``omega^2`` (units ``E / (rho L^2)``).
    """
    params = dict(kind="fe_free", dim=dim, n=n, count=count, element="P2", mass="consistent")

    def compute():
        s = fe_free_spectrum((0.0,) * dim, (1.0,) * dim, E, NU, RHO, "stress", "P2", n, count)
        return {"eigenvalues": s.eigenvalues.tolist(), "ndofs": s.ndofs, "seconds": s.seconds,
                "max_rigid": float(np.max(np.abs(s.rigid)))}

    return np.asarray(_case(params, compute, use_cache)["eigenvalues"])


def fe_convergence(dim: int, levels: Sequence[int], count: int = 20, progress=print,
                   use_cache: bool = True) -> pd.DataFrame:
    """FE P2 free spectra at several levels with the relative change to the finest level."""
    data = {}
    for n in levels:
        progress(f"{STUDY}: FE P2 {dim}D free body n={n}")
        data[f"P2 n={n}"] = fe_reference(dim, n, count, use_cache)
    df = pd.DataFrame(data, index=pd.RangeIndex(1, count + 1, name="mode"))
    fine = df.iloc[:, -1]
    for col in df.columns[:-1]:
        df[f"rel diff {col.split()[-1]} vs finest"] = (df[col] - fine).abs() / fine
    return df


def well_separated_cuts(reference: np.ndarray, min_gap: float = MIN_GAP, kmax: int | None = None) -> list[int]:
    """Indices k (1-based) such that FE eigenvalues k and k+1 are separated by > ``min_gap`` (relative)."""
    w = np.sort(np.asarray(reference, float))
    kmax = w.size - 1 if kmax is None else min(kmax, w.size - 1)
    return [k for k in range(1, kmax + 1) if (w[k] - w[k - 1]) / w[k] > min_gap]


def _q1_operator(dim: int, cells: int, X: np.ndarray):
    """Q1/H8 K, M (lumped) on the grid of the cloud and the cloud index of every Q1 node."""
    Kq, Mq, basis = q1_matrices((0.0,) * dim, (1.0,) * dim, (cells,) * dim, E, NU, "stress", RHO, "lumped")
    dist, perm = cKDTree(X).query(basis.mesh.p.T)
    if dist.max() > 1e-9:
        raise RuntimeError("particle cloud and Q1 grid do not coincide")
    return Kq, Mq, basis, perm


def free_body_spectrum(dim: int, points: int, scheme: str, count: int = 20, use_cache: bool = True) -> dict:
    """Free-body generalized spectrum of an spg model on ``points^d`` uniform particles.

    Parameters
    ----------
    dim : int
        2 (unit square, plane stress) or 3 (unit cube).
    points : int
        Particles per side (``points - 1`` grid cells).
    scheme : str
        Key of :data:`SCHEMES`.
    count : int
        Number of non-rigid eigenvalues (and spurious indices) kept in the record.

    Returns
    -------
    dict
        ``eigenvalues`` (all non-rigid ``omega^2``, ascending), ``rigid`` (the ``d(d+1)/2``
        smallest), ``spurious_index`` (Q1 Rayleigh quotient / eigenvalue of the first ``count``
        non-rigid modes), ``omega2_max``, ``dofs``, ``seconds``.
    """
    params = dict(kind="free", dim=dim, points=points, scheme=scheme, count=count, **SCHEMES[scheme])

    def compute():
        t0 = time.perf_counter()
        cloud = spg.ParticleCloud.grid((0.0,) * dim, (1.0,) * dim, (points - 1,) * dim,
                                       cell="quad" if dim == 2 else "hex")
        model = _model(cloud, **SCHEMES[scheme])
        K = model.stiffness().toarray()
        K = 0.5 * (K + K.T)
        m = model.lumped_mass(RHO)
        n_rigid = dim * (dim + 1) // 2
        w, V = sla.eigh(K, np.diag(m))
        Kq, Mq, basis, perm = _q1_operator(dim, points - 1, cloud.X)
        idx = []
        for j in range(n_rigid, n_rigid + count):
            U = V[:, j].reshape(cloud.n, dim)[perm]
            u = np.zeros(basis.N)
            u[basis.nodal_dofs] = U.T
            idx.append(float(u @ (Kq @ u)) / float(u @ (Mq @ u)) / w[j])
        return {"eigenvalues": w[n_rigid:].tolist(), "rigid": w[:n_rigid].tolist(), "spurious_index": idx,
                "omega2_max": float(w[-1]), "dofs": int(K.shape[0]), "seconds": time.perf_counter() - t0}

    return _case(params, compute, use_cache)


def spectrum_row(rec: dict, reference: np.ndarray, cuts: Sequence[int], count: int) -> dict:
    """Summary of one free-body record: first ``count`` eigenvalues, intruders, spurious modes."""
    w = np.asarray(rec["eigenvalues"])
    sidx = np.asarray(rec["spurious_index"])
    row = {f"w{i + 1}": w[i] for i in range(count)}
    for k in cuts:
        row[f"intr {k}|{k + 1}"] = intruder_count(w, reference, cut_between(reference, k))
    row["spurious (first %d)" % sidx.size] = int(np.sum(sidx > SPURIOUS_RATIO))
    phys, spur = sidx[sidx <= SPURIOUS_RATIO], sidx[sidx > SPURIOUS_RATIO]
    row["max index physical"] = float(phys.max()) if phys.size else float("nan")
    row["min index spurious"] = float(spur.min()) if spur.size else float("nan")
    row["max |rigid| / w1"] = float(np.max(np.abs(rec["rigid"])) / w[0])
    return row


# ==================================================================== 3. Rayleigh quotients
def patterns(X: np.ndarray, h: float) -> dict[str, np.ndarray]:
    """Checkerboard and saw-tooth coefficient patterns (N, d) on grid points ``X`` of spacing ``h``.

    Keys: ``checker u<c>`` (``(-1)^(i+j[+k])`` in component c) and ``saw <axis> u<c>``
    (``(-1)^(index along axis)`` in component c).
    """
    d = X.shape[1]
    names = "xyz"
    out = {}
    for c in range(d):
        out[f"checker u{names[c]}"] = checkerboard(X, h, c, lower=np.zeros(d))
    for ax in range(d):
        for c in range(d):
            out[f"saw {names[ax]} u{names[c]}"] = sawtooth(X, h, ax, c, lower=np.zeros(d))
    return out


def q1_pattern_rq(dim: int, cells: int, name: str) -> float:
    """Fully integrated Q1/H8 Rayleigh quotient (lumped mass) of the pattern ``name`` of :func:`patterns`
    on the open unit grid with ``cells`` cells per axis (:func:`references.rayleigh.q1_rayleigh_quotient`)."""
    h = 1.0 / cells
    return q1_rayleigh_quotient((0.0,) * dim, (1.0,) * dim, (cells,) * dim, lambda X: patterns(X, h)[name],
                                E, NU, "stress", RHO)


def rayleigh_case(dim: int, cells: int, scheme: str, periodic: bool = False, use_cache: bool = True) -> list[dict]:
    """Rayleigh quotients ``u^T K u / u^T M u`` of the patterns for one scheme, next to Q1/H8.

    Parameters
    ----------
    dim : int
    cells : int
        Grid cells per axis (open grid: ``cells + 1`` particles per side; torus: ``cells``
        particles per side, must be even).
    scheme : str
        Key of :data:`SCHEMES`.
    periodic : bool
        Torus instead of the open box.

    Returns
    -------
    list of dict
        One row per pattern: ``rq`` (spg, lumped mass), ``rq_q1`` (fully integrated Q1/H8,
        lumped mass, on an open grid with the same ``cells``) and ``ratio = rq / rq_q1``.

    Notes
    -----
    For these patterns every Q1 element carries the same energy (the local pattern is the same up
    to a global sign), and the lumped Q1 mass of a unit pattern is the box volume on both the open
    and the periodic grid, so the open-grid Q1 quotient is also the periodic one.
    """
    params = dict(kind="rayleigh", dim=dim, cells=cells, scheme=scheme, periodic=periodic, **SCHEMES[scheme])

    def compute():
        cloud = spg.ParticleCloud.grid((0.0,) * dim, (1.0,) * dim, (cells,) * dim, periodic=periodic,
                                       cell="quad" if dim == 2 else "hex")
        model = _model(cloud, **SCHEMES[scheme])
        K = model.stiffness()
        m = model.lumped_mass(RHO)
        h = 1.0 / cells
        rows = []
        for name, U in patterns(cloud.X, h).items():
            u = U.reshape(-1)  # SPG coefficients = pattern values at the particles (DOF d*I + k)
            rq = float(u @ (K @ u)) / float(u @ (m * u))
            rq1 = q1_pattern_rq(dim, cells, name)
            rows.append({"pattern": name, "rq": rq, "rq_q1": rq1, "ratio": rq / rq1})
        return {"rows": rows}

    return _case(params, compute, use_cache)["rows"]


def rayleigh_table(cases: Sequence[tuple], schemes: Sequence[str], progress=print, use_cache: bool = True) -> pd.DataFrame:
    """Rayleigh-quotient table over ``(dim, cells, periodic)`` cases and schemes."""
    rows = []
    for dim, cells, periodic in cases:
        for s in schemes:
            progress(f"{STUDY}: Rayleigh {dim}D cells={cells} {'torus' if periodic else 'open'} {s}")
            for r in rayleigh_case(dim, cells, s, periodic, use_cache):
                rows.append({"dim": dim, "grid": ("torus " if periodic else "open ") + f"{cells}^{dim} cells",
                             "scheme": s, **r})
    return pd.DataFrame(rows)


# ========================================================================== 4. dynamics
def rigid_modes(X: np.ndarray, periodic: bool) -> np.ndarray:
    """Rigid-body modes (d N, r) with DOF ``d*I + k`` (spg's): translations, plus rotations if not
    periodic (a rotation is no motion of a torus)."""
    R, _ = spg_rigid_modes(X)
    return R[:, :X.shape[1]] if periodic else R


def _m_orthonormal(Q: np.ndarray, m: np.ndarray) -> np.ndarray:
    """M-orthonormal basis of the columns of Q (M = diag(m))."""
    s = np.sqrt(m)[:, None]
    q, _ = np.linalg.qr(s * Q)
    return q / s


def omega_max(K, m: np.ndarray) -> float:
    """Largest circular frequency sqrt(lambda_max(M^-1/2 K M^-1/2)) (Lanczos)."""
    Mi = sp.diags(1.0 / np.sqrt(m))
    A = (Mi @ K @ Mi).tocsr()
    A = 0.5 * (A + A.T)
    v0 = np.random.default_rng(1).standard_normal(A.shape[0])
    lam = spla.eigsh(A, k=1, which="LA", v0=v0, tol=1e-10, return_eigenvectors=False)[0]
    return float(np.sqrt(lam))


def dynamic_run(points: int = 20, periodic: bool = False, scheme: str = DEFAULT_SPG, steps: int = 3000,
                seed: int = 0, courant: float = 0.9, use_cache: bool = True) -> dict:
    """Central-difference free vibration of a plate kicked with a random velocity field.

    The initial velocity is standard normal per DOF (``numpy.random.default_rng(seed)``) with the
    rigid-body part removed by M-orthogonal projection and scaled to unit RMS; ``d^0 = 0``.
    Leapfrog: ``v^{n+1/2} = v^{n-1/2} - dt M^-1 K d^n``, ``d^{n+1} = d^n + dt v^{n+1/2}`` with
    ``v^{-1/2} = v^{1/2} = v0`` (``K d^0 = 0``), ``dt = courant * 2 / omega_max``.

    Parameters
    ----------
    points : int
        Particles per side of the unit plate (free: ``points - 1`` cells; torus: ``points`` cells,
        even).
    periodic : bool
        Torus instead of a free plate.
    scheme : str
        Key of :data:`SCHEMES`.
    steps : int
    seed : int
    courant : float
        Fraction of the stability limit ``2 / omega_max``.

    Returns
    -------
    dict
        Scalars ``dt``, ``omega_max``, ``omega_ref`` (``sqrt`` of the smallest Q1 pattern Rayleigh
        quotient), ``v_pattern`` (M-RMS of the pattern part of v0), ``scale = v_pattern /
        omega_ref`` (the pattern amplitude of a Q1-stiff grid), energy statistics; time series
        (every step ``n = 1..steps``, at ``t_n = n dt``): ``t``, ``amp_checker``, ``amp_saw``,
        ``amp`` (M-RMS of the pattern components of ``d^n``), ``ke_checker``, ``ke_saw`` (kinetic
        energy of the pattern components of the mid-step velocity ``(v^{n-1/2}+v^{n+1/2})/2``),
        ``energy`` (kinetic + strain at ``t_n``), ``energy_mod`` (the exactly conserved leapfrog
        energy ``1/2 v^{n+1/2} M v^{n+1/2} + 1/2 d^n K d^{n+1}``), ``proj_checker_x`` (signed
        coefficient of the first pattern).
    """
    params = dict(kind="dynamic", points=points, periodic=periodic, scheme=scheme, steps=steps, seed=seed,
                  courant=courant, **SCHEMES[scheme])

    def compute():
        t0 = time.perf_counter()
        cells = points if periodic else points - 1
        cloud = spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (cells, cells), periodic=periodic)
        model = _model(cloud, **SCHEMES[scheme])
        K = model.stiffness().tocsr()
        m = model.lumped_mass(RHO)
        mass = float(m.sum() / 2)  # total mass (m repeats each particle mass per component)
        wmax = omega_max(K, m)
        dt = courant * 2.0 / wmax
        rng = np.random.default_rng(seed)
        v = rng.standard_normal(K.shape[0])
        R = rigid_modes(cloud.X, periodic)
        G = R.T @ (m[:, None] * R)
        v -= R @ np.linalg.solve(G, R.T @ (m * v))
        v /= np.sqrt(np.mean(v ** 2))
        pats = patterns(cloud.X, 1.0 / cells)
        names = list(pats)
        Q = _m_orthonormal(np.array([pats[k].reshape(-1) for k in names]).T, m)
        checker = np.array([k.startswith("checker") for k in names])
        rq_q1 = [q1_pattern_rq(2, cells, k) for k in names]
        omega_ref = float(np.sqrt(min(rq_q1)))
        pv = Q.T @ (m * v)
        v_pattern = float(np.sqrt(np.sum(pv ** 2) / mass))
        keys = ("amp_checker", "amp_saw", "amp", "ke_checker", "ke_saw", "energy", "energy_mod", "proj_checker_x")
        ser = {k: np.empty(steps + 1) for k in keys}
        d = np.zeros_like(v)          # d^n
        Kd = np.zeros_like(v)         # K d^n
        vh = v.copy()                 # v^{n-1/2}; v^{-1/2} = v0 gives v^{1/2} = v0 since K d^0 = 0
        for n in range(steps + 1):
            vnew = vh - dt * Kd / m   # v^{n+1/2}
            vmid = 0.5 * (vh + vnew)  # v^n
            dnew = d + dt * vnew      # d^{n+1}
            Kdn = K @ dnew
            a = Q.T @ (m * d)
            b = Q.T @ (m * vmid)
            ser["amp_checker"][n] = np.sqrt(np.sum(a[checker] ** 2) / mass)
            ser["amp_saw"][n] = np.sqrt(np.sum(a[~checker] ** 2) / mass)
            ser["amp"][n] = np.sqrt(np.sum(a ** 2) / mass)
            ser["ke_checker"][n] = 0.5 * np.sum(b[checker] ** 2)
            ser["ke_saw"][n] = 0.5 * np.sum(b[~checker] ** 2)
            ser["energy"][n] = 0.5 * vmid @ (m * vmid) + 0.5 * d @ Kd
            ser["energy_mod"][n] = 0.5 * vnew @ (m * vnew) + 0.5 * d @ Kdn
            ser["proj_checker_x"][n] = a[0] / np.sqrt(mass)
            d, Kd, vh = dnew, Kdn, vnew
        e0 = 0.5 * v @ (m * v)
        en = ser["energy"]
        w = max(1, steps // 10)
        out = {"dt": dt, "omega_max": wmax, "omega_ref": omega_ref, "v_pattern": v_pattern,
               "v_pattern_coeffs": (pv / np.sqrt(mass)).tolist(), "pattern_names": names,
               "pattern_rq_q1": rq_q1, "scale": v_pattern / omega_ref, "e0": float(e0),
               "energy_fluct": float((en.max() - en.min()) / e0),
               "energy_drift": float((en[-w:].mean() - en[:w].mean()) / e0),
               "energy_mod_dev": float(np.max(np.abs(ser["energy_mod"] - e0)) / e0),
               "amp_max": float(ser["amp"].max()), "amp_final": float(ser["amp"][-1]),
               "seconds": time.perf_counter() - t0,
               "t": (dt * np.arange(steps + 1)).tolist()}
        out.update({k: v_.tolist() for k, v_ in ser.items()})
        return out

    return _case(params, compute, use_cache)


def dynamic_summary(rec: dict) -> dict:
    """Scalar summary of a :func:`dynamic_run` record."""
    amp = np.asarray(rec["amp"])
    t = np.asarray(rec["t"])
    n = amp.size
    early = amp[: max(2, n // 100)]
    return {"dt": rec["dt"], "omega_max": rec["omega_max"], "steps": rec["steps"], "T": t[-1],
            "v_pattern (M-RMS)": rec["v_pattern"], "omega_ref": rec["omega_ref"], "scale s": rec["scale"],
            "max amp / s": float(amp.max() / rec["scale"]),
            "max amp first 1% / s": float(early.max() / rec["scale"]),
            "max amp last 50% / s": float(amp[n // 2:].max() / rec["scale"]),
            "final amp / s": float(amp[-1] / rec["scale"]),
            "max KE checker / e0": float(np.max(rec["ke_checker"]) / rec["e0"]),
            "max KE saw / e0": float(np.max(rec["ke_saw"]) / rec["e0"]),
            "energy fluct": rec["energy_fluct"], "energy drift": rec["energy_drift"],
            "modified energy dev": rec["energy_mod_dev"]}


def linear_growth_error(rec: dict) -> float:
    """Max relative deviation of the pattern displacement coefficients from ``a(t) = a(v0) t``.

    On the torus every DNI pattern is a null vector of the symmetric K and the lumped mass is
    uniform, so ``d/dt^2 (q^T M d) = -q^T K d = 0`` and leapfrog reproduces the linear growth
    exactly (up to round-off).
    """
    t = np.asarray(rec["t"])
    a = np.asarray(rec["proj_checker_x"])
    a0 = rec["v_pattern_coeffs"][0]
    return float(np.max(np.abs(a - a0 * t)) / (abs(a0) * t[-1]))


# ============================================================================== the study
def _params(quick: bool) -> dict:
    b1 = "spg b=1 D=1.5 axis full"
    d2 = "spg b=0.5 D=2.0 axis full"
    corner = "spg b=0.5 D=1.5 corner full"
    if quick:
        torus = [(dim, n, "dni", D, "-", "gmf", "-") for dim, n in ((2, 8), (3, 6)) for D in (1.5, 2.0)]
        torus += [(dim, n, "spg", D, "axis", "gmf", st) for dim, n in ((2, 8), (3, 6)) for D in (1.5, 2.0)
                  for st in ("full", "deviatoric")]
        return dict(
            torus=torus, fe2=(16, 32), fe3=(6, 8),
            free2=[DEFAULT_DNI] + MAIN_SPG + [b1, d2],
            aligned=list(dict.fromkeys([k for k in (PAPER_SPG, d2, DEFAULT_SPG) if k.startswith("spg")])),
            refine=(8, 12, 16), refine_schemes=[DEFAULT_DNI] + MAIN_SPG,
            free3=[DEFAULT_DNI] + MAIN_SPG, refine3=(6,),
            rayleigh=[(2, 11, False), (2, 23, False), (2, 12, True), (3, 5, False), (3, 6, True)],
            rayleigh_schemes=[DEFAULT_DNI] + MAIN_SPG + [b1],
            steps=1500)
    torus = []
    for dim, ns in ((2, (8, 10)), (3, (6,))):
        for n in ns:
            for approx in ("gmf", "rk"):
                for D in (1.2, 1.5, 1.8, 2.0, 2.5):
                    torus.append((dim, n, "dni", D, "-", approx, "-"))
                    torus += [(dim, n, "spg", D, layout, approx, st) for layout in ("axis", "corner")
                              for st in ("full", "deviatoric")]
    plain = [k for k in SCHEMES if k not in ALIGNED]
    return dict(
        torus=torus, fe2=(16, 32, 64), fe3=(6, 8, 10),
        free2=plain, aligned=[k for k in plain if k.startswith("spg") and (k.endswith("full") or k == DEFAULT_SPG)],
        refine=(8, 12, 16, 24, 32), refine_schemes=list(dict.fromkeys([DEFAULT_DNI, "dni D=2.0"] + MAIN_SPG + [b1])),
        free3=list(dict.fromkeys([DEFAULT_DNI, "dni D=2.0"] + MAIN_SPG + [b1, d2, corner])), refine3=(6, 8, 10),
        rayleigh=[(2, 11, False), (2, 23, False), (2, 12, True), (3, 5, False), (3, 9, False), (3, 6, True)],
        rayleigh_schemes=list(dict.fromkeys([DEFAULT_DNI, "dni D=2.0"] + MAIN_SPG + [b1, d2, corner]
                                            + [k + " aligned" for k in MAIN_SPG if k.startswith("spg")])),
        steps=4000)


def level_summary(quick: bool = False) -> str:
    """The case sizes of a run, for the provenance line of the report."""
    P = _params(quick)
    torus = ", ".join(sorted({f"{n}^{dim}" for dim, n, *_ in P["torus"]}))
    ray = ", ".join(f"{cells}^{dim}{' periodic' if periodic else ''}" for dim, cells, periodic in P["rayleigh"])
    return (f"torus {torus} particles ({len(P['torus'])} cases); FE P2 reference n = "
            f"{', '.join(map(str, P['fe2']))} (2D), {', '.join(map(str, P['fe3']))} (3D); free square "
            f"{', '.join(map(str, P['refine']))} particles per side; free cube {', '.join(map(str, P['refine3']))}; "
            f"Rayleigh grids {ray} cells; dynamics {P['steps']} steps")


def _line_style(scheme: str) -> str:
    return "--" if scheme.startswith("dni") else ("-" if scheme == DEFAULT_SPG else "-.")


def _fmt_list(v, n=7, f="{:.2f}") -> str:
    return " ".join(f.format(x) for x in list(v)[:n])


@dataclass
class ModesResults:
    """Everything the modes study computes: parameters, case records and tables (see :func:`compute`)."""

    P: dict
    torus: pd.DataFrame
    torus_plot: dict  # (dim, n, integration, stabilization) -> torus record of the spectrum plot
    conv2: pd.DataFrame
    conv3: pd.DataFrame
    ref2: np.ndarray
    ref3: np.ndarray
    cuts2: list
    cuts3: list
    free2: pd.DataFrame
    aligned2: pd.DataFrame
    recs12: dict
    rot: dict
    n_square: int
    n_cube: int
    refine: pd.DataFrame
    free3: pd.DataFrame
    recs3: dict  # scheme -> free-cube record at the first refine3 level
    cmp_table: pd.DataFrame
    ray: pd.DataFrame
    dyn: dict
    dsum: pd.DataFrame

    @property
    def spur_col(self) -> str:
        return [c for c in self.free2.columns if c.startswith("spurious")][0]


#: spectra of the free 12x12 square from earlier runs of these configurations (docs/method.md
#: section 10; the FE P2 row is the converged reference), first seven non-rigid eigenvalues
TABLE_ROWS = {
    "FE P2 (fine)": [5.92, 6.71, 6.71, 7.59, 9.81, 13.10, 15.23],
    "DNI, D = 1.5": [3.12, 3.20, 5.61, 6.07, 6.07, 7.27, 7.33],
    "MNSP b=1/2, D = 1.5": [5.69, 6.20, 6.20, 7.37, 9.02, 12.78, 13.84],
    "MNSP b=1, D = 1.5": [5.76, 6.30, 6.30, 7.44, 9.17, 12.87, 14.24],
    "MNSP b=1/2, D = 2.0": [5.70, 6.27, 6.27, 6.68, 6.68, 7.19, 7.80],
    "MNSP b=1, D = 2.0": [5.74, 6.34, 6.34, 7.26, 9.13, 11.79, 11.79],
}
#: table row -> (scheme as is, the same scheme with aligned stress points)
TABLE_SCHEMES = {"DNI, D = 1.5": (DEFAULT_DNI, DEFAULT_DNI),
                 "MNSP b=1/2, D = 1.5": (PAPER_SPG, PAPER_SPG + " aligned"),
                 "MNSP b=1, D = 1.5": ("spg b=1 D=1.5 axis full", "spg b=1 D=1.5 axis full aligned"),
                 "MNSP b=1/2, D = 2.0": ("spg b=0.5 D=2.0 axis full", "spg b=0.5 D=2.0 axis full aligned"),
                 "MNSP b=1, D = 2.0": ("spg b=1 D=2.0 axis full", "spg b=1 D=2.0 axis full aligned")}
#: (integration, stress points, stabilization, marker) of the torus spectrum plot
TORUS_PLOT = (("dni", "-", "-", "o"), ("spg", "axis", "full", "s"), ("spg", "axis", "deviatoric", "^"))


def _table_frame() -> pd.DataFrame:
    return pd.DataFrame(list(TABLE_ROWS.values()), index=list(TABLE_ROWS),
                        columns=[f"w{i}" for i in range(1, 8)])


# ------------------------------------------------------------------------------ compute
def compute(quick: bool = False, progress: Callable[[str], None] = print, use_cache: bool = True) -> ModesResults:
    """Run (or read from the cache) every case of the study and build its tables."""
    P = _params(quick)
    # 1. torus
    torus = torus_table(P["torus"], progress, use_cache)
    torus_plot = {}
    for dim, n in ((2, 8), (3, 6)):
        for integ, layout, stab, _ in TORUS_PLOT:
            params = dict(kind="torus", dim=dim, n=n, integration=integ, dilation=1.5, stress_points=layout,
                          approximation="gmf", stabilization=stab)
            torus_plot[(dim, n, integ, stab)] = _case(
                params, lambda: torus_zero_count(dim, n, integ, 1.5, stabilization="full" if stab == "-" else stab),
                use_cache)
    # 2. free body: FE reference, 12x12 square, aligned axes, refinement, cube
    conv2 = fe_convergence(2, P["fe2"], 20, progress, use_cache)
    ref2 = conv2.iloc[:, len(P["fe2"]) - 1].to_numpy()
    cuts2 = well_separated_cuts(ref2)
    conv3 = fe_convergence(3, P["fe3"], 20, progress, use_cache)
    ref3 = conv3.iloc[:, len(P["fe3"]) - 1].to_numpy()
    cuts3 = well_separated_cuts(ref3)
    free_rows = []
    recs12 = {}
    for s in P["free2"]:
        progress(f"{STUDY}: free square 12x12 {s}")
        rec = free_body_spectrum(2, 12, s, use_cache=use_cache)
        recs12[s] = rec
        free_rows.append({"scheme": s, **spectrum_row(rec, ref2, cuts2, 10)})
    free2 = pd.DataFrame(free_rows).set_index("scheme")
    al_rows = []
    for s in P["aligned"]:
        progress(f"{STUDY}: free square 12x12 {s} aligned")
        rec = free_body_spectrum(2, 12, s + " aligned", use_cache=use_cache)
        recs12[s + " aligned"] = rec
        al_rows.append({"scheme": s + " aligned", **spectrum_row(rec, ref2, cuts2, 10)})
    aligned2 = pd.DataFrame(al_rows).set_index("scheme")
    sq = spg.ParticleCloud.grid((0.0, 0.0), (1.0, 1.0), (11, 11))
    cube = spg.ParticleCloud.grid((0.0,) * 3, (1.0,) * 3, (5,) * 3, cell="hex")
    rot = {"square 12x12 axis": rotated_stress_points(sq, "axis"), "square 12x12 corner": rotated_stress_points(sq, "corner"),
           "cube 6^3 axis": rotated_stress_points(cube, "axis"), "cube 6^3 corner": rotated_stress_points(cube, "corner")}
    ref_rows = []
    for pts in P["refine"]:
        for s in P["refine_schemes"]:
            progress(f"{STUDY}: free square {pts}x{pts} {s}")
            rec = free_body_spectrum(2, pts, s, use_cache=use_cache)
            row = spectrum_row(rec, ref2, cuts2, 10)
            ref_rows.append({"points": pts, "h": 1.0 / (pts - 1), "scheme": s,
                             "w1": row["w1"], "w1 / FE w1": row["w1"] / ref2[0],
                             "lowest physical": next(w for w, i in zip(rec["eigenvalues"], rec["spurious_index"])
                                                     if i <= SPURIOUS_RATIO),
                             **{k: v for k, v in row.items() if k.startswith("intr") or k.startswith("spurious")
                                or k.startswith("max index") or k.startswith("min index")},
                             **{f"w{i}": row[f"w{i}"] for i in range(2, 11)}})
    refine = pd.DataFrame(ref_rows)
    refine["rel err w1"] = (refine["lowest physical"] - ref2[0]).abs() / ref2[0]
    rows3 = []
    recs3 = {}
    for pts in P["refine3"]:
        schemes = P["free3"] if pts == P["refine3"][0] else [DEFAULT_DNI] + MAIN_SPG
        for s in schemes:
            progress(f"{STUDY}: free cube {pts}^3 {s}")
            rec = free_body_spectrum(3, pts, s, use_cache=use_cache)
            if pts == P["refine3"][0]:
                recs3[s] = rec
            rows3.append({"points": pts, "scheme": s, **spectrum_row(rec, ref3, cuts3, 10)})
    free3 = pd.DataFrame(rows3)
    table = _table_frame()
    cmp_rows = []
    for row, (as_is, al) in TABLE_SCHEMES.items():
        if as_is in recs12 and al in recs12:
            ref_m = table.loc[row].to_numpy()
            cmp_rows.append({"table row": row, "spg scheme": as_is,
                             "max |diff| as is": float(np.max(np.abs(np.asarray(recs12[as_is]["eigenvalues"][:7]) - ref_m))),
                             "max |diff| aligned": float(np.max(np.abs(np.asarray(recs12[al]["eigenvalues"][:7]) - ref_m)))})
    # 3. Rayleigh quotients
    ray = rayleigh_table(P["rayleigh"], P["rayleigh_schemes"], progress, use_cache)
    # 4. dynamics
    dyn = {}
    for periodic in (False, True):
        for s in [DEFAULT_DNI] + MAIN_SPG:
            progress(f"{STUDY}: dynamics {'torus' if periodic else 'free'} 20x20 {s} {P['steps']} steps")
            dyn[(periodic, s)] = dynamic_run(20, periodic, s, P["steps"], use_cache=use_cache)
    dsum = pd.DataFrame([{"plate": "torus 20x20" if p else "free 20x20", "scheme": s, **dynamic_summary(r)}
                         for (p, s), r in dyn.items()])
    dsum["linear growth dev"] = [linear_growth_error(r) if p and s == DEFAULT_DNI else np.nan
                                 for (p, s), r in dyn.items()]
    return ModesResults(P=P, torus=torus, torus_plot=torus_plot, conv2=conv2, conv3=conv3, ref2=ref2, ref3=ref3,
                        cuts2=cuts2, cuts3=cuts3, free2=free2, aligned2=aligned2, recs12=recs12, rot=rot,
                        n_square=sq.n, n_cube=cube.n, refine=refine, free3=free3, recs3=recs3,
                        cmp_table=pd.DataFrame(cmp_rows), ray=ray, dyn=dyn, dsum=dsum)


# ------------------------------------------------------------------------------ checks
def checks(R: ModesResults) -> pd.DataFrame:
    """The summary of checks (item, measured, expected, verdict): every expectation of the study
    against the measured numbers, in the order of the report's sections."""
    P, rows = R.P, []

    def check(item, measured, expected, ok):
        rows.append({"item": item, "measured": measured, "expected": expected, "verdict": "pass" if ok else "MISS"})

    torus = R.torus
    for dim in (2, 3):
        for integ in ("dni", "spg"):
            sub = torus[(torus.dim == dim) & (torus.integration == integ) & (torus.zeros >= 0)]
            if len(sub):
                check(f"torus {dim}D {integ}: zero eigenvalues (all {len(sub)} cases)",
                      ", ".join(sorted({str(z) for z in sub.zeros})), str(expected_torus_zeros(dim, integ)),
                      bool((sub.zeros == expected_torus_zeros(dim, integ)).all()))
    p2_row = TABLE_ROWS["FE P2 (fine)"]
    dev = float(np.max(np.abs(np.round(R.ref2[:7], 2) - p2_row)))
    check("FE P2 reference (2D) vs the P2 row of docs/method.md section 10", _fmt_list(R.ref2), _fmt_list(p2_row),
          dev <= 0.011)
    check("spg stress points along the grid axes on a uniform grid (particles with rotated points)",
          ", ".join(f"{k}: {v}" for k, v in R.rot.items()) + f" (of {R.n_square} / {R.n_cube})", "0",
          all(v == 0 for v in R.rot.values()))

    free2, refine, free3, cuts2, ref2 = R.free2, R.refine, R.free3, R.cuts2, R.ref2
    dni12 = free2.loc[DEFAULT_DNI]
    spur_col = R.spur_col
    for sname in MAIN_SPG:
        spg12 = free2.loc[sname]
        check(f"free square 12x12, {sname}: spurious modes among first 20 (Q1 index > {SPURIOUS_RATIO:g})",
              str(int(spg12[spur_col])), "0", int(spg12[spur_col]) == 0)
    check(f"free square 12x12, {DEFAULT_DNI}: spurious modes among first 20", str(int(dni12[spur_col])), ">= 1",
          int(dni12[spur_col]) >= 1)
    for sname in MAIN_SPG:
        spg12 = free2.loc[sname]
        bad = {k: int(spg12[f"intr {k}|{k + 1}"]) for k in cuts2 if k <= 9}
        check(f"free square 12x12, {sname}: intruders below the cuts k|k+1, k <= 9", str(bad), "all 0",
              all(v == 0 for v in bad.values()))
    for k in [k for k in cuts2 if k <= 9]:
        col = f"intr {k}|{k + 1}"
        check(f"free square 12x12, {DEFAULT_DNI}: intruders below cut {k}|{k + 1}", str(int(dni12[col])), ">= 1",
              int(dni12[col]) >= 1)
    finest = refine[refine.points == max(P["refine"])]
    for s in P["refine_schemes"]:
        r = finest[finest.scheme == s].iloc[0]
        if s.startswith(STABILIZED):
            bad = {k: int(r[f"intr {k}|{k + 1}"]) for k in cuts2 if k <= 9}
            check(f"free square {int(r.points)}x{int(r.points)}, {s}: intruders below cuts k <= 9",
                  str(bad), "all 0", all(v == 0 for v in bad.values()))
    dni_ref = refine[refine.scheme == DEFAULT_DNI].sort_values("points")
    check(f"{DEFAULT_DNI}: lowest eigenvalue under refinement ('sinks')",
          " -> ".join(f"{w:.3f}" for w in dni_ref.w1), "decreasing",
          bool(np.all(np.diff(dni_ref.w1.to_numpy()) < 0)))
    for sname in MAIN_SPG:
        spg_ref = refine[refine.scheme == sname].sort_values("points")
        rate = fitted_rate(spg_ref.h, spg_ref["rel err w1"])
        check(f"{sname}: lowest eigenvalue converges to FE w1 = {ref2[0]:.4f}",
              " -> ".join(f"{w:.3f}" for w in spg_ref.w1) + f" (rate {rate:.2f})", "-> FE w1 (rate > 0.5)",
              rate > 0.5)
    dni3 = free3[(free3.points == P["refine3"][0]) & (free3.scheme == DEFAULT_DNI)].iloc[0]
    spur3 = [c for c in free3.columns if c.startswith("spurious")][0]
    for sname in MAIN_SPG:
        spg3 = free3[(free3.points == P["refine3"][0]) & (free3.scheme == sname)].iloc[0]
        check(f"free cube {P['refine3'][0]}^3, {sname}: spurious modes among first 20", str(int(spg3[spur3])), "0",
              int(spg3[spur3]) == 0)
    check(f"free cube {P['refine3'][0]}^3, {DEFAULT_DNI}: spurious modes among first 20", str(int(dni3[spur3])),
          ">= 1", int(dni3[spur3]) >= 1)
    cmp_table = R.cmp_table
    if len(cmp_table):
        check("12x12 square, first 7 eigenvalues vs the rows of docs/method.md section 10 (max |diff| as is / aligned axes)",
              f"{cmp_table['max |diff| as is'].max():.3f} / {cmp_table['max |diff| aligned'].max():.3f}",
              "<= 0.005 (rounding of the 2-decimal table)", cmp_table["max |diff| as is"].max() <= 0.005)

    ray = R.ray
    for dim, cells, periodic in P["rayleigh"]:
        sub = ray[(ray.dim == dim) & (ray.grid == ("torus " if periodic else "open ") + f"{cells}^{dim} cells")]
        d_max = sub[sub.scheme == DEFAULT_DNI].ratio.abs().max()
        tag = f"{dim}D {'torus' if periodic else 'open'} {cells} cells"
        for sname in MAIN_SPG:
            ss = sub[sub.scheme == sname]
            c_min = ss[ss.pattern.str.startswith("checker")].ratio.min()
            s_min = ss.ratio.min()
            worst = ss.pattern.to_numpy()[int(np.argmin(ss.ratio.to_numpy()))]
            check(f"Rayleigh {tag}: {sname} checkerboard rq / Q1", f"{c_min:.3f}", ">= 0.1", c_min >= 0.1)
            check(f"Rayleigh {tag}: {sname} min over all patterns rq / Q1", f"{s_min:.3f} ({worst})", ">= 0.1",
                  s_min >= 0.1)
        if periodic:
            check(f"Rayleigh {tag}: max |{DEFAULT_DNI} rq| / Q1 (exact null vectors)", f"{d_max:.2e}", "<= 1e-12",
                  d_max <= 1e-12)
    for dim in (2, 3):
        opens = sorted(c for d_, c, p_ in P["rayleigh"] if d_ == dim and not p_)
        if len(opens) >= 2:
            c0, c1 = opens[0], opens[-1]
            r0 = ray[(ray.dim == dim) & (ray.grid == f"open {c0}^{dim} cells") & (ray.scheme == DEFAULT_DNI)]
            r1 = ray[(ray.dim == dim) & (ray.grid == f"open {c1}^{dim} cells") & (ray.scheme == DEFAULT_DNI)]
            q = r1.ratio.to_numpy() / r0.ratio.to_numpy()
            check(f"Rayleigh {dim}D open grid, {DEFAULT_DNI}: rq/Q1 at {c1} cells over {c0} cells (boundary-only "
                  f"energy, ~h)", f"{q.min():.3f} .. {q.max():.3f}", f"~ {c0}/{c1} = {c0 / c1:.3f} (0.7x .. 1.3x)",
                  bool(np.all((q >= 0.7 * c0 / c1) & (q <= 1.3 * c0 / c1))))

    dyn = R.dyn
    for (p, s), r in dyn.items():
        tag = f"dynamics {'torus' if p else 'free plate'} {s}"
        check(f"{tag}: modified leapfrog energy deviation", f"{r['energy_mod_dev']:.1e}", "round-off (< 1e-8)",
              r["energy_mod_dev"] < 1e-8)
        if s in MAIN_SPG:
            m = float(np.max(r["amp"]) / r["scale"])
            check(f"{tag}: max pattern displacement amplitude / s", f"{m:.2f}", "<= 10", m <= 10)
    grow = linear_growth_error(dyn[(True, DEFAULT_DNI)])
    check("dynamics torus dni: pattern displacement grows linearly (max rel deviation from a(v0) t)",
          f"{grow:.1e}", "< 1e-6", grow < 1e-6)
    for sname in MAIN_SPG:
        rfree = float(np.max(dyn[(False, DEFAULT_DNI)]["amp"]) / np.max(dyn[(False, sname)]["amp"]))
        check(f"dynamics free plate: max amplitude dni / {sname}", f"{rfree:.2f}", ">= 2", rfree >= 2)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------ report
def _plot_torus(R: ModesResults) -> None:
    fig, axes = new_figure(2, 5.0, 4.0)
    for ax, (dim, n) in zip(axes, ((2, 8), (3, 6))):
        for integ, layout, stab, mk in TORUS_PLOT:
            rec = R.torus_plot[(dim, n, integ, stab)]
            rel = np.maximum(np.abs(np.asarray(rec["lowest_rel"])), 1e-18)
            ax.semilogy(np.arange(1, rel.size + 1), rel, mk, ms=4, mfc="none",
                        label=f"{integ} {'' if stab == '-' else stab}: {rec['zeros']} below threshold")
        ax.axhline(ZERO_TOL, color="k", lw=0.8, ls="--", label="1e-10 lambda_max")
        ax.set_xlabel("eigenvalue index")
        ax.set_ylabel("lambda / lambda_max")
        ax.set_title(f"{dim}D torus, {n}^{dim} particles, D = 1.5")
        ax.legend(fontsize=8)
    save_figure(fig, STUDY, "torus_spectrum.png")


def _plot_spectra(ax, records, marks) -> None:
    """The first 20 eigenvalues of each ``(scheme, record)``, spurious modes crossed in red."""
    idx = np.arange(1, 21)
    for (s, rec), mk in zip(records, marks):
        w = np.asarray(rec["eigenvalues"][:20])
        sp_ = np.asarray(rec["spurious_index"]) > SPURIOUS_RATIO
        ax.plot(idx, w, mk, ms=4, mfc="none", label=s)
        if sp_.any():
            ax.plot(idx[sp_], w[sp_], "x", color="r", ms=4)


def _plot_free_body(R: ModesResults) -> None:
    P, ref2, ref3, refine = R.P, R.ref2, R.ref3, R.refine
    fig, axes = new_figure(2, 5.5, 4.2)
    ax = axes[0]
    idx = np.arange(1, 21)
    ax.plot(idx, ref2[:20], "k-", lw=1.5, label=f"FE P2 n={P['fe2'][-1]} (consistent mass)")
    marks = "osD^v<>ph*"
    shown = list(dict.fromkeys([DEFAULT_DNI] + MAIN_SPG + ["spg b=1 D=1.5 axis full", "spg b=0.5 D=2.0 axis full"]))
    _plot_spectra(ax, [(k, R.recs12[k]) for k in shown if k in R.recs12], marks)
    for k in (6, 8):
        if k in R.cuts2:
            ax.axhline(cut_between(ref2, k), color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("non-rigid eigenvalue index")
    ax.set_ylabel("omega^2  [E/(rho L^2)]")
    ax.set_title("free unit square, 12x12 particles (x: spurious index > 5)")
    ax.legend(fontsize=6)
    ax = axes[1]
    for s, mk in zip(P["refine_schemes"], "osD^v<>"):
        sub = refine[refine.scheme == s].sort_values("points")
        ax.plot(sub.points, sub.w1, mk + "-", mfc="none", label=f"{s}: lowest")
        if s.startswith(STABILIZED):
            continue
        ax.plot(sub.points, sub["lowest physical"], mk + "--", mfc="none", ms=3, label=f"{s}: lowest physical")
    ax.axhline(ref2[0], color="k", lw=1.2, label=f"FE P2 w1 = {ref2[0]:.3f}")
    ax.set_xlabel("particles per side")
    ax.set_ylabel("lowest non-rigid omega^2")
    ax.set_title("lowest eigenvalue under refinement")
    ax.legend(fontsize=7)
    save_figure(fig, STUDY, "free_square.png")

    fig, axes = new_figure(1, 5.0, 4.0)
    ax = axes[0]
    for s, mk in zip(P["refine_schemes"], "osD^v<>"):
        sub = refine[refine.scheme == s].sort_values("points")
        r = fitted_rate(sub.h, sub["rel err w1"])
        ax.loglog(sub.h, sub["rel err w1"], mk + ("-" if s.startswith(STABILIZED) else "--"), mfc="none",
                  label=f"{s}{'' if s.startswith(STABILIZED) else ' (lowest physical)'} (rate {r:.2f})")
    sub = refine[refine.scheme == PAPER_SPG].sort_values("points")
    slope_triangle(ax, float(sub.h.min()) * 1.1, float(refine["rel err w1"].min()) * 0.5, 2.0, width=0.15)
    log_axis(ax, "x", refine.h, at_values=True)
    log_axis(ax, "y", refine["rel err w1"])
    ax.set_xlabel("h = 1 / (particles per side - 1)")
    ax.set_ylabel("|w1 - w1_FE| / w1_FE  (lowest physical mode)")
    ax.set_title("first eigenvalue error, free square")
    ax.legend(fontsize=7)
    save_figure(fig, STUDY, "free_square_rate.png")

    fig, axes = new_figure(1, 5.5, 4.2)
    ax = axes[0]
    ax.plot(idx, ref3[:20], "k-", lw=1.5, label=f"FE P2 tet n={P['fe3'][-1]}")
    _plot_spectra(ax, [(s, R.recs3[s]) for s in P["free3"]], marks)
    ax.set_xlabel("non-rigid eigenvalue index")
    ax.set_ylabel("omega^2  [E/(rho L^2)]")
    ax.set_title(f"free unit cube, {P['refine3'][0]}^3 particles")
    ax.legend(fontsize=6)
    save_figure(fig, STUDY, "free_cube.png")


def _plot_rayleigh(R: ModesResults) -> None:
    ray = R.ray
    sub = ray[(ray.dim == 2) & (ray.grid == "open 11^2 cells")]
    fig, axes = new_figure(1, 7.0, 4.0)
    ax = axes[0]
    pats_ = list(dict.fromkeys(sub.pattern))
    width = 0.8 / len(R.P["rayleigh_schemes"])
    for j, s in enumerate(R.P["rayleigh_schemes"]):
        r = sub[sub.scheme == s].set_index("pattern").loc[pats_, "ratio"]
        ax.bar(np.arange(len(pats_)) + j * width, np.maximum(r.to_numpy(), 1e-6), width, label=s)
    ax.set_yscale("log")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(0.1, color="k", lw=0.8, ls=":")
    ax.set_xticks(np.arange(len(pats_)) + 0.4 - width / 2)
    ax.set_xticklabels(pats_, rotation=20, fontsize=8)
    ax.set_ylabel("u^T K u / u^T M u  relative to Q1")
    ax.set_title("pattern Rayleigh quotients, open 12x12-particle grid")
    ax.set_ylim(1e-2, 5.0)
    ax.legend(fontsize=6, ncol=3, loc="upper left")
    save_figure(fig, STUDY, "rayleigh.png")


def _plot_dynamics(R: ModesResults) -> None:
    dyn = R.dyn
    fig, axes = new_figure(3, 4.6, 3.8)
    for (p, s), r in dyn.items():
        t = np.asarray(r["t"])[1:]
        ls = _line_style(s)
        lab = f"{'torus' if p else 'free'}, {s}"
        ax = axes[1 if p else 0]
        plot = ax.loglog if p else ax.semilogy
        for key, name in (("amp_checker", "checker"), ("amp_saw", "saw-tooth")):
            plot(t, np.asarray(r[key])[1:] / r["scale"], ls, lw=0.8, label=f"{lab} {name}")
        axes[2].plot(np.asarray(r["t"]), np.asarray(r["energy"]) / r["e0"], ls, lw=0.6,
                     label=f"{lab}: mid-step v")
        axes[2].plot(np.asarray(r["t"]), np.asarray(r["energy_mod"]) / r["e0"], "k" + ls, lw=1.0,
                     label=f"{lab}: modified" if (p, s) == (False, DEFAULT_DNI) else None)
    rt = dyn[(True, DEFAULT_DNI)]
    slope_triangle(axes[1], rt["t"][-1] * 0.02, rt["amp"][-1] / rt["scale"] * 0.05, 1.0, width=0.5)
    axes[0].set_ylim(bottom=1e-2)
    axes[1].set_ylim(bottom=1e-2)
    for ax, title in zip(axes[:2], ("free plate (semi-log)", "torus (log-log; slope 1 = linear growth)")):
        ax.set_xlabel("t")
        ax.set_ylabel("pattern displacement amplitude / s")
        ax.set_title(f"{title}", fontsize=9)
        ax.legend(fontsize=5)
    axes[2].set_xlabel("t")
    axes[2].set_ylabel("energy / E0")
    axes[2].set_title("energy: kinetic (mid-step v) + strain, and modified", fontsize=9)
    axes[2].legend(fontsize=6)
    save_figure(fig, STUDY, "dynamics.png")
    fig, axes = new_figure(2, 5.0, 3.8)
    for (p, s), r in dyn.items():
        t = np.asarray(r["t"])
        ls = _line_style(s)
        lab = f"{'torus' if p else 'free'}, {s}"
        axes[0 if not p else 1].semilogy(t, np.maximum((np.asarray(r["ke_checker"]) + np.asarray(r["ke_saw"]))
                                                       / r["e0"], 1e-16), ls, lw=0.6, label=lab)
    for ax, title in zip(axes, ("free plate", "torus")):
        ax.set_xlabel("t")
        ax.set_ylabel("kinetic energy in the patterns / E0")
        ax.set_title(title)
        ax.legend(fontsize=7)
    save_figure(fig, STUDY, "dynamics_pattern_energy.png")


def _write_tables(R: ModesResults, summary: pd.DataFrame) -> None:
    write_csv(R.torus, STUDY, "torus.csv", index=False)
    write_csv(R.conv2, STUDY, "fe_p2_convergence_2d.csv")
    write_csv(R.conv3, STUDY, "fe_p2_convergence_3d.csv")
    write_csv(R.free2, STUDY, "free_square_12.csv")
    write_csv(R.aligned2, STUDY, "free_square_12_aligned.csv")
    write_csv(R.refine, STUDY, "free_square_refinement.csv", index=False)
    write_csv(R.free3, STUDY, "free_cube.csv", index=False)
    write_csv(R.ray, STUDY, "rayleigh.csv", index=False)
    write_csv(R.dsum, STUDY, "dynamics.csv", index=False)
    ts = []
    for (p, s), r in R.dyn.items():
        stride = max(1, len(r["t"]) // 1000)
        ts.append(pd.DataFrame({"plate": "torus" if p else "free", "scheme": s,
                                **{k: np.asarray(r[k])[::stride] for k in ("t", "amp", "amp_checker", "amp_saw",
                                                                           "ke_checker", "ke_saw", "energy",
                                                                           "energy_mod")}}))
    write_csv(pd.concat(ts), STUDY, "dynamics_timeseries.csv", index=False)
    write_csv(summary, STUDY, "summary.csv", index=False)


def write_report(R: ModesResults, summary: pd.DataFrame) -> None:
    """Write the study's CSVs, plots and ``modes.md`` from the results and the checks."""
    P, torus, free2, aligned2, refine, free3, ray = R.P, R.torus, R.free2, R.aligned2, R.refine, R.free3, R.ray
    conv2, conv3, ref2, ref3, cuts2, cuts3, rot, cmp_table = (R.conv2, R.conv3, R.ref2, R.ref3, R.cuts2, R.cuts3,
                                                              R.rot, R.cmp_table)
    _write_tables(R, summary)
    _plot_torus(R)
    _plot_free_body(R)
    _plot_rayleigh(R)
    _plot_dynamics(R)

    body: list[str] = []
    tshow = torus.copy()
    tshow["zeros"] = tshow["zeros"].where(tshow["zeros"] >= 0, other=-1)
    body += ["## 1. Periodic lattice: zero eigenvalues of K",
             "Torus `[0,1)^d`, `n^d` particles (`ParticleCloud.grid(..., periodic=True)`), eigenvalues of the "
             "stiffness counted below `1e-10 lambda_max` (dense `eigvalsh`). Expected ([docs/method.md](../../docs/method.md) section 4): DNI "
             "`d 2^d` (8 in 2D, 24 in 3D: the `2^d` parity classes `(-1)^(sum of a subset of i, j, k)` in each "
             "of the `d` components have zero nodal strain, the empty subset being the translation); MNSP "
             "(`spg`, b = 0.5, full or deviatoric stabilization) only the `d` translations. `largest_zero` is the largest counted eigenvalue and "
             "`next_gap` the first one above the threshold, both relative to `lambda_max`: the count does not "
             "depend on the threshold anywhere in between. `zeros = -1`: support wider than half the period "
             "(rejected by spg).",
             markdown_table(tshow, index=False), "![torus spectrum](torus_spectrum.png)"]

    fe_row = pd.DataFrame([{**{f"w{i + 1}": ref2[i] for i in range(10)}}], index=[f"FE P2 n={P['fe2'][-1]}"])
    show2 = pd.concat([fe_row, free2])
    spur_col = R.spur_col
    spur3 = [c for c in free3.columns if c.startswith("spurious")][0]
    wcols = [f"w{i}" for i in range(1, 11)]
    intr_cols = [c for c in free2.columns if c.startswith("intr")]
    diag_cols = [spur_col, "max index physical", "min index spurious", "max |rigid| / w1"]
    body += ["## 2. Free-body spectra against scikit-fem P2",
             f"Reference: `references.modal.fe_free_spectrum`, P2 on the crossed triangle mesh (2D) / P2 "
             f"tetrahedra (3D), consistent mass, E = 1, rho = 1, nu = 0.3, plane stress. Convergence of the "
             f"reference (relative difference to the finest level n = {P['fe2'][-1]} in 2D, n = {P['fe3'][-1]} in 3D):",
             markdown_table(conv2.head(12), floatfmt=".5g"), markdown_table(conv3.head(12), floatfmt=".5g"),
             "spg: free unit square, `ParticleCloud.grid((0,0),(1,1),(11,11))` (12x12 particles), lumped mass "
             "`model.lumped_mass(1.0)`, all generalized eigenvalues by dense `scipy.linalg.eigh`, the 3 rigid ones "
             "dropped. `intr k|k+1` = `intruder_count` below `cut_between(FE, k)` (the geometric mean of FE "
             f"eigenvalues k and k+1), evaluated only where the FE pair is separated by more than "
             f"{100 * MIN_GAP:g} % (cuts used: {cuts2}). The FE pairs 2/3, 7/8, 10/11, 16/17 are exactly degenerate "
             "(square symmetry), so the cuts 7|8 and 10|11 asked for in the study plan do not exist; the nearest "
             "well-separated cuts are 6|7, 8|9 and 9|10, 11|12.",
             "**Spurious index** of a discrete mode: the Rayleigh quotient of its coefficient field on the fully "
             "integrated Q1 grid of the same nodes (lumped mass) divided by its own eigenvalue. A smooth mode has "
             "index 1 + O(h^2); a checkerboard-like mode has an O(1) eigenvalue but an O(1/h^2) Q1 energy. "
             f"`spurious (first 20)` counts indices > {SPURIOUS_RATIO:g}; the two index columns show how "
             "wide the separation is.",
             markdown_table(show2[wcols + intr_cols], floatfmt=".3g"),
             markdown_table(free2[diag_cols], floatfmt=".3g"),
             "The table of docs/method.md section 10 for comparison (earlier runs, not a reference):",
             markdown_table(_table_frame(), floatfmt=".2f"),
             "### Principal axes of the nodal second moments",
             "spg places the axis (and corner) stress points along the principal axes of the nodal second "
             "moment M_I. On a uniform grid M_I is exactly diagonal, and isotropic for interior particles, but "
             "the computed M_I carry ~1e-16 relative off-diagonal round-off; if the axes are taken as the "
             "eigenvectors of such an M_I, that round-off alone picks them, stress points of many particles are "
             "rotated by up to 45 degrees and the square's symmetry is lost (split degenerate pairs). Particles "
             f"whose stress points are off the grid axes in this run: {', '.join(f'{k}: {v}' for k, v in rot.items())} "
             f"(of {R.n_square} / {R.n_cube} particles; `rotated_stress_points`). For comparison the rows below rerun the "
             "spg schemes after zeroing the off-diagonal round-off of M_I (`align_principal_axes`, entries below "
             "1e-12 trace(M_I)), which makes every stress point grid-aligned whatever spg does; all other tables "
             "use spg as it is.",
             markdown_table(aligned2[wcols + intr_cols + [spur_col]], floatfmt=".4g"),
             "Agreement of the first seven eigenvalues with the rows of that table (which are given to two "
             "decimals), as is and with aligned stress points:",
             markdown_table(cmp_table, index=False, floatfmt=".3f") if len(cmp_table) else "",
             "![free square](free_square.png)",
             "### Refinement (free square)",
             "`w1` is the lowest non-rigid eigenvalue, `lowest physical` the lowest one with spurious index <= "
             f"{SPURIOUS_RATIO:g}; `rel err w1` is the error of the latter against FE w1 = {ref2[0]:.5f}.",
             markdown_table(refine[["points", "scheme", "w1", "w1 / FE w1", "lowest physical", "rel err w1"]
                                   + [c for c in refine.columns if c.startswith("intr")]
                                   + [c for c in refine.columns if c.startswith("spurious")]], index=False,
                            floatfmt=".4g"),
             "![first eigenvalue error](free_square_rate.png)",
             "### Free unit cube",
             f"`ParticleCloud.grid((0,0,0),(1,1,1),(p-1,)*3, cell='hex')`, lumped mass, against P2 tetrahedra "
             f"n = {P['fe3'][-1]}; cuts used: {cuts3} (the tetrahedral reference splits the cube's exact "
             "multiplets by ~1e-3, hence the 2 % gap rule).",
             markdown_table(pd.concat([pd.DataFrame([{"points": "FE", "scheme": f"P2 n={P['fe3'][-1]}",
                                                      **{f"w{i + 1}": ref3[i] for i in range(10)}}]), free3]
                                      )[["points", "scheme"] + wcols + [c for c in free3.columns if c.startswith("intr")]
                                        + [spur3, "max index physical", "min index spurious"]],
                            index=False, floatfmt=".3g"),
             "![free cube](free_cube.png)"]

    piv = ray.pivot_table(index=["dim", "grid", "pattern"], columns="scheme", values="ratio", sort=False)
    q1 = ray.drop_duplicates(["dim", "grid", "pattern"]).set_index(["dim", "grid", "pattern"])["rq_q1"]
    piv.insert(0, "Q1/H8 rq", q1)
    body += ["## 3. Rayleigh quotients of checkerboard and saw-tooth patterns",
             "`u^T K u / u^T M u` with the spg coefficients set to the pattern values at the particles (lumped "
             "mass), divided by the fully integrated Q1/H8 value on the same grid (`references.rayleigh`, lumped "
             "mass). For these patterns every Q1 element carries the same energy, so the open-grid Q1 value is "
             "also the torus value. `checker` = `(-1)^(i+j[+k])`, `saw a uc` = `(-1)^(index along a)` in "
             "component c. First column: the Q1/H8 quotient; the others: ratio spg / Q1.",
             markdown_table(piv, floatfmt=".3g"), "![Rayleigh quotients](rayleigh.png)"]

    body += ["## 4. Explicit dynamics: a plate kicked with a random velocity",
             f"20x20 particles on the unit square (free plate: 19x19 cells; torus: 20x20 cells), E = 1, rho = 1, "
             f"nu = 0.3. Initial velocity: standard normal per DOF (seed 0) with the rigid-body part removed "
             f"(M-orthogonal projection) and scaled to unit RMS; d0 = 0. Leapfrog on K and the lumped mass with "
             f"dt = 0.9 * 2 / omega_max (omega_max by Lanczos on M^-1/2 K M^-1/2), {P['steps']} steps. Tracked: "
             "the M-RMS amplitude of the displacement's components along the M-orthonormalized checkerboard and "
             "saw-tooth patterns (2 + 4), the kinetic energy in those patterns, the total energy at integer steps "
             "(mid-step velocity) and the modified leapfrog energy `1/2 v^(n+1/2) M v^(n+1/2) + 1/2 d^n K d^(n+1)`, "
             "which the scheme conserves exactly for symmetric K. Amplitudes are given in units of "
             "`s = |P v0|_M / omega_ref`: the pattern velocity content divided by `omega_ref = sqrt(min Q1 pattern "
             "Rayleigh quotient)`, i.e. the amplitude a Q1-stiff grid would reach.",
             markdown_table(R.dsum, index=False, floatfmt=".3g"),
             "![dynamics](dynamics.png)", "![pattern energy](dynamics_pattern_energy.png)"]

    axes_par = (
        ("**Stress-point axes.** spg's stress points are rotated off the grid axes at "
         f"{rot['square 12x12 axis']} of {R.n_square} particles of the 12x12 square and {rot['cube 6^3 axis']} of "
         f"{R.n_cube} of the 6^3 cube, because round-off decides the eigenvectors of (nearly) isotropic second "
         "moments; this breaks the grid symmetry (split degenerate pairs). "
         if any(rot.values()) else
         "**Stress-point axes.** All spg stress points of the uniform test grids lie on the grid axes "
         "(axis layout) or diagonals (corner layout). ")
        + (f"With the round-off removed the 12x12 spectra agree with the table rows of docs/method.md section 10 to "
           f"{cmp_table['max |diff| aligned'].max():.3f} (as is: {cmp_table['max |diff| as is'].max():.3f}); "
           if len(cmp_table) else "")
        + _aligned_difference(free2, aligned2, spur_col))
    body = ["## Summary of checks", markdown_table(summary, index=False), _interpretation(
        torus, free2, R.recs12, refine, free3, ray, R.dsum, ref2, ref3, cuts2, P) + "\n\n" + axes_par] + body
    write_markdown(STUDY, "Zero-energy and spurious modes", body)


def run(quick: bool = False, progress: Callable[[str], None] = print, use_cache: bool = True) -> pd.DataFrame:
    """Run the zero-energy-mode study and write ``reports/modes/`` (``reports/quick/modes/`` if
    ``quick``): :func:`compute`, then :func:`checks`, then :func:`write_report`.

    Parameters
    ----------
    quick : bool
        Smaller parameter sets (a few minutes).
    progress : callable
        Receives one line per case.
    use_cache : bool
        Reuse cached cases from ``reports/.cache/modes``.

    Returns
    -------
    pandas.DataFrame
        The summary of checks (item, measured, expected, verdict) written at the top of the report.
    """
    out = begin_study(STUDY, quick, level_summary(quick))
    results = compute(quick, progress, use_cache)
    summary = checks(results)
    write_report(results, summary)
    progress(f"{STUDY}: wrote {out / (STUDY + '.md')}")
    return summary


def _aligned_difference(free2: pd.DataFrame, aligned2: pd.DataFrame, col: str) -> str:
    """Sentence comparing spurious/intruder counts of spg as is and with aligned stress points."""
    diffs = []
    for s in aligned2.index:
        base = s[: -len(" aligned")]
        if base not in free2.index:
            continue
        cols = [col] + [c for c in aligned2.columns if c.startswith("intr") and int(c.split()[1].split("|")[0]) <= 9]
        d = {c: (int(free2.loc[base, c]), int(aligned2.loc[s, c])) for c in cols if free2.loc[base, c] != aligned2.loc[s, c]}
        if d:
            diffs.append(f"{base}: " + ", ".join(f"{c} {a} -> {b}" for c, (a, b) in d.items()))
    if not diffs:
        return ("spurious counts and intruder counts below the cuts k <= 9 on the 12x12 square are identical "
                "with and without the workaround.")
    return ("spurious counts and intruder counts below the cuts k <= 9 that change with the workaround (as is -> "
            "aligned): " + "; ".join(diffs) + "; all others are identical.")


def _max_intermediate(refine: pd.DataFrame, free2: pd.DataFrame) -> str:
    """Largest 'physical' spurious index (<= SPURIOUS_RATIO) over the free-square tables, with its case."""
    best = (0.0, "")
    for _, r in refine.iterrows():
        if r["max index physical"] > best[0]:
            best = (float(r["max index physical"]), f"{r.scheme}, {int(r.points)}x{int(r.points)}")
    for s, r in free2.iterrows():
        if r["max index physical"] > best[0]:
            best = (float(r["max index physical"]), f"{s}, 12x12")
    return f"{best[0]:.2f} for {best[1]}"


def _cube_paragraph(free3: pd.DataFrame, ref3: np.ndarray) -> str:
    """Interpretation of the free-cube table (text built from the numbers)."""
    spur = [c for c in free3.columns if c.startswith("spurious")][0]
    intr = [c for c in free3.columns if c.startswith("intr")][:3]
    parts = []
    for _, r in free3.iterrows():
        parts.append(f"{r.scheme} at {int(r.points)}^3: {int(r[spur])} spurious, w1 = {r.w1:.2f}, intruders "
                     f"{'/'.join(str(int(r[c])) for c in intr)}")
    clean = free3[free3[spur] == 0]
    low = (1.0 - clean.w1 / ref3[0]) * 100.0
    all_zero = [f"{r.scheme} at {int(r.points)}^3" for _, r in free3.iterrows() if all(int(r[c]) == 0 for c in intr)]
    only_spur = sorted({r.scheme for _, r in free3.iterrows() if int(r[spur]) == 20})
    txt = (f"**Free cube** (FE P2 w1 = {ref3[0]:.3f}; intruders below the first three well-separated cuts "
           f"{', '.join(c.split()[1] for c in intr)}): " + "; ".join(parts) + ". ")
    if len(clean):
        txt += (f"The schemes without spurious modes still have w1 {low.min():.0f} .. {low.max():.0f} % below FE on "
                "these coarse particle sets, so the cut criterion counts their too-soft physical modes as "
                "intruders; ")
    txt += ("zero intruders below all three cuts: " + (", ".join(all_zero) if all_zero else "none") + ". ")
    if only_spur:
        txt += f"Only spurious modes among the first 20: {', '.join(only_spur)}."
    return txt


def _extra_modes(rec: dict, reference: np.ndarray, cuts: dict) -> str:
    """The discrete eigenvalues (with spurious index) in excess of the FE count below each cut."""
    w = np.asarray(rec["eigenvalues"])
    idx = np.asarray(rec["spurious_index"])
    parts = []
    for k in cuts:
        c = cut_between(reference, k)
        below = np.flatnonzero(w < c)
        extra = below[k:]
        parts.append(f"cut {k}|{k + 1} = {c:.2f}: " + ", ".join(
            f"({w[j]:.2f}, {idx[j]:.2f})" if j < idx.size else f"({w[j]:.2f}, -)" for j in extra))
    return "; ".join(parts)


def _spg_free_sentence(name: str, free2, rec12: dict, refine, cuts2, ref2) -> str:
    """What the 12x12 spectrum and the refinement say about one spg configuration."""
    spur = [c for c in free2.columns if c.startswith("spurious")][0]
    r = free2.loc[name]
    nonzero = {k: int(r[f"intr {k}|{k + 1}"]) for k in cuts2 if k <= 9 and r[f"intr {k}|{k + 1}"] != 0}
    ref = refine[refine.scheme == name].sort_values("points")
    txt = (f"{name} has {int(r[spur])} spurious modes among the first 20 (all indices <= "
           f"{r['max index physical']:.2f}) and follows the FE spectrum from below "
           f"({_fmt_list(r[[f'w{i}' for i in range(1, 8)]])}). ")
    if nonzero:
        txt += (f"Below the log-midpoint cuts it nevertheless has non-zero intruder counts {nonzero} on 12x12 "
                f"particles; the extra eigenvalues below those cuts are {_extra_modes(rec12[name], ref2, nonzero)} "
                "(omega^2, spurious index): physical modes that are too soft, not spurious ones. ")
    else:
        txt += "Below every well-separated cut k <= 9 its intruder count is 0. "
    if len(ref):
        fin = ref.iloc[-1]
        bad = {k: int(fin[f"intr {k}|{k + 1}"]) for k in cuts2 if k <= 9 and fin[f"intr {k}|{k + 1}"] != 0}
        txt += (f"Under refinement its lowest eigenvalue goes {' -> '.join(f'{w:.3f}' for w in ref.w1)} "
                f"(observed rate {fitted_rate(ref.h, ref['rel err w1']):.2f} in h), and at "
                f"{int(fin.points)}x{int(fin.points)} particles the intruder counts below the cuts k <= 9 are "
                f"{'all 0' if not bad else bad}. ")
    return txt


def _interpretation(torus, free2, recs12, refine, free3, ray, dsum, ref2, ref3, cuts2, P) -> str:
    """Paragraphs interpreting the measured numbers (text built from the tables)."""
    dni12 = free2.loc[DEFAULT_DNI]
    spur = [c for c in free2.columns if c.startswith("spurious")][0]
    dni_ref = refine[refine.scheme == DEFAULT_DNI].sort_values("points")
    d_free = dsum[(dsum.plate == "free 20x20") & (dsum.scheme == DEFAULT_DNI)].iloc[0]
    d_tor = dsum[(dsum.plate == "torus 20x20") & (dsum.scheme == DEFAULT_DNI)].iloc[0]
    tor_ok = bool((torus[torus.zeros >= 0].zeros == torus[torus.zeros >= 0].expected).all())
    other = [s for s in free2.index if s.startswith(STABILIZED) and int(free2.loc[s, spur]) > 0]
    ray_txt = []
    for name in MAIN_SPG:
        rr = ray[ray.scheme == name]
        worst = rr.iloc[int(np.argmin(rr.ratio.to_numpy()))]
        ray_txt.append(f"{name} keeps at least {rr[rr.pattern.str.startswith('checker')].ratio.min():.3f} of the "
                       f"Q1 value for the checkerboards and {worst.ratio:.3f} for the weakest pattern "
                       f"({worst.pattern}, {worst.grid})")
    dyn_txt = []
    for name in MAIN_SPG:
        sf = dsum[(dsum.plate == "free 20x20") & (dsum.scheme == name)].iloc[0]
        st = dsum[(dsum.plate == "torus 20x20") & (dsum.scheme == name)].iloc[0]
        dyn_txt.append(f"{name}: max {st['max amp / s']:.2f} s on the torus, {sf['max amp / s']:.2f} s on the "
                       f"free plate (DNI / spg = {d_free['max amp / s'] / sf['max amp / s']:.1f})")
    txt = [
        "## Interpretation",
        (f"Two spg configurations are checked throughout: {DEFAULT_SPG} (spg.LinearModel's defaults) and "
         f"{PAPER_SPG} (the configuration of the paper, Wu et al. 2018)."
         if len(MAIN_SPG) > 1 else f"The spg configuration checked throughout is {DEFAULT_SPG} (spg.LinearModel's "
         "defaults, also the configuration of the paper, Wu et al. 2018)."),
        f"**Torus.** {'Every' if tor_ok else 'Not every'} case reproduces the expected count: DNI leaves "
        "8 (2D) / 24 (3D) zero eigenvalues, the d translations plus every parity pattern in every component, "
        "independent of the dilation, the approximation (GMF or RK) and n; the multiple nodal stress points "
        "(axis and corner layouts, full or deviatoric stabilization) remove all of them and leave only the "
        "translations. The first eigenvalue above the threshold is at least "
        f"{torus[torus.zeros >= 0].next_gap.min():.1e} lambda_max and the largest counted one at most "
        f"{torus[torus.zeros >= 0].largest_zero.max():.1e} lambda_max, so the counts do not depend on the "
        "1e-10 threshold.",
        f"**Free square.** DNI (D = 1.5) shows {int(dni12[spur])} spurious modes among the first 20, the "
        f"lowest at omega^2 = {dni12.w1:.2f} against FE {ref2[0]:.2f}; its spurious indices are >= "
        f"{dni12['min index spurious']:.0f} and its physical ones <= {dni12['max index physical']:.2f}. "
        f"Intermediate indices (up to {_max_intermediate(refine, free2)}) occur only where a spurious and a "
        "physical eigenvalue nearly coincide and the two modes mix. "
        + " ".join(_spg_free_sentence(n, free2, recs12, refine, cuts2, ref2) for n in MAIN_SPG)
        + "The cut criterion cannot tell discretization error from a spurious mode when the error exceeds the "
        "half-gap of the cut; the spurious index can. "
        + (f"spg variants with spurious modes on 12x12 (count among the first 20, smallest index): "
           + ", ".join(f"{o} ({int(free2.loc[o, spur])}, {free2.loc[o, 'min index spurious']:.1f})" for o in other)
           + (". All D = 2.0 variants are among them" if all(o in other for o in free2.index
                                                              if o.startswith(STABILIZED) and "D=2.0" in o)
              else ". Not every D = 2.0 variant is among them")
           + " (the table of docs/method.md section 10 shows the weakly stabilized D = 2.0 cases)"
           + ("" if all("D=2.0" in o for o in other) else
              f"; with D = 1.5 only {', '.join(o for o in other if 'D=1.5' in o)}")
           + ". " if other else ""),
        f"**Refinement.** The lowest DNI eigenvalue goes {' -> '.join(f'{w:.3f}' for w in dni_ref.w1)} for "
        f"{', '.join(str(p) for p in dni_ref.points)} particles per side: it does "
        f"{'not sink' if not np.all(np.diff(dni_ref.w1.to_numpy()) < 0) else 'sink'}; the spurious branch "
        "converges to its own limit spectrum well below the FE one (a checkerboard carrier with a smooth "
        "envelope: in the interior the nodal strain of the carrier vanishes and only the envelope's gradient "
        "and the boundary rows store energy, so the eigenvalue stays O(1) while its Q1 energy grows like "
        "1/h^2 - the spurious index grows accordingly). A common expectation is that these modes sink under "
        "refinement; that is not what is measured here.",
        _cube_paragraph(free3, ref3),
        f"**Rayleigh quotients.** On the torus DNI gives zero (round-off) for every pattern: the patterns are "
        "exact null vectors. On the open grid only the boundary rows store energy, so the DNI quotient is "
        "non-zero (up to "
        f"{ray[(ray.scheme == DEFAULT_DNI) & ray.grid.str.startswith('open')].ratio.max():.3f} of Q1 on the "
        "coarsest grids) but falls like h relative to Q1 under refinement (boundary-layer energy ~ 1/h against "
        "the Q1 value ~ 1/h^2); it is not small on a 12x12 or 6x6x6 grid. " + "; ".join(ray_txt) + ".",
        f"**Dynamics.** The modified leapfrog energy is conserved to round-off in all runs (largest "
        f"deviation {dsum['modified energy dev'].max():.1e}); the integer-step energy with the mid-step "
        f"velocity oscillates by up to {dsum['energy fluct'].max():.2f} E0 (the O((omega dt)^2) difference "
        f"between the two energies at 0.9 of the stability limit) without secular drift (largest drift of the "
        f"windowed mean {np.abs(dsum['energy drift']).max():.1e} E0). On the torus the DNI pattern displacement "
        f"grows linearly in time (deviation from a(v0) t: {d_tor['linear growth dev']:.1e}) to "
        f"{d_tor['final amp / s']:.0f} s at t = {d_tor['T']:.0f}. On the free plate the boundary gives the DNI "
        f"patterns a small stiffness, so the DNI amplitude saturates instead of growing (max "
        f"{d_free['max amp / s']:.1f} s, of which {d_free['max amp first 1% / s']:.1f} s are already reached in "
        "the first 1 % of the steps). spg stays bounded: " + "; ".join(dyn_txt) + ". Unbounded "
        "growth holds for the exact zero-energy modes (torus), not on the free plate.",
    ]
    return "\n\n".join(txt)
