"""Numba kernel: the multiplicative logarithmic (Hencky) return map of Simo (1992).

One kernel serves every material of :mod:`spg.materials` (Hencky elasticity, J2 with linear
isotropic hardening, Johnson-Cook), one material point per ``prange`` iteration.

Per point (Simo 1992, CMAME 99:61; Simo & Hughes 1998, *Computational Inelasticity*, ch. 9):

1. trial elastic left Cauchy-Green tensor ``be_tr = F Cp_inv_n F^T`` (``Cp_inv = I`` for
   elasticity, so ``be_tr = F F^T``);
2. spectral decomposition ``be_tr = sum_a lam_a^2 n_a n_a^T`` (cyclic Jacobi, accurate to
   round-off, also for repeated eigenvalues) and trial principal log strains
   ``e_a = 1/2 ln(lam_a^2)``;
3. trial principal Kirchhoff stresses ``tau_a = lambda tr(e) + 2 mu e_a``; Mises stress
   ``q_tr = sqrt(3/2) |dev tau|``;
4. if ``q_tr > sigma_f(ep_n)``, radial return in principal log-strain space:
   ``q_tr - 3 mu dg - sigma_f(ep_n + dg, dg/dt, T_n) = 0`` for the equivalent plastic strain
   increment ``dg`` (closed form for linear hardening, otherwise a bracketed Newton iteration),
   ``e_a <- e_a - dg * 3/2 * s_a / q_tr``;
5. ``be_{n+1} = sum_a exp(2 e_a) n_a n_a^T``, ``Cp_inv_{n+1} = F^-1 be_{n+1} F^-T``.

Flow stress (Johnson & Cook 1983)::

    sigma_f = (A + B ep^n) * (1 + C ln(max(dg / (dt eps_dot0), 1))) * (1 - T*^m)

with the rate factor only when ``rate`` is set and the softening factor only when ``thermal``
is set (temperature ``T_n`` of the start of the step: isothermal split). Linear isotropic
hardening is ``A = yield stress, B = hardening modulus, n = 1`` with ``linear`` set.

The plastic work increment per unit reference volume is ``dw = tau_{n+1} : d eps^p
= q_{n+1} dg`` and the adiabatic temperature rise ``heat * dw`` with
``heat = taylor_quinney / (density * heat_capacity)``.

Status per point: ``OK``, ``NOT_CONVERGED`` (Newton), ``BAD_F`` (det F <= 0 or non-finite).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

OK = 0
NOT_CONVERGED = 1
BAD_F = 2
#: material points per parallel chunk (scratch allocated once a chunk)
CHUNK = 512


@njit(cache=True, inline="always")
def _jacobi_rotation(app, aqq, apq, apr, aqr, v0p, v1p, v2p, v0q, v1q, v2q):
    """One Jacobi rotation ``a <- J^T a J`` annihilating ``a_pq`` of a symmetric 3x3 (``r`` the
    third index), and ``V <- V J`` on the columns p, q of V.

    Returns the new ``a_pp, a_qq, a_pr, a_qr`` and columns ``V[:, p], V[:, q]``; the operations
    are those of the two one-sided updates ``a <- a J``, ``a <- J^T a`` (symmetric to the bit)."""
    theta = (aqq - app) / (2.0 * apq)
    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
    if theta < 0.0:
        t = -t
    c = 1.0 / np.sqrt(t * t + 1.0)
    s = t * c
    pp = c * app - s * apq  # a J: columns p, q
    qp = c * apq - s * aqq
    pq = s * app + c * apq
    qq = s * apq + c * aqq
    return (c * pp - s * qp, s * pq + c * qq, c * apr - s * aqr, s * apr + c * aqr,
            c * v0p - s * v0q, c * v1p - s * v1q, c * v2p - s * v2q,
            s * v0p + c * v0q, s * v1p + c * v1q, s * v2p + c * v2q)


@njit(cache=True, inline="always")
def _jacobi_eig3(a, w, V):
    """Eigen-decomposition of the symmetric 3x3 ``a`` (read only): ``a = V diag(w) V^T``.

    Cyclic Jacobi on scalars (the matrix stays in registers), sweeps until the off-diagonal
    part is zero or below 1e-40 of the diagonal (in squares)."""
    a00 = a[0, 0]
    a11 = a[1, 1]
    a22 = a[2, 2]
    a01 = a[0, 1]
    a02 = a[0, 2]
    a12 = a[1, 2]
    v00, v01, v02 = 1.0, 0.0, 0.0
    v10, v11, v12 = 0.0, 1.0, 0.0
    v20, v21, v22 = 0.0, 0.0, 1.0
    for sweep in range(50):
        off = a01 * a01 + a02 * a02 + a12 * a12
        dia = a00 * a00 + a11 * a11 + a22 * a22
        if off == 0.0 or off <= 1e-40 * dia:
            break
        if a01 != 0.0:  # (p, q, r) = (0, 1, 2)
            a00, a11, a02, a12, v00, v10, v20, v01, v11, v21 = _jacobi_rotation(
                a00, a11, a01, a02, a12, v00, v10, v20, v01, v11, v21)
            a01 = 0.0
        if a02 != 0.0:  # (0, 2, 1)
            a00, a22, a01, a12, v00, v10, v20, v02, v12, v22 = _jacobi_rotation(
                a00, a22, a02, a01, a12, v00, v10, v20, v02, v12, v22)
            a02 = 0.0
        if a12 != 0.0:  # (1, 2, 0)
            a11, a22, a01, a02, v01, v11, v21, v02, v12, v22 = _jacobi_rotation(
                a11, a22, a12, a01, a02, v01, v11, v21, v02, v12, v22)
            a12 = 0.0
    w[0] = a00
    w[1] = a11
    w[2] = a22
    V[0, 0], V[0, 1], V[0, 2] = v00, v01, v02
    V[1, 0], V[1, 1], V[1, 2] = v10, v11, v12
    V[2, 0], V[2, 1], V[2, 2] = v20, v21, v22


@njit(cache=True, inline="always")
def _flow(ep, dg, dt, A, B, nexp, C, epsdot0, rate, soft):
    """Flow stress and its derivative with respect to the increment ``dg``."""
    if ep > 0.0:
        h = A + B * ep ** nexp
        if nexp == 0.0:
            dh = 0.0
        else:
            dh = B * nexp * ep ** (nexp - 1.0)
    else:
        h = A + (B if nexp == 0.0 else 0.0)
        if nexp == 0.0 or B == 0.0:
            dh = 0.0
        elif nexp == 1.0:
            dh = B
        elif nexp > 1.0:
            dh = 0.0
        else:
            dh = np.inf
    g = 1.0
    dg_ = 0.0
    if rate:
        x = dg / (dt * epsdot0)
        if x > 1.0:
            g = 1.0 + C * np.log(x)
            dg_ = C / dg
    return h * g * soft, (dh * g + h * dg_) * soft


@njit(cache=True)
def _chunk(c, F, history, dt, moduli, flow, flags, newton, out):
    """Points ``c * CHUNK ...`` of :func:`hencky_update`. Its own function, not the body of the
    parallel loop: the parallel kernel stays small, so that numba's parfor passes compile it in
    a fraction of the time (the loop over the points is the same code)."""
    Cp_inv, ep, T = history
    lam, mu = moduli
    A, B, nexp, C, epsdot0, mexp, T_room, T_melt, heat = flow
    plastic, rate, thermal, linear = flags
    tol, maxit = newton
    tau, Cp_inv_new, ep_new, T_new, dw, status = out
    P = F.shape[0]
    # per-point scratch, allocated once a chunk of points
    M = np.empty((3, 3))
    G = np.empty((3, 3))
    V = np.empty((3, 3))
    w = np.empty(3)
    e = np.empty(3)
    for p in range(c * CHUNK, min(P, (c + 1) * CHUNK)):
        status[p] = OK
        dw[p] = 0.0
        # be_tr = F Cp_inv F^T (F F^T for elasticity)
        if plastic:
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += F[p, i, k] * Cp_inv[p, k, j]
                    G[i, j] = acc
        else:
            for i in range(3):
                for j in range(3):
                    G[i, j] = F[p, i, j]
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for k in range(3):
                    acc += G[i, k] * F[p, j, k]
                M[i, j] = acc
        for i in range(3):
            for j in range(i + 1, 3):
                sym = 0.5 * (M[i, j] + M[j, i])
                M[i, j] = sym
                M[j, i] = sym
        detF = (F[p, 0, 0] * (F[p, 1, 1] * F[p, 2, 2] - F[p, 1, 2] * F[p, 2, 1])
                - F[p, 0, 1] * (F[p, 1, 0] * F[p, 2, 2] - F[p, 1, 2] * F[p, 2, 0])
                + F[p, 0, 2] * (F[p, 1, 0] * F[p, 2, 1] - F[p, 1, 1] * F[p, 2, 0]))
        if not (detF > 0.0) or not np.isfinite(detF):
            status[p] = BAD_F
            continue
        _jacobi_eig3(M, w, V)
        bad = False
        for a in range(3):
            if not (w[a] > 0.0) or not np.isfinite(w[a]):
                bad = True
        if bad:
            status[p] = BAD_F
            continue
        for a in range(3):
            e[a] = 0.5 * np.log(w[a])
        tr = e[0] + e[1] + e[2]
        mean = tr / 3.0
        s0 = 2.0 * mu * (e[0] - mean)
        s1 = 2.0 * mu * (e[1] - mean)
        s2 = 2.0 * mu * (e[2] - mean)
        q_tr = np.sqrt(1.5 * (s0 * s0 + s1 * s1 + s2 * s2))
        dg = 0.0
        yielded = False
        if plastic:
            soft = 1.0
            if thermal:
                Ts = (T[p] - T_room) / (T_melt - T_room)
                if Ts < 0.0:
                    Ts = 0.0
                if Ts > 1.0:
                    Ts = 1.0
                soft = 1.0 - Ts ** mexp
            # with a rate term, a zero time step admits no plastic increment (unbounded rate
            # factor): the elastic trial with the committed history (start, reference reset)
            rate_on = rate and dt > 0.0
            sig0, dsig0 = _flow(ep[p], 0.0, dt, A, B, nexp, C, epsdot0, rate_on, soft)
            f = q_tr - sig0
            if f > 0.0 and not (rate and not rate_on):
                yielded = True
                if linear:
                    dg = f / (3.0 * mu + B * soft)
                else:
                    lo = 0.0
                    hi = f / (3.0 * mu)  # residual <= 0 there: sigma_f is nondecreasing in dg
                    x = hi
                    conv = False
                    for it in range(maxit):
                        sig, dsig = _flow(ep[p] + x, x, dt, A, B, nexp, C, epsdot0, rate_on, soft)
                        r = q_tr - 3.0 * mu * x - sig
                        if abs(r) <= tol * q_tr:
                            conv = True
                            break
                        if r > 0.0:
                            lo = x
                        else:
                            hi = x
                        if hi - lo <= 1e-15 * hi:
                            conv = True
                            break
                        dr = -3.0 * mu - dsig
                        xn = x - r / dr
                        if not (xn > lo and xn < hi) or not np.isfinite(xn):
                            xn = 0.5 * (lo + hi)
                        x = xn
                    dg = x
                    if not conv:
                        status[p] = NOT_CONVERGED
                factor = 1.5 * dg / q_tr
                e[0] -= factor * s0
                e[1] -= factor * s1
                e[2] -= factor * s2
                dw[p] = (q_tr - 3.0 * mu * dg) * dg
            ep_new[p] = ep[p] + dg
            if thermal:
                T_new[p] = T[p] + heat * dw[p]
        # Kirchhoff stress, tau = sum_a tau_a n_a n_a^T
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for a in range(3):
                    acc += (lam * tr + 2.0 * mu * e[a]) * V[i, a] * V[j, a]
                tau[p, i, j] = acc
        if plastic:
            if not yielded:
                for i in range(3):
                    for j in range(3):
                        Cp_inv_new[p, i, j] = Cp_inv[p, i, j]
            else:
                # be_{n+1} = V diag(exp(2 e)) V^T; Cp_inv = F^-1 be F^-T
                for i in range(3):
                    for j in range(3):
                        acc = 0.0
                        for a in range(3):
                            acc += np.exp(2.0 * e[a]) * V[i, a] * V[j, a]
                        M[i, j] = acc
                # inverse of F by cofactors
                G[0, 0] = (F[p, 1, 1] * F[p, 2, 2] - F[p, 1, 2] * F[p, 2, 1]) / detF
                G[0, 1] = (F[p, 0, 2] * F[p, 2, 1] - F[p, 0, 1] * F[p, 2, 2]) / detF
                G[0, 2] = (F[p, 0, 1] * F[p, 1, 2] - F[p, 0, 2] * F[p, 1, 1]) / detF
                G[1, 0] = (F[p, 1, 2] * F[p, 2, 0] - F[p, 1, 0] * F[p, 2, 2]) / detF
                G[1, 1] = (F[p, 0, 0] * F[p, 2, 2] - F[p, 0, 2] * F[p, 2, 0]) / detF
                G[1, 2] = (F[p, 0, 2] * F[p, 1, 0] - F[p, 0, 0] * F[p, 1, 2]) / detF
                G[2, 0] = (F[p, 1, 0] * F[p, 2, 1] - F[p, 1, 1] * F[p, 2, 0]) / detF
                G[2, 1] = (F[p, 0, 1] * F[p, 2, 0] - F[p, 0, 0] * F[p, 2, 1]) / detF
                G[2, 2] = (F[p, 0, 0] * F[p, 1, 1] - F[p, 0, 1] * F[p, 1, 0]) / detF
                for i in range(3):
                    for j in range(3):
                        acc = 0.0
                        for k in range(3):
                            for l in range(3):
                                acc += G[i, k] * M[k, l] * G[j, l]
                        Cp_inv_new[p, i, j] = acc
                for i in range(3):
                    for j in range(i + 1, 3):
                        sym = 0.5 * (Cp_inv_new[p, i, j] + Cp_inv_new[p, j, i])
                        Cp_inv_new[p, i, j] = sym
                        Cp_inv_new[p, j, i] = sym


@njit(cache=True, parallel=True)
def hencky_update(F, history, dt, moduli, flow, flags, newton, out):
    """Kirchhoff stress and new history of every point (see the module docstring).

    Arguments (one compile signature: float64 C-contiguous arrays, float tuples, bool flags):

    * ``F`` (P, 3, 3): deformation gradient at the end of the step;
    * ``history = (Cp_inv (P, 3, 3), ep (P,), T (P,))``: the committed history; ``Cp_inv`` and
      ``ep`` are read only if ``plastic``, ``T`` only if ``thermal`` (unused ones may be empty
      arrays of the same rank);
    * ``dt``: time step (time; the rate term uses ``dg / dt``);
    * ``moduli = (lam, mu)``: 3D Lame parameters (stress);
    * ``flow = (A, B, nexp, C, epsdot0, mexp, T_room, T_melt, heat)``: flow-stress parameters
      (module docstring; ``heat = taylor_quinney / (density heat_capacity)``, temperature per
      stress);
    * ``flags = (plastic, rate, thermal, linear)``: the effects and the closed-form return for
      linear hardening;
    * ``newton = (tol, maxit)``: Newton tolerance on the residual relative to ``q_tr``, iteration
      cap (int);
    * ``out = (tau (P, 3, 3), Cp_inv_new (P, 3, 3), ep_new (P,), T_new (P,), dw (P,),
      status (P,) int64)``: written; the outputs of the unused history are not written.
    """
    P = F.shape[0]
    for c in prange((P + CHUNK - 1) // CHUNK):
        _chunk(np.int64(c), F, history, dt, moduli, flow, flags, newton, out)
