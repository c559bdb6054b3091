"""Linear solvers for the assembled systems: sparse direct and AMG-preconditioned Krylov."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

SOLVERS = ("auto", "direct", "amg")
# Largest system solved directly by "auto" (a sparse LU of a 3D meshfree stiffness fills in fast).
DIRECT_LIMIT = {2: 60_000, 3: 20_000}


def solve_linear(A: sp.csr_matrix, b: np.ndarray, solver: str = "auto", tol: float = 1e-10,
                 symmetric: bool = True, near_null: np.ndarray | None = None, dim: int = 2):
    """Solve ``A x = b``; returns ``(x, info)`` with info = {"method", "iterations", "residual"}.

    ``solver="amg"`` uses pyamg smoothed aggregation (near-null space = ``near_null``, the
    rigid-body modes restricted to the free DOFs) as a preconditioner for CG (symmetric) or
    GMRES (non-symmetric, e.g. with VCI).
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if solver == "auto":
        solver = "direct" if A.shape[0] <= DIRECT_LIMIT.get(dim, 60_000) else "amg"
    bnorm = float(np.linalg.norm(b)) or 1.0
    if solver == "direct":
        # minimum degree on A^T + A: far less fill than the default COLAMD for these
        # symmetric-pattern stiffness matrices (measured 17 s vs 124 s at 2e5 DOFs in 2D)
        x = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A").solve(b)
        res = float(np.linalg.norm(A @ x - b)) / bnorm
        if not np.all(np.isfinite(x)):
            raise np.linalg.LinAlgError("sparse direct solve returned non-finite values (singular system?)")
        return x, {"method": "direct", "iterations": 1, "residual": res}
    import pyamg

    B = None if near_null is None else np.ascontiguousarray(near_null)
    ml = pyamg.smoothed_aggregation_solver(A, B=B, symmetry="symmetric" if symmetric else "nonsymmetric",
                                           max_coarse=500)
    resid: list[float] = []
    x = ml.solve(b, tol=tol, accel="cg" if symmetric else "gmres", maxiter=2000, residuals=resid)
    res = float(np.linalg.norm(A @ x - b)) / bnorm
    if not res < max(100 * tol, 1e-8):
        raise np.linalg.LinAlgError(f"AMG-preconditioned solve did not converge: relative residual {res:.2e} "
                                    f"after {len(resid)} iterations")
    return x, {"method": "amg-" + ("cg" if symmetric else "gmres"), "iterations": len(resid), "residual": res}
