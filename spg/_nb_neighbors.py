"""Numba kernels: O(N) cell-list search of the particles whose support covers a point.

The particles are binned into a uniform grid of cells whose edge is the largest support
half-width; every query point then scans the 3^d cells around its own cell. Two passes
(count, fill) run in parallel over the query points and write a CSR structure without locks.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._nb_kernel import BOX


@njit(cache=True)
def build_cells(centers, lower, cell, ncell, period_flag):
    """Bin ``centers`` (N, d) into cells; returns (cell_start (ncells+1,), order (N,))."""
    n, d = centers.shape
    total = 1
    for k in range(d):
        total *= ncell[k]
    cid = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = 0
        stride = 1
        for k in range(d):
            ik = int(np.floor((centers[i, k] - lower[k]) / cell[k]))
            if period_flag:
                ik = ik % ncell[k]
            else:
                ik = min(max(ik, 0), ncell[k] - 1)
            c += ik * stride
            stride *= ncell[k]
        cid[i] = c
    order = np.argsort(cid, kind="mergesort")
    start = np.zeros(total + 1, dtype=np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(total):
        start[c + 1] += start[c]
    return start, order


# Points within a relative 1e-12 of the support edge (window value below 2e-36) are not
# neighbours: on a uniform lattice they would otherwise enter stencils by round-off alone.
EDGE = 1.0 - 1e-12


@njit(cache=True, inline="always")
def _inside(dx, a, shape):
    d = dx.shape[0]
    if shape == BOX:
        for k in range(d):
            if abs(dx[k]) >= a[k] * EDGE:
                return False
        return True
    s = 0.0
    for k in range(d):
        t = dx[k] / a[k]
        s += t * t
    return s < EDGE * EDGE


@njit(cache=True)
def _scan(x, centers, support, shape, lower, cell, ncell, start, order, period, out_idx, out_dx, fill):
    """Scan the 3^d cells around ``x``; count (fill=False) or write the neighbours."""
    d = centers.shape[1]
    periodic = period[0] > 0.0
    base = np.empty(d, dtype=np.int64)
    for k in range(d):
        ik = int(np.floor((x[k] - lower[k]) / cell[k]))
        if not periodic:
            ik = min(max(ik, 0), ncell[k] - 1)
        base[k] = ik
    count = 0
    dx = np.empty(d)
    noff = 1
    for k in range(d):
        noff *= 3
    visited = np.empty(noff, dtype=np.int64)
    nvisited = 0
    for off in range(noff):
        rem = off
        c = 0
        stride = 1
        skip = False
        for k in range(d):
            ik = base[k] + (rem % 3) - 1
            rem //= 3
            if periodic:
                ik = ik % ncell[k]
            elif ik < 0 or ik >= ncell[k]:
                skip = True
                break
            c += ik * stride
            stride *= ncell[k]
        if skip:
            continue
        # a periodic box with fewer than 3 cells per axis wraps onto the same cell twice
        for v in range(nvisited):
            if visited[v] == c:
                skip = True
                break
        if skip:
            continue
        visited[nvisited] = c
        nvisited += 1
        for p in range(start[c], start[c + 1]):
            j = order[p]
            for k in range(d):
                t = x[k] - centers[j, k]
                if periodic:
                    t -= period[k] * np.round(t / period[k])
                dx[k] = t
            if _inside(dx, support[j], shape):
                if fill:
                    out_idx[count] = j
                    for k in range(d):
                        out_dx[count, k] = dx[k]
                count += 1
    return count


@njit(cache=True, parallel=True)
def neighbor_csr(points, centers, support, shape, lower, cell, ncell, period):
    """CSR of the particles J whose support contains each point.

    Returns ``indptr`` (P+1,), ``indices`` (nnz,) sorted per row, ``dx`` (nnz, d) = x - X_J
    (minimum image for periodic clouds).
    """
    npts, d = points.shape
    periodic = period[0] > 0.0
    start, order = build_cells(centers, lower, cell, ncell, periodic)
    counts = np.zeros(npts, dtype=np.int64)
    dummy_i = np.empty(0, dtype=np.int64)
    dummy_x = np.empty((0, d))
    for p in prange(npts):
        counts[p] = _scan(points[p], centers, support, shape, lower, cell, ncell, start, order,
                          period, dummy_i, dummy_x, False)
    indptr = np.zeros(npts + 1, dtype=np.int64)
    for p in range(npts):
        indptr[p + 1] = indptr[p] + counts[p]
    indices = np.empty(indptr[npts], dtype=np.int64)
    dxs = np.empty((indptr[npts], d))
    for p in prange(npts):
        lo = indptr[p]
        hi = indptr[p + 1]
        _scan(points[p], centers, support, shape, lower, cell, ncell, start, order,
              period, indices[lo:hi], dxs[lo:hi], True)
        _sort_row(indices, dxs, lo, hi)
    return indptr, indices, dxs


@njit(cache=True)
def _sort_row(indices, dxs, lo, hi):
    """Sort one CSR row by particle index, permuting the offsets along."""
    if hi - lo < 2:
        return
    order = np.argsort(indices[lo:hi])
    idx = indices[lo:hi].copy()
    dd = dxs[lo:hi].copy()
    for m in range(hi - lo):
        indices[lo + m] = idx[order[m]]
        for k in range(dxs.shape[1]):
            dxs[lo + m, k] = dd[order[m], k]
