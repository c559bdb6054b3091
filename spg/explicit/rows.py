"""Anchored single-precision gradient rows of the explicit force.

The kinematics ``F_p = I + sum_J d_J (x) grad Psi_J(x_p)`` and the gather
``f_J = sum_p T_p grad Psi_J(x_p)`` stream every gradient entry of the streamed points once
per force evaluation each; in 3D that is hundreds of entries per particle and the two passes
may be bound by memory bandwidth. :class:`AnchoredRows` (``Body(row_precision="float32")``) stores the entries in float32 with int32
indices (16 bytes an entry in 3D instead of 32), relative to an anchor, so that what the
float64 rows guarantee exactly still holds exactly:

* the anchor of point ``p`` is its parent particle ``a`` (in every point's support); its entry
  is not stored but taken as ``ga_p = -sum_q g_q`` of the stored float32 entries (summed in
  float64), and the kinematics use the differences ``d_q - d_a``. So ``sum_J grad_J = 0``:
  a rigid translation gives ``F = I`` and the internal forces sum to zero (linear momentum is
  conserved) whatever the precision of ``g_q``;
* float32 entries break the linear reproduction ``sum_J X_J (x) grad Psi_J = I`` by about
  1e-7, which would leave stress under a rigid rotation and spoil the affine patch checks. The
  per-point ``A_p = sum_q (X_q - X_a) (x) g_q`` (d x d, float64, about I) is stored inverted and
  the rows used are ``g_q A_p^-1``: ``F_p = I + [sum_q (d_q - d_a) (x) g_q] A_p^-1``. Any affine
  field ``d = G X + c`` then gives ``F = I + G`` to round-off (rigid rotations: zero strain; the
  affine patch checks hold to round-off), and the force ``f_J = sum_p (T_p A_p^-T) g_J`` is the
  exact derivative of the discrete energy with these rows (the energy book stays consistent).

The rows used differ from the float64 ones by the float32 rounding of the entries (relative
1e-7 per entry): the divergence (integration) constraint of the smoothed rows holds to that
level instead of round-off, which changes results by that relative amount.

Where the construction does not apply the body keeps the float64 rows
(:func:`anchored_rows` returns None): Petrov-Galerkin rows (two gradient families), a point
whose parent is not in its row, a periodic cloud, or an ``A_p`` further than
:data:`A_TOLERANCE` from the identity (an approximation without linear reproduction).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: largest |A_p - I| (max norm) accepted for the anchored rows (float32 rounding gives ~1e-6)
A_TOLERANCE = 1e-3


@dataclass(frozen=True)
class AnchoredRows:
    """Streamed points ``start ... P-1`` of an integration-point set, rows anchored at the parent.

    ``r_ptr`` (S+1,) int64, ``r_col`` (m,) int32, ``r_g`` (m, d) float32: rows without the
    anchor entry; ``anc`` (S,) int32 the anchor particle of each point; ``ga`` (S, d) float64 the
    anchor entries; ``Ainv`` (S, d, d) float64; ``c_ptr`` (N+1,) int64, ``c_row`` (m,) int32
    (local point index ``k = p - start``), ``c_g`` (m, d) float32: the same entries in column
    order; ``a_ptr`` (N+1,) int64, ``a_pts`` (S,) int32: the points anchored at each particle.
    """

    start: int
    r_ptr: np.ndarray
    r_col: np.ndarray
    r_g: np.ndarray
    anc: np.ndarray
    ga: np.ndarray
    Ainv: np.ndarray
    c_ptr: np.ndarray
    c_row: np.ndarray
    c_g: np.ndarray
    a_ptr: np.ndarray
    a_pts: np.ndarray

    @property
    def n_entries(self) -> int:
        """Stored gradient entries (anchor entries not counted)."""
        return int(self.r_col.shape[0])

    @property
    def nbytes(self) -> int:
        return int(sum(getattr(self, k).nbytes for k in ("r_ptr", "r_col", "r_g", "anc", "ga", "Ainv", "c_ptr",
                                                           "c_row", "c_g", "a_ptr", "a_pts")))


def anchored_rows(points, X: np.ndarray, start: int, periodic: bool = False) -> AnchoredRows | None:
    """Anchored float32 rows of the points ``start ...`` of ``points`` (the seam,
    :class:`spg.integration.points.IntegrationPoints`) on the particle positions ``X`` (N, d);
    None where they do not apply (see the module docstring)."""
    if points.petrov or periodic:
        return None
    P, N = points.n_points, points.n_particles
    dim = X.shape[1]
    S = P - start
    if S <= 0 or P >= 2**31 or N >= 2**31:
        return None
    e0 = int(points.indptr[start])
    idx = points.indices[e0:]
    rows = points.rows()[e0:] - start
    par = np.asarray(points.parent[start:], dtype=np.int64)
    if np.any(par < 0):
        return None
    is_anchor = idx == par[rows]
    if np.count_nonzero(is_anchor) != S or not np.array_equal(np.bincount(rows[is_anchor], minlength=S),
                                                                np.ones(S, np.int64)):
        return None
    keep = ~is_anchor
    col = idx[keep]
    row = rows[keep]
    g = np.ascontiguousarray(points.trial[e0:][keep], dtype=np.float32)
    g64 = g.astype(np.float64)
    cnt = np.bincount(row, minlength=S)
    r_ptr = np.zeros(S + 1, dtype=np.int64)
    np.cumsum(cnt, out=r_ptr[1:])
    ga = np.zeros((S, dim))
    for j in range(dim):
        ga[:, j] = -np.bincount(row, weights=g64[:, j], minlength=S)
    dX = X[col] - X[par[row]]
    A = np.zeros((S, dim, dim))
    for i in range(dim):
        for j in range(dim):
            A[:, i, j] = np.bincount(row, weights=dX[:, i] * g64[:, j], minlength=S)
    if not np.all(np.isfinite(A)) or np.abs(A - np.eye(dim)).max() > A_TOLERANCE:
        return None
    Ainv = np.linalg.inv(A)
    order = np.argsort(col, kind="stable")
    c_ptr = np.zeros(N + 1, dtype=np.int64)
    np.cumsum(np.bincount(col, minlength=N), out=c_ptr[1:])
    a_order = np.argsort(par, kind="stable")
    a_ptr = np.zeros(N + 1, dtype=np.int64)
    np.cumsum(np.bincount(par, minlength=N), out=a_ptr[1:])
    return AnchoredRows(start=int(start), r_ptr=r_ptr, r_col=col.astype(np.int32), r_g=g,
                        anc=par.astype(np.int32), ga=ga, Ainv=np.ascontiguousarray(Ainv), c_ptr=c_ptr,
                        c_row=np.ascontiguousarray(row[order], dtype=np.int32), c_g=np.ascontiguousarray(g[order]),
                        a_ptr=a_ptr, a_pts=a_order.astype(np.int32))


__all__ = ["A_TOLERANCE", "AnchoredRows", "anchored_rows"]
