"""Numba kernels: sub-cell corners, face Gauss points and area vectors of the median-dual
decomposition (:mod:`spg.integration.smoothing`).

Each kernel does, cell by cell, the arithmetic of the numpy expressions it replaces
(``einsum`` contractions summed in index order, ``np.cross`` as products then a difference),
so the results are the same bits; it only avoids the (E, q, d, d) temporaries.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True)
def subcell_corners(W, Xc):
    """``Xsub[e, s, a, i] = sum_b W[s, a, b] Xc[e, b, i]`` (E, nv, 2^d, d)."""
    E, nv, d = Xc.shape
    nb = W.shape[1]
    out = np.empty((E, nv, nb, d))
    for e in prange(E):
        for s in range(nv):
            for a in range(nb):
                for i in range(d):
                    acc = 0.0
                    for b in range(nv):
                        acc += W[s, a, b] * Xc[e, b, i]
                    out[e, s, a, i] = acc
    return out


@njit(cache=True, parallel=True)
def face_points(Xs, N, dN, k, side, w):
    """Gauss points ``x`` (E, q, d) and area vectors ``nda`` (E, q, d) of face (k, side) of the
    sub-cells with corners ``Xs`` (E, 2^d, d): ``x = sum_a N[q, a] Xs[e, a]``, the Jacobian
    ``J[i, j] = sum_a dN[q, j, a] Xs[e, a, i]``, the cofactor of the face's tangents and the
    weight, signed outward for ``side`` 1 (see :func:`spg.integration.smoothing._face_points`)."""
    E, nb, d = Xs.shape
    q = N.shape[0]
    x = np.empty((E, q, d))
    nda = np.empty((E, q, d))
    sgn = 2.0 * side - 1.0
    for e in prange(E):
        J = np.empty((d, d))
        for g in range(q):
            for i in range(d):
                acc = 0.0
                for a in range(nb):
                    acc += N[g, a] * Xs[e, a, i]
                x[e, g, i] = acc
            for i in range(d):
                for j in range(d):
                    acc = 0.0
                    for a in range(nb):
                        acc += dN[g, j, a] * Xs[e, a, i]
                    J[i, j] = acc
            if d == 2:
                t0 = J[0, 1 - k]
                t1 = J[1, 1 - k]
                if k == 0:
                    c0, c1 = t1, -t0
                else:
                    c0, c1 = -t1, t0
                nda[e, g, 0] = sgn * c0 * w[g]
                nda[e, g, 1] = sgn * c1 * w[g]
            else:
                u = (k + 1) % 3
                v = (k + 2) % 3
                a0, a1, a2 = J[0, u], J[1, u], J[2, u]
                b0, b1, b2 = J[0, v], J[1, v], J[2, v]
                c0 = a1 * b2 - a2 * b1
                c1 = a2 * b0 - a0 * b2
                c2 = a0 * b1 - a1 * b0
                nda[e, g, 0] = sgn * c0 * w[g]
                nda[e, g, 1] = sgn * c1 * w[g]
                nda[e, g, 2] = sgn * c2 * w[g]
    return x, nda


@njit(cache=True, parallel=True)
def planar_faces(Xs, corners, tol):
    """Planarity (E,) of 3D sub-cell faces with cyclic corners ``corners`` (4,) of ``Xs`` (E, 8, 3),
    their area centroids (E, 3) and the two triangle areas A1, A2 (E,) (see
    :func:`spg.integration.smoothing._planar_faces`)."""
    E = Xs.shape[0]
    planar = np.empty(E, dtype=np.bool_)
    cen = np.empty((E, 3))
    A1 = np.empty(E)
    A2 = np.empty(E)
    ia, ib, ic, ie = corners[0], corners[1], corners[2], corners[3]
    for n in prange(E):
        ca0 = Xs[n, ic, 0] - Xs[n, ia, 0]
        ca1 = Xs[n, ic, 1] - Xs[n, ia, 1]
        ca2 = Xs[n, ic, 2] - Xs[n, ia, 2]
        ba0 = Xs[n, ib, 0] - Xs[n, ia, 0]
        ba1 = Xs[n, ib, 1] - Xs[n, ia, 1]
        ba2 = Xs[n, ib, 2] - Xs[n, ia, 2]
        ea0 = Xs[n, ie, 0] - Xs[n, ia, 0]
        ea1 = Xs[n, ie, 1] - Xs[n, ia, 1]
        ea2 = Xs[n, ie, 2] - Xs[n, ia, 2]
        size = np.sqrt(ca0 * ca0 + ca1 * ca1 + ca2 * ca2)
        t10 = ba1 * ca2 - ba2 * ca1
        t11 = ba2 * ca0 - ba0 * ca2
        t12 = ba0 * ca1 - ba1 * ca0
        t20 = ca1 * ea2 - ca2 * ea1
        t21 = ca2 * ea0 - ca0 * ea2
        t22 = ca0 * ea1 - ca1 * ea0
        twist = abs(ea0 * t10 + ea1 * t11 + ea2 * t12)
        planar[n] = twist <= tol * size ** 3.0
        a1 = np.sqrt(t10 * t10 + t11 * t11 + t12 * t12)
        a2 = np.sqrt(t20 * t20 + t21 * t21 + t22 * t22)
        A1[n] = a1
        A2[n] = a2
        den = 3.0 * max(a1 + a2, 1e-300)
        for i in range(3):
            xa = Xs[n, ia, i]
            xb = Xs[n, ib, i]
            xc = Xs[n, ic, i]
            xe = Xs[n, ie, i]
            cen[n, i] = ((xa + xb + xc) * a1 + (xa + xc + xe) * a2) / den
    return planar, cen, A1, A2
