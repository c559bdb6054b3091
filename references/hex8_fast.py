"""Optimized explicit internal forces of trilinear hexahedra: the speed references of issues 7
and 17 (elastic :class:`Hex8Force`; J2 with F-bar :class:`Hex8J2FbarForce`, below).

Independent of :mod:`spg` (nothing imported from it). Trilinear hexahedra (hex8) with 2x2x2
Gauss points, total Lagrangian, isotropic Hencky elasticity:

    F_g = sum_a x_a (x) grad_0 N_a(xi_g)            (reference gradients stored once)
    b = F F^T = sum_k lam_k^2 n_k n_k^T             (cyclic Jacobi, to round-off)
    tau = sum_k (K ln J + 2 G dev(e)_k) n_k n_k^T,  e_k = ln lam_k
    P = tau F^-T,   f_a = sum_g w_g P_g grad_0 N_a(xi_g)

This is the elastic range of the force of :class:`references.explicit_fe.Forces` without
F-bar (``fbar=False``), with its arithmetic in its order except in the Jacobi sweeps: here the
annihilated entry is set to zero and the matrix kept symmetric (``explicit_fe`` keeps the
round-off residue of ``a_pq``). Both eigen-decompositions are accurate to round-off of ``b``
(entries ~ 1), so the log strains, and the nodal forces, agree to about ``1e-16 / strain``
relative (1e-13 at strains of 1e-3). After steps that committed a history ``Forces`` forms
``b`` as ``F F_old^-1 b_old F_old^-T F^T``: equal to the same round-off.

What makes it fast (compared with ``explicit_fe._element_forces`` + ``_scatter``):

* one compiled call per force (:func:`hex8_forces`): a ``prange`` over elements computes the
  element forces into a preallocated buffer, then a ``prange`` over nodes gathers them through
  the node -> (element, corner) incidence list (race-free: every thread writes its own nodes;
  incidences in element order, so the sum is the one of the sequential scatter);
* no allocation in the hot call: ``F``, ``b``, the eigen-decomposition, ``tau`` and ``P`` live in
  scalars (registers), the outputs are preallocated by :class:`Hex8Force`;
* no history, no plasticity branch, no energy sums.

The cost is dominated by the Jacobi eigen-decomposition at the 8 Gauss points (the same
algorithm as the Hencky update of the library under test), not by the kinematics or the
force assembly (8 nodes per Gauss point).

:class:`Hex8J2FbarForce` (:func:`hex8_j2_fbar_forces`) is the same design with J2
plasticity (Hencky return map of Simo 1992, CMAME 99:61, linear isotropic hardening in closed
form) and F-bar (de Souza Neto et al. 1996, IJSS 33:3277; ``F_bar = (J_e / J)^(1/3) F``, the
Kirchhoff stress of ``F_bar`` with the element's mean-dilatation pressure ``(J / J_e) <p>``,
as :class:`references.explicit_fe.Forces`): per element three passes over the Gauss points
(kinematics and ``J``; return map; forces) with the per-point ``F^-1`` and stress in
preallocated work arrays, the history as the symmetric ``Cp^-1`` of ``F_bar`` (6 numbers)
and ``ep``, the symmetric Jacobi sweep above; no energy sums, no temperature, no elastic
trial. It is the yardstick of issue 17: ``explicit_fe`` per node and step within 1.5 times
its force per node (``references/fe_speed.py`` measures both).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["Hex8Force", "Hex8J2FbarForce", "hex8_forces", "hex8_j2_fbar_forces", "hencky_tau",
           "node_incidence"]


@njit(cache=True, inline="always")
def _rotate(app, aqq, apq, apr, aqr, v0p, v1p, v2p, v0q, v1q, v2q):
    """Jacobi rotation annihilating ``a_pq`` of a symmetric 3x3 (``r`` the third index):
    new ``a_pp, a_qq, a_pr, a_qr`` and the columns p, q of the eigenvector matrix."""
    theta = (aqq - app) / (2.0 * apq)
    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
    if theta < 0.0:
        t = -t
    c = 1.0 / np.sqrt(t * t + 1.0)
    s = t * c
    pp = c * app - s * apq
    qp = c * apq - s * aqq
    pq = s * app + c * apq
    qq = s * apq + c * aqq
    return (c * pp - s * qp, s * pq + c * qq, c * apr - s * aqr, s * apr + c * aqr,
            c * v0p - s * v0q, c * v1p - s * v1q, c * v2p - s * v2q,
            s * v0p + c * v0q, s * v1p + c * v1q, s * v2p + c * v2q)


@njit(cache=True, inline="always")
def _eigh3(a00, a11, a22, a01, a02, a12):
    """Eigenvalues and eigenvectors (columns) of a symmetric 3x3 by cyclic Jacobi; stops when
    the off-diagonal sum of magnitudes is below 1e-17 of the diagonal one. Returns
    ``(w0, w1, w2, v00, v01, v02, v10, v11, v12, v20, v21, v22)`` with ``V[i, k]`` = v_ik."""
    v00, v01, v02 = 1.0, 0.0, 0.0
    v10, v11, v12 = 0.0, 1.0, 0.0
    v20, v21, v22 = 0.0, 0.0, 1.0
    scale = abs(a00) + abs(a11) + abs(a22) + 1e-300
    for sweep in range(50):
        off = abs(a01) + abs(a02) + abs(a12)
        if off <= 1e-17 * scale:
            break
        if abs(a01) > 1e-300:  # (p, q, r) = (0, 1, 2)
            a00, a11, a02, a12, v00, v10, v20, v01, v11, v21 = _rotate(
                a00, a11, a01, a02, a12, v00, v10, v20, v01, v11, v21)
            a01 = 0.0
        if abs(a02) > 1e-300:  # (0, 2, 1)
            a00, a22, a01, a12, v00, v10, v20, v02, v12, v22 = _rotate(
                a00, a22, a02, a01, a12, v00, v10, v20, v02, v12, v22)
            a02 = 0.0
        if abs(a12) > 1e-300:  # (1, 2, 0)
            a11, a22, a01, a02, v01, v11, v21, v02, v12, v22 = _rotate(
                a11, a22, a12, a01, a02, v01, v11, v21, v02, v12, v22)
            a12 = 0.0
    return a00, a11, a22, v00, v01, v02, v10, v11, v12, v20, v21, v22


@njit(cache=True, inline="always")
def _hencky(f00, f01, f02, f10, f11, f12, f20, f21, f22, K, G):
    """Hencky Kirchhoff stress of F (row-major scalars): the 9 entries of tau, row-major."""
    b00 = 0.0 + f00 * f00 + f01 * f01 + f02 * f02
    b01 = 0.0 + f00 * f10 + f01 * f11 + f02 * f12
    b02 = 0.0 + f00 * f20 + f01 * f21 + f02 * f22
    b11 = 0.0 + f10 * f10 + f11 * f11 + f12 * f12
    b12 = 0.0 + f10 * f20 + f11 * f21 + f12 * f22
    b22 = 0.0 + f20 * f20 + f21 * f21 + f22 * f22
    w0, w1, w2, q00, q01, q02, q10, q11, q12, q20, q21, q22 = _eigh3(b00, b11, b22, b01, b02, b12)
    e0 = 0.5 * np.log(w0)
    e1 = 0.5 * np.log(w1)
    e2 = 0.5 * np.log(w2)
    vol = e0 + e1 + e2
    press = K * vol
    t0 = press + 2.0 * G * (e0 - vol / 3.0)
    t1 = press + 2.0 * G * (e1 - vol / 3.0)
    t2 = press + 2.0 * G * (e2 - vol / 3.0)
    return (0.0 + q00 * t0 * q00 + q01 * t1 * q01 + q02 * t2 * q02,
            0.0 + q00 * t0 * q10 + q01 * t1 * q11 + q02 * t2 * q12,
            0.0 + q00 * t0 * q20 + q01 * t1 * q21 + q02 * t2 * q22,
            0.0 + q10 * t0 * q00 + q11 * t1 * q01 + q12 * t2 * q02,
            0.0 + q10 * t0 * q10 + q11 * t1 * q11 + q12 * t2 * q12,
            0.0 + q10 * t0 * q20 + q11 * t1 * q21 + q12 * t2 * q22,
            0.0 + q20 * t0 * q00 + q21 * t1 * q01 + q22 * t2 * q02,
            0.0 + q20 * t0 * q10 + q21 * t1 * q11 + q22 * t2 * q12,
            0.0 + q20 * t0 * q20 + q21 * t1 * q21 + q22 * t2 * q22)


@njit(cache=True)
def hencky_tau(F, K, G, tau):
    """Hencky Kirchhoff stress ``tau`` (P, 3, 3) of ``F`` (P, 3, 3) (for tests)."""
    for p in range(F.shape[0]):
        r = _hencky(F[p, 0, 0], F[p, 0, 1], F[p, 0, 2], F[p, 1, 0], F[p, 1, 1], F[p, 1, 2],
                    F[p, 2, 0], F[p, 2, 1], F[p, 2, 2], K, G)
        for k in range(9):
            tau[p, k // 3, k % 3] = r[k]


@njit(cache=True)
def _element(e, x, conn, dNdX, w0, K, G, fe):
    """Forces ``fe[e]`` of element ``e`` (:func:`hex8_forces`; its own function: the parallel
    kernel stays small, so that numba's parfor passes compile it in a fraction of the time)."""
    for a in range(8):
        fe[e, a, 0] = 0.0
        fe[e, a, 1] = 0.0
        fe[e, a, 2] = 0.0
    for g in range(8):
        f00 = 0.0
        f01 = 0.0
        f02 = 0.0
        f10 = 0.0
        f11 = 0.0
        f12 = 0.0
        f20 = 0.0
        f21 = 0.0
        f22 = 0.0
        for a in range(8):
            n = conn[e, a]
            x0 = x[n, 0]
            x1 = x[n, 1]
            x2 = x[n, 2]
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
        t00, t01, t02, t10, t11, t12, t20, t21, t22 = _hencky(f00, f01, f02, f10, f11, f12,
                                                              f20, f21, f22, K, G)
        # F^-1 by cofactors (i_jk = (F^-1)_jk)
        A = f11 * f22 - f12 * f21
        B = -(f10 * f22 - f12 * f20)
        C = f10 * f21 - f11 * f20
        det = f00 * A + f01 * B + f02 * C
        i00 = A / det
        i10 = B / det
        i20 = C / det
        i01 = -(f01 * f22 - f02 * f21) / det
        i11 = (f00 * f22 - f02 * f20) / det
        i21 = -(f00 * f21 - f01 * f20) / det
        i02 = (f01 * f12 - f02 * f11) / det
        i12 = -(f00 * f12 - f02 * f10) / det
        i22 = (f00 * f11 - f01 * f10) / det
        # P = tau F^-T: P_ij = sum_k tau_ik (F^-1)_jk
        p00 = 0.0 + t00 * i00 + t01 * i01 + t02 * i02
        p01 = 0.0 + t00 * i10 + t01 * i11 + t02 * i12
        p02 = 0.0 + t00 * i20 + t01 * i21 + t02 * i22
        p10 = 0.0 + t10 * i00 + t11 * i01 + t12 * i02
        p11 = 0.0 + t10 * i10 + t11 * i11 + t12 * i12
        p12 = 0.0 + t10 * i20 + t11 * i21 + t12 * i22
        p20 = 0.0 + t20 * i00 + t21 * i01 + t22 * i02
        p21 = 0.0 + t20 * i10 + t21 * i11 + t22 * i12
        p22 = 0.0 + t20 * i20 + t21 * i21 + t22 * i22
        wg = w0[e, g]
        for a in range(8):
            d0 = dNdX[e, g, a, 0]
            d1 = dNdX[e, g, a, 1]
            d2 = dNdX[e, g, a, 2]
            fe[e, a, 0] += wg * (0.0 + p00 * d0 + p01 * d1 + p02 * d2)
            fe[e, a, 1] += wg * (0.0 + p10 * d0 + p11 * d1 + p12 * d2)
            fe[e, a, 2] += wg * (0.0 + p20 * d0 + p21 * d1 + p22 * d2)

@njit(cache=True, parallel=True)
def hex8_forces(x, conn, dNdX, w0, K, G, node_ptr, node_inc, fe, f):
    """Internal nodal forces ``f`` (nn, 3) of hex8 elements at the current positions ``x`` (nn, 3).

    ``conn`` (ne, 8) nodes; ``dNdX`` (ne, 8, 8, 3) reference gradients [element, Gauss point,
    corner, direction]; ``w0`` (ne, 8) reference volume weights; ``K``, ``G`` bulk and shear
    moduli; ``node_ptr`` (nn+1,), ``node_inc`` (8 ne,) the incidences ``8 e + a`` of every node in
    element order (:func:`node_incidence`); ``fe`` (ne, 8, 3) scratch (element forces).
    """
    ne = conn.shape[0]
    nn = f.shape[0]
    for e in prange(ne):
        _element(np.int64(e), x, conn, dNdX, w0, K, G, fe)
    for n in prange(nn):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for t in range(node_ptr[n], node_ptr[n + 1]):
            k = node_inc[t]
            e = k // 8
            a = k - 8 * e
            s0 += fe[e, a, 0]
            s1 += fe[e, a, 1]
            s2 += fe[e, a, 2]
        f[n, 0] = s0
        f[n, 1] = s1
        f[n, 2] = s2


def node_incidence(conn: np.ndarray, n_nodes: int):
    """Node -> incidence CSR of ``conn`` (ne, 8): ``node_ptr`` (nn+1,) and ``node_inc``
    (8 ne,) with entries ``8 e + a``, in increasing element order within every node."""
    flat = np.ascontiguousarray(conn, dtype=np.int64).ravel()
    order = np.argsort(flat, kind="stable")  # stable: element order within a node
    node_ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n_nodes), out=node_ptr[1:])
    return node_ptr, np.ascontiguousarray(order.astype(np.int64))


