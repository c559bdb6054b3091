"""Numba kernel: smoothed gradients (and point values) of targets from face-point values.

A *target* (a smoothing cell or a nodal domain) is a list of entries ``(q, w, c)``: a point
``q`` with shape-function values ``Psi_J(x_q)`` (CSR ``indptr``, ``indices``, ``values``), a
weight vector ``w`` (d,) and a value weight ``c``. The target's row is

    grad_J = sum_entries w Psi_J(x_q),     value_J = sum_entries c Psi_J(x_q),

over the sorted union of the entries' particles. With ``w = +/- n dA / V`` on the faces of
the target's boundary this is the smoothed gradient ``(1/V) int_{dV} Psi_J n dA``.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _target_union(t_ptr, t_pt, indptr, indices, t):
    m = 0
    for e in range(t_ptr[t], t_ptr[t + 1]):
        q = t_pt[e]
        m += indptr[q + 1] - indptr[q]
    buf = np.empty(m, dtype=np.int64)
    n = 0
    for e in range(t_ptr[t], t_ptr[t + 1]):
        q = t_pt[e]
        for k in range(indptr[q], indptr[q + 1]):
            buf[n] = indices[k]
            n += 1
    buf = np.sort(buf)
    u = 0
    for k in range(n):
        if k == 0 or buf[k] != buf[k - 1]:
            buf[u] = buf[k]
            u += 1
    return buf[:u]


@njit(cache=True, parallel=True)
def smoothed_rows(t_ptr, t_pt, t_w, t_c, indptr, indices, values):
    """CSR rows of the targets: ``(out_indptr, out_indices, out_values, out_grads)``.

    t_ptr (T+1,), t_pt (E,) point per entry, t_w (E, d) weight vectors, t_c (E,) value weights.
    Entries whose weight is exactly zero still add their particles to the row (a structural
    zero), so the pattern of a target does not depend on round-off.
    """
    T = t_ptr.shape[0] - 1
    d = t_w.shape[1]
    counts = np.zeros(T, dtype=np.int64)
    for t in prange(T):
        counts[t] = _target_union(t_ptr, t_pt, indptr, indices, t).shape[0]
    out_indptr = np.zeros(T + 1, dtype=np.int64)
    for t in range(T):
        out_indptr[t + 1] = out_indptr[t] + counts[t]
    nnz = out_indptr[T]
    out_indices = np.empty(nnz, dtype=np.int64)
    out_values = np.zeros(nnz)
    out_grads = np.zeros((nnz, d))
    for t in prange(T):
        cols = _target_union(t_ptr, t_pt, indptr, indices, t)
        o = out_indptr[t]
        out_indices[o:o + cols.shape[0]] = cols
        for e in range(t_ptr[t], t_ptr[t + 1]):
            q = t_pt[e]
            c = t_c[e]
            for k in range(indptr[q], indptr[q + 1]):
                slot = o + np.searchsorted(cols, indices[k])
                v = values[k]
                out_values[slot] += c * v
                for a in range(d):
                    out_grads[slot, a] += t_w[e, a] * v
    return out_indptr, out_indices, out_values, out_grads
