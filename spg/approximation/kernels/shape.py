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

The point kernels take their scratch arrays from the caller (one set per chunk of
:data:`CHUNK` points, sized for the longest row of the chunk: no allocation per point) and
keep array-argument calls out of their loops over neighbours (every such call costs
reference-count updates). For d <= 3 the per-neighbour sums are accumulated in registers,
each in the same order as the generic loops, so the results are the same bits.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .window import windows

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
#: points per parallel chunk (one set of scratch arrays per chunk)
CHUNK = 64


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


@njit(cache=True)
def _scratch(nmax, d):
    """Scratch of the point kernels for rows of at most ``nmax`` neighbours: per neighbour
    ``r``, ``gw`` (nmax, d), ``logw``, ``psi``, ``ptrial`` (nmax,), ``active`` (nmax,) bool; small
    ``vec`` (6, d), ``mat`` (3, d, d), ``step`` (d, 1) (see :func:`_gmf_eval`); RK moments
    ``rk`` (3, d+1, d+1), ``H`` (d+1,), ``b`` (d+1, 1), ``rhs`` (d+1, d) (see :func:`_rk_point`)."""
    nb = d + 1
    return (np.empty((nmax, d)), np.empty((nmax, d)), np.empty(nmax), np.empty(nmax), np.empty(nmax),
            np.empty(nmax, dtype=np.bool_), np.empty((6, d)), np.empty((3, d, d)), np.empty((d, 1)),
            np.empty((3, nb, nb)), np.empty(nb), np.empty((nb, 1)), np.empty((nb, d)))


@njit(cache=True, inline="always")
def _store3(v, d, a0, a1, a2):
    """``v[:d] = (a0, a1, a2)[:d]`` for d <= 3 (sums kept in registers)."""
    v[0] = a0
    if d > 1:
        v[1] = a1
        if d > 2:
            v[2] = a2


@njit(cache=True)
def _mean_support(nbr, support, s):
    """Mean support half-width per axis over the neighbours into ``s`` (d,) (the scaling of
    the local systems)."""
    d = s.shape[0]
    n = nbr.shape[0]
    if d > 3:
        for k in range(d):
            s[k] = 0.0
        for j in range(n):
            for k in range(d):
                s[k] += support[nbr[j], k]
    else:  # the same sums in registers
        s0 = s1 = s2 = 0.0
        for j in range(n):
            J = nbr[j]
            s0 += support[J, 0]
            if d > 1:
                s1 += support[J, 1]
                if d > 2:
                    s2 += support[J, 2]
        _store3(s, d, s0, s1, s2)
    for k in range(d):
        s[k] /= n


@njit(cache=True)
def _basis(dx, j, s, H):
    """Scaled linear basis H = [1, (x - X_J) / s] of neighbour ``j`` (row of ``dx``), into ``H`` (d + 1,)."""
    H[0] = 1.0
    for k in range(dx.shape[1]):
        H[k + 1] = dx[j, k] / s[k]


@njit(cache=True)
def _rk_moments(dx, w, s, H, M):
    """Moment matrix ``M = sum_J w_J H_J H_J^T`` (d+1, d+1) of the scaled basis."""
    nb = M.shape[0]
    for p in range(nb):
        for q in range(nb):
            M[p, q] = 0.0
    for j in range(dx.shape[0]):
        _basis(dx, j, s, H)
        for p in range(nb):
            for q in range(nb):
                M[p, q] += w[j] * H[p] * H[q]


