"""Linear solvers for the assembled systems: sparse direct and AMG-preconditioned Krylov.

Both solve the scaled system ``(A / s) y = b / beta`` with ``s = max |A_ij|`` and
``beta = max |b_i|`` and return ``x = (beta / s) y``: the answer is unchanged, but the factor
and the Krylov iteration see numbers of order one, so a Young's modulus of 1e-200 or 1e+200
(or loads of such size) neither underflows nor overflows inside SuperLU / pyamg. Every
solve's relative residual ``|A x - b| / |b|`` is checked: a direct solve that leaves a residual
above :data:`DIRECT_RESIDUAL` (a singular or numerically singular matrix, e.g. a part of the
body held by nothing) raises :class:`spg.SolverError` instead of returning garbage.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..core import validate as _val
from ..core.errors import InputError, InputTypeError, SingularSystemError, SolverError

SOLVERS = ("auto", "direct", "amg")
# Largest system solved directly by "auto" (a sparse LU of a 3D meshfree stiffness fills in fast).
DIRECT_LIMIT = {2: 60_000, 3: 20_000}
# Largest relative residual accepted from the sparse direct solve (backward-stable LU of a
# well-posed stiffness leaves about 1e-15; a singular one leaves O(1): 0.8 .. 10 measured for a
# free part of the body).
# The residual of an ill-conditioned but regular system (a bar of aspect ratio 1e4: 1.6e-10)
# stays orders of magnitude below this; one step of iterative refinement is taken above
# REFINE_ABOVE.
DIRECT_RESIDUAL = 1e-6
REFINE_ABOVE = 1e-12
# Smallest accepted ratio of the smallest to the largest LU pivot. A free part of the body
# gives round-off level (2e-16 measured, also when its load is zero and the residual is
# small); regular systems measured: 2e-2 (cantilever 96 x 24), 1e-4 (nu = 0.4999), 7e-13 (a
# bar of aspect ratio 1e4, the most ill-conditioned case met).
PIVOT_RATIO_MIN = 1e-14


def _check_system(A, b):
    if not sp.issparse(A):
        raise InputTypeError(f"A must be a scipy.sparse matrix, got {type(A).__name__}")
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise InputError(f"A must be square, got shape {A.shape}")
    b = np.asarray(b)
    if b.shape != (A.shape[0],):
        raise InputError(f"the right-hand side must have shape ({A.shape[0]},), got {b.shape}")
    b = b.astype(float)
    bad = np.flatnonzero(~np.isfinite(b))
    if bad.size:
        raise InputError(f"the load vector (right-hand side) has {bad.size} non-finite entries (first: DOF "
                         f"{bad[0]} = {b[bad[0]]}); check body_force, the traction values and the Dirichlet "
                         "values for NaN or inf")
    data = A.data if A.nnz else np.zeros(1)
    if not np.all(np.isfinite(data)):
        raise InputError("the system matrix has non-finite entries (check the material parameters)")
    return b


def solve_linear(A: sp.csr_matrix, b: np.ndarray, solver: str = "auto", tol: float = 1e-10,
                 symmetric: bool = True, near_null: np.ndarray | None = None, dim: int = 2,
                 overwrite_a: bool = False):
    """Solve ``A x = b``; returns ``(x, info)`` with info = {"method", "iterations", "residual"}.

    ``solver="amg"`` uses pyamg smoothed aggregation (near-null space = ``near_null``, the
    rigid-body modes restricted to the free DOFs) as a preconditioner for CG (symmetric) or
    GMRES (non-symmetric, e.g. with VCI).

    Parameters
    ----------
    tol : relative residual of the iterative solver, ``0 < tol < 1`` (checked for every solver).
    overwrite_a : scale ``A`` in place (the caller's matrix is then divided by ``max |A_ij|``)
        instead of scaling a copy: saves one copy of the matrix for large 3D systems.

    Raises
    ------
    InputError / InputTypeError
        Bad ``solver`` or ``tol``, non-finite loads (NaN or inf body force) or matrix entries.
    SingularSystemError
        The sparse LU finds the matrix exactly singular, a pivot below :data:`PIVOT_RATIO_MIN`
        times the largest (numerically singular), or a zero matrix.
    SolverError
        The direct solve leaves a relative residual above :data:`DIRECT_RESIDUAL`, or AMG does
        not converge.
    """
    solver = _val.choice("solver", solver, SOLVERS)
    tol = _val.positive_float("tol", tol)
    if not tol < 1.0:
        raise InputError(f"tol must be in (0, 1) (a relative residual), got {tol!r}")
    b = _check_system(A, b)
    n = A.shape[0]
    if solver == "auto":
        solver = "direct" if n <= DIRECT_LIMIT.get(dim, 60_000) else "amg"
    if n == 0:
        return np.zeros(0), {"method": solver, "iterations": 0, "residual": 0.0}
    s = float(np.abs(A.data).max()) if A.nnz else 0.0
    if s == 0.0:
        raise SingularSystemError("the system matrix is zero (no stiffness: check the material and the model)")
    beta = float(np.abs(b).max())
    if beta == 0.0:
        return np.zeros(n), {"method": solver, "iterations": 0, "residual": 0.0}
    if overwrite_a and sp.isspmatrix_csr(A):
        As = A
        As.data *= 1.0 / s
    else:
        As = (A * (1.0 / s)).tocsr()
    bs = b / beta

    def residual(y):
        return float(np.linalg.norm(As @ y - bs) / np.linalg.norm(bs))

    if solver == "direct":
        # minimum degree on A^T + A: far less fill than the default COLAMD for these
        # symmetric-pattern stiffness matrices (measured 17 s vs 124 s at 2e5 DOFs in 2D)
        try:
            lu = spla.splu(As.tocsc(), permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
            raise SingularSystemError(f"the stiffness matrix is singular (sparse LU: {exc}); a part of the body "
                                      "or a rigid-body mode is not held by the Dirichlet data") from None
        piv = np.abs(lu.U.diagonal())
        ratio = float(piv.min() / piv.max()) if piv.size else 1.0
        if not ratio >= PIVOT_RATIO_MIN:
            j = int(lu.perm_c[int(np.argmin(piv))])
            raise SingularSystemError(f"the stiffness matrix is numerically singular: the smallest LU pivot is "
                                      f"{ratio:.2g} of the largest (allowed {PIVOT_RATIO_MIN:g}), at unknown {j} of "
                                      "the system; a part of the body or a rigid-body mode is not held by the "
                                      "Dirichlet data")
        y = lu.solve(bs)
        if not np.all(np.isfinite(y)):
            raise SingularSystemError("the sparse direct solve returned non-finite values: the stiffness matrix is "
                                      "singular (a part of the body or a rigid-body mode is not held)")
        res = residual(y)
        if res > REFINE_ABOVE:  # one step of iterative refinement for ill-conditioned (long, thin) bodies
            y2 = y + lu.solve(bs - As @ y)
            res2 = residual(y2) if np.all(np.isfinite(y2)) else np.inf
            if res2 < res:
                y, res = y2, res2
        if not res <= DIRECT_RESIDUAL:
            raise SolverError(f"the sparse direct solve left a relative residual of {res:.3g} (allowed "
                              f"{DIRECT_RESIDUAL:g}): the stiffness matrix is singular or numerically singular "
                              "(a disconnected part of the body held by nothing, or a free rigid-body mode)")
        x = y * (beta / s)
        return x, {"method": "direct", "iterations": 1, "residual": res}
    import pyamg

    B = None if near_null is None else np.ascontiguousarray(near_null)
    ml = pyamg.smoothed_aggregation_solver(As, B=B, symmetry="symmetric" if symmetric else "nonsymmetric",
                                           max_coarse=500)
    resid: list[float] = []
    y = ml.solve(bs, tol=tol, accel="cg" if symmetric else "gmres", maxiter=2000, residuals=resid)
    res = residual(y) if np.all(np.isfinite(y)) else np.inf
    if not res < max(100 * tol, 1e-8):
        raise SolverError(f"AMG-preconditioned solve did not converge: relative residual {res:.2e} "
                          f"after {len(resid)} iterations (tol={tol:g})")
    x = y * (beta / s)
    return x, {"method": "amg-" + ("cg" if symmetric else "gmres"), "iterations": len(resid), "residual": res}