class Hex8Force:
    """Preallocated hex8 internal-force evaluation: ``Hex8Force(conn, dNdX, w0, K, G, n_nodes)``,
    then ``f = force(x)`` (the same (nn, 3) array every call).

    ``conn`` (ne, 8), ``dNdX`` (ne, 8, 8, 3), ``w0`` (ne, 8): see :func:`hex8_forces`.
    :meth:`from_model` takes them from a :class:`references.explicit_fe.Model` (3D).
    """

    def __init__(self, conn, dNdX, w0, K: float, G: float, n_nodes: int):
        self.conn = np.ascontiguousarray(conn, dtype=np.int64)
        ne = self.conn.shape[0]
        if self.conn.shape != (ne, 8):
            raise ValueError(f"conn must be (ne, 8), got {self.conn.shape}")
        self.dNdX = np.ascontiguousarray(dNdX, dtype=float)
        self.w0 = np.ascontiguousarray(w0, dtype=float)
        if self.dNdX.shape != (ne, 8, 8, 3) or self.w0.shape != (ne, 8):
            raise ValueError("dNdX must be (ne, 8, 8, 3) and w0 (ne, 8) (2x2x2 Gauss points)")
        self.K, self.G = float(K), float(G)
        self.node_ptr, self.node_inc = node_incidence(self.conn, n_nodes)
        self.fe = np.empty((ne, 8, 3))
        self.f = np.empty((n_nodes, 3))

    @classmethod
    def from_model(cls, model) -> "Hex8Force":
        if model.kind != "3d":
            raise ValueError("Hex8Force needs a 3D hexahedral model")
        mat = model.material
        return cls(model.conn, model.dNdX, model.w0, mat.K, mat.G, model.nodes)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        hex8_forces(x, self.conn, self.dNdX, self.w0, self.K, self.G, self.node_ptr, self.node_inc,
                    self.fe, self.f)
        return self.f