@njit(cache=True)
def _rk_point(dx, nbr, support, shape, want_grad, vals, grads, gw, w, s, rks):
    """Linear RK at one point. ``dx`` (n, d) = x - X_J. Fills vals (n,), grads (n, d).

    Scratch: ``gw`` (>= n, d), ``w`` (>= n,), ``s`` (d,), ``rks = (rk, H, b, rhs)`` with ``rk``
    (3, d+1, d+1) (moment matrix and two work copies), ``H`` (d+1,), ``b`` (d+1, 1), ``rhs`` (d+1, d)."""
    rk, H, b, rhs = rks
    n, d = dx.shape
    nb = d + 1
    M, Mf, Mk = rk[0], rk[1], rk[2]
    _mean_support(nbr, support, s)
    windows(dx, nbr, support, shape, w, gw, want_grad)
    _rk_moments(dx, w, s, H, M)
    Mf[:, :] = M
    b[:, 0] = 0.0
    b[0, 0] = 1.0
    ratio = solve_small(Mf, b)
    if ratio < PIVOT_TOL:
        return SINGULAR_MOMENT
    for j in range(n):
        _basis(dx, j, s, H)
        v = 0.0
        for p in range(nb):
            v += b[p, 0] * H[p]
        vals[j] = v * w[j]
    if not want_grad:
        return OK
    # b_,k = -M^-1 M_,k b for each axis k (one solve with d right-hand sides)
    for k in range(d):
        Mk[:, :] = 0.0
        for j in range(n):
            _basis(dx, j, s, H)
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
    Mf[:, :] = M
    solve_small(Mf, rhs)
    for j in range(n):
        _basis(dx, j, s, H)
        bh = 0.0
        for p in range(nb):
            bh += b[p, 0] * H[p]
        for k in range(d):
            dbh = 0.0
            for p in range(nb):
                dbh += rhs[p, k] * H[p]
            grads[j, k] = dbh * w[j] + b[k + 1, 0] / s[k] * w[j] + bh * gw[j, k]
    return OK


@njit(cache=True, inline="always")
def _gmf_weights(lam, r, logw, active, psi, n):
    """Psi_J proportional to w_J exp(lam . r_J) over the active set of the first ``n`` rows;
    returns log Z."""
    d = r.shape[1]
    mx = -np.inf
    if d > 3:
        for j in range(n):
            if active[j]:
                e = logw[j]
                for k in range(d):
                    e += lam[k] * r[j, k]
                psi[j] = e
                if e > mx:
                    mx = e
    else:  # the same sums, lam in registers
        l0 = lam[0]
        l1 = lam[1] if d > 1 else 0.0
        l2 = lam[2] if d > 2 else 0.0
        for j in range(n):
            if active[j]:
                e = logw[j]
                e += l0 * r[j, 0]
                if d > 1:
                    e += l1 * r[j, 1]
                    if d > 2:
                        e += l2 * r[j, 2]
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


@njit(cache=True, inline="always")
def _gmf_moments(psi, r, m, restricted, n, R, J):
    """Residual ``R = sum_J Psi_J r_J`` (d,) and Hessian of log Z, ``J = sum_J Psi_J r_J r_J^T
    - R R^T`` (d, d) (+ m m^T on the facet plane), over the first ``n`` rows, in one pass."""
    d = R.shape[0]
    if d > 3:
        for k in range(d):
            acc = 0.0
            for j in range(n):
                acc += psi[j] * r[j, k]
            R[k] = acc
        for p in range(d):
            for q in range(d):
                acc = 0.0
                for j in range(n):
                    acc += psi[j] * r[j, p] * r[j, q]
                J[p, q] = acc
    else:  # the same d + d^2 sums, each over J in order, in registers
        a0 = a1 = a2 = 0.0
        h00 = h01 = h02 = h10 = h11 = h12 = h20 = h21 = h22 = 0.0
        for j in range(n):
            r0 = r[j, 0]
            t0 = psi[j] * r0
            a0 += t0
            h00 += t0 * r0
            if d > 1:
                r1 = r[j, 1]
                t1 = psi[j] * r1
                a1 += t1
                h01 += t0 * r1
                h10 += t1 * r0
                h11 += t1 * r1
                if d > 2:
                    r2 = r[j, 2]
                    t2 = psi[j] * r2
                    a2 += t2
                    h02 += t0 * r2
                    h12 += t1 * r2
                    h20 += t2 * r0
                    h21 += t2 * r1
                    h22 += t2 * r2
        _store3(R, d, a0, a1, a2)
        h = (h00, h01, h02, h10, h11, h12, h20, h21, h22)
        for p in range(d):
            for q in range(d):
                J[p, q] = h[3 * p + q]
    for p in range(d):
        for q in range(d):
            J[p, q] = J[p, q] - R[p] * R[q] + (m[p] * m[q] if restricted else 0.0)


