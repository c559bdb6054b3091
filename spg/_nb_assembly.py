"""Numba kernels: particle stencils and stiffness triplets of nodal/stress-point integration.

Layout of the integration points (see ``spg.integration``): point ``I`` (0 <= I < N) is the
nodal point of particle I; its ``s`` stress points are ``N + I*s + t``. The *stencil* of a
particle is the sorted union of the neighbour lists of its 1 + s points. Each particle
contributes one dense block over its stencil, like a finite element; blocks are written as
COO triplets in parallel (offsets precomputed, no races).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _union(indptr, indices, N, s, I):
    """Sorted unique particle indices of the neighbour lists of particle I's 1 + s points."""
    m = indptr[I + 1] - indptr[I]
    for t in range(s):
        p = N + I * s + t
        m += indptr[p + 1] - indptr[p]
    buf = np.empty(m, dtype=np.int64)
    n = 0
    for q in range(indptr[I], indptr[I + 1]):
        buf[n] = indices[q]
        n += 1
    for t in range(s):
        p = N + I * s + t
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
def stencils(indptr, indices, N, s):
    """Per-particle sorted union of the neighbour lists of its points: (st_indptr, st_indices)."""
    counts = np.zeros(N, dtype=np.int64)
    for I in prange(N):
        counts[I] = _union(indptr, indices, N, s, I).shape[0]
    st_indptr = np.zeros(N + 1, dtype=np.int64)
    for I in range(N):
        st_indptr[I + 1] = st_indptr[I] + counts[I]
    st_indices = np.empty(st_indptr[N], dtype=np.int64)
    for I in prange(N):
        st_indices[st_indptr[I]:st_indptr[I + 1]] = _union(indptr, indices, N, s, I)
    return st_indptr, st_indices


@njit(cache=True)
def local_gradients(indptr, indices, grads, p, stencil, out):
    """Scatter the gradients of point ``p`` into ``out`` (n_stencil, d) over the stencil slots."""
    out[:, :] = 0.0
    for q in range(indptr[p], indptr[p + 1]):
        slot = np.searchsorted(stencil, indices[q])
        for k in range(out.shape[1]):
            out[slot, k] = grads[q, k]


@njit(cache=True, inline="always")
def _bmatrix(G, B):
    """Voigt strain-displacement matrix (nv, d*n) of gradients G (n, d), engineering shear."""
    n, d = G.shape
    B[:, :] = 0.0
    if d == 2:
        for j in range(n):
            B[0, 2 * j] = G[j, 0]
            B[1, 2 * j + 1] = G[j, 1]
            B[2, 2 * j] = G[j, 1]
            B[2, 2 * j + 1] = G[j, 0]
    else:
        for j in range(n):
            B[0, 3 * j] = G[j, 0]
            B[1, 3 * j + 1] = G[j, 1]
            B[2, 3 * j + 2] = G[j, 2]
            B[3, 3 * j + 1] = G[j, 2]
            B[3, 3 * j + 2] = G[j, 1]
            B[4, 3 * j] = G[j, 2]
            B[4, 3 * j + 2] = G[j, 0]
            B[5, 3 * j] = G[j, 1]
            B[5, 3 * j + 1] = G[j, 0]


@njit(cache=True, inline="always")
def _add_btcb(Bt, B, C, w, K, CB):
    """K += w Bt^T C B."""
    nv, m = B.shape
    for a in range(nv):
        for c in range(m):
            acc = 0.0
            for b in range(nv):
                acc += C[a, b] * B[b, c]
            CB[a, c] = acc
    for r in range(m):
        for a in range(nv):
            t = w * Bt[a, r]
            if t != 0.0:
                for c in range(m):
                    K[r, c] += t * CB[a, c]


@njit(cache=True, parallel=True)
def stiffness_triplets(indptr, indices, values, grads, N, s, st_indptr, st_indices,
                       first, last, V, ws, beta, C, Cstab, corr, use_vci):
    """COO triplets of the stiffness blocks of particles ``first <= I < last``.

    Nodal term ``V_I Bhat0^T C B0`` (``Bhat0`` = B0 with the VCI-corrected test gradients
    ``grad Psi_J + corr[q]`` of the nodal CSR entries q when ``use_vci``) plus the stabilisation
    ``beta sum_t w_t (B_t - B0)^T Cstab (B_t - B0)``. DOF index ``d*J + k``.
    """
    d = grads.shape[1]
    nv = C.shape[0]
    offs = np.zeros(last - first + 1, dtype=np.int64)
    for I in range(first, last):
        m = d * (st_indptr[I + 1] - st_indptr[I])
        offs[I - first + 1] = offs[I - first] + m * m
    rows = np.empty(offs[-1], dtype=np.int32)
    cols = np.empty(offs[-1], dtype=np.int32)
    data = np.empty(offs[-1])
    for I in prange(first, last):
        stencil = st_indices[st_indptr[I]:st_indptr[I + 1]]
        n = stencil.shape[0]
        m = d * n
        K = np.zeros((m, m))
        CB = np.empty((nv, m))
        G0 = np.empty((n, d))
        Gt = np.empty((n, d))
        B0 = np.empty((nv, m))
        Bt = np.empty((nv, m))
        local_gradients(indptr, indices, grads, I, stencil, G0)
        _bmatrix(G0, B0)
        if use_vci:
            Gt[:, :] = G0
            for q in range(indptr[I], indptr[I + 1]):
                slot = np.searchsorted(stencil, indices[q])
                for k in range(d):
                    Gt[slot, k] += corr[q, k]
            _bmatrix(Gt, Bt)
            _add_btcb(Bt, B0, C, V[I], K, CB)
        else:
            _add_btcb(B0, B0, C, V[I], K, CB)
        for t in range(s):
            local_gradients(indptr, indices, grads, N + I * s + t, stencil, Gt)
            for j in range(n):
                for k in range(d):
                    Gt[j, k] -= G0[j, k]
            _bmatrix(Gt, Bt)
            _add_btcb(Bt, Bt, Cstab, beta * ws[I, t], K, CB)
        o = offs[I - first]
        for a in range(n):
            for ka in range(d):
                r = a * d + ka
                for b in range(n):
                    for kb in range(d):
                        c = b * d + kb
                        rows[o] = d * stencil[a] + ka
                        cols[o] = d * stencil[b] + kb
                        data[o] = K[r, c]
                        o += 1
    return rows, cols, data
