"""Numba kernels: block stencils and stiffness blocks over integration-point groups.

Contract (see :class:`spg.integration.discretization.IntegrationPoints`): the points are split into
consistency points ``0 <= p < n_cons`` and stabilization points ``n_cons <= p < P``. Group
``g`` owns the consistency points ``cons_ptr[g] <= p < cons_ptr[g + 1]`` and the
stabilization points ``n_cons + stab_ptr[g] <= p < n_cons + stab_ptr[g + 1]``; every
stabilization point ``p`` names the consistency point ``anchor[p]`` of its group whose
gradient it is compared with. For nodal rules group g is particle g; for Gauss quadrature it
is a mesh cell. Shape functions are CSR rows per point (``indptr``, ``indices``), with trial
and test gradients ``(nnz, d)`` (equal unless a Petrov-Galerkin correction is used).

The *stencil* of a group is the sorted union of its points' neighbour lists. Each group
contributes one dense block over its stencil, like a finite element.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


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


@njit(cache=True)
def _group_block(seam, groups, forms, g, stencil, K):
    """Dense stiffness block K (d n, d n) of group g over its stencil (n particles).

    Consistency points: ``w_p Btest_p^T C Btrial_p``. Stabilization points:
    ``beta w_p (B_p - B_a)^T Cs (B_p - B_a)`` with the trial gradients of the point and of its
    anchor ``a``. Argument groups: see :func:`stiffness_triplets`.
    """
    indptr, indices, trial, test = seam
    n_cons, cons_ptr, stab_ptr, anchor, weight = groups
    petrov, beta, C, Cs = forms
    d = trial.shape[1]
    nv = C.shape[0]
    n = stencil.shape[0]
    m = d * n
    K[:, :] = 0.0
    CB = np.empty((nv, m))
    G0 = np.empty((n, d))
    Gt = np.empty((n, d))
    B0 = np.empty((nv, m))
    Bt = np.empty((nv, m))
    for p in range(cons_ptr[g], cons_ptr[g + 1]):
        local_gradients(indptr, indices, trial, p, stencil, G0)
        _bmatrix(G0, B0)
        if petrov:
            local_gradients(indptr, indices, test, p, stencil, Gt)
            _bmatrix(Gt, Bt)
            _add_btcb(Bt, B0, C, weight[p], K, CB)
        else:
            _add_btcb(B0, B0, C, weight[p], K, CB)
    last_anchor = -1
    for p in range(n_cons + stab_ptr[g], n_cons + stab_ptr[g + 1]):
        a = anchor[p]
        if a != last_anchor:
            local_gradients(indptr, indices, trial, a, stencil, G0)
            last_anchor = a
        local_gradients(indptr, indices, trial, p, stencil, Gt)
        for j in range(n):
            for k in range(d):
                Gt[j, k] -= G0[j, k]
        _bmatrix(Gt, Bt)
        _add_btcb(Bt, Bt, Cs, beta * weight[p], K, CB)


@njit(cache=True, parallel=True)
def stiffness_triplets(seam, groups, forms, stencils, first, last):
    """COO triplets (rows, cols, data) of the stiffness blocks of groups ``first <= g < last``.

    DOF index ``d*J + k``. Blocks are written in parallel at precomputed offsets (no races).

    Argument groups (tuples): ``seam = (indptr, indices, trial, test)`` the CSR rows and
    gradients of the points; ``groups = (n_cons, cons_ptr, stab_ptr, anchor, weight)`` the
    group layout; ``forms = (petrov, beta, C, Cs)`` the bilinear forms; ``stencils =
    (st_indptr, st_indices)`` the group stencils.
    """
    trial = seam[2]
    st_indptr, st_indices = stencils
    d = trial.shape[1]
    offs = np.zeros(last - first + 1, dtype=np.int64)
    for g in range(first, last):
        m = d * (st_indptr[g + 1] - st_indptr[g])
        offs[g - first + 1] = offs[g - first] + m * m
    rows = np.empty(offs[-1], dtype=np.int32)
    cols = np.empty(offs[-1], dtype=np.int32)
    data = np.empty(offs[-1])
    for g in prange(first, last):
        stencil = st_indices[st_indptr[g]:st_indptr[g + 1]]
        n = stencil.shape[0]
        m = d * n
        K = np.empty((m, m))
        _group_block(seam, groups, forms, g, stencil, K)
        o = offs[g - first]
        for a in range(n):
            for ka in range(d):
                r = a * d + ka
                for b in range(n):
                    for kb in range(d):
                        rows[o] = d * stencil[a] + ka
                        cols[o] = d * stencil[b] + kb
                        data[o] = K[r, b * d + kb]
                        o += 1
    return rows, cols, data


# ----------------------------------------------------------------- CSR filled in place
@njit(cache=True)
def group_incidence(st_indptr, st_indices, N):
    """Groups whose stencil contains each particle: ``(gp_ptr (N+1,), gp_idx)``, ascending per particle."""
    G = st_indptr.shape[0] - 1
    cnt = np.zeros(N + 1, dtype=np.int64)
    for q in range(st_indptr[G]):
        cnt[st_indices[q] + 1] += 1
    for J in range(N):
        cnt[J + 1] += cnt[J]
    fill = cnt[:N].copy()
    gp_idx = np.empty(cnt[N], dtype=np.int64)
    for g in range(G):
        for q in range(st_indptr[g], st_indptr[g + 1]):
            J = st_indices[q]
            gp_idx[fill[J]] = g
            fill[J] += 1
    return cnt, gp_idx


@njit(cache=True, parallel=True)
def particle_pattern(st_indptr, st_indices, gp_ptr, gp_idx, nchunks):
    """Particle-level sparsity of the stiffness: for each particle J the sorted union of the
    stencils of the groups containing J. Each of ``nchunks`` parallel chunks of particles keeps its
    own marker array, so the union costs O(sum of the stencil sizes) and no sort of long lists."""
    N = gp_ptr.shape[0] - 1
    counts = np.zeros(N, dtype=np.int64)
    bounds = np.linspace(0, N, nchunks + 1).astype(np.int64)
    for c in prange(nchunks):
        mark = np.full(N, -1, dtype=np.int64)
        for J in range(bounds[c], bounds[c + 1]):
            n = 0
            for t in range(gp_ptr[J], gp_ptr[J + 1]):
                g = gp_idx[t]
                for q in range(st_indptr[g], st_indptr[g + 1]):
                    K = st_indices[q]
                    if mark[K] != J:
                        mark[K] = J
                        n += 1
            counts[J] = n
    ptr = np.zeros(N + 1, dtype=np.int64)
    for J in range(N):
        ptr[J + 1] = ptr[J] + counts[J]
    idx = np.empty(ptr[N], dtype=np.int64)
    for c in prange(nchunks):
        mark = np.full(N, -1, dtype=np.int64)
        for J in range(bounds[c], bounds[c + 1]):
            o = ptr[J]
            for t in range(gp_ptr[J], gp_ptr[J + 1]):
                g = gp_idx[t]
                for q in range(st_indptr[g], st_indptr[g + 1]):
                    K = st_indices[q]
                    if mark[K] != J:
                        mark[K] = J
                        idx[o] = K
                        o += 1
            idx[ptr[J]:ptr[J + 1]] = np.sort(idx[ptr[J]:ptr[J + 1]])
    return ptr, idx


@njit(cache=True, parallel=True)
def dof_pattern(pp_ptr, pp_idx, d):
    """Expand the particle pattern to DOFs ``d*J + k``: CSR ``(indptr, indices)``, sorted rows."""
    N = pp_ptr.shape[0] - 1
    indptr = np.zeros(d * N + 1, dtype=np.int64)
    for J in range(N):
        n = d * (pp_ptr[J + 1] - pp_ptr[J])
        for ka in range(d):
            indptr[d * J + ka + 1] = n
    for r in range(d * N):
        indptr[r + 1] += indptr[r]
    indices = np.empty(indptr[d * N], dtype=np.int32)
    for J in prange(N):
        for ka in range(d):
            o = indptr[d * J + ka]
            for p in range(pp_ptr[J], pp_ptr[J + 1]):
                for kb in range(d):
                    indices[o] = d * pp_idx[p] + kb
                    o += 1
    return indptr, indices


@njit(cache=True, parallel=True)
def fill_csr(seam, groups, forms, stencils, first, last, incidence, pattern, out):
    """Add the blocks of groups ``first <= g < last`` into ``K_data`` (the known CSR pattern of
    :func:`dof_pattern`): the blocks are computed in parallel into one buffer, then every particle's
    rows gather their parts from the blocks of the groups containing it (one writer per row).

    ``seam``, ``groups``, ``forms``, ``stencils``: as in :func:`stiffness_triplets`;
    ``incidence = (gp_ptr, gp_idx)`` of :func:`group_incidence`, ``pattern = (pp_ptr, pp_idx)``
    of :func:`particle_pattern`, ``out = (K_indptr, K_data)`` (``K_data`` added into)."""
    trial = seam[2]
    st_indptr, st_indices = stencils
    gp_ptr, gp_idx = incidence
    pp_ptr, pp_idx = pattern
    K_indptr, K_data = out
    d = trial.shape[1]
    offs = np.zeros(last - first + 1, dtype=np.int64)
    for g in range(first, last):
        m = d * (st_indptr[g + 1] - st_indptr[g])
        offs[g - first + 1] = offs[g - first] + m * m
    buf = np.empty(offs[-1])
    for g in prange(first, last):
        stencil = st_indices[st_indptr[g]:st_indptr[g + 1]]
        m = d * stencil.shape[0]
        K = np.empty((m, m))
        _group_block(seam, groups, forms, g, stencil, K)
        o = offs[g - first]
        for r in range(m):
            for c in range(m):
                buf[o + r * m + c] = K[r, c]
    N = gp_ptr.shape[0] - 1
    for J in prange(N):
        lo = gp_ptr[J] + np.searchsorted(gp_idx[gp_ptr[J]:gp_ptr[J + 1]], first)
        hi = gp_ptr[J] + np.searchsorted(gp_idx[gp_ptr[J]:gp_ptr[J + 1]], last)
        row_p = pp_idx[pp_ptr[J]:pp_ptr[J + 1]]
        for t in range(lo, hi):
            g = gp_idx[t]
            stencil = st_indices[st_indptr[g]:st_indptr[g + 1]]
            n = stencil.shape[0]
            m = d * n
            a = np.searchsorted(stencil, J)
            o = offs[g - first]
            for ka in range(d):
                r = d * J + ka
                base = K_indptr[r]
                pos = 0
                src = o + (a * d + ka) * m
                for b in range(n):
                    while row_p[pos] < stencil[b]:
                        pos += 1
                    for kb in range(d):
                        K_data[base + pos * d + kb] += buf[src + b * d + kb]