@njit(cache=True, inline="always")
def _gmf_point(dx, nbr, support, shape, normal, want_grad, vals, grads, gmf):
    """GMF convex approximation at one point; optional facet normal for boundary points.

    With a normal: on the local hull the facet-plane (lower-dimensional) approximation is
    used; off the hull the full one, and if that is singular (a facet point on a concave
    boundary whose only neighbours beyond the facet plane are barely beyond it) the facet-plane
    approximation again. Both reproduce linear fields, so boundary quadratures (tractions, VCI)
    stay consistent; values only in the facet-plane case. ``gmf``: the scratch tuple of
    :func:`_gmf_eval`.
    """
    nn = 0.0
    for k in range(dx.shape[1]):
        nn += normal[k] * normal[k]
    # force_plane as run-time bools (nn < 0 is False, nn > 0 is True where it is passed), not
    # the constants False / True: a literal argument would compile _gmf_eval twice
    status = _gmf_eval(dx, nbr, support, shape, normal, nn < 0.0, want_grad, vals, grads, gmf)
    if status != OK and status != HULL_GRADIENT and nn > 0.0 and not want_grad:
        status = _gmf_eval(dx, nbr, support, shape, normal, nn > 0.0, want_grad, vals, grads, gmf)
    return status


@njit(cache=True)
def _gmf_setup(dx, nbr, support, shape, want_grad, r, gw, logw, active, s):
    """Scaling ``s`` (d,), scaled ``r_J = (X_J - x) / s``, ``log w_J``, ``grad w_J / w_J`` (if
    ``want_grad``; zero rows where ``w_J = 0``) and the active set ``w_J > 0``."""
    n, d = dx.shape
    _mean_support(nbr, support, s)
    for j in range(n):
        for k in range(d):
            r[j, k] = -dx[j, k] / s[k]
    windows(dx, nbr, support, shape, logw, gw, want_grad)
    for j in range(n):
        wj = logw[j]
        if wj <= 0.0:
            active[j] = False
            logw[j] = 0.0
            if want_grad:
                for k in range(d):
                    gw[j, k] = 0.0
            continue
        active[j] = True
        logw[j] = np.log(wj)
        if want_grad:
            for k in range(d):
                gw[j, k] = gw[j, k] / wj  # grad w / w


@njit(cache=True)
def _gmf_restrict(dx, normal, force_plane, r, active, s, m):
    """Facet points: if no active neighbour lies outside the facet plane of ``normal`` (or
    ``force_plane``), restrict to the coplanar neighbours and project the point onto the
    plane; sets the scaled plane normal ``m`` (zero otherwise). Returns whether restricted."""
    n, d = dx.shape
    for k in range(d):
        m[k] = 0.0
    nn = 0.0
    for k in range(d):
        nn += normal[k] * normal[k]
    if not nn > 0.0:
        return False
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
    if not (force_plane or not outside):
        return False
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
    return True


@njit(cache=True)
def _gmf_newton(n, restricted, rows, psi, ptrial, m, lam, trial, R, J, step):
    """Damped Newton on the dual ``log Z(lam)`` over the first ``n`` rows, ``rows = (r, logw,
    active)`` (scaled offsets, log weights, active set). At convergence (returns OK) ``lam``,
    ``psi`` and the residual ``R`` and Hessian ``J`` at ``lam``; else returns SINGULAR_MOMENT
    or NEWTON_FAILED."""
    r, logw, active = rows
    d = lam.shape[0]
    for k in range(d):
        lam[k] = 0.0
    F = _gmf_weights(lam, r, logw, active, psi, n)
    for it in range(NEWTON_MAXIT):
        _gmf_moments(psi, r, m, restricted, n, R, J)
        res = 0.0
        for k in range(d):
            res = max(res, abs(R[k]))
        if res < NEWTON_TOL:
            return OK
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
            Ft = _gmf_weights(trial, r, logw, active, ptrial, n)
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
    return NEWTON_FAILED


@njit(cache=True)
def _gmf_gradients(dx, psi, gw, gbar, Hm, rhs, grads):
    """Gradients by implicit differentiation (unscaled: rr_J = X_J - x, gbar = sum Psi g)."""
    n, d = dx.shape
    for k in range(d):
        gbar[k] = 0.0
    for j in range(n):
        for k in range(d):
            gbar[k] += psi[j] * gw[j, k]
    for p in range(d):
        for q in range(d):
            Hm[p, q] = 0.0
            rhs[p, q] = 1.0 if p == q else 0.0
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