# --------------------------------------------------------------------------------------------
# J2 plasticity with F-bar: the yardstick of the explicit FE reference
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _element_j2(e, x, conn, dNdX, w0, K, G, sy, H, Cpo, epo, Cpn, epn, fe, wF, wt, wJ):
    """Element ``e`` of :func:`hex8_j2_fbar_forces` (its own function: see :func:`_element`)."""
    V0 = 0.0
    VJ = 0.0
    for g in range(8):
        f00 = 0.0
        f01 = 0.0
        f02 = 0.0
        f10 = 0.0
        f11 = 0.0
        f12 = 0.0
        f20 = 0.0
        f21 = 0.0
        f22 = 0.0
        for a in range(8):
            n = conn[e, a]
            x0 = x[n, 0]
            x1 = x[n, 1]
            x2 = x[n, 2]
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
        J = f00 * (f11 * f22 - f12 * f21) - f01 * (f10 * f22 - f12 * f20) + f02 * (f10 * f21 - f11 * f20)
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
    for g in range(8):
        f00 = wF[e, g, 0]
        f01 = wF[e, g, 1]
        f02 = wF[e, g, 2]
        f10 = wF[e, g, 3]
        f11 = wF[e, g, 4]
        f12 = wF[e, g, 5]
        f20 = wF[e, g, 6]
        f21 = wF[e, g, 7]
        f22 = wF[e, g, 8]
        J = wJ[e, g]
        c = (Je / J) ** (1.0 / 3.0)
        # be_tr = Fb Cp^-1 Fb^T = c^2 F Cp^-1 F^T
        c00 = Cpo[e, g, 0]
        c11 = Cpo[e, g, 1]
        c22 = Cpo[e, g, 2]
        c01 = Cpo[e, g, 3]
        c02 = Cpo[e, g, 4]
        c12 = Cpo[e, g, 5]
        m00 = f00 * c00 + f01 * c01 + f02 * c02
        m01 = f00 * c01 + f01 * c11 + f02 * c12
        m02 = f00 * c02 + f01 * c12 + f02 * c22
        m10 = f10 * c00 + f11 * c01 + f12 * c02
        m11 = f10 * c01 + f11 * c11 + f12 * c12
        m12 = f10 * c02 + f11 * c12 + f12 * c22
        m20 = f20 * c00 + f21 * c01 + f22 * c02
        m21 = f20 * c01 + f21 * c11 + f22 * c12
        m22 = f20 * c02 + f21 * c12 + f22 * c22
        c2 = c * c
        b00 = c2 * (m00 * f00 + m01 * f01 + m02 * f02)
        b01 = c2 * (m00 * f10 + m01 * f11 + m02 * f12)
        b02 = c2 * (m00 * f20 + m01 * f21 + m02 * f22)
        b11 = c2 * (m10 * f10 + m11 * f11 + m12 * f12)
        b12 = c2 * (m10 * f20 + m11 * f21 + m12 * f22)
        b22 = c2 * (m20 * f20 + m21 * f21 + m22 * f22)
        w0_, w1_, w2_, q00, q01, q02, q10, q11, q12, q20, q21, q22 = _eigh3(b00, b11, b22, b01, b02, b12)
        e0 = 0.5 * np.log(w0_)
        e1 = 0.5 * np.log(w1_)
        e2 = 0.5 * np.log(w2_)
        vol = e0 + e1 + e2
        press = K * vol
        s0 = 2.0 * G * (e0 - vol / 3.0)
        s1 = 2.0 * G * (e1 - vol / 3.0)
        s2 = 2.0 * G * (e2 - vol / 3.0)
        q_tr = np.sqrt(1.5 * (s0 * s0 + s1 * s1 + s2 * s2))
        ep = epo[e, g]
        ftr = q_tr - (sy + H * ep)
        # F^-1 by cofactors (kept for the force; Fb^-1 = F^-1 / c)
        A_ = f11 * f22 - f12 * f21
        B_ = f12 * f20 - f10 * f22
        C_ = f10 * f21 - f11 * f20
        i00 = A_ / J
        i10 = B_ / J
        i20 = C_ / J
        i01 = (f02 * f21 - f01 * f22) / J
        i11 = (f00 * f22 - f02 * f20) / J
        i21 = (f01 * f20 - f00 * f21) / J
        i02 = (f01 * f12 - f02 * f11) / J
        i12 = (f02 * f10 - f00 * f12) / J
        i22 = (f00 * f11 - f01 * f10) / J
        if ftr > 0.0:
            dg = ftr / (3.0 * G + H)
            scale = 1.0 - 3.0 * G * dg / q_tr
            s0 *= scale
            s1 *= scale
            s2 *= scale
            epn[e, g] = ep + dg
            # be_new = sum exp(2 e_el) n n^T with e_el = vol / 3 + s / (2 G);
            # Cp^-1 = Fb^-1 be_new Fb^-T = F^-1 be_new F^-T / c^2
            x0 = np.exp(2.0 * (vol / 3.0 + s0 / (2.0 * G))) / c2
            x1 = np.exp(2.0 * (vol / 3.0 + s1 / (2.0 * G))) / c2
            x2 = np.exp(2.0 * (vol / 3.0 + s2 / (2.0 * G))) / c2
            # u_k = F^-1 n_k
            u00 = i00 * q00 + i01 * q10 + i02 * q20
            u10 = i10 * q00 + i11 * q10 + i12 * q20
            u20 = i20 * q00 + i21 * q10 + i22 * q20
            u01 = i00 * q01 + i01 * q11 + i02 * q21
            u11 = i10 * q01 + i11 * q11 + i12 * q21
            u21 = i20 * q01 + i21 * q11 + i22 * q21
            u02 = i00 * q02 + i01 * q12 + i02 * q22
            u12 = i10 * q02 + i11 * q12 + i12 * q22
            u22 = i20 * q02 + i21 * q12 + i22 * q22
            Cpn[e, g, 0] = x0 * u00 * u00 + x1 * u01 * u01 + x2 * u02 * u02
            Cpn[e, g, 1] = x0 * u10 * u10 + x1 * u11 * u11 + x2 * u12 * u12
            Cpn[e, g, 2] = x0 * u20 * u20 + x1 * u21 * u21 + x2 * u22 * u22
            Cpn[e, g, 3] = x0 * u00 * u10 + x1 * u01 * u11 + x2 * u02 * u12
            Cpn[e, g, 4] = x0 * u00 * u20 + x1 * u01 * u21 + x2 * u02 * u22
            Cpn[e, g, 5] = x0 * u10 * u20 + x1 * u11 * u21 + x2 * u12 * u22
        else:
            epn[e, g] = ep
            for k in range(6):
                Cpn[e, g, k] = Cpo[e, g, k]
        # deviatoric Kirchhoff stress sum_k s_k n_k n_k^T (symmetric), pressure kept apart
        wt[e, g, 0] = q00 * s0 * q00 + q01 * s1 * q01 + q02 * s2 * q02
        wt[e, g, 1] = q10 * s0 * q10 + q11 * s1 * q11 + q12 * s2 * q12
        wt[e, g, 2] = q20 * s0 * q20 + q21 * s1 * q21 + q22 * s2 * q22
        wt[e, g, 3] = q00 * s0 * q10 + q01 * s1 * q11 + q02 * s2 * q12
        wt[e, g, 4] = q00 * s0 * q20 + q01 * s1 * q21 + q02 * s2 * q22
        wt[e, g, 5] = q10 * s0 * q20 + q11 * s1 * q21 + q12 * s2 * q22
        wF[e, g, 0] = i00
        wF[e, g, 1] = i01
        wF[e, g, 2] = i02
        wF[e, g, 3] = i10
        wF[e, g, 4] = i11
        wF[e, g, 5] = i12
        wF[e, g, 6] = i20
        wF[e, g, 7] = i21
        wF[e, g, 8] = i22
        psum += w0[e, g] * press
    pbar = psum / VJ   # the mean-dilatation pressure: tau* = dev tau + (J / J_e) <p_tau> I
    for a in range(8):
        fe[e, a, 0] = 0.0
        fe[e, a, 1] = 0.0
        fe[e, a, 2] = 0.0
    for g in range(8):
        p = pbar * wJ[e, g]
        t00 = wt[e, g, 0] + p
        t11 = wt[e, g, 1] + p
        t22 = wt[e, g, 2] + p
        t01 = wt[e, g, 3]
        t02 = wt[e, g, 4]
        t12 = wt[e, g, 5]
        i00 = wF[e, g, 0]
        i01 = wF[e, g, 1]
        i02 = wF[e, g, 2]
        i10 = wF[e, g, 3]
        i11 = wF[e, g, 4]
        i12 = wF[e, g, 5]
        i20 = wF[e, g, 6]
        i21 = wF[e, g, 7]
        i22 = wF[e, g, 8]
        # P = tau F^-T: P_ij = sum_k tau_ik (F^-1)_jk
        p00 = t00 * i00 + t01 * i01 + t02 * i02
        p01 = t00 * i10 + t01 * i11 + t02 * i12
        p02 = t00 * i20 + t01 * i21 + t02 * i22
        p10 = t01 * i00 + t11 * i01 + t12 * i02
        p11 = t01 * i10 + t11 * i11 + t12 * i12
        p12 = t01 * i20 + t11 * i21 + t12 * i22
        p20 = t02 * i00 + t12 * i01 + t22 * i02
        p21 = t02 * i10 + t12 * i11 + t22 * i12
        p22 = t02 * i20 + t12 * i21 + t22 * i22
        wg = w0[e, g]
        for a in range(8):
            d0 = dNdX[e, g, a, 0]
            d1 = dNdX[e, g, a, 1]
            d2 = dNdX[e, g, a, 2]
            fe[e, a, 0] += wg * (p00 * d0 + p01 * d1 + p02 * d2)
            fe[e, a, 1] += wg * (p10 * d0 + p11 * d1 + p12 * d2)
            fe[e, a, 2] += wg * (p20 * d0 + p21 * d1 + p22 * d2)


