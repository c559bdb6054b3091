"""Numba kernels: the cubic B-spline window and its gradient (box and spherical supports).

All functions are njit helpers called from other numba modules (:func:`windows`: all
neighbours of a point at once). A support is
described per particle and per axis by half-widths ``a[k] > 0``; a point ``x`` is inside the
support of particle J when

* box support:       ``|x_k - X_Jk| < a_Jk`` for every axis k (tensor-product window),
* spherical support: ``sum_k ((x_k - X_Jk) / a_Jk)^2 < 1``.

The window is normalised so that ``phi(0) = 2/3``; the normalisation cancels in every
shape function spg builds.
"""
from __future__ import annotations

import numpy as np
from numba import njit

BOX = 0
SPHERE = 1
#: supports in a per-particle frame (the adaptive kernel, :mod:`spg.approximation.frames`): the
#: window of particle J is that of a unit box / sphere in ``r = A_J^-1 (x - X_J)``, and
#: ``support[J]`` holds the bounding half-widths (d) followed by ``A_J^-1`` row by row (d * d)
BOX_FRAME = 2
SPHERE_FRAME = 3


@njit(cache=True, inline="always")
def cubic(z):
    """Cubic B-spline of the normalised distance ``z >= 0`` (zero for ``z >= 1``).

    Both pieces are evaluated and one is selected: no branch on ``z`` to mispredict."""
    inner = 2.0 / 3.0 - 4.0 * z * z + 4.0 * z * z * z
    t = 1.0 - z  # 4/3 (1 - z)^3, written without cancellation near z = 1
    outer = 4.0 / 3.0 * t * t * t
    return inner if z <= 0.5 else (outer if z < 1.0 else 0.0)


@njit(cache=True, inline="always")
def cubic_dz(z):
    """Derivative of :func:`cubic` with respect to ``z`` (both pieces evaluated, one selected)."""
    inner = -8.0 * z + 12.0 * z * z
    t = 1.0 - z
    outer = -4.0 * t * t
    return inner if z <= 0.5 else (outer if z < 1.0 else 0.0)


@njit(cache=True)
def window(dx, a, shape, grad):
    """Window value ``w(x - X_J)`` and, into ``grad`` (d,), its gradient with respect to ``x``.

    ``dx`` (d,) is ``x - X_J``, ``a`` (d,) the support half-widths of particle J.
    """
    d = dx.shape[0]
    if shape == BOX:
        val = 1.0
        for k in range(d):
            z = abs(dx[k]) / a[k]
            if z >= 1.0:
                for m in range(d):
                    grad[m] = 0.0
                return 0.0
            val *= cubic(z)
        for m in range(d):
            sgn = 1.0 if dx[m] >= 0.0 else -1.0
            g = cubic_dz(abs(dx[m]) / a[m]) * sgn / a[m]
            for k in range(d):
                if k != m:
                    g *= cubic(abs(dx[k]) / a[k])
            grad[m] = g
        return val
    s = 0.0
    for k in range(d):
        t = dx[k] / a[k]
        s += t * t
    z = np.sqrt(s)
    if z >= 1.0:
        for m in range(d):
            grad[m] = 0.0
        return 0.0
    val = cubic(z)
    if z > 0.0:
        dz = cubic_dz(z) / z
        for m in range(d):
            grad[m] = dz * dx[m] / (a[m] * a[m])
    else:
        for m in range(d):
            grad[m] = 0.0
    return val


@njit(cache=True)
def windows(dx, nbr, support, shape, w, grad, want_grad):
    """Window values ``w[j] = w(x - X_J)`` (n,) of the rows of ``dx`` (n, d) = x - X_J, with
    ``J = nbr[j]`` and half-widths ``support[J]``, and, if ``want_grad``, their gradients into
    ``grad`` (n, d) (not touched otherwise). The arithmetic of :func:`window`, row by row, with
    no per-row array views."""
    n, d = dx.shape
    if shape >= BOX_FRAME:
        _frame_windows(dx, nbr, support, shape, w, grad, want_grad)
        return
    for j in range(n):
        J = nbr[j]
        if shape == BOX:
            val = 1.0
            outside = False
            for k in range(d):
                z = abs(dx[j, k]) / support[J, k]
                if z >= 1.0:
                    outside = True
                    break
                val *= cubic(z)
            if outside:
                w[j] = 0.0
                if want_grad:
                    for m in range(d):
                        grad[j, m] = 0.0
                continue
            w[j] = val
            if want_grad:
                for m in range(d):
                    sgn = 1.0 if dx[j, m] >= 0.0 else -1.0
                    g = cubic_dz(abs(dx[j, m]) / support[J, m]) * sgn / support[J, m]
                    for k in range(d):
                        if k != m:
                            g *= cubic(abs(dx[j, k]) / support[J, k])
                    grad[j, m] = g
            continue
        s = 0.0
        for k in range(d):
            t = dx[j, k] / support[J, k]
            s += t * t
        z = np.sqrt(s)
        if z >= 1.0:
            w[j] = 0.0
            if want_grad:
                for m in range(d):
                    grad[j, m] = 0.0
            continue
        w[j] = cubic(z)
        if want_grad:
            if z > 0.0:
                dz = cubic_dz(z) / z
                for m in range(d):
                    grad[j, m] = dz * dx[j, m] / (support[J, m] * support[J, m])
            else:
                for m in range(d):
                    grad[j, m] = 0.0


@njit(cache=True)
def _frame_windows(dx, nbr, support, shape, w, grad, want_grad):
    """:func:`windows` for supports in per-particle frames (``shape`` BOX_FRAME or SPHERE_FRAME):
    ``r = A_J^-1 dx``, the unit window of ``r``, and ``grad_x w = A_J^-T grad_r w``."""
    n, d = dx.shape
    r = np.empty(3)
    gr = np.empty(3)
    for j in range(n):
        J = nbr[j]
        for k in range(d):
            t = 0.0
            for m in range(d):
                t += support[J, d + k * d + m] * dx[j, m]
            r[k] = t
        if shape == BOX_FRAME:
            val = 1.0
            outside = False
            for k in range(d):
                z = abs(r[k])
                if z >= 1.0:
                    outside = True
                    break
                val *= cubic(z)
            if outside:
                val = 0.0
            elif want_grad:
                for m in range(d):
                    sgn = 1.0 if r[m] >= 0.0 else -1.0
                    g = cubic_dz(abs(r[m])) * sgn
                    for k in range(d):
                        if k != m:
                            g *= cubic(abs(r[k]))
                    gr[m] = g
        else:
            q = 0.0
            for k in range(d):
                q += r[k] * r[k]
            z = np.sqrt(q)
            outside = z >= 1.0
            val = 0.0 if outside else cubic(z)
            if want_grad and not outside:
                dz = cubic_dz(z) / z if z > 0.0 else 0.0
                for m in range(d):
                    gr[m] = dz * r[m]
        w[j] = val
        if want_grad:
            for m in range(d):
                g = 0.0
                if not outside:
                    for k in range(d):
                        g += support[J, d + k * d + m] * gr[k]
                grad[j, m] = g