@njit(cache=True)
def _gmf_eval(dx, nbr, support, shape, normal, force_plane, want_grad, vals, grads, gmf):
    """GMF at one point; ``force_plane`` restricts to the facet plane of ``normal``.

    Scratch ``gmf = (r, gw, logw, psi, ptrial, active, vec, mat, step)``: ``r``, ``gw`` (>= n, d),
    ``logw``, ``psi``, ``ptrial`` (>= n,), ``active`` (>= n,) bool, ``vec`` (6, d) (s, m, lam,
    trial, R, gbar), ``mat`` (3, d, d) (J, Hm, rhs), ``step`` (d, 1).
    """
    r, gw, logw, psi, ptrial, active, vec, mat, step = gmf
    n, d = dx.shape
    s, m, lam, trial, R, gbar = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5]
    J = mat[0]
    _gmf_setup(dx, nbr, support, shape, want_grad, r, gw, logw, active, s)
    restricted = _gmf_restrict(dx, normal, force_plane, r, active, s, m)
    nact = 0
    for j in range(n):
        if active[j]:
            nact += 1
    if nact == 0:
        return NO_NEIGHBOURS
    status = _gmf_newton(n, restricted, (r, logw, active), psi, ptrial, m, lam, trial, R, J, step)
    if status != OK:
        return status
    # one more full Newton step (J is the Hessian at lam): the gradient identity
    # sum grad Psi = D^T R holds to the residual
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
        _gmf_weights(lam, r, logw, active, psi, n)
    for j in range(n):
        vals[j] = psi[j]
    if not want_grad:
        return OK
    if restricted:
        return HULL_GRADIENT
    return _gmf_gradients(dx, psi, gw, gbar, mat[1], mat[2], grads)


@njit(cache=True)
def _chunk(c, indptr, indices, dx, support, shape, approximation, normals, want_grad, vals, grads, status):
    """Points ``c * CHUNK ...`` of :func:`shape_functions` (one set of scratch arrays). Its own
    function, not the body of the parallel loop: the parallel kernel stays small, so that
    numba's parfor passes compile it in a fraction of the time."""
    npts = indptr.shape[0] - 1
    d = dx.shape[1]
    first = c * CHUNK
    last = min(npts, first + CHUNK)
    nmax = np.int64(1)  # not the literal 1: _scratch would be compiled for Literal[int](1) too
    for p in range(first, last):
        nmax = max(nmax, indptr[p + 1] - indptr[p])
    r, gw, logw, psi, ptrial, active, vec, mat, step, rk, H, b, rhs = _scratch(nmax, d)
    rks = (rk, H, b, rhs)
    gmf = (r, gw, logw, psi, ptrial, active, vec, mat, step)
    for p in range(first, last):
        lo = indptr[p]
        hi = indptr[p + 1]
        if hi == lo:
            status[p] = NO_NEIGHBOURS
            continue
        g = grads[lo:hi]  # (0, d) when gradients are not wanted: never written then
        if approximation == RK:
            status[p] = _rk_point(dx[lo:hi], indices[lo:hi], support, shape, want_grad, vals[lo:hi], g,
                                  gw, logw, vec[0], rks)
        else:
            status[p] = _gmf_point(dx[lo:hi], indices[lo:hi], support, shape, normals[p], want_grad,
                                   vals[lo:hi], g, gmf)


@njit(cache=True, parallel=True)
def shape_functions(indptr, indices, dx, support, shape, approximation, normals, want_grad):
    """Shape functions at all points of a neighbour CSR.

    Returns ``values`` (nnz,), ``gradients`` (nnz, d) (an empty (0, d) array when ``want_grad``
    is False: values-only evaluations, e.g. at the smoothing face points, do not hold d zeros per
    entry) and ``status`` (P,) int64 codes. Chunks of :data:`CHUNK` points run in parallel,
    each with one set of scratch arrays.
    """
    npts = indptr.shape[0] - 1
    nnz, d = dx.shape
    vals = np.zeros(nnz)
    grads = np.zeros((nnz if want_grad else 0, d))
    status = np.zeros(npts, dtype=np.int64)
    nchunks = (npts + CHUNK - 1) // CHUNK
    for c in prange(nchunks):
        _chunk(np.int64(c), indptr, indices, dx, support, shape, approximation, normals, want_grad, vals, grads, status)
    return vals, grads, status
