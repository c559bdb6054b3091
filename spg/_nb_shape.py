"""Numba kernels: meshfree shape functions at a set of points.

Two approximations share one CSR layout (rows = evaluation points, columns = particles, as
found by the neighbour search):

* ``RK``  - reproducing kernel with a linear basis (Liu, Jun, Zhang 1995):
  ``Psi_J(x) = H(0)^T M(x)^-1 H(x - X_J) w_J(x)``, ``M = sum_J H H^T w_J``.
* ``GMF`` - generalized meshfree convex approximation with the exponential basis
  (Wu, Park, Chen 2011): ``Psi_J = w_J exp(lam . (X_J - x)) / Z`` with ``lam`` solving the
  linear-consistency condition ``sum_J Psi_J (X_J - x) = 0`` (damped Newton on the convex
  dual ``log Z``). Gradients by implicit differentiation (docs/method.md section 3).

Every point returns a status code (0 = ok); the Python layer turns codes into errors that
name the point. Coordinates are scaled per axis by the mean support of the neighbours so
that the small systems are O(1).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._nb_kernel import window

RK = 0
GMF = 1

OK = 0
SINGULAR_MOMENT = 1  # too few / degenerate neighbours (RK moment matrix, GMF Hessian)
NEWTON_FAILED = 2  # GMF Newton did not converge (point on or outside the local hull)
NO_NEIGHBOURS = 3
HULL_GRADIENT = 4  # gradients requested at a point on the convex hull (values only there)

NEWTON_TOL = 1e-13
NEWTON_MAXIT = 60
PIVOT_TOL = 1e-12
HULL_TOL = 1e-9
# Smallest pivot of the scaled GMF Hessian accepted at a converged point. On the hull the
# Hessian is singular in the normal direction while the Newton residual still decays (like
# exp(-|lambda|)), so without this test a point on the hull "converges" to a one-sided
# approximation with wrong gradients. The pivot scales like the relative distance to the hull.
HULL_PIVOT = 1e-10


@njit(cache=True)
def solve_small(A, B):
    """Solve ``A X = B`` in place for a small dense system (Gauss, partial pivoting).

    ``A`` (n, n) is overwritten, ``B`` (n, m) receives X. Returns the ratio of the smallest to
    the largest pivot magnitude (0 for an exactly singular matrix).
    """
    n = A.shape[0]
    m = B.shape[1]
    pmin = np.inf
    pmax = 0.0
    for c in range(n):
        p = c
        best = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > best:
                best = abs(A[r, c])
                p = r
        if best == 0.0:
            return 0.0
        pmin = min(pmin, best)
        pmax = max(pmax, best)
        if p != c:
            for k in range(n):
                t = A[c, k]
                A[c, k] = A[p, k]
                A[p, k] = t
            for k in range(m):
                t = B[c, k]
                B[c, k] = B[p, k]
                B[p, k] = t
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] * inv
            if f != 0.0:
                for k in range(c, n):
                    A[r, k] -= f * A[c, k]
                for k in range(m):
                    B[r, k] -= f * B[c, k]
    for c in range(n - 1, -1, -1):
        inv = 1.0 / A[c, c]
        for k in range(m):
            s = B[c, k]
            for r in range(c + 1, n):
                s -= A[c, r] * B[r, k]
            B[c, k] = s * inv
    return pmin / pmax


@njit(cache=True, inline="always")
def _mean_support(nbr, support, d):
    """Mean support half-width per axis over the neighbours (the scaling of the local systems)."""
    s = np.zeros(d)
    n = nbr.shape[0]
    for j in range(n):
        for k in range(d):
            s[k] += support[nbr[j], k]
    for k in range(d):
        s[k] /= n
    return s


@njit(cache=True, inline="always")
def _basis(dxj, s, H):
    """Scaled linear basis H = [1, (x - X_J) / s] of one neighbour, into ``H`` (d + 1,)."""
    H[0] = 1.0
    for k in range(dxj.shape[0]):
        H[k + 1] = dxj[k] / s[k]


@njit(cache=True)
def _rk_point(dx, nbr, support, shape, want_grad, vals, grads):
    """Linear RK at one point. ``dx`` (n, d) = x - X_J. Fills vals (n,), grads (n, d)."""
    n, d = dx.shape
    nb = d + 1
    s = _mean_support(nbr, support, d)
    w = np.empty(n)
    gw = np.zeros((n, d))
    g = np.empty(d)
    a = np.empty(d)
    for j in range(n):
        for k in range(d):
            a[k] = support[nbr[j], k]
        w[j] = window(dx[j], a, shape, g)
        for k in range(d):
            gw[j, k] = g[k]
    M = np.zeros((nb, nb))
    H = np.empty(nb)
    for j in range(n):
        _basis(dx[j], s, H)
        for p in range(nb):
            for q in range(nb):
                M[p, q] += w[j] * H[p] * H[q]
    Mf = M.copy()
    b = np.zeros((nb, 1))
    b[0, 0] = 1.0
    ratio = solve_small(Mf, b)
    if ratio < PIVOT_TOL:
        return SINGULAR_MOMENT
    for j in range(n):
        _basis(dx[j], s, H)
        v = 0.0
        for p in range(nb):
            v += b[p, 0] * H[p]
        vals[j] = v * w[j]
    if not want_grad:
        return OK
    # b_,k = -M^-1 M_,k b for each axis k (one solve with d right-hand sides)
    rhs = np.zeros((nb, d))
    for k in range(d):
        Mk = np.zeros((nb, nb))
        for j in range(n):
            _basis(dx[j], s, H)
            for p in range(nb):
                for q in range(nb):
                    Mk[p, q] += gw[j, k] * H[p] * H[q]
            # d/dx_k of H' is e_{k+1} / s_k
            for p in range(nb):
                Mk[p, k + 1] += w[j] * H[p] / s[k]
                Mk[k + 1, p] += w[j] * H[p] / s[k]
        for p in range(nb):
            acc = 0.0
            for q in range(nb):
                acc += Mk[p, q] * b[q, 0]
            rhs[p, k] = -acc
    Mf = M.copy()
    solve_small(Mf, rhs)
    for j in range(n):
        _basis(dx[j], s, H)
        bh = 0.0
        for p in range(nb):
            bh += b[p, 0] * H[p]
        for k in range(d):
            dbh = 0.0
            for p in range(nb):
                dbh += rhs[p, k] * H[p]
            grads[j, k] = dbh * w[j] + b[k + 1, 0] / s[k] * w[j] + bh * gw[j, k]
    return OK


@njit(cache=True)
def _gmf_weights(lam, r, logw, active, psi):
    """Psi_J proportional to w_J exp(lam . r_J) over the active set; returns log Z."""
    n, d = r.shape
    mx = -np.inf
    for j in range(n):
        if active[j]:
            e = logw[j]
            for k in range(d):
                e += lam[k] * r[j, k]
            psi[j] = e
            if e > mx:
                mx = e
    z = 0.0
    for j in range(n):
        if active[j]:
            psi[j] = np.exp(psi[j] - mx)
            z += psi[j]
        else:
            psi[j] = 0.0
    for j in range(n):
        psi[j] /= z
    return mx + np.log(z)


@njit(cache=True)
def _gmf_point(dx, nbr, support, shape, normal, want_grad, vals, grads):
    """GMF convex approximation at one point; optional facet normal for boundary points.

    With a normal: on the local hull the facet-plane (lower-dimensional) approximation is
    used; off the hull the full one, and if that is singular (a facet point on a concave
    boundary whose only neighbours beyond the facet plane are barely beyond it) the facet-plane
    approximation again. Both reproduce linear fields, so boundary quadratures (tractions, VCI)
    stay consistent; values only in the facet-plane case.
    """
    status = _gmf_eval(dx, nbr, support, shape, normal, False, want_grad, vals, grads)
    nn = 0.0
    for k in range(dx.shape[1]):
        nn += normal[k] * normal[k]
    if status != OK and status != HULL_GRADIENT and nn > 0.0 and not want_grad:
        status = _gmf_eval(dx, nbr, support, shape, normal, True, want_grad, vals, grads)
    return status


@njit(cache=True)
def _gmf_eval(dx, nbr, support, shape, normal, force_plane, want_grad, vals, grads):
    """GMF at one point; ``force_plane`` restricts to the facet plane of ``normal``."""
    n, d = dx.shape
    s = _mean_support(nbr, support, d)
    # scaled r_J = (X_J - x) / s
    r = np.empty((n, d))
    for j in range(n):
        for k in range(d):
            r[j, k] = -dx[j, k] / s[k]
    logw = np.empty(n)
    gw = np.zeros((n, d))
    g = np.empty(d)
    a = np.empty(d)
    active = np.ones(n, dtype=np.bool_)
    for j in range(n):
        for k in range(d):
            a[k] = support[nbr[j], k]
        wj = window(dx[j], a, shape, g)
        if wj <= 0.0:
            active[j] = False
            logw[j] = 0.0
            continue
        logw[j] = np.log(wj)
        for k in range(d):
            gw[j, k] = g[k] / wj  # grad w / w
    # facet points: if no active neighbour lies outside the facet plane, the point is on the
    # local hull and the approximation is the lower-dimensional one of the coplanar nodes.
    restricted = False
    m = np.zeros(d)
    nn = 0.0
    for k in range(d):
        nn += normal[k] * normal[k]
    if nn > 0.0:
        smean = 0.0
        for k in range(d):
            smean += s[k] / d
        outside = False
        for j in range(n):
            if active[j]:
                t = 0.0
                for k in range(d):
                    t -= normal[k] * dx[j, k] / smean
                if t > HULL_TOL:
                    outside = True
                    break
        if force_plane or not outside:
            restricted = True
            for j in range(n):
                if active[j]:
                    t = 0.0
                    for k in range(d):
                        t -= normal[k] * dx[j, k] / smean
                    if abs(t) > HULL_TOL:
                        active[j] = False
            mm = 0.0
            for k in range(d):
                m[k] = normal[k] * s[k]
                mm += m[k] * m[k]
            mm = np.sqrt(mm)
            for k in range(d):
                m[k] /= mm
            # evaluate at the point's projection onto the facet plane: a point within HULL_TOL of
            # the face (round-off, or a user's point a hair inside) gets the face's values, which
            # differ from the interior ones by O(distance), so the field stays continuous
            for j in range(n):
                if active[j]:
                    c = 0.0
                    for k in range(d):
                        c += r[j, k] * m[k]
                    for k in range(d):
                        r[j, k] -= c * m[k]
    nact = 0
    for j in range(n):
        if active[j]:
            nact += 1
    if nact == 0:
        return NO_NEIGHBOURS
    lam = np.zeros(d)
    trial = np.empty(d)
    psi = np.empty(n)
    ptrial = np.empty(n)
    R = np.empty(d)
    J = np.empty((d, d))
    step = np.empty((d, 1))
    F = _gmf_weights(lam, r, logw, active, psi)
    converged = False
    for it in range(NEWTON_MAXIT):
        for k in range(d):
            acc = 0.0
            for j in range(n):
                acc += psi[j] * r[j, k]
            R[k] = acc
        res = 0.0
        for k in range(d):
            res = max(res, abs(R[k]))
        if res < NEWTON_TOL:
            converged = True
            break
        for p in range(d):
            for q in range(d):
                acc = 0.0
                for j in range(n):
                    acc += psi[j] * r[j, p] * r[j, q]
                J[p, q] = acc - R[p] * R[q] + (m[p] * m[q] if restricted else 0.0)
        for k in range(d):
            step[k, 0] = -R[k]
        ratio = solve_small(J, step)
        if ratio < 1e-15:
            return SINGULAR_MOMENT
        slope = 0.0
        for k in range(d):
            slope += R[k] * step[k, 0]
        alpha = 1.0
        accepted = False
        for ls in range(50):
            for k in range(d):
                trial[k] = lam[k] + alpha * step[k, 0]
            Ft = _gmf_weights(trial, r, logw, active, ptrial)
            # near the solution log Z changes below round-off: take the full Newton step
            if Ft <= F + 1e-4 * alpha * slope or res < 1e-6:
                accepted = True
                break
            alpha *= 0.5
            if alpha < 1e-12:
                break
        if not accepted:
            return NEWTON_FAILED
        for k in range(d):
            lam[k] = trial[k]
        for j in range(n):
            psi[j] = ptrial[j]
        F = Ft
    if not converged:
        return NEWTON_FAILED
    # one more full Newton step: the gradient identity sum grad Psi = D^T R holds to the residual
    for p in range(d):
        for q in range(d):
            acc = 0.0
            for j in range(n):
                acc += psi[j] * r[j, p] * r[j, q]
            J[p, q] = acc - R[p] * R[q] + (m[p] * m[q] if restricted else 0.0)
    trace = 0.0
    for k in range(d):
        step[k, 0] = -R[k]
        trace += J[k, k]
    ratio = solve_small(J, step)
    # smallest pivot ~ ratio * largest pivot >= ratio * trace / d (absolute, in support units:
    # it vanishes on a hull face, and at a hull corner where every direction degenerates)
    if not restricted and ratio * trace / d < HULL_PIVOT:
        return NEWTON_FAILED
    if ratio > 1e-15:
        for k in range(d):
            lam[k] += step[k, 0]
        _gmf_weights(lam, r, logw, active, psi)
    for j in range(n):
        vals[j] = psi[j]
    if not want_grad:
        return OK
    if restricted:
        return HULL_GRADIENT
    # implicit differentiation, unscaled: rr_J = X_J - x, gbar = sum Psi g
    gbar = np.zeros(d)
    for j in range(n):
        for k in range(d):
            gbar[k] += psi[j] * gw[j, k]
    Hm = np.zeros((d, d))
    rhs = np.zeros((d, d))
    for p in range(d):
        rhs[p, p] = 1.0
    for j in range(n):
        if psi[j] == 0.0:
            continue
        for p in range(d):
            rp = -dx[j, p]
            for q in range(d):
                Hm[p, q] += psi[j] * rp * (-dx[j, q])
                rhs[p, q] -= psi[j] * rp * (gw[j, q] - gbar[q])
    ratio = solve_small(Hm, rhs)  # rhs <- D = dlam/dx, D[p, q] = dlam_p / dx_q
    if ratio < 1e-15:
        return SINGULAR_MOMENT
    for j in range(n):
        for q in range(d):
            t = gw[j, q] - gbar[q]
            for p in range(d):
                t += rhs[p, q] * (-dx[j, p])
            grads[j, q] = psi[j] * t
    return OK


@njit(cache=True, parallel=True)
def shape_functions(indptr, indices, dx, support, shape, approximation, normals, want_grad):
    """Shape functions at all points of a neighbour CSR.

    Returns ``values`` (nnz,), ``gradients`` (nnz, d) (an empty (0, d) array when ``want_grad``
    is False: values-only evaluations, e.g. at the smoothing face points, do not hold d zeros per
    entry) and ``status`` (P,) int64 codes.
    """
    npts = indptr.shape[0] - 1
    nnz, d = dx.shape
    vals = np.zeros(nnz)
    grads = np.zeros((nnz if want_grad else 0, d))
    status = np.zeros(npts, dtype=np.int64)
    for p in prange(npts):
        lo = indptr[p]
        hi = indptr[p + 1]
        if hi == lo:
            status[p] = NO_NEIGHBOURS
            continue
        g = grads[lo:hi] if want_grad else np.zeros((hi - lo, d))
        if approximation == RK:
            status[p] = _rk_point(dx[lo:hi], indices[lo:hi], support, shape, want_grad,
                                  vals[lo:hi], g)
        else:
            status[p] = _gmf_point(dx[lo:hi], indices[lo:hi], support, shape, normals[p],
                                   want_grad, vals[lo:hi], g)
    return vals, grads, status
