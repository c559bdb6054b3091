"""Numba kernels of the explicit engine (array code only).

All kernels read the integration seam (:class:`spg.integration.discretization.IntegrationPoints`): CSR
rows ``indptr``/``indices`` per point with trial and test gradients ``(nnz, d)`` in the
reference configuration, weights, the consistency / stabilization split ``n_cons`` and the
``anchor`` of every stabilization point. Nothing here knows which scheme made the points.

* :func:`deformation_gradients`: ``F_p = I + sum_J d_J (x) grad Psi_J(x_p)`` and ``det F_p`` at
  every point (3x3; plane strain has ``F_33 = 1``);
* :func:`elastic_stabilization`: co-rotational elastic stabilization stress
  ``R [C_stab : sym(R^T (F_s - F_a))]`` with ``R`` the rotation of ``F_a`` (polar decomposition);
* :func:`tangent_stabilization`: the same in incremental form with the anchor's
  elastic-plastic (Mises) continuum tangent, carried as a co-rotated stress;
* :func:`material_stabilization`: stress difference ``P_s - P_a`` (optionally its deviator);
* :func:`point_loads` and :func:`gather_forces`: internal force
  ``f_J = sum_c w_c P_c grad Psi_J(x_c) + beta sum_s w_s Pst_s (grad Psi_J(x_s) - grad Psi_J(x_a))``
  (SPG with multiple stress points: Wu, Wu, Liu, Wang 2018, FEAD 146), written as per-point
  loads ``T_p`` gathered column-wise (a transposed CSR), so that no two threads write the same
  particle;
* :func:`first_piola`: ``P = tau F^-T`` and the Cauchy stress ``tau / J`` (``tau`` per volume of
  the current reference);
* :func:`mean_row_defect`, :func:`consistency_from_means`, :func:`fold_consistency_loads`: where
  every consistency gradient row is the weighted mean of its group's stabilization rows
  (smoothing schemes), F at the consistency points is that mean of the stabilization points' F
  and their loads are folded onto the stabilization points, so kinematics and gather stream
  the stabilization rows only (the same sums regrouped: equal to round-off).

Every kernel is ``parallel=True`` with ``prange`` over points, groups or particle columns, each
iteration writing only its own rows (no races, results independent of the thread count). Kernels
that need per-point 3x3 scratch allocate it once per chunk of :data:`CHUNK` points, not per point.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _det3(F):
    """det of a 3x3 (cofactor expansion along the first row)."""
    return (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
            - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
            + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))


@njit(cache=True, parallel=True)
def deformation_gradients(indptr, indices, trial, d, F, J):
    """F (P, 3, 3) at every point from the coefficients d (N, dim), and J (P,) = det F.

    One row of the CSR per point (a point writes only its own F and J: no races).
    """
    P = indptr.shape[0] - 1
    dim = trial.shape[1]
    for p in prange(P):
        h00 = 0.0
        h01 = 0.0
        h02 = 0.0
        h10 = 0.0
        h11 = 0.0
        h12 = 0.0
        h20 = 0.0
        h21 = 0.0
        h22 = 0.0
        if dim == 2:
            for q in range(indptr[p], indptr[p + 1]):
                k = indices[q]
                d0 = d[k, 0]
                d1 = d[k, 1]
                g0 = trial[q, 0]
                g1 = trial[q, 1]
                h00 += d0 * g0
                h01 += d0 * g1
                h10 += d1 * g0
                h11 += d1 * g1
        else:
            for q in range(indptr[p], indptr[p + 1]):
                k = indices[q]
                d0 = d[k, 0]
                d1 = d[k, 1]
                d2 = d[k, 2]
                g0 = trial[q, 0]
                g1 = trial[q, 1]
                g2 = trial[q, 2]
                h00 += d0 * g0
                h01 += d0 * g1
                h02 += d0 * g2
                h10 += d1 * g0
                h11 += d1 * g1
                h12 += d1 * g2
                h20 += d2 * g0
                h21 += d2 * g1
                h22 += d2 * g2
        Fp = F[p]
        Fp[0, 0] = h00 + 1.0
        Fp[0, 1] = h01
        Fp[0, 2] = h02
        Fp[1, 0] = h10
        Fp[1, 1] = h11 + 1.0
        Fp[1, 2] = h12
        Fp[2, 0] = h20
        Fp[2, 1] = h21
        Fp[2, 2] = h22 + 1.0
        J[p] = _det3(Fp)


@njit(cache=True, parallel=True)
def first_piola(F, tau, J_acc, P_out, sigma_out, J_out, bad):
    """P = tau_r F^-T (P, 3, 3) and the Cauchy stress sigma = tau_r / J with
    ``tau_r = tau / J_acc`` (P,) (the Kirchhoff stress per volume of the current reference);
    J_out = det F; bad[p] = 1 where J <= 0 or not finite."""
    n = F.shape[0]
    for p in prange(n):
        a = F[p]
        c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
        c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
        c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
        c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
        c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
        c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
        c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
        c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
        c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
        J_out[p] = det
        if not (det > 0.0) or not np.isfinite(det):
            bad[p] = 1
            for i in range(3):
                for j in range(3):
                    P_out[p, i, j] = 0.0
                    sigma_out[p, i, j] = 0.0
            continue
        bad[p] = 0
        # F^-T = cofactor / det
        inv = 1.0 / det
        k00 = c00 * inv
        k01 = c01 * inv
        k02 = c02 * inv
        k10 = c10 * inv
        k11 = c11 * inv
        k12 = c12 * inv
        k20 = c20 * inv
        k21 = c21 * inv
        k22 = c22 * inv
        ja = J_acc[p]
        for i in range(3):
            t0 = tau[p, i, 0] / ja
            t1 = tau[p, i, 1] / ja
            t2 = tau[p, i, 2] / ja
            P_out[p, i, 0] = 0.0 + t0 * k00 + t1 * k10 + t2 * k20
            P_out[p, i, 1] = 0.0 + t0 * k01 + t1 * k11 + t2 * k21
            P_out[p, i, 2] = 0.0 + t0 * k02 + t1 * k12 + t2 * k22
            sigma_out[p, i, 0] = t0 * inv
            sigma_out[p, i, 1] = t1 * inv
            sigma_out[p, i, 2] = t2 * inv


@njit(cache=True, inline="always")
def _rotation(F, dim, R, X, Y):
    """Rotation factor of the polar decomposition F = R U (det F > 0); X, Y (3, 3) scratch.

    2D: closed form from the in-plane block. 3D: scaled Newton iteration
    ``X <- (g X + X^-T / g) / 2`` with ``g = |det X|^(-1/3)`` (Higham 1986), quadratically
    convergent; stops at round-off.
    """
    for i in range(3):
        for j in range(3):
            R[i, j] = 1.0 if i == j else 0.0
    if dim == 2:
        th = np.arctan2(F[1, 0] - F[0, 1], F[0, 0] + F[1, 1])
        c = np.cos(th)
        s = np.sin(th)
        R[0, 0] = c
        R[0, 1] = -s
        R[1, 0] = s
        R[1, 1] = c
        return
    for i in range(3):
        for j in range(3):
            X[i, j] = F[i, j]
    for it in range(30):
        c00 = X[1, 1] * X[2, 2] - X[1, 2] * X[2, 1]
        c01 = X[1, 2] * X[2, 0] - X[1, 0] * X[2, 2]
        c02 = X[1, 0] * X[2, 1] - X[1, 1] * X[2, 0]
        c10 = X[0, 2] * X[2, 1] - X[0, 1] * X[2, 2]
        c11 = X[0, 0] * X[2, 2] - X[0, 2] * X[2, 0]
        c12 = X[0, 1] * X[2, 0] - X[0, 0] * X[2, 1]
        c20 = X[0, 1] * X[1, 2] - X[0, 2] * X[1, 1]
        c21 = X[0, 2] * X[1, 0] - X[0, 0] * X[1, 2]
        c22 = X[0, 0] * X[1, 1] - X[0, 1] * X[1, 0]
        det = X[0, 0] * c00 + X[0, 1] * c01 + X[0, 2] * c02
        g = np.abs(det) ** (-1.0 / 3.0)
        h = 1.0 / (g * det)
        Y[0, 0] = c00 * h
        Y[0, 1] = c01 * h
        Y[0, 2] = c02 * h
        Y[1, 0] = c10 * h
        Y[1, 1] = c11 * h
        Y[1, 2] = c12 * h
        Y[2, 0] = c20 * h
        Y[2, 1] = c21 * h
        Y[2, 2] = c22 * h
        diff = 0.0
        for i in range(3):
            for j in range(3):
                nv = 0.5 * (g * X[i, j] + Y[i, j])
                diff = max(diff, abs(nv - X[i, j]))
                X[i, j] = nv
        if diff < 1e-15:
            break
    for i in range(3):
        for j in range(3):
            R[i, j] = X[i, j]


#: points per parallel chunk of the kernels that keep per-point scratch (allocated once a chunk)
CHUNK = 512


@njit(cache=True, parallel=True)
def polar_rotations(F, dim, R_out):
    """Rotations R (P, 3, 3) of the polar decompositions of F (P, 3, 3)."""
    n = F.shape[0]
    for c in prange((n + CHUNK - 1) // CHUNK):
        X = np.empty((3, 3))
        Y = np.empty((3, 3))
        for p in range(c * CHUNK, min(n, (c + 1) * CHUNK)):
            _rotation(F[p], dim, R_out[p], X, Y)


@njit(cache=True, inline="always")
def _corotated_difference(F, R, s, a, dim, E):
    """``E = R^T (F_s - F_a)`` (in-plane ``dim x dim`` block written; E (3, 3)): the
    co-rotated deformation difference of stabilization point ``s`` and its anchor ``a``
    (its symmetric part is the stabilization strain)."""
    for i in range(dim):
        for j in range(dim):
            acc = 0.0
            for m in range(dim):
                acc += R[m, i] * (F[s, m, j] - F[a, m, j])
            E[i, j] = acc


@njit(cache=True, inline="always")
def _rotate_into(R, Sg, dim, Pst, k):
    """``Pst[k] = R Sg`` on the in-plane ``dim x dim`` block (the co-rotated stabilization
    stress back in the spatial frame; the rest of ``Pst[k]`` is left as it is)."""
    for i in range(dim):
        for j in range(dim):
            acc = 0.0
            for m in range(dim):
                acc += R[i, m] * Sg[m, j]
            Pst[k, i, j] = acc


@njit(cache=True, parallel=True)
def elastic_stabilization(F, Ra, n_cons, anchor, dim, lam_s, mu_s, Pst):
    """Co-rotational elastic stabilization stress at the stabilization points.

    ``Pst[s - n_cons] = R_a [lam_s tr(E) 1 + 2 mu_s E]``, ``E = sym(R_a^T (F_s - F_a))``
    (in-plane ``dim x dim``), ``R_a = Ra[a]`` the rotation of the anchor's ``F_a`` (from
    :func:`polar_rotations` of the consistency points). A deviatoric stabilization has
    ``lam_s = -2 mu / dim``. Zero for any rigid motion.
    """
    S = F.shape[0] - n_cons
    for c in prange((S + CHUNK - 1) // CHUNK):
        E = np.zeros((3, 3))
        Sg = np.zeros((3, 3))
        for k in range(c * CHUNK, min(S, (c + 1) * CHUNK)):
            if dim == 3:  # a literal dimension in the inlined body: fixed-length loops the compiler unrolls
                _elastic_stab_point(F, Ra, n_cons, anchor, 3, lam_s, mu_s, Pst, k, E, Sg)
            else:
                _elastic_stab_point(F, Ra, n_cons, anchor, 2, lam_s, mu_s, Pst, k, E, Sg)


@njit(cache=True, inline="always")
def _elastic_stab_point(F, Ra, n_cons, anchor, dim, lam_s, mu_s, Pst, k, E, Sg):
    """One point of :func:`elastic_stabilization` (E, Sg: (3, 3) scratch; their in-plane
    ``dim x dim`` blocks are overwritten before they are read)."""
    s = n_cons + k
    a = anchor[s]
    R = Ra[a]
    _corotated_difference(F, R, s, a, dim, E)
    tr = 0.0
    for i in range(dim):
        tr += E[i, i]
    for i in range(dim):
        for j in range(dim):
            Sg[i, j] = mu_s * (E[i, j] + E[j, i])
        Sg[i, i] += lam_s * tr
    for i in range(3):
        for j in range(3):
            Pst[k, i, j] = 0.0
    _rotate_into(R, Sg, dim, Pst, k)


@njit(cache=True, parallel=True)
def tangent_stabilization(kin, dim, moduli, flow, state, Pst):
    """Incremental co-rotational stabilization with the anchor's elastic-plastic tangent.

    ``E = sym(R_a^T (F_s - F_a))`` as in :func:`elastic_stabilization`; with ``dE = E - E_old``
    the co-rotated stabilization stress is updated as
    ``Sig = Sig_old + lam_s tr(dE) 1 + 2 mu_s dE - 2 mu gamma_a (n_a : dE) n_a``, where
    ``n_a`` (the unit deviator of the anchor's Cauchy stress, spatial, co-rotated here with
    ``R_a^T n R_a``) and ``gamma_a = 3 mu / (3 mu + H)`` while the anchor flows plastically
    (0 otherwise) make ``2 mu (I_dev - gamma n (x) n)`` the continuum elastic-plastic tangent
    of a Mises material. ``Pst = R_a Sig``. Elastic (gamma = 0) and from zero state it equals
    :func:`elastic_stabilization` exactly.

    Argument groups (tuples): ``kin = (F, Ra, n_cons, anchor)`` (F at all points, anchor
    rotations, the consistency count and the anchors), ``moduli = (lam_s, mu_s, mu)``,
    ``flow = (ndir, gamma)`` of the anchors, ``state = (Sig_old, E_old, Sig_new, E_new)``
    the co-rotated stabilization stress and strain, read and written.
    """
    F, Ra, n_cons, anchor = kin
    lam_s, mu_s, mu = moduli
    ndir, gamma = flow
    Sig_old, E_old, Sig_new, E_new = state
    S = F.shape[0] - n_cons
    for c in prange((S + CHUNK - 1) // CHUNK):
        E = np.zeros((3, 3))
        dE = np.zeros((3, 3))
        Sg = np.zeros((3, 3))
        nc = np.zeros((3, 3))
        # the groups built again in the parallel body: an argument tuple captured by the
        # parallel loop would be read through memory at every point (about 6 % slower)
        kin_c = (F, Ra, n_cons, anchor)
        moduli_c = (lam_s, mu_s, mu)
        flow_c = (ndir, gamma)
        state_c = (Sig_old, E_old, Sig_new, E_new)
        for k in range(c * CHUNK, min(S, (c + 1) * CHUNK)):
            if dim == 3:  # literal dimension, as in elastic_stabilization
                _tangent_stab_point(kin_c, 3, moduli_c, flow_c, state_c, Pst, k, E, dE, Sg, nc)
            else:
                _tangent_stab_point(kin_c, 2, moduli_c, flow_c, state_c, Pst, k, E, dE, Sg, nc)


@njit(cache=True, inline="always")
def _tangent_stab_point(kin, dim, moduli, flow, state, Pst, k, E, dE, Sg, nc):
    """One point of :func:`tangent_stabilization` (E, dE, Sg, nc: (3, 3) scratch; Sg is
    zeroed here because all of it is stored, the others' in-plane blocks are overwritten
    before they are read)."""
    F, Ra, n_cons, anchor = kin
    lam_s, mu_s, mu = moduli
    ndir, gamma = flow
    Sig_old, E_old, Sig_new, E_new = state
    s = n_cons + k
    a = anchor[s]
    R = Ra[a]
    _corotated_difference(F, R, s, a, dim, E)
    for i in range(dim):
        for j in range(dim):
            e = 0.5 * (E[i, j] + E[j, i])
            E_new[k, i, j] = e
            dE[i, j] = e - E_old[k, i, j]
    tr = 0.0
    for i in range(dim):
        tr += dE[i, i]
    for i in range(3):
        for j in range(3):
            Sg[i, j] = 0.0
    for i in range(dim):
        for j in range(dim):
            Sg[i, j] = Sig_old[k, i, j] + 2.0 * mu_s * dE[i, j]
        Sg[i, i] += lam_s * tr
    g = gamma[a]
    if g > 0.0:
        for i in range(dim):
            for j in range(dim):
                acc = 0.0
                for m in range(3):
                    for l in range(3):
                        acc += R[m, i] * ndir[a, m, l] * R[l, j]
                nc[i, j] = acc
        nde = 0.0
        for i in range(dim):
            for j in range(dim):
                nde += nc[i, j] * dE[i, j]
        for i in range(dim):
            for j in range(dim):
                Sg[i, j] -= 2.0 * mu * g * nde * nc[i, j]
    for i in range(3):
        for j in range(3):
            Sig_new[k, i, j] = Sg[i, j]
            Pst[k, i, j] = 0.0
    _rotate_into(R, Sg, dim, Pst, k)


@njit(cache=True, parallel=True)
def material_stabilization(Pfull, Ra, n_cons, anchor, dim, deviatoric, Pst):
    """Stress-difference stabilization ``Pst = P_s - P_a``; deviatoric: its deviator in the
    co-rotated frame of the anchor, ``dP - tr(R_a^T dP) / dim R_a`` (objective: unchanged by
    a superposed rotation, unlike the deviator of dP itself)."""
    S = Pfull.shape[0] - n_cons
    for k in prange(S):
        s = n_cons + k
        a = anchor[s]
        for i in range(3):
            for j in range(3):
                Pst[k, i, j] = 0.0
        for i in range(dim):
            for j in range(dim):
                Pst[k, i, j] = Pfull[s, i, j] - Pfull[a, i, j]
        if deviatoric:
            R = Ra[a]
            tr = 0.0
            for i in range(dim):
                for m in range(dim):
                    tr += R[m, i] * Pst[k, m, i]
            for i in range(dim):
                for j in range(dim):
                    Pst[k, i, j] -= tr / dim * R[i, j]


@njit(cache=True, parallel=True)
def point_loads(P, Pst, weight, n_cons, cons_ptr, stab_ptr, anchor, beta, dim, combine, Tc, Ts):
    """Per-point loads: consistency part ``Tc`` (with test gradients) and stabilization part
    ``Ts`` (with trial gradients), both (P_pts, dim, dim), from the first Piola stress ``P``
    (read at the consistency points, at least (n_cons, 3, 3)) and ``Pst`` (S, 3, 3) (the
    in-plane ``dim x dim`` blocks are read).

    ``Tc_c = w_c P_c``; ``Ts_s = beta w_s Pst_s`` and ``Ts_a -= beta w_s Pst_s`` for the
    anchor ``a`` of ``s`` (groups in parallel: a group owns its anchors, so no races).
    ``combine`` (one gradient family, Bubnov-Galerkin): ``Tc <- Tc + Ts`` afterwards.
    """
    G = cons_ptr.shape[0] - 1
    for g in prange(G):
        for c in range(cons_ptr[g], cons_ptr[g + 1]):
            w = weight[c]
            for i in range(dim):
                for j in range(dim):
                    Tc[c, i, j] = w * P[c, i, j]
                    Ts[c, i, j] = 0.0
        for s in range(n_cons + stab_ptr[g], n_cons + stab_ptr[g + 1]):
            a = anchor[s]
            w = beta * weight[s]
            k = s - n_cons
            for i in range(dim):
                for j in range(dim):
                    v = w * Pst[k, i, j]
                    Ts[s, i, j] = v
                    Tc[s, i, j] = 0.0
                    Ts[a, i, j] -= v
        if combine:
            for c in range(cons_ptr[g], cons_ptr[g + 1]):
                for i in range(dim):
                    for j in range(dim):
                        Tc[c, i, j] += Ts[c, i, j]
            for s in range(n_cons + stab_ptr[g], n_cons + stab_ptr[g + 1]):
                for i in range(dim):
                    for j in range(dim):
                        Tc[s, i, j] += Ts[s, i, j]


@njit(cache=True, parallel=True)
def gather_forces(col_ptr, col_row, col_grad, T, f):
    """``f_J = sum_t T_{p(t)} g_t`` over the entries t of column J (one gradient family).

    ``col_ptr`` (N+1,), and per entry in column order: ``col_row`` (nnz,) the point and
    ``col_grad`` (nnz, d) the gradient (a column-ordered copy of the CSR gradients, so the
    loop streams through memory and reads only the per-point loads at random).
    Called once with ``Tc + Ts`` and the trial gradients, or (Petrov-Galerkin) twice.
    """
    N = col_ptr.shape[0] - 1
    dim = col_grad.shape[1]
    for J in prange(N):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for t in range(col_ptr[J], col_ptr[J + 1]):
            p = col_row[t]
            if dim == 2:
                g0 = col_grad[t, 0]
                g1 = col_grad[t, 1]
                a0 += T[p, 0, 0] * g0 + T[p, 0, 1] * g1
                a1 += T[p, 1, 0] * g0 + T[p, 1, 1] * g1
            else:
                g0 = col_grad[t, 0]
                g1 = col_grad[t, 1]
                g2 = col_grad[t, 2]
                a0 += T[p, 0, 0] * g0 + T[p, 0, 1] * g1 + T[p, 0, 2] * g2
                a1 += T[p, 1, 0] * g0 + T[p, 1, 1] * g1 + T[p, 1, 2] * g2
                a2 += T[p, 2, 0] * g0 + T[p, 2, 1] * g1 + T[p, 2, 2] * g2
        f[J, 0] += a0
        f[J, 1] += a1
        if dim == 3:
            f[J, 2] += a2


@njit(cache=True, inline="always")
def _sym3_extreme_eigenvalues(C):
    """Smallest and largest eigenvalue of the symmetric 3x3 ``C`` in closed form (the
    trigonometric solution of the characteristic cubic, Smith 1961, Commun. ACM 4:168):
    with ``m = tr C / 3``, ``B = (C - m I) / p``, ``p = sqrt(|C - m I|^2 / 6)`` the eigenvalues
    are ``m + 2 p cos(phi + 2 pi k / 3)``, ``phi = acos(det B / 2) / 3``. Accurate to a few
    ulps of ``|C|`` (enough for a reset trigger; a repeated eigenvalue gives ``p = 0``)."""
    m = (C[0, 0] + C[1, 1] + C[2, 2]) / 3.0
    a00 = C[0, 0] - m
    a11 = C[1, 1] - m
    a22 = C[2, 2] - m
    a01 = 0.5 * (C[0, 1] + C[1, 0])
    a02 = 0.5 * (C[0, 2] + C[2, 0])
    a12 = 0.5 * (C[1, 2] + C[2, 1])
    q = a01 * a01 + a02 * a02 + a12 * a12
    p2 = (a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * q) / 6.0
    if p2 <= 0.0:
        return m, m
    p = np.sqrt(p2)
    inv = 1.0 / p
    b00 = a00 * inv
    b11 = a11 * inv
    b22 = a22 * inv
    b01 = a01 * inv
    b02 = a02 * inv
    b12 = a12 * inv
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
    if r <= -1.0:
        phi = np.pi / 3.0
    elif r >= 1.0:
        phi = 0.0
    else:
        phi = np.arccos(r) / 3.0
    lmax = m + 2.0 * p * np.cos(phi)
    lmin = m + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    return lmin, lmax


@njit(cache=True, parallel=True)
def incremental_stretch(F, dim, out_stretch, out_J):
    """Smallest and largest principal stretch (square roots of the eigenvalues of C = F^T F)
    and det F of the deformation F relative to the current reference (the reset trigger)."""
    n = F.shape[0]
    for c in prange((n + CHUNK - 1) // CHUNK):
        C = np.empty((3, 3))
        for p in range(c * CHUNK, min(n, (c + 1) * CHUNK)):
            _stretch_point(F, dim, out_stretch, out_J, p, C)


@njit(cache=True, inline="always")
def _stretch_point(F, dim, out_stretch, out_J, p, C):
    """One point of :func:`incremental_stretch` (C: (3, 3) scratch, overwritten)."""
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += F[p, k, i] * F[p, k, j]
            C[i, j] = acc
    # eigenvalue bounds of the symmetric in-plane block
    if dim == 2:
        tr = C[0, 0] + C[1, 1]
        det = C[0, 0] * C[1, 1] - C[0, 1] * C[1, 0]
        disc = max(tr * tr / 4.0 - det, 0.0)
        lmax = tr / 2.0 + np.sqrt(disc)
        lmin = tr / 2.0 - np.sqrt(disc)
    else:
        lmin, lmax = _sym3_extreme_eigenvalues(C)
    out_stretch[p, 0] = np.sqrt(max(lmin, 0.0))
    out_stretch[p, 1] = np.sqrt(max(lmax, 0.0))
    out_J[p] = (F[p, 0, 0] * (F[p, 1, 1] * F[p, 2, 2] - F[p, 1, 2] * F[p, 2, 1])
                - F[p, 0, 1] * (F[p, 1, 0] * F[p, 2, 2] - F[p, 1, 2] * F[p, 2, 0])
                + F[p, 0, 2] * (F[p, 1, 0] * F[p, 2, 1] - F[p, 1, 1] * F[p, 2, 0]))


@njit(cache=True, parallel=True)
def compose(Finc, Facc, out):
    """out_p = Finc_p Facc_p (the deformation from the original configuration)."""
    for p in prange(Finc.shape[0]):
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for k in range(3):
                    acc += Finc[p, i, k] * Facc[p, k, j]
                out[p, i, j] = acc


@njit(cache=True, parallel=True)
def mean_row_defect(indptr, indices, grad, weight, cons_ptr, stab_ptr, n_cons, out):
    """Per group g with one consistency point c and stabilization points s: the largest
    ``|w_c grad_c - sum_s w_s grad_s|`` over the particles and axes, divided by the largest
    ``|w_c grad_c|`` (out (G,); -1 where a group has not exactly one consistency point or no
    stabilization point). Zero to round-off where the consistency row is the weighted mean of
    the group's stabilization rows (smoothing schemes: the divergence theorem on the sub-cells)."""
    G = cons_ptr.shape[0] - 1
    d = grad.shape[1]
    for g in prange(G):
        c = cons_ptr[g]
        s0 = n_cons + stab_ptr[g]
        s1 = n_cons + stab_ptr[g + 1]
        if cons_ptr[g + 1] - c != 1 or s1 == s0:
            out[g] = -1.0
            continue
        m = indptr[c + 1] - indptr[c]
        for s in range(s0, s1):
            m += indptr[s + 1] - indptr[s]
        cols = np.empty(m, dtype=np.int64)
        vals = np.empty((m, d))
        k = 0
        scale = 0.0
        for q in range(indptr[c], indptr[c + 1]):
            cols[k] = indices[q]
            for a in range(d):
                v = weight[c] * grad[q, a]
                vals[k, a] = v
                scale = max(scale, abs(v))
            k += 1
        for s in range(s0, s1):
            for q in range(indptr[s], indptr[s + 1]):
                cols[k] = indices[q]
                for a in range(d):
                    vals[k, a] = -weight[s] * grad[q, a]
                k += 1
        order = np.argsort(cols)
        worst = 0.0
        acc = np.zeros(d)
        for i in range(m):
            j = order[i]
            for a in range(d):
                acc[a] += vals[j, a]
            if i == m - 1 or cols[order[i + 1]] != cols[j]:
                for a in range(d):
                    worst = max(worst, abs(acc[a]))
                    acc[a] = 0.0
        out[g] = worst / scale if scale > 0.0 else 0.0


