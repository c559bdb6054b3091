"""The fused internal-force kernel of :class:`references.explicit_fe.Forces` (axisymmetric Q1
and hex8, F-bar, J2 / Johnson-Cook Hencky return map with adiabatic heating).

Independent of :mod:`spg` (nothing imported from it). It computes what the straightforward
kernel ``references.explicit_fe._element_plain`` (+ the sequential scatter) computes, with the
same floating-point operations in the same order, so that the two agree to the last bit (the
test ``tests/references/test_fe_fast.py`` compares them on deformed meshes with a plastic
history, axisymmetric and 3D, J2 and Johnson-Cook with heating). What differs is how:

* one compiled call per force (:func:`element_forces`): a ``prange`` over elements computes
  kinematics, F-bar, the return map of every Gauss point, the stress and the element forces
  into a preallocated buffer, then a ``prange`` over nodes gathers them through the node ->
  (element, corner) incidence list (race-free: every thread writes its own nodes; the
  incidences in element order, so each nodal sum is the one of the sequential scatter);
* no allocation per call: the 3x3 tensors of a Gauss point (``F``, ``F_n^-1``, ``f``,
  ``be_tr``, its eigen-decomposition, ``tau``, ``be_{n+1}``, ``P``) live in scalars
  (registers); what an element carries from one pass over its Gauss points to the next
  (``F``, ``J``, ``tau``, mean pressure terms) goes to preallocated per-element work arrays;
* the eigen-decomposition is the cyclic Jacobi iteration of
  :func:`references.plasticity_nb.jacobi_eigh3` written on scalars (the full 3x3 matrix is
  kept, including the round-off residues of the annihilated entries, as that function does);
* the elastic trial of the stable-step estimate (``elastic_only``) skips the history and the
  energy sums.

Arguments of :func:`element_forces` (float64 C-contiguous arrays): ``x`` (nn, dim) current
positions (m); ``conn`` (ne, nen); ``N`` (ne, nq, nen) shape function values and ``dNdX`` (ne,
nq, nen, dim) reference gradients (1/m) at the Gauss points; ``w0`` (ne, nq) reference volume
weights (m^3, of the full bar); ``Rg`` (ne, nq) reference radius of the Gauss points
(axisymmetric; m); history ``Fo``, ``beo`` (ne, nq, 3, 3), ``epo``, ``To`` (ne, nq) (F-bar
deformation gradient, elastic left Cauchy-Green tensor, equivalent plastic strain,
temperature in K); ``dt`` the step (s; the rate term uses ``dg / dt``); ``mat = (K, G, A, B, n,
C, epsdot0, m, T_room, T_melt, heat)`` (Pa, Pa, Pa, Pa, -, -, 1/s, -, K, K, K/Pa with ``heat =
taylor_quinney / (density heat_capacity)``); ``flags = (axi, fbar, elastic_only, rate,
thermal)``; outputs ``Fn``, ``ben``, ``epn``, ``Tn`` (new history; not written with
``elastic_only``), ``dwe``, ``psie`` (ne,) element sums of ``w0 dw`` and ``w0 psi`` (J), ``fe``
(ne, nen, dim) element forces (N), ``f`` (nn, dim) nodal internal forces (N); work arrays
``wF``, ``wt`` (ne, nq, 9), ``wJ``, ``wp`` (ne, nq); ``node_ptr`` (nn + 1,), ``node_inc``
(ne nen,) the incidences ``nen e + a`` of every node in element order (:func:`node_incidence`).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .plasticity_nb import _flow, softening, solve_increment

__all__ = ["element_forces", "node_incidence", "point_update_scalar"]


@njit(cache=True, inline="always")
def _rot(app, apq, apr, aqp, aqq, aqr, arp, arq, v0p, v1p, v2p, v0q, v1q, v2q):
    """Jacobi rotation annihilating ``a_pq`` (``r`` the third index) applied as in
    :func:`references.plasticity_nb.jacobi_eigh3`: columns p, q of ``a``, then rows p, q, then
    columns p, q of the eigenvector matrix. Returns the new ``a_pp, a_pq, a_pr, a_qp, a_qq,
    a_qr, a_rp, a_rq`` and ``V[:, p], V[:, q]``."""
    theta = (aqq - app) / (2.0 * apq)
    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
    if theta < 0.0:
        t = -t
    c = 1.0 / np.sqrt(t * t + 1.0)
    s = t * c
    pp1 = c * app - s * apq
    pq1 = s * app + c * apq
    qp1 = c * aqp - s * aqq
    qq1 = s * aqp + c * aqq
    rp1 = c * arp - s * arq
    rq1 = s * arp + c * arq
    return (c * pp1 - s * qp1, c * pq1 - s * qq1, c * apr - s * aqr,
            s * pp1 + c * qp1, s * pq1 + c * qq1, s * apr + c * aqr, rp1, rq1,
            c * v0p - s * v0q, c * v1p - s * v1q, c * v2p - s * v2q,
            s * v0p + c * v0q, s * v1p + c * v1q, s * v2p + c * v2q)


@njit(cache=True, inline="always")
def _jacobi(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """Cyclic Jacobi of a (nearly) symmetric 3x3 given row-major: eigenvalues ``w0, w1, w2``
    and eigenvectors ``V`` (row-major, columns the vectors)."""
    v00, v01, v02 = 1.0, 0.0, 0.0
    v10, v11, v12 = 0.0, 1.0, 0.0
    v20, v21, v22 = 0.0, 0.0, 1.0
    scale = abs(a00) + abs(a11) + abs(a22) + 1e-300
    for sweep in range(50):
        off = abs(a01) + abs(a02) + abs(a12)
        if off <= 1e-17 * scale:
            break
        if abs(a01) > 1e-300:  # (p, q, r) = (0, 1, 2)
            (a00, a01, a02, a10, a11, a12, a20, a21,
             v00, v10, v20, v01, v11, v21) = _rot(a00, a01, a02, a10, a11, a12, a20, a21,
                                                  v00, v10, v20, v01, v11, v21)
        if abs(a02) > 1e-300:  # (0, 2, 1)
            (a00, a02, a01, a20, a22, a21, a10, a12,
             v00, v10, v20, v02, v12, v22) = _rot(a00, a02, a01, a20, a22, a21, a10, a12,
                                                  v00, v10, v20, v02, v12, v22)
        if abs(a12) > 1e-300:  # (1, 2, 0)
            (a11, a12, a10, a21, a22, a20, a01, a02,
             v01, v11, v21, v02, v12, v22) = _rot(a11, a12, a10, a21, a22, a20, a01, a02,
                                                  v01, v11, v21, v02, v12, v22)
    return a00, a11, a22, (v00, v01, v02, v10, v11, v12, v20, v21, v22)


@njit(cache=True, inline="always")
def _inv(F):
    """Inverse of a row-major 3x3 by cofactors (the arithmetic of ``plasticity_nb._inv3``)."""
    a, b, c, d, e, f, g, h, i = F
    A = e * i - f * h
    B = -(d * i - f * g)
    C = d * h - e * g
    det = a * A + b * B + c * C
    return (A / det, -(b * i - c * h) / det, (b * f - c * e) / det,
            B / det, (a * i - c * g) / det, -(a * f - c * d) / det,
            C / det, -(a * h - b * g) / det, (a * e - b * d) / det)


@njit(cache=True, inline="always")
def _mm(a, b):
    """``a b`` of row-major 3x3 tuples, each entry summed from 0 in the order of k."""
    return (0.0 + a[0] * b[0] + a[1] * b[3] + a[2] * b[6],
            0.0 + a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
            0.0 + a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
            0.0 + a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
            0.0 + a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
            0.0 + a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
            0.0 + a[6] * b[0] + a[7] * b[3] + a[8] * b[6],
            0.0 + a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
            0.0 + a[6] * b[2] + a[7] * b[5] + a[8] * b[8])


@njit(cache=True, inline="always")
def _mmT(a, b):
    """``a b^T`` of row-major 3x3 tuples (entry ij = sum_k a_ik b_jk, summed from 0)."""
    return (0.0 + a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
            0.0 + a[0] * b[3] + a[1] * b[4] + a[2] * b[5],
            0.0 + a[0] * b[6] + a[1] * b[7] + a[2] * b[8],
            0.0 + a[3] * b[0] + a[4] * b[1] + a[5] * b[2],
            0.0 + a[3] * b[3] + a[4] * b[4] + a[5] * b[5],
            0.0 + a[3] * b[6] + a[4] * b[7] + a[5] * b[8],
            0.0 + a[6] * b[0] + a[7] * b[1] + a[8] * b[2],
            0.0 + a[6] * b[3] + a[7] * b[4] + a[8] * b[5],
            0.0 + a[6] * b[6] + a[7] * b[7] + a[8] * b[8])


@njit(cache=True, inline="always")
def _spectral(V, l0, l1, l2):
    """``sum_a l_a V[:, a] V[:, a]^T`` row-major, entry ij summed from 0 as
    ``(V_ia l_a) V_ja`` in the order of a."""
    return (0.0 + V[0] * l0 * V[0] + V[1] * l1 * V[1] + V[2] * l2 * V[2],
            0.0 + V[0] * l0 * V[3] + V[1] * l1 * V[4] + V[2] * l2 * V[5],
            0.0 + V[0] * l0 * V[6] + V[1] * l1 * V[7] + V[2] * l2 * V[8],
            0.0 + V[3] * l0 * V[0] + V[4] * l1 * V[1] + V[5] * l2 * V[2],
            0.0 + V[3] * l0 * V[3] + V[4] * l1 * V[4] + V[5] * l2 * V[5],
            0.0 + V[3] * l0 * V[6] + V[4] * l1 * V[7] + V[5] * l2 * V[8],
            0.0 + V[6] * l0 * V[0] + V[7] * l1 * V[1] + V[8] * l2 * V[2],
            0.0 + V[6] * l0 * V[3] + V[7] * l1 * V[4] + V[8] * l2 * V[5],
            0.0 + V[6] * l0 * V[6] + V[7] * l1 * V[7] + V[8] * l2 * V[8])


@njit(cache=True, inline="always")
def point_update_scalar(Fb, Fo, be, ep_old, T_old, dt, mat, rate, thermal, elastic_only):
    """The return map of :func:`references.plasticity_nb.point_update` on row-major tuples:
    ``(tau, be_new, ep_new, dw, psi)`` (``be_new`` is ``be`` itself with ``elastic_only``)."""
    K, G, A, B, n, C, epsdot0, m, T_room, T_melt, heat = mat
    f = _mm(Fb, _inv(Fo))
    fb = _mm(f, be)
    b00 = 0.0 + fb[0] * f[0] + fb[1] * f[1] + fb[2] * f[2]
    b01 = 0.0 + fb[0] * f[3] + fb[1] * f[4] + fb[2] * f[5]
    b02 = 0.0 + fb[0] * f[6] + fb[1] * f[7] + fb[2] * f[8]
    b11 = 0.0 + fb[3] * f[3] + fb[4] * f[4] + fb[5] * f[5]
    b12 = 0.0 + fb[3] * f[6] + fb[4] * f[7] + fb[5] * f[8]
    b22 = 0.0 + fb[6] * f[6] + fb[7] * f[7] + fb[8] * f[8]
    w0, w1, w2, V = _jacobi(b00, b01, b02, b01, b11, b12, b02, b12, b22)
    e0 = 0.5 * np.log(w0)
    e1 = 0.5 * np.log(w1)
    e2 = 0.5 * np.log(w2)
    vol = e0 + e1 + e2
    s0 = 2.0 * G * (e0 - vol / 3.0)
    s1 = 2.0 * G * (e1 - vol / 3.0)
    s2 = 2.0 * G * (e2 - vol / 3.0)
    nrm2 = 0.0 + s0 * s0 + s1 * s1 + s2 * s2
    q_tr = np.sqrt(1.5 * nrm2)
    press = K * vol
    dg = 0.0
    if not elastic_only and not (rate and not dt > 0.0):
        soft = softening(T_old, T_room, T_melt, m) if thermal else 1.0
        ftr = q_tr - _flow(A, B, n, ep_old) * soft
        if ftr > 0.0:
            dg = solve_increment(q_tr, ftr, ep_old, dt, G, A, B, n, C, epsdot0, soft, rate)
    scale = 1.0
    if dg > 0.0:
        scale = 1.0 - 3.0 * G * dg / q_tr
    sa0 = scale * s0
    sa1 = scale * s1
    sa2 = scale * s2
    t0 = press + sa0
    t1 = press + sa1
    t2 = press + sa2
    d0 = 0.0
    d1 = 0.0
    d2 = 0.0
    if dg > 0.0:
        d0 = 1.5 * dg * s0 / q_tr
        d1 = 1.5 * dg * s1 / q_tr
        d2 = 1.5 * dg * s2 / q_tr
    dw = 0.0 + t0 * d0 + t1 * d1 + t2 * d2
    psi = 0.5 * K * vol * vol + sa0 * sa0 / (4.0 * G) + sa1 * sa1 / (4.0 * G) + sa2 * sa2 / (4.0 * G)
    tau = _spectral(V, t0, t1, t2)
    if elastic_only:
        return tau, be, ep_old, dw, psi
    be_new = _spectral(V, np.exp(2.0 * (e0 - d0)), np.exp(2.0 * (e1 - d1)), np.exp(2.0 * (e2 - d2)))
    return tau, be_new, ep_old + dg, dw, psi


@njit(cache=True, inline="always")
def _load9(A, e, g):
    return (A[e, g, 0, 0], A[e, g, 0, 1], A[e, g, 0, 2], A[e, g, 1, 0], A[e, g, 1, 1],
            A[e, g, 1, 2], A[e, g, 2, 0], A[e, g, 2, 1], A[e, g, 2, 2])


@njit(cache=True, inline="always")
def _store9(A, e, g, t):
    A[e, g, 0, 0] = t[0]
    A[e, g, 0, 1] = t[1]
    A[e, g, 0, 2] = t[2]
    A[e, g, 1, 0] = t[3]
    A[e, g, 1, 1] = t[4]
    A[e, g, 1, 2] = t[5]
    A[e, g, 2, 0] = t[6]
    A[e, g, 2, 1] = t[7]
    A[e, g, 2, 2] = t[8]


@njit(cache=True)
def _element(e, x, conn, N, dNdX, w0, Rg, Fo, beo, epo, To, dt, mat, flags,
             Fn, ben, epn, Tn, dwe, psie, fe, wF, wt, wJ, wp):
    """Element ``e`` of :func:`element_forces` (its own function: the parallel kernel stays
    small, so that numba's parfor passes compile it in a fraction of the time)."""
    axi, fbar, elastic_only, rate, thermal = flags
    heat = mat[10]
    nq = N.shape[1]
    nen = N.shape[2]
    V0 = 0.0
    VJ = 0.0
    for g in range(nq):
        f00 = 0.0
        f01 = 0.0
        f02 = 0.0
        f10 = 0.0
        f11 = 0.0
        f12 = 0.0
        f20 = 0.0
        f21 = 0.0
        f22 = 0.0
        if axi:
            for a in range(nen):
                na = conn[e, a]
                x0 = x[na, 0]
                x1 = x[na, 1]
                d0 = dNdX[e, g, a, 0]
                d1 = dNdX[e, g, a, 1]
                f00 += x0 * d0
                f01 += x0 * d1
                f10 += x1 * d0
                f11 += x1 * d1
            r = 0.0
            for a in range(nen):
                r += N[e, g, a] * x[conn[e, a], 0]
            f22 = r / Rg[e, g]
        else:
            for a in range(nen):
                na = conn[e, a]
                x0 = x[na, 0]
                x1 = x[na, 1]
                x2 = x[na, 2]
                d0 = dNdX[e, g, a, 0]
                d1 = dNdX[e, g, a, 1]
                d2 = dNdX[e, g, a, 2]
                f00 += x0 * d0
                f01 += x0 * d1
                f02 += x0 * d2
                f10 += x1 * d0
                f11 += x1 * d1
                f12 += x1 * d2
                f20 += x2 * d0
                f21 += x2 * d1
                f22 += x2 * d2
        J = (f00 * (f11 * f22 - f12 * f21)
             - f01 * (f10 * f22 - f12 * f20)
             + f02 * (f10 * f21 - f11 * f20))
        wF[e, g, 0] = f00
        wF[e, g, 1] = f01
        wF[e, g, 2] = f02
        wF[e, g, 3] = f10
        wF[e, g, 4] = f11
        wF[e, g, 5] = f12
        wF[e, g, 6] = f20
        wF[e, g, 7] = f21
        wF[e, g, 8] = f22
        wJ[e, g] = J
        V0 += w0[e, g]
        VJ += w0[e, g] * J
    Je = VJ / V0
    psum = 0.0
    dws = 0.0
    psis = 0.0
    for g in range(nq):
        if fbar:
            c = (Je / wJ[e, g]) ** (1.0 / 3.0)
            Fb = (wF[e, g, 0] * c, wF[e, g, 1] * c, wF[e, g, 2] * c,
                  wF[e, g, 3] * c, wF[e, g, 4] * c, wF[e, g, 5] * c,
                  wF[e, g, 6] * c, wF[e, g, 7] * c, wF[e, g, 8] * c)
        else:
            Fb = (wF[e, g, 0], wF[e, g, 1], wF[e, g, 2], wF[e, g, 3], wF[e, g, 4], wF[e, g, 5],
                  wF[e, g, 6], wF[e, g, 7], wF[e, g, 8])
        tau, be_new, ep_new, dw, psi = point_update_scalar(
            Fb, _load9(Fo, e, g), _load9(beo, e, g), epo[e, g], To[e, g], dt, mat, rate,
            thermal, elastic_only)
        for k in range(9):
            wt[e, g, k] = tau[k]
        if not elastic_only:
            _store9(Fn, e, g, Fb)
            _store9(ben, e, g, be_new)
            epn[e, g] = ep_new
            Tn[e, g] = To[e, g] + heat * dw if thermal else To[e, g]
            dws += w0[e, g] * dw
            psis += w0[e, g] * psi
        p = (tau[0] + tau[4] + tau[8]) / 3.0
        wp[e, g] = p
        psum += w0[e, g] * p
    if not elastic_only:
        dwe[e] = dws
        psie[e] = psis
    dim = fe.shape[2]
    for a in range(nen):
        for i in range(dim):
            fe[e, a, i] = 0.0
    for g in range(nq):
        t00 = wt[e, g, 0]
        t11 = wt[e, g, 4]
        t22 = wt[e, g, 8]
        if fbar:
            padd = psum * wJ[e, g] / VJ - wp[e, g]
            t00 += padd
            t11 += padd
            t22 += padd
        t = (t00, wt[e, g, 1], wt[e, g, 2], wt[e, g, 3], t11, wt[e, g, 5],
             wt[e, g, 6], wt[e, g, 7], t22)
        Fi = _inv((wF[e, g, 0], wF[e, g, 1], wF[e, g, 2], wF[e, g, 3], wF[e, g, 4],
                   wF[e, g, 5], wF[e, g, 6], wF[e, g, 7], wF[e, g, 8]))
        P = _mmT(t, Fi)
        wg = w0[e, g]
        if axi:
            rg = Rg[e, g]
            for a in range(nen):
                d0 = dNdX[e, g, a, 0]
                d1 = dNdX[e, g, a, 1]
                fe[e, a, 0] += wg * (0.0 + P[0] * d0 + P[1] * d1)
                fe[e, a, 1] += wg * (0.0 + P[3] * d0 + P[4] * d1)
                fe[e, a, 0] += wg * P[8] * N[e, g, a] / rg
        else:
            for a in range(nen):
                d0 = dNdX[e, g, a, 0]
                d1 = dNdX[e, g, a, 1]
                d2 = dNdX[e, g, a, 2]
                fe[e, a, 0] += wg * (0.0 + P[0] * d0 + P[1] * d1 + P[2] * d2)
                fe[e, a, 1] += wg * (0.0 + P[3] * d0 + P[4] * d1 + P[5] * d2)
                fe[e, a, 2] += wg * (0.0 + P[6] * d0 + P[7] * d1 + P[8] * d2)


@njit(cache=True, parallel=True)
def element_forces(x, conn, N, dNdX, w0, Rg, Fo, beo, epo, To, dt, mat, flags,
                   Fn, ben, epn, Tn, dwe, psie, fe, f, wF, wt, wJ, wp, node_ptr, node_inc):
    """Internal nodal forces ``f`` and the new history (module docstring for the arguments)."""
    ne = conn.shape[0]
    nen = conn.shape[1]
    nn = f.shape[0]
    dim = f.shape[1]
    for e in prange(ne):
        _element(np.int64(e), x, conn, N, dNdX, w0, Rg, Fo, beo, epo, To, dt, mat, flags,
                 Fn, ben, epn, Tn, dwe, psie, fe, wF, wt, wJ, wp)
    for nd in prange(nn):
        for i in range(dim):
            s = 0.0
            for k in range(node_ptr[nd], node_ptr[nd + 1]):
                inc = node_inc[k]
                el = inc // nen
                s += fe[el, inc - nen * el, i]
            f[nd, i] = s


def node_incidence(conn: np.ndarray, n_nodes: int):
    """Node -> incidence CSR of ``conn`` (ne, nen): ``node_ptr`` (nn+1,) and ``node_inc``
    (nen ne,) with entries ``nen e + a``, in increasing element order within every node."""
    flat = np.ascontiguousarray(conn, dtype=np.int64).ravel()
    order = np.argsort(flat, kind="stable")  # stable: element order within a node
    node_ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n_nodes), out=node_ptr[1:])
    return node_ptr, np.ascontiguousarray(order.astype(np.int64))