@njit(cache=True, parallel=True)
def hex8_j2_fbar_forces(x, conn, dNdX, w0, K, G, sy, H, Cpo, epo, Cpn, epn, node_ptr, node_inc,
                        fe, f, wF, wt, wJ):
    """Internal nodal forces ``f`` (nn, 3) of F-bar hex8 elements with J2 plasticity (Hencky
    elasticity, linear isotropic hardening ``sy + H ep``) at the positions ``x`` (nn, 3) (m),
    and the new history.

    ``conn``, ``dNdX``, ``w0``, ``node_ptr``, ``node_inc``, ``fe``: as :func:`hex8_forces`;
    ``K``, ``G``, ``sy``, ``H`` bulk and shear moduli, yield stress, hardening modulus (Pa);
    history ``Cpo`` (ne, 8, 6) the inverse plastic right Cauchy-Green tensor ``Cp^-1`` of the
    F-bar gradient (symmetric: xx, yy, zz, xy, xz, yz), ``epo`` (ne, 8) the equivalent plastic
    strain; ``Cpn``, ``epn`` the new history (written); work arrays ``wF`` (ne, 8, 9), ``wt``
    (ne, 8, 6), ``wJ`` (ne, 8).
    """
    ne = conn.shape[0]
    nn = f.shape[0]
    for e in prange(ne):
        _element_j2(np.int64(e), x, conn, dNdX, w0, K, G, sy, H, Cpo, epo, Cpn, epn, fe, wF, wt, wJ)
    for n in prange(nn):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for t in range(node_ptr[n], node_ptr[n + 1]):
            k = node_inc[t]
            e = k // 8
            a = k - 8 * e
            s0 += fe[e, a, 0]
            s1 += fe[e, a, 1]
            s2 += fe[e, a, 2]
        f[n, 0] = s0
        f[n, 1] = s1
        f[n, 2] = s2


