"""Meshfree shape functions at arbitrary points (layer 3 of spg).

``evaluate`` returns a :class:`ShapeFunctions` table in CSR layout: for point p the
particles ``indices[indptr[p]:indptr[p+1]]`` with values ``Psi_J(x_p)`` and gradients
``grad Psi_J(x_p)`` (with respect to the reference coordinates). The explicit solver calls
this once per kernel reset; statics once per model.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .kernels import shape as _nb_shape
from ..core.errors import ShapeFunctionError
from .kernels.window import BOX_FRAME, SPHERE_FRAME
from .neighbors import SUPPORT_SHAPES, Neighbors, find_neighbors

#: kernel codes of the supports in per-particle frames (:mod:`spg.approximation.frames`)
FRAME_CODES = {"box_frame": BOX_FRAME, "sphere_frame": SPHERE_FRAME}

APPROXIMATIONS = {"rk": _nb_shape.RK, "gmf": _nb_shape.GMF}

_STATUS_TEXT = {
    _nb_shape.SINGULAR_MOMENT: "too few or degenerate neighbours for a linear approximation "
                               "(singular moment matrix; increase the dilation)",
    _nb_shape.NEWTON_FAILED: "the convex (GMF) Newton solve did not converge: the point is on or "
                             "outside the convex hull of its neighbours",
    _nb_shape.NO_NEIGHBOURS: "no particle support covers the point",
    _nb_shape.HULL_GRADIENT: "the point lies on the convex hull of its neighbours, where the convex "
                             "approximation has values but no gradient (evaluate strains inside the body)",
}


#: what :func:`evaluate` does at a point with too few or degenerate neighbours
DEGENERATE = ("error", "nearest")


def _row_entries(indptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry indices of the CSR rows ``rows`` (concatenated) and the row counts."""
    a, b = indptr[rows], indptr[rows + 1]
    cnt = b - a
    ent = np.repeat(a, cnt) + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
    return ent, cnt


def _rk_rows(nb: Neighbors, status, vals, grads, support, shape_code, normals, want_grad) -> None:
    """GMF rows that failed (no Newton solution, a hull point asked for gradients, singular) and
    the rows a pair filter cut (``nb.cut``: next to a crack, close to the hull of their remaining
    neighbours, where the convex approximation's gradients grow without bound): evaluated again
    with the linear RK approximation on the same neighbours (each point's functions stay a
    partition of unity with linear reproduction); their status becomes RK's. In place."""
    bad = status != 0
    if nb.cut is not None:
        bad |= nb.cut
    rows = np.flatnonzero(bad)
    if not rows.size:
        return
    ent, cnt = _row_entries(nb.indptr, rows)
    indptr = np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)
    v2, g2, st2 = _nb_shape.shape_functions(indptr, nb.indices[ent], np.ascontiguousarray(nb.dx[ent]), support,
                                            shape_code, _nb_shape.RK, np.zeros((rows.size, nb.dx.shape[1])),
                                            want_grad)
    vals[ent] = v2
    if want_grad:
        grads[ent] = g2
    status[rows] = st2


def _nearest_rows(nb: Neighbors, status: np.ndarray, vals: np.ndarray, grads: np.ndarray) -> None:
    """Rows of singular points (status SINGULAR_MOMENT) with at least one neighbour: the constant
    approximation of the nearest neighbour (value 1 there, 0 elsewhere, zero gradients); their
    status becomes 0. In place; vectorised over the failed rows."""
    rows = np.flatnonzero((status == _nb_shape.SINGULAR_MOMENT) & (np.diff(nb.indptr) > 0))
    if not rows.size:
        return
    ent, cnt = _row_entries(nb.indptr, rows)
    r2 = np.einsum("ij,ij->i", nb.dx[ent], nb.dx[ent])
    owner = np.repeat(np.arange(rows.size), cnt)
    # the first entry of the smallest distance in each row
    order = np.lexsort((ent, r2, owner))
    first = order[np.concatenate([[0], np.flatnonzero(np.diff(owner[order])) + 1])]
    vals[ent] = 0.0
    vals[ent[first]] = 1.0
    if grads.shape[0]:
        grads[ent] = 0.0
    status[rows] = 0


@dataclass(frozen=True, eq=False)
class ShapeFunctions:
    """Shape-function values and gradients at P points, CSR layout.

    Attributes
    ----------
    indptr : (P+1,) int64
    indices : (nnz,) int64     particle index J of each entry (sorted per row)
    values : (nnz,) float64    Psi_J(x_p)
    gradients : (nnz, d)       d Psi_J / dX (reference configuration); (0, d) if not requested
    status : (P,) int64 status codes of :mod:`spg.approximation.kernels.shape` (0 = ok) when the evaluation was
        asked to ``tolerate`` failures at some points (their rows are then not valid), else None
    """

    indptr: np.ndarray
    indices: np.ndarray
    values: np.ndarray
    gradients: np.ndarray
    n_particles: int
    status: np.ndarray | None = None

    @property
    def n_points(self) -> int:
        return int(self.indptr.shape[0] - 1)

    def matrix(self) -> sp.csr_matrix:
        """Interpolation matrix (P, N): ``u(x_p) = (matrix @ coefficients)[p]``."""
        return sp.csr_matrix((self.values, self.indices, self.indptr), shape=(self.n_points, self.n_particles))

    def gradient_matrix(self, k: int) -> sp.csr_matrix:
        """(P, N) matrix of ``d Psi_J / dX_k`` at the points."""
        return sp.csr_matrix((self.gradients[:, k].copy(), self.indices, self.indptr),
                             shape=(self.n_points, self.n_particles))

    def interpolate(self, coefficients: np.ndarray) -> np.ndarray:
        """Field values (P, m) from nodal coefficients (N, m)."""
        return self.matrix() @ coefficients

    def gradient(self, coefficients: np.ndarray) -> np.ndarray:
        """Gradient tensor (P, m, d), ``G[p, i, k] = sum_J c_Ji dPsi_J/dX_k`` ((P, d) for 1-D c)."""
        d = self.gradients.shape[1]
        c = np.asarray(coefficients, dtype=float)
        c2 = c[:, None] if c.ndim == 1 else c
        G = np.stack([self.gradient_matrix(k) @ c2 for k in range(d)], axis=2)
        return G[:, 0, :] if c.ndim == 1 else G


