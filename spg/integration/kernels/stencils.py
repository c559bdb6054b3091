"""Numba kernels: the block stencil of every integration-point group.

The *stencil* of a group (see :class:`spg.integration.points.IntegrationPoints`) is the sorted
union of its points' neighbour lists; each group contributes one dense block over its stencil
to the stiffness, like a finite element (:mod:`spg.statics.kernels.assembly`).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _union(indptr, indices, n_cons, cons_ptr, stab_ptr, g):
    """Sorted unique particle indices of the neighbour lists of group g's points."""
    m = 0
    for p in range(cons_ptr[g], cons_ptr[g + 1]):
        m += indptr[p + 1] - indptr[p]
    for p in range(n_cons + stab_ptr[g], n_cons + stab_ptr[g + 1]):
        m += indptr[p + 1] - indptr[p]
    buf = np.empty(m, dtype=np.int64)
    n = 0
    for p in range(cons_ptr[g], cons_ptr[g + 1]):
        for q in range(indptr[p], indptr[p + 1]):
            buf[n] = indices[q]
            n += 1
    for p in range(n_cons + stab_ptr[g], n_cons + stab_ptr[g + 1]):
        for q in range(indptr[p], indptr[p + 1]):
            buf[n] = indices[q]
            n += 1
    buf = np.sort(buf)
    u = 0
    for q in range(n):
        if q == 0 or buf[q] != buf[q - 1]:
            buf[u] = buf[q]
            u += 1
    return buf[:u]


@njit(cache=True, parallel=True)
def stencils(indptr, indices, n_cons, cons_ptr, stab_ptr):
    """Per-group sorted union of its points' neighbour lists: ``(st_indptr, st_indices)``."""
    G = cons_ptr.shape[0] - 1
    # np.int64(g): the parallel loop index is unsigned; one signature of _union, not two
    counts = np.zeros(G, dtype=np.int64)
    for g in prange(G):
        counts[g] = _union(indptr, indices, n_cons, cons_ptr, stab_ptr, np.int64(g)).shape[0]
    st_indptr = np.zeros(G + 1, dtype=np.int64)
    for g in range(G):
        st_indptr[g + 1] = st_indptr[g] + counts[g]
    st_indices = np.empty(st_indptr[G], dtype=np.int64)
    for g in prange(G):
        st_indices[st_indptr[g]:st_indptr[g + 1]] = _union(indptr, indices, n_cons, cons_ptr, stab_ptr, np.int64(g))
    return st_indptr, st_indices


__all__ = ["stencils"]
