"""Vectorized numba J2 / Johnson-Cook return map (Hencky elasticity), for the explicit FE reference.

Independent of :mod:`spg`. Same formulation as :mod:`references.plasticity` (Simo 1992, CMAME
99:61; Simo & Hughes 1998, section 9.2, in the incremental form): history ``F_n``, elastic left
Cauchy-Green ``be_n``, equivalent plastic strain ``ep_n`` and temperature ``T_n`` per point;
``f = F_{n+1} F_n^-1``, ``be_tr = f be_n f^T``, principal logarithmic elastic strains, radial
return of the Kirchhoff deviator. The eigen-decomposition is a cyclic Jacobi iteration written
here (the numpy module uses LAPACK ``eigh``), so the two implementations share no numerical
code; ``tests/references/test_explicit_fe.py`` and ``tests/verification/test_fe_johnson_cook.py``
cross-check them (and this module against spg's own return map).

Flow stress (Johnson & Cook 1983, Proc. 7th Int. Symp. Ballistics, p. 541)::

    sigma_f = (A + B ep^n) (1 + C ln(max(epdot / eps_dot0, 1))) (1 - T*^m),
    T* = clip((T - T_room) / (T_melt - T_room), 0, 1)

with the rate factor only when ``rate`` is set and the softening factor only when ``thermal``
is set. The rate is that of the step, ``epdot = dg / dt`` (implicit in the return map); the
temperature is the one at the start of the step (isothermal split). The plastic increment
``dg`` solves ``q_tr - 3 G dg - sigma_f(ep_n + dg, dg / dt, T_n) = 0``: closed form for
linear hardening without rate (``n = 1``: ``dg = f_tr / (3 G + B S)``, ``S`` the softening
factor), otherwise a Newton iteration safeguarded by bisection inside the bracket
``[0, f_tr / (3 G)]`` (the residual is positive at 0 and <= 0 at the upper end, since
``sigma_f`` does not decrease with ``dg``), iterated to round-off (step below 1e-15 of the
iterate or the bracket below 1e-16 of its upper end). With the rate term a step ``dt <= 0``
admits no plastic increment (the rate factor is unbounded): elastic trial.

The per-point kernel :func:`point_update` returns the Kirchhoff stress, the new ``be`` and
``ep``, the plastic work density increment ``dw = sum_a tau_a d eps^p_a`` (``= q_{n+1} dg``)
and the Hencky elastic energy density ``psi = K/2 (tr e)^2 + G |dev e|^2`` of the new elastic
log strain; the caller adds the adiabatic heating ``T_{n+1} = T_n + heat dw`` with ``heat =
taylor_quinney / (density heat_capacity)``.

Units: any consistent set (stresses, moduli and ``dw`` in one unit; time; absolute
temperatures).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["point_update", "return_map_batch", "jc_return_map_batch", "jacobi_eigh3", "softening",
           "solve_increment"]


@njit(cache=True)
def jacobi_eigh3(A, lam, Q):
    """Eigenvalues ``lam`` (3,) and eigenvectors (columns of ``Q``) of a symmetric 3x3 ``A``."""
    a = A.copy()
    for i in range(3):
        for j in range(3):
            Q[i, j] = 1.0 if i == j else 0.0
    scale = abs(a[0, 0]) + abs(a[1, 1]) + abs(a[2, 2]) + 1e-300
    for sweep in range(50):
        off = abs(a[0, 1]) + abs(a[0, 2]) + abs(a[1, 2])
        if off <= 1e-17 * scale:
            break
        for p in range(2):
            for q in range(p + 1, 3):
                apq = a[p, q]
                if abs(apq) <= 1e-300:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):  # columns p, q
                    akp = a[k, p]
                    akq = a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(3):  # rows p, q
                    apk = a[p, k]
                    aqk = a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(3):
                    qkp = Q[k, p]
                    qkq = Q[k, q]
                    Q[k, p] = c * qkp - s * qkq
                    Q[k, q] = s * qkp + c * qkq
    for i in range(3):
        lam[i] = a[i, i]


@njit(cache=True)
def _inv3(F, out):
    a, b, c = F[0, 0], F[0, 1], F[0, 2]
    d, e, f = F[1, 0], F[1, 1], F[1, 2]
    g, h, i = F[2, 0], F[2, 1], F[2, 2]
    A = e * i - f * h
    B = -(d * i - f * g)
    C = d * h - e * g
    det = a * A + b * B + c * C
    out[0, 0] = A / det
    out[1, 0] = B / det
    out[2, 0] = C / det
    out[0, 1] = -(b * i - c * h) / det
    out[1, 1] = (a * i - c * g) / det
    out[2, 1] = -(a * h - b * g) / det
    out[0, 2] = (b * f - c * e) / det
    out[1, 2] = -(a * f - c * d) / det
    out[2, 2] = (a * e - b * d) / det
    return det


@njit(cache=True)
def _flow(A, B, n, ep):
    """Hardening part ``A + B ep^n`` (``ep^0 = 1``)."""
    if n == 0.0:
        return A + B
    if ep <= 0.0:
        return A
    return A + B * ep ** n


@njit(cache=True)
def _dflow(B, n, ep):
    """``d (A + B ep^n) / d ep`` (0 at ``ep = 0`` for ``n < 1``: the Newton step is then
    rejected by the bracket and replaced by bisection)."""
    if n == 0.0 or ep <= 0.0:
        return B if n == 1.0 else 0.0
    return B * n * ep ** (n - 1.0)


@njit(cache=True)
def softening(T, T_room, T_melt, m):
    """Thermal softening factor ``1 - T*^m``, ``T* = clip((T - T_room)/(T_melt - T_room), 0, 1)``."""
    Ts = (T - T_room) / (T_melt - T_room)
    if Ts <= 0.0:
        return 1.0
    if Ts >= 1.0:
        return 0.0
    return 1.0 - Ts ** m


@njit(cache=True)
def solve_increment(q_tr, ftr, ep_old, dt, G, A, B, n, C, epsdot0, soft, rate):
    """Plastic increment ``dg > 0`` of ``q_tr - 3 G dg - sigma_f(ep_old + dg, dg / dt) = 0``
    with ``sigma_f = (A + B ep^n) R S``, ``R = 1 + C ln(max(dg / (dt epsdot0), 1))`` (``R = 1``
    without ``rate``), ``S = soft``; ``ftr = q_tr - (A + B ep_old^n) S > 0`` the trial
    overstress. Newton safeguarded by bisection (module docstring)."""
    if n == 1.0 and not rate:
        return ftr / (3.0 * G + B * soft)
    x0 = dt * epsdot0          # rate factor 1 below this increment
    lo = 0.0
    hi = ftr / (3.0 * G)
    x = 0.5 * hi
    for it in range(200):
        h = _flow(A, B, n, ep_old + x)
        R = 1.0
        dR = 0.0
        if rate and x > x0:
            R = 1.0 + C * np.log(x / x0)
            dR = C / x
        g = q_tr - 3.0 * G * x - h * R * soft
        if g > 0.0:
            lo = x
        else:
            hi = x
        dh = _dflow(B, n, ep_old + x)
        xn = x + g / (3.0 * G + (dh * R + h * dR) * soft)
        if not (xn > lo and xn < hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-15 * (abs(x) + 1e-300) or hi - lo <= 1e-16 * hi:
            x = xn
            break
        x = xn
    return x


@njit(cache=True)
def point_update(F_new, F_old, be_old, ep_old, T_old, dt, K, G, jc, rate, thermal, elastic_only,
                 tau, be_new):
    """One point: writes ``tau`` and ``be_new`` (3, 3); returns ``(ep_new, dw, psi)``.

    ``F_new``, ``F_old``, ``be_old`` (3, 3); ``ep_old``, ``T_old`` (absolute) scalars; ``dt``
    the step (time); ``K``, ``G`` bulk and shear moduli; ``jc = (A, B, n, C, epsdot0, m,
    T_room, T_melt)`` the flow stress (module docstring); ``rate``, ``thermal`` its factors;
    ``elastic_only``: the elastic trial (no return).
    """
    A, B, n, C, epsdot0, m, T_room, T_melt = jc
    Finv = np.empty((3, 3))
    _inv3(F_old, Finv)
    f = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                f[i, j] += F_new[i, k] * Finv[k, j]
    fb = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                fb[i, j] += f[i, k] * be_old[k, j]
    bt = np.zeros((3, 3))
    for i in range(3):
        for j in range(i, 3):
            s = 0.0
            for k in range(3):
                s += fb[i, k] * f[j, k]
            bt[i, j] = s
            bt[j, i] = s
    lam2 = np.empty(3)
    Q = np.empty((3, 3))
    jacobi_eigh3(bt, lam2, Q)
    e = np.empty(3)
    for a in range(3):
        e[a] = 0.5 * np.log(lam2[a])
    vol = e[0] + e[1] + e[2]
    s_tr = np.empty(3)
    nrm2 = 0.0
    for a in range(3):
        s_tr[a] = 2.0 * G * (e[a] - vol / 3.0)
        nrm2 += s_tr[a] * s_tr[a]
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
    tau_p = np.empty(3)
    dw = 0.0
    psi = 0.5 * K * vol * vol
    eel = np.empty(3)
    for a in range(3):
        sa = scale * s_tr[a]
        tau_p[a] = press + sa
        deps = 0.0
        if dg > 0.0:
            deps = 1.5 * dg * s_tr[a] / q_tr
        dw += tau_p[a] * deps
        eel[a] = e[a] - deps
        psi += sa * sa / (4.0 * G)
    for i in range(3):
        for j in range(3):
            t = 0.0
            b = 0.0
            for a in range(3):
                t += Q[i, a] * tau_p[a] * Q[j, a]
                b += Q[i, a] * np.exp(2.0 * eel[a]) * Q[j, a]
            tau[i, j] = t
            be_new[i, j] = b
    return ep_old + dg, dw, psi


@njit(cache=True, parallel=True)
def _batch(F_new, F_old, be_old, ep_old, T_old, dt, K, G, jc, rate, thermal, heat,
           tau, be_new, ep_new, T_new, dw, psi):
    for p in prange(F_new.shape[0]):
        t = np.empty((3, 3))
        b = np.empty((3, 3))
        # elastic_only as a run-time False (shape < 0), not the constant: a literal argument
        # would compile point_update a second time, for Literal[bool](False)
        e1, d1, s1 = point_update(F_new[p], F_old[p], be_old[p], ep_old[p], T_old[p], dt, K, G,
                                  jc, rate, thermal, F_new.shape[0] < 0, t, b)
        tau[p] = t
        be_new[p] = b
        ep_new[p] = e1
        T_new[p] = T_old[p] + heat * d1 if thermal else T_old[p]
        dw[p] = d1
        psi[p] = s1


def jc_return_map_batch(F_new, F_old, be_old, ep_old, T_old, dt, *, E, nu, A, B=0.0, n=1.0,
                        C=0.0, eps_dot0=1.0, m=1.0, T_room=293.0, T_melt=1793.0, heat=0.0,
                        rate=False, thermal=False):
    """Vectorized Johnson-Cook update of ``P`` points over one step ``dt`` (time).

    ``F_new``, ``F_old``, ``be_old`` (P, 3, 3); ``ep_old``, ``T_old`` (P,) (absolute
    temperatures); ``heat = taylor_quinney / (density heat_capacity)`` (temperature per unit
    of ``dw``). Returns ``(tau, be_new, ep_new, T_new, dw, psi)``: Kirchhoff stress (P, 3, 3),
    new ``be`` (P, 3, 3), plastic strain, temperature (``T_old + heat dw`` with ``thermal``,
    else ``T_old``), plastic work density increment and elastic energy density (P,).
    """
    F_new = np.ascontiguousarray(F_new, dtype=float)
    P = F_new.shape[0]
    K = E / (3.0 * (1.0 - 2.0 * nu))
    G = E / (2.0 * (1.0 + nu))
    tau = np.empty((P, 3, 3))
    be_new = np.empty((P, 3, 3))
    ep_new = np.empty(P)
    T_new = np.empty(P)
    dw = np.empty(P)
    psi = np.empty(P)
    jc = (float(A), float(B), float(n), float(C), float(eps_dot0), float(m), float(T_room),
          float(T_melt))
    _batch(F_new, np.ascontiguousarray(F_old, dtype=float), np.ascontiguousarray(be_old, dtype=float),
           np.ascontiguousarray(ep_old, dtype=float), np.ascontiguousarray(T_old, dtype=float),
           float(dt), K, G, jc, bool(rate), bool(thermal), float(heat),
           tau, be_new, ep_new, T_new, dw, psi)
    return tau, be_new, ep_new, T_new, dw, psi


def return_map_batch(F_new, F_old, be_old, ep_old, *, E, nu, A, B=0.0, n=1.0):
    """Vectorized J2 update (``A + B ep^n``, no rate, no temperature) of ``P`` points: arrays
    (P, 3, 3), (P, 3, 3), (P, 3, 3), (P,).

    Returns ``(tau, be_new, ep_new, dw, psi)``.
    """
    P = np.shape(F_new)[0]
    tau, be_new, ep_new, _, dw, psi = jc_return_map_batch(
        F_new, F_old, be_old, ep_old, np.zeros(P), 0.0, E=E, nu=nu, A=A, B=B, n=n)
    return tau, be_new, ep_new, dw, psi