@njit(cache=True, parallel=True)
def consistency_from_means(F, J, weight, cons_ptr, stab_ptr, n_cons):
    """``F_c = I + sum_s (w_s / w_c) (F_s - I)`` and ``J_c = det F_c`` at the consistency point
    c of every group from its stabilization points s (valid where the consistency gradient row
    is the weighted mean of the stabilization rows, :func:`mean_row_defect`)."""
    G = cons_ptr.shape[0] - 1
    for g in prange(G):
        c = cons_ptr[g]
        inv = 1.0 / weight[c]
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for s in range(n_cons + stab_ptr[g], n_cons + stab_ptr[g + 1]):
                    acc += weight[s] * (F[s, i, j] - (1.0 if i == j else 0.0))
                F[c, i, j] = acc * inv + (1.0 if i == j else 0.0)
        J[c] = _det3(F[c])


@njit(cache=True, parallel=True)
def fold_consistency_loads(T, weight, cons_ptr, stab_ptr, n_cons, dim):
    """Move the load of every consistency point c onto its group's stabilization points,
    ``T_s += (w_s / w_c) T_c`` (where ``grad_c = sum_s (w_s / w_c) grad_s``, the same force),
    so that the gather runs over the stabilization rows only."""
    G = cons_ptr.shape[0] - 1
    for g in prange(G):
        c = cons_ptr[g]
        inv = 1.0 / weight[c]
        for s in range(n_cons + stab_ptr[g], n_cons + stab_ptr[g + 1]):
            r = weight[s] * inv
            for i in range(dim):
                for j in range(dim):
                    T[s, i, j] += r * T[c, i, j]


