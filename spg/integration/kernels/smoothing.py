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

#: targets per parallel chunk (at least; more for large N: each chunk holds (N,) scratch)
CHUNK = 256


@njit(cache=True)
def _union(t_ptr, t_pt, indptr, indices, t, pos, cols):
    """Particles of target ``t`` (each once, in order of appearance) into ``cols``; returns their
    number. ``pos`` (N,) must be -1 for every particle on entry; the particles found are marked."""
    u = 0
    for e in range(t_ptr[t], t_ptr[t + 1]):
        q = t_pt[e]
        for k in range(indptr[q], indptr[q + 1]):
            j = indices[k]
            if pos[j] < 0:
                pos[j] = 0
                cols[u] = j
                u += 1
    return u


@njit(cache=True)
def _accumulate(t_ptr, t_pt, t_w, t_c, indptr, indices, values, t, pos, cols, acc):
    """Sums of target ``t`` per particle, in order of first appearance: ``cols[m]`` and
    ``acc[m]`` = (value, gradient (d,)), each sum taken over the entries in entry order (as a
    sum into the final row would be). Marks the particles in ``pos`` (-1 on entry for every
    particle) with their local index; returns the number of particles."""
    d = t_w.shape[1]
    u = 0
    for e in range(t_ptr[t], t_ptr[t + 1]):
        q = t_pt[e]
        c = t_c[e]
        for k in range(indptr[q], indptr[q + 1]):
            j = indices[k]
            m = pos[j]
            if m < 0:
                m = u
                pos[j] = m
                cols[m] = j
                for a in range(d + 1):
                    acc[m, a] = 0.0
                u += 1
            v = values[k]
            acc[m, 0] += c * v
            for a in range(d):
                acc[m, a + 1] += t_w[e, a] * v
    return u


@njit(cache=True)
def _write_row(pos, cols, acc, u, o, out_indices, out_values, out_grads):
    """Write the ``u`` particles of a target at offset ``o``, sorted by index (insertion sort:
    rows are short), with their sums from :func:`_accumulate`; resets their ``pos`` to -1."""
    for m in range(u):
        j = cols[m]
        b = o + m
        while b > o and out_indices[b - 1] > j:
            out_indices[b] = out_indices[b - 1]
            b -= 1
        out_indices[b] = j
    d = out_grads.shape[1]
    for r in range(o, o + u):
        m = pos[out_indices[r]]
        out_values[r] = acc[m, 0]
        for a in range(d):
            out_grads[r, a] = acc[m, a + 1]
    for m in range(u):
        pos[cols[m]] = -1


@njit(cache=True, parallel=True)
def smoothed_rows(t_ptr, t_pt, t_w, t_c, indptr, indices, values):
    """CSR rows of the targets: ``(out_indptr, out_indices, out_values, out_grads)``.

    t_ptr (T+1,), t_pt (E,) point per entry, t_w (E, d) weight vectors, t_c (E,) value weights.
    Entries whose weight is exactly zero still add their particles to the row (a structural
    zero), so the pattern of a target does not depend on round-off. Two passes (count, fill)
    over chunks of targets; each chunk marks particles in an (N,) scratch array (N = largest
    particle index + 1, reset after every target) and sums a target's row in (N, d + 1) scratch
    before writing it sorted.
    """
    T = t_ptr.shape[0] - 1
    d = t_w.shape[1]
    n = 0
    for k in range(indices.shape[0]):
        n = max(n, indices[k] + 1)
    size = max(CHUNK, n // 16)  # the (N,) scratch of a chunk costs little next to its work
    nchunks = (T + size - 1) // size
    counts = np.zeros(T, dtype=np.int64)
    for ch in prange(nchunks):
        pos = np.full(n, -1, dtype=np.int64)
        cols = np.empty(n, dtype=np.int64)
        for t in range(ch * size, min(T, (ch + 1) * size)):
            u = _union(t_ptr, t_pt, indptr, indices, t, pos, cols)
            counts[t] = u
            for m in range(u):
                pos[cols[m]] = -1
    out_indptr = np.zeros(T + 1, dtype=np.int64)
    for t in range(T):
        out_indptr[t + 1] = out_indptr[t] + counts[t]
    nnz = out_indptr[T]
    out_indices = np.empty(nnz, dtype=np.int64)
    out_values = np.empty(nnz)
    out_grads = np.empty((nnz, d))
    for ch in prange(nchunks):
        pos = np.full(n, -1, dtype=np.int64)
        cols = np.empty(n, dtype=np.int64)
        acc = np.empty((n, d + 1))
        for t in range(ch * size, min(T, (ch + 1) * size)):
            u = _accumulate(t_ptr, t_pt, t_w, t_c, indptr, indices, values, t, pos, cols, acc)
            _write_row(pos, cols, acc, u, out_indptr[t], out_indices, out_values, out_grads)
    return out_indptr, out_indices, out_values, out_grads