def evaluate(points, centers, support, approximation: str = "gmf", shape: str = "box", period=None,
             normals=None, gradients: bool = True, neighbors: Neighbors | None = None,
             tolerate=None, degenerate: str = "error") -> ShapeFunctions:
    """Evaluate RK or GMF shape functions of the particles at ``points``.

    Parameters
    ----------
    points : (P, d) evaluation points (reference configuration).
    centers : (N, d) particle coordinates.
    support : (N, d) support half-widths (see :func:`spg.approximation.neighbors.support_sizes`).
    approximation : "gmf" (convex, default) or "rk" (linear reproducing kernel).
    shape : kernel support shape, "box" or "sphere".
    period : (d,) periodic box lengths or None.
    normals : (P, d) optional outward unit normals of boundary facets containing the points
        (zero rows elsewhere). GMF points on the convex hull of their neighbours are then
        evaluated with the lower-dimensional approximation of the facet plane's particles
        (weak Kronecker property); values only.
    gradients : whether to compute gradients.
    neighbors : a precomputed neighbour CSR for ``points``.
    tolerate : (P,) bool, optional: points where a failure is not an error; the result then
        carries ``status`` and the caller replaces the rows of the failed points.
    degenerate : "error" (default) or "nearest": with "nearest", a GMF point without a solution
        (outside or on the hull of its neighbours) or cut by a pair filter (``neighbors.cut``) is
        evaluated with the linear RK approximation
        on the same neighbours, and a point whose neighbours are too few or degenerate for a
        linear approximation (a singular moment matrix, or no neighbour other than one) takes
        the constant approximation of its nearest neighbour: value 1 there, 0 at the others,
        zero gradients (:data:`DEGENERATE`). A failure effect
        (:mod:`spg.explicit.failure`) asks for it: a point cut off by broken bonds carries no
        strain and no force instead of stopping the run.

    Raises
    ------
    ShapeFunctionError
        Naming the first point where evaluation failed and why (points not tolerated).
    """
    if approximation not in APPROXIMATIONS:
        raise ValueError(f"approximation must be one of {sorted(APPROXIMATIONS)}, got {approximation!r}")
    points = np.ascontiguousarray(points, dtype=float)
    centers = np.ascontiguousarray(centers, dtype=float)
    support = np.ascontiguousarray(support, dtype=float)
    if not np.all(np.isfinite(points)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(points), axis=1))[0])
        raise ValueError(f"evaluation point {bad} has non-finite coordinates {points[bad]}")
    if shape in FRAME_CODES:  # supports in per-particle frames (spg.approximation.frames)
        if neighbors is None:
            raise ValueError("frame supports need the neighbours (spg.approximation.frames.inside)")
    elif shape not in SUPPORT_SHAPES:
        raise ValueError(f"support shape must be one of {sorted(SUPPORT_SHAPES)}, got {shape!r}")
    nb = neighbors if neighbors is not None else find_neighbors(points, centers, support, shape, period)
    code = FRAME_CODES[shape] if shape in FRAME_CODES else SUPPORT_SHAPES[shape]
    if normals is None:
        normals = np.zeros_like(points)
    normals = np.ascontiguousarray(normals, dtype=float)
    if normals.shape != points.shape:
        raise ValueError(f"normals must have the shape of points {points.shape}, got {normals.shape}")
    vals, grads, status = _nb_shape.shape_functions(
        nb.indptr, nb.indices, nb.dx, support, code,
        APPROXIMATIONS[approximation], normals, bool(gradients))
    if degenerate not in DEGENERATE:
        raise ValueError(f"degenerate must be one of {DEGENERATE}, got {degenerate!r}")
    if degenerate == "nearest":
        if approximation == "gmf":
            _rk_rows(nb, status, vals, grads, support, code, normals, bool(gradients))
        _nearest_rows(nb, status, vals, grads)
    bad = np.flatnonzero(status)
    if tolerate is not None:
        tolerate = np.asarray(tolerate, dtype=bool)
        if tolerate.shape != (points.shape[0],):
            raise ValueError(f"tolerate must be a bool array of shape ({points.shape[0]},), got {tolerate.shape}")
        bad = bad[~tolerate[bad]]
    if bad.size:
        p = int(bad[0])
        raise ShapeFunctionError(
            f"{approximation.upper()} shape functions failed at {bad.size} of {len(points)} points; first: "
            f"point {p} at {points[p]} with {nb.indptr[p + 1] - nb.indptr[p]} neighbours: "
            f"{_STATUS_TEXT.get(int(status[p]), 'unknown status')}")
    return ShapeFunctions(nb.indptr, nb.indices, vals, grads, int(centers.shape[0]),
                          status=None if tolerate is None else status)