@njit(cache=True, parallel=True)
def step_work(F_old, F_new, P_old, P_new, Pst_old, Pst_new, weight, anchor, n_cons, dim, partial):
    """Work increments of one step by the trapezoidal rule (in-plane ``dim x dim`` blocks):
    ``partial[c, 0] = sum_p w_p (P_old + P_new) / 2 : (F_new - F_old)`` over the consistency
    points of chunk ``c`` and ``partial[c, 1] = sum_s w_s (Pst_old + Pst_new) / 2 : (dF_s - dF_a)``
    over its stabilization points (``a`` the anchor, ``dF = F_new - F_old``), chunks of
    :data:`CHUNK` points (partial (n_chunks, 2); summed by the caller in chunk order, so the
    result does not depend on the thread count)."""
    P = F_new.shape[0]
    nch = partial.shape[0]
    for c in prange(nch):
        wc = 0.0
        ws = 0.0
        for p in range(c * CHUNK, min(P, (c + 1) * CHUNK)):
            w = weight[p]
            acc = 0.0
            if p < n_cons:
                for i in range(dim):
                    for j in range(dim):
                        acc += 0.5 * (P_new[p, i, j] + P_old[p, i, j]) * (F_new[p, i, j] - F_old[p, i, j])
                wc += w * acc
            else:
                a = anchor[p]
                k = p - n_cons
                for i in range(dim):
                    for j in range(dim):
                        dd = (F_new[p, i, j] - F_old[p, i, j]) - (F_new[a, i, j] - F_old[a, i, j])
                        acc += 0.5 * (Pst_new[k, i, j] + Pst_old[k, i, j]) * dd
                ws += w * acc
        partial[c, 0] = wc
        partial[c, 1] = ws


@njit(cache=True, parallel=True)
def flow_directions(sig, flowing, H, mu, ndir, gamma):
    """Per anchor ``p`` (the first ``gamma.shape[0]`` points of ``sig``): the unit deviator
    ``ndir[p] = dev(sig_p) / |dev(sig_p)|`` (zero where the deviator vanishes) and the tangent
    factor ``gamma[p] = 3 mu / (3 mu + H_p)`` where the point flowed plastically (0 otherwise)."""
    n = gamma.shape[0]
    for p in prange(n):
        m = (sig[p, 0, 0] + sig[p, 1, 1] + sig[p, 2, 2]) / 3.0
        nrm2 = 0.0
        for i in range(3):
            for j in range(3):
                v = sig[p, i, j] - (m if i == j else 0.0)
                ndir[p, i, j] = v
                nrm2 += v * v
        nrm = np.sqrt(nrm2)
        inv = 1.0 / nrm if nrm > 0.0 else 0.0
        for i in range(3):
            for j in range(3):
                ndir[p, i, j] *= inv
        gamma[p] = 3.0 * mu / (3.0 * mu + H[p]) if flowing[p] else 0.0
