"""Numba kernels: O(N) cell-list search of the particles whose support covers a point.

The particles are binned into a uniform grid of cells whose edge is the largest support
half-width; every query point then scans the 3^d cells around its own cell. Two passes
(count, fill) run in parallel over the query points and write a CSR structure without locks.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .window import BOX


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
    start = np.zeros(total + 1, dtype=np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(total):
        start[c + 1] += start[c]
    # counting sort: the particles of each cell in index order, i.e. the stable (mergesort)
    # argsort of cid, in O(N) and without compiling a generic sort
    slot = start[:total].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cid[i]
        order[slot[c]] = i
        slot[c] += 1
    return start, order


# Points within a relative 1e-12 of the support edge (window value below 2e-36) are not
# neighbours: on a uniform lattice they would otherwise enter stencils by round-off alone.
EDGE = 1.0 - 1e-12
#: query points per parallel chunk (the scan's scratch arrays are allocated once per chunk)
CHUNK = 256


@njit(cache=True)
def _cell_ranges(x, lower, cell, ncell, start, periodic, rows, ranges):
    """Candidate particles of the point ``x``: the 3^d cells around its cell, as ranges of
    cell-ordered particle positions ``ranges[r] = (lo, hi)``; returns the number of ranges.

    The (up to) three cells along axis 0 of one row are contiguous in cell order and form one
    range (two where a periodic row wraps). A periodic axis with fewer than three cells
    would visit a cell twice; such repeats are dropped (``rows`` (3^(d-1),) is scratch).
    """
    d = lower.shape[0]
    b0 = int(np.floor((x[0] - lower[0]) / cell[0]))
    n0 = ncell[0]
    if not periodic:
        b0 = min(max(b0, 0), n0 - 1)
    nrange = 0
    nrows = 0
    for off in range(rows.shape[0]):
        rem = off
        row = 0
        stride = n0
        for k in range(1, d):
            ik = int(np.floor((x[k] - lower[k]) / cell[k]))
            if not periodic:
                ik = min(max(ik, 0), ncell[k] - 1)
            ik += (rem % 3) - 1
            rem //= 3
            if periodic:
                ik = ik % ncell[k]
            elif ik < 0 or ik >= ncell[k]:
                row = -1
                break
            row += ik * stride
            stride *= ncell[k]
        if row < 0:
            continue
        seen = False
        for v in range(nrows):
            seen |= rows[v] == row
        if seen:
            continue
        rows[nrows] = row
        nrows += 1
        if not periodic:
            ranges[nrange, 0] = start[row + max(b0 - 1, 0)]
            ranges[nrange, 1] = start[row + min(b0 + 1, n0 - 1) + 1]
            nrange += 1
            continue
        first = b0 - 1
        last = min(b0 + 1, first + n0 - 1)  # fewer than three cells: each once
        lo = first % n0
        hi = last % n0
        if lo <= hi:
            ranges[nrange, 0] = start[row + lo]
            ranges[nrange, 1] = start[row + hi + 1]
            nrange += 1
        else:  # wraps: [lo, n0) and [0, hi]
            ranges[nrange, 0] = start[row + lo]
            ranges[nrange, 1] = start[row + n0]
            ranges[nrange + 1, 0] = start[row]
            ranges[nrange + 1, 1] = start[row + hi + 1]
            nrange += 2
    return nrange


@njit(cache=True, error_model="numpy")
def _candidates(x, cxT, caT, shape, lower, cell, ncell, start, period, scratch):
    """Test the candidate particles of the point ``x`` (the ranges of :func:`_cell_ranges`):
    ``ok[m]`` for the m-th candidate, ranges concatenated. Returns (number of ranges, number of
    candidates).

    Branch-free over contiguous (d, N) arrays, so that the loops vectorize (``error_model=
    "numpy"``: no zero-division checks; supports and periods are positive). One call per point:
    array arguments cost reference-count updates per call.
    """
    rows, ranges, ok, r2, hits, keys = scratch
    periodic = period[0] > 0.0
    nrange = _cell_ranges(x, lower, cell, ncell, start, periodic, rows, ranges)
    base = 0
    for r in range(nrange):
        # unsigned indices: no negative-index wraparound, so the loops vectorize
        lo = np.uint64(ranges[r, 0])
        n = np.uint64(ranges[r, 1] - ranges[r, 0])
        ub = np.uint64(base)
        for m in range(n):
            ok[ub + m] = True
            r2[ub + m] = 0.0
        for k in range(cxT.shape[0]):
            for m in range(n):
                i = lo + m
                t = x[k] - cxT[k, i]  # as in _fill
                if periodic:
                    t -= period[k] * np.round(t / period[k])
                if shape == BOX:
                    ok[ub + m] &= not abs(t) >= caT[k, i] * EDGE
                else:
                    u = t / caT[k, i]
                    r2[ub + m] += u * u
        base += int(n)
    if shape != BOX:
        for m in range(base):
            ok[m] = r2[m] < EDGE * EDGE
    return nrange, base


@njit(cache=True)
def _fill(x, cxT, order, period, scratch, nrange, out_idx, out_dx, lo_out):
    """Write the particles that passed :func:`_candidates`, sorted by particle index, with
    their offsets ``x - X_J`` (minimum image) into ``out_idx[lo_out:]`` / ``out_dx[lo_out:]``."""
    rows, ranges, ok, r2, hits, keys = scratch
    periodic = period[0] > 0.0
    nh = 0
    base = 0
    for r in range(nrange):
        lo = ranges[r, 0]
        n = ranges[r, 1] - lo
        for m in range(n):  # branch-free compaction of the hits
            hits[nh] = lo + m
            nh += ok[base + m]
        base += n
    # insertion sort of the hits by particle index (rows are short)
    for a in range(nh):
        i = hits[a]
        j = order[i]
        b = a
        while b > 0 and keys[b - 1] > j:
            keys[b] = keys[b - 1]
            hits[b] = hits[b - 1]
            b -= 1
        keys[b] = j
        hits[b] = i
    for a in range(nh):
        out_idx[lo_out + a] = keys[a]
        i = hits[a]
        for k in range(cxT.shape[0]):
            t = x[k] - cxT[k, i]
            if periodic:
                t -= period[k] * np.round(t / period[k])
            out_dx[lo_out + a, k] = t


@njit(cache=True)
def _cell_order(a, order):
    """``a`` (N, d) in the cell order ``order`` (N,), transposed to (d, N)."""
    out = np.empty((a.shape[1], a.shape[0]))
    for i in range(order.shape[0]):
        for k in range(a.shape[1]):
            out[k, i] = a[order[i], k]
    return out


@njit(cache=True)
def _scratch(d, cap):
    """Per-chunk scratch of the scan: rows (3^(d-1),), ranges (2 * 3^(d-1), 2), ok, r2, hits,
    keys (cap,) with ``cap`` the largest number of candidates of a point."""
    nrows = 3 ** (d - 1)
    return (np.empty(nrows, dtype=np.int64), np.empty((2 * nrows, 2), dtype=np.int64),
            np.empty(cap, dtype=np.bool_), np.empty(cap), np.empty(cap, dtype=np.int64),
            np.empty(cap, dtype=np.int64))


@njit(cache=True, parallel=True)
def neighbor_csr(points, centers, support, shape, lower, cell, ncell, period):
    """CSR of the particles J whose support contains each point.

    Returns ``indptr`` (P+1,), ``indices`` (nnz,) sorted per row, ``dx`` (nnz, d) = x - X_J
    (minimum image for periodic clouds). Two passes (count, fill) over chunks of
    :data:`CHUNK` points; the particles are read in cell order, as (d, N) arrays.
    """
    npts, d = points.shape
    periodic = period[0] > 0.0
    start, order = build_cells(centers, lower, cell, ncell, periodic)
    cxT = _cell_order(centers, order)
    caT = _cell_order(support, order)
    cap = 1
    for c in range(start.shape[0] - 1):
        cap = max(cap, start[c + 1] - start[c])
    cap *= 3 ** d
    nchunks = (npts + CHUNK - 1) // CHUNK
    counts = np.zeros(npts, dtype=np.int64)
    for ch in prange(nchunks):
        scratch = _scratch(d, cap)
        for p in range(ch * CHUNK, min(npts, (ch + 1) * CHUNK)):
            nrange, ncand = _candidates(points[p], cxT, caT, shape, lower, cell, ncell, start, period, scratch)
            ok = scratch[2]
            n = 0
            for m in range(ncand):
                n += ok[m]
            counts[p] = n
    indptr = np.zeros(npts + 1, dtype=np.int64)
    for p in range(npts):
        indptr[p + 1] = indptr[p] + counts[p]
    indices = np.empty(indptr[npts], dtype=np.int64)
    dxs = np.empty((indptr[npts], d))
    for ch in prange(nchunks):
        scratch = _scratch(d, cap)
        for p in range(ch * CHUNK, min(npts, (ch + 1) * CHUNK)):
            nrange, ncand = _candidates(points[p], cxT, caT, shape, lower, cell, ncell, start, period, scratch)
            _fill(points[p], cxT, order, period, scratch, nrange, indices, dxs, indptr[p])
    return indptr, indices, dxs