class Hex8J2FbarForce:
    """Preallocated F-bar hex8 force with J2 plasticity and its history (the yardstick of the
    explicit FE reference): ``Hex8J2FbarForce(conn, dNdX, w0, K, G, sy, H, n_nodes)``, then
    ``f = force(x)`` (the same (nn, 3) array every call; history not committed) and
    :meth:`commit` (the new history becomes the old one).

    The formulation is that of :class:`references.explicit_fe.Forces` (Simo 1992 Hencky return
    map; F-bar of de Souza Neto et al. 1996 with the mean-dilatation pressure) with the history
    stored as ``Cp^-1`` of the F-bar gradient (``be_tr = F_bar Cp^-1 F_bar^T``; explicit_fe
    stores ``F_n`` and ``be_n`` and forms ``f be_n f^T``, equal to round-off), linear
    hardening in closed form, no energy sums, no temperature.
    """

    def __init__(self, conn, dNdX, w0, K: float, G: float, sy: float, H: float, n_nodes: int):
        self.conn = np.ascontiguousarray(conn, dtype=np.int64)
        ne = self.conn.shape[0]
        if self.conn.shape != (ne, 8):
            raise ValueError(f"conn must be (ne, 8), got {self.conn.shape}")
        self.dNdX = np.ascontiguousarray(dNdX, dtype=float)
        self.w0 = np.ascontiguousarray(w0, dtype=float)
        if self.dNdX.shape != (ne, 8, 8, 3) or self.w0.shape != (ne, 8):
            raise ValueError("dNdX must be (ne, 8, 8, 3) and w0 (ne, 8) (2x2x2 Gauss points)")
        self.K, self.G, self.sy, self.H = float(K), float(G), float(sy), float(H)
        self.node_ptr, self.node_inc = node_incidence(self.conn, n_nodes)
        self.Cpo = np.zeros((ne, 8, 6))
        self.Cpo[:, :, :3] = 1.0
        self.Cpn = self.Cpo.copy()
        self.epo = np.zeros((ne, 8))
        self.epn = self.epo.copy()
        self.fe = np.empty((ne, 8, 3))
        self.f = np.empty((n_nodes, 3))
        self.wF = np.empty((ne, 8, 9))
        self.wt = np.empty((ne, 8, 6))
        self.wJ = np.empty((ne, 8))

    @classmethod
    def from_model(cls, model) -> "Hex8J2FbarForce":
        """From a :class:`references.explicit_fe.Model` (3D) with linear hardening (``n = 1``)."""
        if model.kind != "3d":
            raise ValueError("Hex8J2FbarForce needs a 3D hexahedral model")
        mat = model.material
        if mat.n != 1.0:
            raise ValueError("Hex8J2FbarForce has linear hardening only (material n = 1)")
        return cls(model.conn, model.dNdX, model.w0, mat.K, mat.G, mat.A, mat.B, model.nodes)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        hex8_j2_fbar_forces(x, self.conn, self.dNdX, self.w0, self.K, self.G, self.sy, self.H,
                            self.Cpo, self.epo, self.Cpn, self.epn, self.node_ptr, self.node_inc,
                            self.fe, self.f, self.wF, self.wt, self.wJ)
        return self.f

    def commit(self):
        self.Cpo, self.Cpn = self.Cpn, self.Cpo
        self.epo, self.epn = self.epn, self.epo
