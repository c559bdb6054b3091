"""Numba kernels of the anchored single-precision gradient rows (array code only; the layout
is described in :mod:`spg.explicit.rows`).

Per streamed point ``p`` (local index ``k``, global ``p = start + k``): the entries ``q`` of its
row other than its anchor particle ``a_k`` (the point's parent) hold ``g_q`` in float32, the
anchor's entry is ``ga_k = -sum_q g_q`` (float64, from the stored float32 values), and
``Ainv_k`` (d x d, float64) is the inverse of ``A_k = sum_q (X_q - X_a) (x) g_q``:

* :func:`anchored_deformation_gradients`:
  ``F_p = I + [sum_q (d_q - d_a) (x) g_q] Ainv_k`` (float64 accumulation);
* :func:`anchored_loads`: ``T'_k = T_p Ainv_k^T`` (the load seen by the stored rows);
* :func:`anchored_gather`: ``f_J += sum_t T'_{k(t)} g_t`` over the column entries of J and
  ``+ sum_k T'_k ga_k`` over the points anchored at J.

Every kernel is ``parallel=True`` over points or particle columns, each iteration writing its
own rows only (results independent of the thread count).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True)
def anchored_deformation_gradients(r_ptr, r_col, r_g, anc, Ainv, d, start, F, J):
    """F (P, 3, 3) and J (P,) = det F at the streamed points ``start ...`` (rows of F before
    ``start`` are not touched); ``d`` (N, dim) the coefficients (float64)."""
    S = r_ptr.shape[0] - 1
    dim = r_g.shape[1]
    for k in prange(S):
        a = anc[k]
        h00 = 0.0
        h01 = 0.0
        h02 = 0.0
        h10 = 0.0
        h11 = 0.0
        h12 = 0.0
        h20 = 0.0
        h21 = 0.0
        h22 = 0.0
        p = start + k
        Fp = F[p]
        if dim == 2:
            da0 = d[a, 0]
            da1 = d[a, 1]
            for q in range(r_ptr[k], r_ptr[k + 1]):
                j = r_col[q]
                d0 = d[j, 0] - da0
                d1 = d[j, 1] - da1
                g0 = np.float64(r_g[q, 0])
                g1 = np.float64(r_g[q, 1])
                h00 += d0 * g0
                h01 += d0 * g1
                h10 += d1 * g0
                h11 += d1 * g1
            B = Ainv[k]
            Fp[0, 0] = 1.0 + h00 * B[0, 0] + h01 * B[1, 0]
            Fp[0, 1] = h00 * B[0, 1] + h01 * B[1, 1]
            Fp[0, 2] = 0.0
            Fp[1, 0] = h10 * B[0, 0] + h11 * B[1, 0]
            Fp[1, 1] = 1.0 + h10 * B[0, 1] + h11 * B[1, 1]
            Fp[1, 2] = 0.0
            Fp[2, 0] = 0.0
            Fp[2, 1] = 0.0
            Fp[2, 2] = 1.0
            J[p] = Fp[0, 0] * Fp[1, 1] - Fp[0, 1] * Fp[1, 0]
        else:
            da0 = d[a, 0]
            da1 = d[a, 1]
            da2 = d[a, 2]
            for q in range(r_ptr[k], r_ptr[k + 1]):
                j = r_col[q]
                d0 = d[j, 0] - da0
                d1 = d[j, 1] - da1
                d2 = d[j, 2] - da2
                g0 = np.float64(r_g[q, 0])
                g1 = np.float64(r_g[q, 1])
                g2 = np.float64(r_g[q, 2])
                h00 += d0 * g0
                h01 += d0 * g1
                h02 += d0 * g2
                h10 += d1 * g0
                h11 += d1 * g1
                h12 += d1 * g2
                h20 += d2 * g0
                h21 += d2 * g1
                h22 += d2 * g2
            B = Ainv[k]
            Fp[0, 0] = 1.0 + h00 * B[0, 0] + h01 * B[1, 0] + h02 * B[2, 0]
            Fp[0, 1] = h00 * B[0, 1] + h01 * B[1, 1] + h02 * B[2, 1]
            Fp[0, 2] = h00 * B[0, 2] + h01 * B[1, 2] + h02 * B[2, 2]
            Fp[1, 0] = h10 * B[0, 0] + h11 * B[1, 0] + h12 * B[2, 0]
            Fp[1, 1] = 1.0 + h10 * B[0, 1] + h11 * B[1, 1] + h12 * B[2, 1]
            Fp[1, 2] = h10 * B[0, 2] + h11 * B[1, 2] + h12 * B[2, 2]
            Fp[2, 0] = h20 * B[0, 0] + h21 * B[1, 0] + h22 * B[2, 0]
            Fp[2, 1] = h20 * B[0, 1] + h21 * B[1, 1] + h22 * B[2, 1]
            Fp[2, 2] = 1.0 + h20 * B[0, 2] + h21 * B[1, 2] + h22 * B[2, 2]
            J[p] = (Fp[0, 0] * (Fp[1, 1] * Fp[2, 2] - Fp[1, 2] * Fp[2, 1])
                    - Fp[0, 1] * (Fp[1, 0] * Fp[2, 2] - Fp[1, 2] * Fp[2, 0])
                    + Fp[0, 2] * (Fp[1, 0] * Fp[2, 1] - Fp[1, 1] * Fp[2, 0]))


@njit(cache=True, parallel=True)
def anchored_loads(T, Ainv, start, out):
    """``out[k] = T[start + k] Ainv[k]^T`` (S, dim, dim): the per-point loads against the stored rows."""
    S = out.shape[0]
    dim = out.shape[1]
    for k in prange(S):
        p = start + k
        for i in range(dim):
            for j in range(dim):
                acc = 0.0
                for m in range(dim):
                    acc += T[p, i, m] * Ainv[k, j, m]
                out[k, i, j] = acc


@njit(cache=True, parallel=True)
def anchored_gather(c_ptr, c_row, c_g, a_ptr, a_pts, ga, Tp, f):
    """``f_J += sum_t Tp[c_row[t]] c_g[t] + sum_{k in a_pts[a_ptr[J]:a_ptr[J+1]]} Tp[k] ga[k]``
    (f (N, dim), added to)."""
    N = c_ptr.shape[0] - 1
    dim = c_g.shape[1]
    for J in prange(N):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        if dim == 2:
            for t in range(c_ptr[J], c_ptr[J + 1]):
                k = c_row[t]
                g0 = np.float64(c_g[t, 0])
                g1 = np.float64(c_g[t, 1])
                a0 += Tp[k, 0, 0] * g0 + Tp[k, 0, 1] * g1
                a1 += Tp[k, 1, 0] * g0 + Tp[k, 1, 1] * g1
            for i in range(a_ptr[J], a_ptr[J + 1]):
                k = a_pts[i]
                g0 = ga[k, 0]
                g1 = ga[k, 1]
                a0 += Tp[k, 0, 0] * g0 + Tp[k, 0, 1] * g1
                a1 += Tp[k, 1, 0] * g0 + Tp[k, 1, 1] * g1
        else:
            for t in range(c_ptr[J], c_ptr[J + 1]):
                k = c_row[t]
                g0 = np.float64(c_g[t, 0])
                g1 = np.float64(c_g[t, 1])
                g2 = np.float64(c_g[t, 2])
                a0 += Tp[k, 0, 0] * g0 + Tp[k, 0, 1] * g1 + Tp[k, 0, 2] * g2
                a1 += Tp[k, 1, 0] * g0 + Tp[k, 1, 1] * g1 + Tp[k, 1, 2] * g2
                a2 += Tp[k, 2, 0] * g0 + Tp[k, 2, 1] * g1 + Tp[k, 2, 2] * g2
            for i in range(a_ptr[J], a_ptr[J + 1]):
                k = a_pts[i]
                g0 = ga[k, 0]
                g1 = ga[k, 1]
                g2 = ga[k, 2]
                a0 += Tp[k, 0, 0] * g0 + Tp[k, 0, 1] * g1 + Tp[k, 0, 2] * g2
                a1 += Tp[k, 1, 0] * g0 + Tp[k, 1, 1] * g1 + Tp[k, 1, 2] * g2
                a2 += Tp[k, 2, 0] * g0 + Tp[k, 2, 1] * g1 + Tp[k, 2, 2] * g2
        f[J, 0] += a0
        f[J, 1] += a1
        if dim == 3:
            f[J, 2] += a2
