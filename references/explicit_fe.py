"""Explicit large-strain finite elements on scikit-fem meshes: the Taylor bar impact reference.

Independent of :mod:`spg` (nothing imported from it). scikit-fem supplies the meshes
(:meth:`skfem.MeshQuad.init_tensor` in (r, z); an O-grid quarter cylinder of
:meth:`skfem.MeshHex.init_tensor` blocks) and the element basis functions (``ElementQuad1`` /
``ElementHex1`` values and reference gradients at the 2x2 / 2x2x2 Gauss points of a
:class:`skfem.Basis` on the reference mesh). Everything else is written here:

* total-Lagrangian kinematics: reference gradients computed once; ``F = sum_a x_a (x) grad_0 N_a``;
  axisymmetric: ``F`` in the (r, z) block and the hoop stretch ``F_thth = r / R``
  (volume weight ``2 pi R dA``); 3D quarter bar: weights times 4 so that masses, forces and
  energies are those of the full bar;
* F-bar (de Souza Neto et al. 1996, IJSS 33:3277): ``F_bar = (J_e / J)^(1/3) F`` with the
  element mean ``J_e = int J dV0 / int dV0``. The internal force is the exact derivative of
  the discrete stored energy: with ``tau`` the Kirchhoff stress of ``F_bar``, every Gauss point
  of an element carries ``dev tau + (J / J_e) <p_tau> I`` (``<p_tau>`` the volume mean of the
  Kirchhoff pressure), and ``P = tau* F^-T`` (a mean-dilatation pressure). Plastic
  incompressibility then does not lock;
* J2 / Johnson-Cook Hencky return map :mod:`references.plasticity_nb` (numba, cross-checked
  against the numpy :mod:`references.plasticity`);
* lumped (row-sum) mass, central differences, symmetry conditions (axis ``r = 0``; quarter
  planes ``x = 0`` and ``y = 0``);
* rigid frictionless wall ``z = 0``: a node that would cross it is put on it (its velocity
  becomes ``-z_n / dt``, zero once on the wall), the tangential motion is free. The contact
  work is the work of the wall impulses on the mean of the velocities before and after each
  step (so that the kinetic-energy change of a step is exactly the work of its impulses);
* stable step ``0.9 * 2 / sqrt(lambda_max(M^-1 K))``, ``lambda_max`` by power iteration (Rayleigh
  quotient) on difference quotients of the elastic-trial internal force around the current
  state (elastic tangent: an upper bound of the elasto-plastic one): 100 iterations at the
  start, 12 warm-started ones every 100 steps; between two measurements the step is scaled
  down with the shortest element edge (the elements at the impact face flatten fast);
* energies: kinetic ``T_n = 1/2 v^{n-1/2} M v^{n+1/2}`` (conserved exactly by the central
  difference with the stored energy of a linear system), stored Hencky elastic energy and
  plastic work of the return map at step n, contact work; balance error
  ``(T + U_el + W_p + W_contact - T_0) / T_0``. In the Taylor impact it is a start-up error of
  first order in the step (the impact face row is crushed at ``v0 dt / h`` per step in the
  first steps): 0.38 % on 4 x 40, 0.10 % on 4 x 40 with half the step, 0.11 % on 16 x 160.

Measured quantities (:class:`TaylorResult`): ``L_f`` the largest axial coordinate; ``R_f`` the
largest radial coordinate of the nodes whose reference position lies on the impact face
(``R_f_plane``: only those on the symmetry plane y = 0 of the quarter bar); ``R_contact`` the
largest radius of the nodes on the wall; ``lip`` the height above the wall of the face node
that defines ``R_f``; the final outer profile (height, radius of the reference lateral
surface), ``L_f(t)``, ``R_f(t)``, the energy history, the plastic strain at the Gauss points,
steps, wall time, and the internal-force cost per node and step.

Case A (Taylor 1948, Proc. R. Soc. A 194:289; the copper bar of Wilkins & Guinan 1973,
J. Appl. Phys. 44:1200, as used by Kamoulakos 1990 and Zhu & Cescotto 1995, Int. J. Numer.
Meth. Engng 38:3697): L0 = 32.4 mm, R0 = 3.2 mm, v0 = 227 m/s, t_end = 80 us, rho = 8930
kg/m3, E = 117 GPa, nu = 0.35, sigma_y = 400 MPa, linear hardening H = 100 MPa, rigid
frictionless wall. Published converged values (collected in the Carina.jl benchmark README,
Cthonios/Carina.jl): R_f = 7.22 mm (Q1/P0 hexahedra, Foulk et al. 2021); L_f = 21.42 mm
(TET15-P1), 21.43 mm (composite tetrahedron, h = 0.19 mm); Simo 1992 R_f = 7.12 mm,
Zienkiewicz et al. 1998 R_f = 7.11 mm.

Case-A results of this module (``references/data/taylor_fe_caseA.csv``; Q1 / hexahedra with
F-bar, frictionless wall, t = 80 us):

============  ======  =======  =======  ========  =======  ======
mesh          nodes   L_f mm   R_f mm   peak eps  balance  steps
============  ======  =======  =======  ========  =======  ======
axi 4x40         205  21.4937   7.1782      3.31  0.38 %     5104
axi 6x60         427  21.4806   7.2451      3.73  0.27 %    10019
axi 8x80         729  21.4758   7.2882      3.96  0.20 %    15075
axi 16x160      2737  21.4715   7.3368      4.51  0.11 %    34865
3D 2x2x40        779  21.5013   7.1740*     3.21  0.34 %     4818
3D 3x3x60       2257  21.4923   7.2489*     3.51  0.19 %     9525
============  ======  =======  =======  ========  =======  ======

(* on the symmetry plane; over all face nodes 7.2584 / 7.3233 mm, the node on the 45-degree
line of the O-grid.) Richardson extrapolation from 4x40 / 8x80 / 16x160: L_f = 21.470 mm
(observed order 2.05), R_f = 7.375 mm (observed order 1.18). L_f agrees with the published
21.42 mm within 0.24 % (finest and extrapolated). R_f does not reach the published 7.22 mm:
it grows with refinement (from below, unlike the tetrahedral sequences of the same
collection), 1.6 % above on 16x160 and 2.1 % after extrapolation. The face node that defines
R_f belongs to a lip that curls off the wall (0.14 mm high on 4x40, 0.27 mm on 16x160); the
radius of the nodes still on the wall is 6.0 - 6.5 mm. The quarter bar agrees with the
axisymmetric model at the same radial resolution (L_f and R_f on the symmetry plane within
0.06 %), so the difference is not in the axisymmetric kinematics; it is unexplained (R_f
definition of the published values, wall model). Halving the step changes L_f and R_f of 4x40
by 0.02 % / 0.06 %. Full 2x2 integration (``fbar=False``) locks: R_f = 4.82 mm on 4x40.

Regenerate the case-A tables (``references/data/taylor_fe_caseA.csv``, ``..._history.csv``,
``..._profile.csv``; about 15 min of one core in calls of at most ``--budget`` seconds) with::

    rm -rf /tmp/taylor_fe
    until PYTHONPATH=. NUMBA_NUM_THREADS=1 python -m references.explicit_fe --work /tmp/taylor_fe \
          --budget 400 --csv references/data/taylor_fe_caseA.csv; [ $? -ne 3 ]; do :; done
"""
from __future__ import annotations

import argparse
import csv
import math
import time
from dataclasses import dataclass, field

import numpy as np
import skfem
from numba import njit, prange

from .fe_fast import element_forces, node_incidence
from .plasticity_nb import _inv3, point_update

__all__ = [
    "Material", "CASE_A", "CASE_STEEL", "CASES", "PUBLISHED_CASE_A", "Model", "TaylorResult", "axisymmetric_mesh",
    "quarter_cylinder_mesh", "axisymmetric_model", "quarter_model", "simulate", "run_taylor",
    "elastic_stiffness", "stable_step", "Run", "taylor_run", "extrapolate",
    "quarter_dims_for_nodes",
    "richardson", "fe_model", "mesh_model", "Forces",
]


@dataclass(frozen=True)
class Material:
    """Hencky elasticity and a Johnson-Cook flow stress (SI units: kg/m3, Pa, 1/s, K, J/(kg K)).

    ``sigma_f = (A + B ep^n)(1 + C ln(max(epdot/eps_dot0, 1)))(1 - T*^m)``,
    ``T* = clip((T - T_room)/(T_melt - T_room), 0, 1)`` (:mod:`references.plasticity_nb`): the
    rate factor with ``C > 0``, the softening factor and the adiabatic heating ``dT =
    taylor_quinney dw / (rho heat_capacity)`` with a ``heat_capacity``. Linear isotropic
    hardening is ``A = sigma_y, B = H, n = 1``. Every Gauss point starts at ``T_room``.
    """
    rho: float
    E: float
    nu: float
    A: float           # initial yield stress
    B: float = 0.0     # hardening modulus (n = 1) or Johnson-Cook B
    n: float = 1.0
    C: float = 0.0     # strain-rate coefficient (rate factor with C > 0)
    eps_dot0: float = 1.0
    m: float = 1.0     # thermal softening exponent
    T_room: float = 293.15
    T_melt: float = 1793.15
    heat_capacity: float | None = None   # J/(kg K); None: isothermal (no heating, no softening)
    taylor_quinney: float = 0.9

    @property
    def K(self):
        return self.E / (3.0 * (1.0 - 2.0 * self.nu))

    @property
    def G(self):
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def rate(self) -> bool:
        return self.C > 0.0

    @property
    def thermal(self) -> bool:
        return self.heat_capacity is not None

    @property
    def heat(self) -> float:
        """Temperature rise per unit plastic work density (K/Pa)."""
        return self.taylor_quinney / (self.rho * self.heat_capacity) if self.thermal else 0.0

    @property
    def jc(self) -> tuple:
        """``(A, B, n, C, eps_dot0, m, T_room, T_melt)`` of :func:`references.plasticity_nb.point_update`."""
        return tuple(float(v) for v in (self.A, self.B, self.n, self.C, self.eps_dot0, self.m,
                                         self.T_room, self.T_melt))

    def flow_stress(self, ep, epdot=0.0, T=None):
        """Johnson-Cook flow stress (Pa) at plastic strain ``ep``, rate ``epdot`` (1/s) and
        temperature ``T`` (K; default ``T_room``); the rate factor only with ``C > 0``, the
        softening only with a heat capacity."""
        ep = np.asarray(ep, dtype=float)
        s = self.A + self.B * (np.ones_like(ep) if self.n == 0.0 else ep ** self.n)
        if self.rate:
            s = s * (1.0 + self.C * np.log(np.maximum(np.asarray(epdot, float) / self.eps_dot0, 1.0)))
        if self.thermal and T is not None:
            Ts = np.clip((np.asarray(T, float) - self.T_room) / (self.T_melt - self.T_room), 0.0, 1.0)
            s = s * (1.0 - Ts ** self.m)
        return s


#: case A: geometry (m), impact speed (m/s), end time (s), copper
CASE_A = dict(L0=32.4e-3, R0=3.2e-3, v0=227.0, t_end=80e-6,
              material=Material(rho=8930.0, E=117e9, nu=0.35, A=400e6, B=100e6, n=1.0))

#: steel case: 42CrMo4 with the Johnson-Cook rate and thermal terms and adiabatic heating
#: (Taylor-Quinney 0.9), the geometry of case A, 287 m/s onto the rigid frictionless wall, 80 us
CASE_STEEL = dict(L0=32.4e-3, R0=3.2e-3, v0=287.0, t_end=80e-6,
                  material=Material(rho=7830.0, E=206.9e9, nu=0.3, A=806e6, B=614e6, n=0.168,
                                    C=0.0089, eps_dot0=1.0, m=1.1, T_room=293.15,
                                    T_melt=1813.15, heat_capacity=460.0, taylor_quinney=0.9))

#: named cases of the CLI
CASES = {"A": CASE_A, "steel": CASE_STEEL}

#: published converged values (m): R_f of converged Q1/P0 hexahedra (Foulk et al. 2021); L_f of
#: converged TET15-P1 (same collection)
PUBLISHED_CASE_A = dict(R_f=7.22e-3, L_f=21.42e-3)


# --------------------------------------------------------------------------------------------
# meshes
# --------------------------------------------------------------------------------------------
def axisymmetric_mesh(nr: int, nz: int, R0: float, L0: float) -> skfem.MeshQuad:
    """``nr x nz`` Q1 elements on (r, z) in [0, R0] x [0, L0] (impact face z = 0)."""
    return skfem.MeshQuad.init_tensor(np.linspace(0.0, R0, nr + 1), np.linspace(0.0, L0, nz + 1))


def quarter_cylinder_mesh(nc: int, nring: int, nz: int, R0: float, L0: float,
                          core: float = 0.5) -> skfem.MeshHex:
    """O-grid quarter cylinder (x, y >= 0, 0 <= z <= L0): a core square of side ``core * R0``
    with ``nc x nc`` elements and two ring blocks of ``nring x nc`` elements, ``nz`` layers."""
    a = core * R0
    z = np.linspace(0.0, L0, nz + 1)
    u = np.linspace(0.0, 1.0, nc + 1)
    s = np.linspace(0.0, 1.0, nring + 1)
    pts, cells, off = [], [], 0

    def add(mesh, fmap):
        nonlocal off
        p = mesh.p.copy()
        x, y = fmap(p[0], p[1])
        p[0], p[1] = x, y
        pts.append(p)
        cells.append(mesh.t + off)
        off += p.shape[1]

    add(skfem.MeshHex.init_tensor(u, u, z), lambda x, y: (a * x, a * y))

    def ring1(sr, t):  # next to the x axis: s radial, t tangential
        th = 0.25 * np.pi * t
        return (1 - sr) * a + sr * R0 * np.cos(th), (1 - sr) * a * t + sr * R0 * np.sin(th)

    def ring2(t, sr):  # next to the y axis: t tangential (towards x), s radial
        th = 0.5 * np.pi - 0.25 * np.pi * t
        return (1 - sr) * a * t + sr * R0 * np.cos(th), (1 - sr) * a + sr * R0 * np.sin(th)

    add(skfem.MeshHex.init_tensor(s, u, z), ring1)
    add(skfem.MeshHex.init_tensor(u, s, z), ring2)
    p = np.hstack(pts)
    t = np.hstack(cells)
    key = np.round(p.T / (1e-9 * max(R0, L0))).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    p = p[:, first]
    t = inverse.ravel()[t]
    p[0, np.abs(p[0]) < 1e-12 * R0] = 0.0
    p[1, np.abs(p[1]) < 1e-12 * R0] = 0.0
    return skfem.MeshHex(np.ascontiguousarray(p), np.ascontiguousarray(t))


# --------------------------------------------------------------------------------------------
# model: reference gradients, weights, masses, constraints
# --------------------------------------------------------------------------------------------
@dataclass
class Model:
    kind: str                 # "axisymmetric" or "3d"
    mesh: skfem.Mesh
    material: Material
    X: np.ndarray             # (nn, dim) reference positions
    conn: np.ndarray          # (ne, nen)
    N: np.ndarray             # (ne, nq, nen)
    dNdX: np.ndarray          # (ne, nq, nen, dim)
    w0: np.ndarray            # (ne, nq) reference volume weights (full bar)
    Rg: np.ndarray            # (ne, nq) reference radius at Gauss points (axisymmetric)
    mass: np.ndarray          # (nn,)
    fixed: np.ndarray         # (nn, dim) bool, symmetry constraints
    face: np.ndarray          # node indices with reference position on the impact face
    outer: np.ndarray         # node indices on the reference lateral surface r = R0
    R0: float
    L0: float

    @property
    def nodes(self):
        return self.X.shape[0]

    @property
    def elements(self):
        return self.conn.shape[0]

    @property
    def axi(self):
        return self.kind == "axisymmetric"


def fe_model(kind, mesh, element, material, R0, L0, weight_factor):
    basis = skfem.Basis(mesh, element, intorder=3)  # 2x2 (quad) / 2x2x2 (hex) Gauss
    conn = np.ascontiguousarray(basis.element_dofs.T.astype(np.int64))
    nen = conn.shape[1]
    N = np.ascontiguousarray(np.stack([np.asarray(basis.basis[a][0]) for a in range(nen)], axis=-1))
    dNdX = np.ascontiguousarray(np.stack([np.moveaxis(basis.basis[a][0].grad, 0, -1)
                                          for a in range(nen)], axis=2))
    xq = basis.mapping.F(basis.X)  # (dim, ne, nq)
    X = np.ascontiguousarray(mesh.p.T)
    if kind == "axisymmetric":
        Rg = np.ascontiguousarray(xq[0])
        w0 = 2.0 * np.pi * Rg * basis.dx
        rad = X[:, 0]
    else:
        Rg = np.ones_like(basis.dx)
        w0 = weight_factor * basis.dx
        rad = np.hypot(X[:, 0], X[:, 1])
    if np.any(basis.dx <= 0):
        raise ValueError("mesh has inverted elements")
    mass = np.zeros(X.shape[0])
    np.add.at(mass, conn, material.rho * np.einsum("eq,eqa->ea", w0, N))
    dim = X.shape[1]
    fixed = np.zeros((X.shape[0], dim), dtype=bool)
    tol = 1e-9 * R0
    fixed[:, 0] = np.abs(X[:, 0]) < tol
    if kind == "3d":
        fixed[:, 1] = np.abs(X[:, 1]) < tol
    face = np.flatnonzero(np.abs(X[:, -1]) < 1e-9 * L0)
    outer = np.flatnonzero(np.abs(rad - R0) < 1e-9 * R0)
    return Model(kind, mesh, material, X, conn, N, dNdX, np.ascontiguousarray(w0), Rg, mass,
                 fixed, face, outer, R0, L0)


def axisymmetric_model(nr, nz, R0=CASE_A["R0"], L0=CASE_A["L0"], material=CASE_A["material"]):
    return fe_model("axisymmetric", axisymmetric_mesh(nr, nz, R0, L0), skfem.ElementQuad1(),
                  material, R0, L0, 1.0)


def quarter_model(nc, nring, nz, R0=CASE_A["R0"], L0=CASE_A["L0"], material=CASE_A["material"],
                  core=0.5):
    return fe_model("3d", quarter_cylinder_mesh(nc, nring, nz, R0, L0, core), skfem.ElementHex1(),
                  material, R0, L0, 4.0)


def quarter_dims_for_nodes(n_nodes: int, R0=CASE_A["R0"], L0=CASE_A["L0"]):
    """O-grid ``(nc, nring, nz)`` of the quarter bar whose node count is closest to
    ``n_nodes`` (e.g. an spg particle count) with near-cubic elements: ``nc = nring = k``, and
    ``nz`` chosen for the count among ``k`` with an axial size within a factor 1.5 of the
    radial one (``R0 / 2k``)."""
    best = None
    for k in range(1, 64):
        layer = (k + 1) ** 2 + 2 * k * (k + 1) - k
        nz = max(1, int(round(n_nodes / layer)) - 1)
        aspect = (L0 / nz) / (R0 / (2 * k))
        if not 1 / 1.5 <= aspect <= 1.5:
            continue
        cand = (abs(layer * (nz + 1) - n_nodes), (k, k, nz))
        best = cand if best is None or cand < best else best
    if best is None:
        raise ValueError(f"no near-cubic quarter mesh with about {n_nodes} nodes")
    return best[1]


# --------------------------------------------------------------------------------------------
# numba kernels
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _element_plain(e, x, conn, N, dNdX, w0, Rg, axi, fbar, elastic_only, Fo, beo, epo, To, dt,
                   K, G, jc, rate, thermal, heat, fe, Fn, ben, epn, Tn, dwe, psie):
    """Element ``e`` of :func:`_element_forces_plain`: the straightforward kernel (small
    arrays per element and point, :func:`references.plasticity_nb.point_update`). The force
    of the runs is :mod:`references.fe_fast`, which computes the same operations in the same
    order in registers; this one is its cross-check (``Forces(..., kernel="plain")``)."""
    ne, nq, nen = N.shape
    dim = x.shape[1]
    Fl = np.zeros((nq, 3, 3))
    Jl = np.empty(nq)
    V0 = 0.0
    VJ = 0.0
    for g in range(nq):
        F = Fl[g]
        for a in range(nen):
            na = conn[e, a]
            for i in range(dim):
                xi = x[na, i]
                for j in range(dim):
                    F[i, j] += xi * dNdX[e, g, a, j]
        if axi:
            r = 0.0
            for a in range(nen):
                r += N[e, g, a] * x[conn[e, a], 0]
            F[2, 2] = r / Rg[e, g]
        J = (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
             - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
             + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))
        Jl[g] = J
        V0 += w0[e, g]
        VJ += w0[e, g] * J
    Je = VJ / V0
    taul = np.empty((nq, 3, 3))
    pl = np.empty(nq)
    psum = 0.0
    dws = 0.0
    psis = 0.0
    for g in range(nq):
        Fb = Fl[g].copy()
        if fbar:
            c = (Je / Jl[g]) ** (1.0 / 3.0)
            for i in range(3):
                for j in range(3):
                    Fb[i, j] *= c
        t = np.empty((3, 3))
        b = np.empty((3, 3))
        e1, d1, s1 = point_update(Fb, Fo[e, g], beo[e, g], epo[e, g], To[e, g], dt, K, G, jc,
                                  rate, thermal, elastic_only, t, b)
        taul[g] = t
        Fn[e, g] = Fb
        ben[e, g] = b
        epn[e, g] = e1
        Tn[e, g] = To[e, g] + heat * d1 if thermal else To[e, g]
        dws += w0[e, g] * d1
        psis += w0[e, g] * s1
        pl[g] = (t[0, 0] + t[1, 1] + t[2, 2]) / 3.0
        psum += w0[e, g] * pl[g]
    dwe[e] = dws
    psie[e] = psis
    for a in range(nen):
        for i in range(dim):
            fe[e, a, i] = 0.0
    Finv = np.empty((3, 3))
    for g in range(nq):
        t = taul[g]
        if fbar:
            padd = psum * Jl[g] / VJ - pl[g]
            for i in range(3):
                t[i, i] += padd
        _inv3(Fl[g], Finv)
        P = np.zeros((3, 3))
        for i in range(3):
            for j in range(3):
                for k in range(3):
                    P[i, j] += t[i, k] * Finv[j, k]
        wg = w0[e, g]
        for a in range(nen):
            for i in range(dim):
                s = 0.0
                for j in range(dim):
                    s += P[i, j] * dNdX[e, g, a, j]
                fe[e, a, i] += wg * s
            if axi:
                fe[e, a, 0] += wg * P[2, 2] * N[e, g, a] / Rg[e, g]


@njit(cache=True, parallel=True)
def _element_forces_plain(x, conn, N, dNdX, w0, Rg, axi, fbar, elastic_only, Fo, beo, epo, To, dt,
                          K, G, jc, rate, thermal, heat, fe, Fn, ben, epn, Tn, dwe, psie):
    """Element internal forces ``fe`` (ne, nen, dim), new history, element sums of
    ``w0 dw`` and ``w0 psi`` (straightforward kernel)."""
    ne, nq, nen = N.shape
    for e in prange(ne):
        _element_plain(np.int64(e), x, conn, N, dNdX, w0, Rg, axi, fbar, elastic_only, Fo, beo,
                       epo, To, dt, K, G, jc, rate, thermal, heat, fe, Fn, ben, epn, Tn, dwe, psie)


@njit(cache=True)
def _scatter(conn, fe, f):
    f[:] = 0.0
    ne, nen = conn.shape
    for e in range(ne):
        for a in range(nen):
            na = conn[e, a]
            for i in range(f.shape[1]):
                f[na, i] += fe[e, a, i]


class Forces:
    """Internal force evaluation with committed history and preallocated buffers.

    ``kernel="fast"`` (default): the fused kernel :func:`references.fe_fast.element_forces`;
    ``"plain"``: the straightforward :func:`_element_forces_plain` and a sequential scatter
    (the same arithmetic, for the cross-check and the timing of the old code). History per
    Gauss point: ``Fo`` (F-bar deformation gradient), ``beo`` (elastic left Cauchy-Green),
    ``epo`` (equivalent plastic strain), ``To`` (temperature, K; ``T_room`` throughout for an
    isothermal material).
    """

    def __init__(self, model: Model, fbar: bool = True, kernel: str = "fast"):
        if kernel not in ("fast", "plain"):
            raise ValueError(f"kernel must be 'fast' or 'plain', got {kernel!r}")
        m = model
        self.m = m
        self.fbar = fbar
        self.kernel = kernel
        ne, nq, nen = m.N.shape
        dim = m.X.shape[1]
        mat = m.material
        self.Fo = np.tile(np.eye(3), (ne, nq, 1, 1))
        self.beo = self.Fo.copy()
        self.epo = np.zeros((ne, nq))
        self.To = np.full((ne, nq), float(mat.T_room))
        self.Fn, self.ben, self.epn, self.Tn = self.Fo.copy(), self.Fo.copy(), self.epo.copy(), self.To.copy()
        self.fe = np.zeros((ne, nen, dim))
        self.dwe = np.zeros(ne)
        self.psie = np.zeros(ne)
        self.f = np.zeros((m.nodes, dim))
        # trial (elastic) evaluations: their own output buffers, history untouched
        self.fe_trial = np.zeros((ne, nen, dim))
        self.f_trial = np.zeros((m.nodes, dim))
        self.scratch = (self.Fo.copy(), self.Fo.copy(), self.epo.copy(), self.To.copy(),
                        np.zeros(ne), np.zeros(ne))
        self.work = (np.zeros((ne, nq, 9)), np.zeros((ne, nq, 9)), np.zeros((ne, nq)),
                     np.zeros((ne, nq)))
        self.node_ptr, self.node_inc = node_incidence(m.conn, m.nodes)
        self.K, self.G = float(mat.K), float(mat.G)
        self.jc = mat.jc
        self.rate, self.thermal, self.heat = bool(mat.rate), bool(mat.thermal), float(mat.heat)
        self.mat = (self.K, self.G) + self.jc + (self.heat,)
        self.Wp = 0.0
        self.calls = 0
        self.seconds = 0.0

    def _evaluate(self, x, dt, elastic_only, hist_new, fe, f):
        m = self.m
        Fn, ben, epn, Tn, dwe, psie = hist_new
        x = np.ascontiguousarray(x, dtype=float)
        if self.kernel == "fast":
            element_forces(x, m.conn, m.N, m.dNdX, m.w0, m.Rg, self.Fo, self.beo, self.epo,
                           self.To, float(dt), self.mat,
                           (bool(m.axi), bool(self.fbar), bool(elastic_only), self.rate, self.thermal),
                           Fn, ben, epn, Tn, dwe, psie, fe, f, *self.work, self.node_ptr,
                           self.node_inc)
        else:
            _element_forces_plain(x, m.conn, m.N, m.dNdX, m.w0, m.Rg, m.axi, self.fbar,
                                  elastic_only, self.Fo, self.beo, self.epo, self.To, float(dt),
                                  self.K, self.G, self.jc, self.rate, self.thermal, self.heat,
                                  fe, Fn, ben, epn, Tn, dwe, psie)
            _scatter(m.conn, fe, f)

    def trial(self, x, out=None):
        """Elastic-trial internal force at ``x`` (history untouched). Returns ``out`` if given,
        else a buffer that the next call overwrites."""
        self._evaluate(x, 0.0, True, self.scratch, self.fe_trial, self.f_trial)
        if out is not None:
            out[...] = self.f_trial
            return out
        return self.f_trial

    def step(self, x, dt=0.0):
        """Internal force at ``x`` with the return map over a step ``dt`` (s; used by the rate
        term); commits the history. Returns ``(f, elastic energy)``; the plastic work so far
        is :attr:`Wp`."""
        t0 = time.perf_counter()
        self._evaluate(x, dt, False, (self.Fn, self.ben, self.epn, self.Tn, self.dwe, self.psie),
                       self.fe, self.f)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        self.Fo, self.Fn = self.Fn, self.Fo
        self.beo, self.ben = self.ben, self.beo
        self.epo, self.epn = self.epn, self.epo
        self.To, self.Tn = self.Tn, self.To
        self.Wp += float(self.dwe.sum())
        return self.f, float(self.psie.sum())


def stable_step(forces: Forces, x, mass, fixed, v0=None, iterations=40, safety=0.9, rng=None,
                f0=None):
    """``safety * 2 / sqrt(lambda_max)`` of ``M^-1 K`` (elastic tangent at ``x``) by power
    iteration with the Rayleigh quotient; returns ``(dt, lambda_max, eigenvector)``.

    ``K v`` is a difference quotient of the elastic-trial internal force around ``x``: forward
    from ``f0`` (the committed internal force at ``x``, which the elastic trial reproduces) if
    given, central otherwise."""
    rng = np.random.default_rng(0) if rng is None else rng
    v = rng.standard_normal(x.shape) if v0 is None else v0.copy()
    v[fixed] = 0.0
    eps = 1e-7 * max(forces.m.R0, forces.m.L0)
    lam = 0.0
    mm = mass[:, None]
    for _ in range(iterations):
        v /= np.abs(v).max()
        if f0 is None:
            Kv = (forces.trial(x + eps * v).copy() - forces.trial(x - eps * v)) / (2.0 * eps)
        else:
            Kv = (forces.trial(x + eps * v) - f0) / eps
        Kv[fixed] = 0.0
        lam = float(np.sum(v * Kv) / np.sum(mm * v * v))
        v = Kv / mm
    return safety * 2.0 / math.sqrt(lam), lam, v


def elastic_stiffness(model: Model, x=None, fbar: bool = True, eps: float = 1e-7):
    """Dense elastic tangent ``K = d f_int / d x`` at ``x`` (reference by default) by central
    differences of the internal force, over all ``nodes * dim`` components (node-major)."""
    forces = Forces(model, fbar)
    x = model.X.copy() if x is None else np.array(x, dtype=float)
    h = eps * max(model.R0, model.L0)
    n = x.size
    K = np.zeros((n, n))
    for k in range(n):
        d = np.zeros(n)
        d[k] = h
        d = d.reshape(x.shape)
        K[:, k] = ((forces.trial(x + d).copy() - forces.trial(x - d)) / (2.0 * h)).ravel()
    return 0.5 * (K + K.T)


# --------------------------------------------------------------------------------------------
# explicit integration
# --------------------------------------------------------------------------------------------
@dataclass
class TaylorResult:
    kind: str
    label: str
    nodes: int
    elements: int
    L_f: float
    R_f: float
    R_f_plane: float                   # R_f among face nodes on the plane y = 0 (3D; axi: R_f)
    R_contact: float                   # largest radius of the nodes on the wall at the end (nan: none)
    lip: float                         # height above the wall of the face node at R_f
    peak_eps: float
    steps: int
    wall_time: float                   # seconds of stepping and step measurement (no compilation)
    cost_per_node_step: float          # seconds of internal-force evaluation per node per step
    energy_error: float                # final |balance| / T0
    max_energy_error: float            # max over the history
    T0: float
    history: dict = field(repr=False, default_factory=dict)   # t, L_f, R_f, T, U_el, W_p, W_c, err, dt
    profile: np.ndarray = field(repr=False, default=None)     # (k, 2): height z, radius r
    eps_field: np.ndarray = field(repr=False, default=None)   # (ne*nq, dim + 1): gp position, ep
    x: np.ndarray = field(repr=False, default=None)           # final positions
    T_max: float = float("nan")        # largest Gauss-point temperature at the end (K)
    thermal: bool = False              # the material heats (Johnson-Cook with a heat capacity)
    length: float = float("nan")       # bar length z_max - z_min at the end (m)
    z_min: float = float("nan")        # height of the lowest node above the wall (> 0: rebounded)
    T_field: np.ndarray = field(repr=False, default=None)     # (ne*nq,): gp temperature (K)
    status: str = "completed"          # "completed" (reached t_end / nsteps) or "stopped" (see Run)
    stop_time: float = float("nan")    # time (s) of the state that stopped the run (nan: completed)
    stop_step: int = -1                # step index of that state (-1: completed)
    stop_reason: str = ""              # why the run stopped ("" when completed)

    @property
    def D_f(self) -> float:
        """Footprint diameter ``2 R_f`` (m)."""
        return 2.0 * self.R_f


def _edges(model):
    """Element edges (pairs of node indices) from scikit-fem's mesh topology."""
    e = model.mesh.facets if model.axi else model.mesh.edges
    return np.ascontiguousarray(e.T.astype(np.int64))


@njit(cache=True)
def _min_edge(x, edges):
    """Length of the shortest edge (``edges`` (k, 2) node pairs) at the positions ``x``."""
    dim = x.shape[1]
    best = np.inf
    for k in range(edges.shape[0]):
        a = edges[k, 0]
        b = edges[k, 1]
        d2 = 0.0
        for i in range(dim):
            d = x[a, i] - x[b, i]
            d2 += d * d
        if d2 < best:
            best = d2
    return np.sqrt(best)


@njit(cache=True)
def _kick_drift(x, v, vb, f, mass, fixed, dt, dt_prev, first, wall):
    """One central-difference update in place: ``a = -f / m`` (0 on the fixed components),
    ``vb`` the velocity before the update (``v - dt/2 a`` at the first step: ``v^{-1/2}``),
    ``v += (dt_prev + dt)/2 a``; with the ``wall``, a node whose ``z + dt v_z`` would be
    negative gets ``v_z = -z / dt`` (and lands on the wall); ``x += dt v``. Returns the work
    of the wall impulses of the step (J, <= 0): impulse times the mean of the velocities
    before and after."""
    nn, dim = x.shape
    h = 0.5 * (dt_prev + dt)
    hb = 0.5 * dt
    wc = 0.0
    for k in range(nn):
        for i in range(dim):
            a = -f[k, i] / mass[k]
            if fixed[k, i]:
                a = 0.0
            vb[k, i] = v[k, i] - hb * a if first else v[k, i]
            v[k, i] = v[k, i] + h * a
        hit = False
        if wall:
            z = x[k, dim - 1]
            vz = v[k, dim - 1]
            if z + dt * vz < 0.0:
                hit = True
                vn = -z / dt
                v[k, dim - 1] = vn
                wc -= mass[k] * (vn - vz) * 0.5 * (vn + vb[k, dim - 1])
        for i in range(dim):
            x[k, i] = x[k, i] + dt * v[k, i]
        if hit:
            x[k, dim - 1] = 0.0
    return wc


@njit(cache=True)
def _gauss_jmin(x, conn, N, dNdX, Rg, axi):
    """The smallest ``J = det F`` over all Gauss points at the positions ``x`` (axisymmetric:
    with the hoop stretch ``r / R``) and its element and Gauss point: ``(J, e, g)``. A
    non-finite ``J`` is returned as found (``J > 0`` is then false)."""
    ne, nq, nen = N.shape
    dim = x.shape[1]
    best, be, bg = np.inf, -1, -1
    F = np.zeros((3, 3))
    for e in range(ne):
        for g in range(nq):
            F[:, :] = 0.0
            F[2, 2] = 1.0
            for a in range(nen):
                na = conn[e, a]
                for i in range(dim):
                    xi = x[na, i]
                    for j in range(dim):
                        F[i, j] += xi * dNdX[e, g, a, j]
            if axi:
                r = 0.0
                for a in range(nen):
                    r += N[e, g, a] * x[conn[e, a], 0]
                F[2, 2] = r / Rg[e, g]
            J = (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
                 - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
                 + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))
            if not J > 0.0:
                return J, e, g
            if J < best:
                best, be, bg = J, e, g
    return best, be, bg


def _radius(model, x):
    return x[:, 0] if model.axi else np.hypot(x[:, 0], x[:, 1])


#: a run stops when its stable step falls below this fraction of its first one
DT_STOP_FRACTION = 1e-3


class Run:
    """State of an explicit run; :meth:`advance` may stop on a wall-clock budget and be resumed
    (the object pickles), :meth:`result` collects the outputs.

    Stop conditions (the run ends there instead of running on; :attr:`status` becomes
    ``"stopped"`` with :attr:`stop_time`, :attr:`stop_step` and :attr:`stop_reason`):

    * ``J <= 0`` or a non-finite ``J`` at a Gauss point (an inverted element), or a non-finite
      internal force or stored energy, in the state reached by a step (checked after every
      step; the stop time and step are those of that state);
    * a stable step below :data:`DT_STOP_FRACTION` of the first one (checked before a step,
      without the shortening of the last step to ``t_end``), or one that cannot be measured
      (the power iteration gives ``lambda_max <= 0`` or not a number).

    The history ends with the last recorded state before the stop. A run that meets no stop
    condition does exactly the arithmetic it did without the checks (they only read the state).
    """

    def __init__(self, model: Model, velocity, t_end=None, nsteps=None, wall=True, fbar=True,
                 dt_every=100, record_every=10, label="", fixed_dt=None, kernel="fast"):
        m = self.model = model
        self.t_end, self.nsteps, self.wall, self.label = t_end, nsteps, wall, label
        self.dt_every, self.record_every, self.fixed_dt = dt_every, record_every, fixed_dt
        self.x = m.X.copy()
        self.v = np.array(velocity, dtype=float, copy=True)
        self.v[m.fixed] = 0.0
        self.forces = Forces(m, fbar, kernel)
        self.f, self.U = self.forces.step(self.x)
        self.forces.seconds, self.forces.calls = 0.0, 0   # the first call compiles: not timed
        self.T0 = 0.5 * float(np.sum(m.mass[:, None] * self.v * self.v))
        self.Wc = 0.0
        self.t = 0.0
        self.step = 0
        self.wall_time = 0.0
        self.hist = {k: [] for k in ("t", "L_f", "R_f", "T", "U_el", "W_p", "W_c", "err", "dt",
                                     "T_max")}
        t0 = time.perf_counter()
        if fixed_dt:
            self.dt, self.evec = fixed_dt, None
        else:
            self.dt, _, self.evec = stable_step(self.forces, self.x, m.mass, m.fixed,
                                                iterations=100, f0=self.f)
        self.wall_time += time.perf_counter() - t0
        self.edges = _edges(m)
        self.dt_meas, self.h_meas = self.dt, _min_edge(self.x, self.edges)
        self.dt_prev = 0.0   # the first velocity update is a half step
        self.dt_first = self.dt
        self.status = "running"
        self.stop_time, self.stop_step, self.stop_reason = float("nan"), -1, ""

    def _stop(self, reason: str):
        self.status = "stopped"
        self.stop_time, self.stop_step, self.stop_reason = float(self.t), int(self.step), reason

    def _geometry(self, x):
        """``(L_f, R_f)`` of the positions ``x``."""
        m = self.model
        return float(x[:, -1].max()), float(_radius(m, x[m.face]).max())

    def _record(self, T, Uavg, Wp, geometry):
        """Record of step n: ``geometry = (L_f, R_f)`` of ``x_n``; energies: kinetic ``T_n =
        1/2 v^{n-1/2} M v^{n+1/2}`` (the form that the central difference conserves exactly with
        ``U(x_n)`` for a linear system), stored elastic energy and plastic work at step n,
        contact work up to step n; the largest temperature at step n."""
        h = self.hist
        h["t"].append(self.t)
        h["L_f"].append(geometry[0])
        h["R_f"].append(geometry[1])
        h["T"].append(T)
        h["U_el"].append(Uavg)
        h["W_p"].append(Wp)
        h["W_c"].append(self.Wc)
        h["err"].append((T + Uavg + Wp + self.Wc - self.T0) / self.T0 if self.T0 > 0 else 0.0)
        h["dt"].append(self.dt)
        h["T_max"].append(float(self.forces.To.max()))

    @property
    def stopped(self) -> bool:
        return getattr(self, "status", "running") == "stopped"

    @property
    def done(self):
        if self.stopped:
            return True
        if self.nsteps is not None and self.step >= self.nsteps:
            return True
        return self.t_end is not None and self.t >= self.t_end * (1 - 1e-12)

    def advance(self, max_wall: float | None = None):
        """Step until the end (or until ``max_wall`` seconds have passed); returns ``done``."""
        t_start = time.perf_counter()
        m, fixed, forces = self.model, self.model.fixed, self.forces
        mm = m.mass[:, None]
        x, v, f = self.x, self.v, self.f
        vb = np.empty_like(v)
        while not self.done:
            if max_wall is not None and time.perf_counter() - t_start > max_wall:
                break
            dt = self.dt
            if not self.fixed_dt:
                # the measured step every dt_every steps; in between scaled by the shrinking of
                # the shortest element edge since the measurement
                h_now = _min_edge(x, self.edges)
                if self.step > 0 and self.step % self.dt_every == 0:
                    try:
                        self.dt_meas, _, self.evec = stable_step(forces, x, m.mass, fixed,
                                                                 v0=self.evec, iterations=12, f0=f)
                    except ValueError:   # math.sqrt of lambda_max <= 0
                        self._stop("stable step not measurable (lambda_max <= 0)")
                        break
                    self.h_meas = h_now
                dt = self.dt_meas * min(1.0, h_now / self.h_meas)
                if not dt >= DT_STOP_FRACTION * self.dt_first:
                    self._stop(f"stable step {dt:.4g} s below {DT_STOP_FRACTION:g} of the first "
                               f"({self.dt_first:.4g} s)")
                    break
            if self.t_end is not None:
                dt = min(dt, self.t_end - self.t)
            self.dt = dt
            record = self.step % self.record_every == 0
            if record:
                geometry = self._geometry(x)
            # kick, wall, drift in place (the arithmetic of the numpy form, one compiled call)
            self.Wc += _kick_drift(x, v, vb, f, m.mass, fixed, dt, self.dt_prev, self.step == 0,
                                   self.wall)
            if record:
                self._record(0.5 * float(np.sum(mm * vb * v)), self.U, forces.Wp, geometry)
            fn, U = forces.step(x, dt)
            f = fn
            self.f = f
            self.t += dt
            self.step += 1
            self.dt_prev = dt
            self.U = U
            jmin, e_bad, g_bad = _gauss_jmin(x, m.conn, m.N, m.dNdX, m.Rg, m.axi)
            if not jmin > 0.0:
                self._stop(f"J = {jmin:.4g} <= 0 (or not finite) at Gauss point {g_bad} of "
                           f"element {e_bad}")
                break
            if not (math.isfinite(U) and np.isfinite(f).all()):
                self._stop("non-finite internal force or stored energy")
                break
        if self.stopped:
            pass
        elif self.done and (not self.hist["t"] or self.hist["t"][-1] < self.t):
            v_next = v - (self.dt_prev * f / mm) * ~fixed     # tentative, for the record only
            self._record(0.5 * float(np.sum(mm * v * v_next)), self.U, forces.Wp, self._geometry(x))
        if self.done and not self.stopped:
            self.status = "completed"
        self.wall_time += time.perf_counter() - t_start
        return self.done

    def result(self) -> TaylorResult:
        m, x, forces = self.model, self.x, self.forces
        hist = {k: np.asarray(val) for k, val in self.hist.items()}
        r = _radius(m, x)
        order = np.argsort(x[m.outer, -1])
        profile = np.column_stack([x[m.outer[order], -1], r[m.outer[order]]])
        xq = np.einsum("eqa,eai->eqi", m.N, x[m.conn]).reshape(-1, x.shape[1])
        plane = m.face if m.axi else m.face[np.abs(m.X[m.face, 1]) < 1e-9 * m.R0]
        r_wall = _radius(m, x[x[:, -1] <= 1e-12 * m.L0])
        return TaylorResult(
            kind=m.kind, label=self.label, nodes=m.nodes, elements=m.elements,
            L_f=float(x[:, -1].max()), R_f=float(_radius(m, x[m.face]).max()),
            R_f_plane=float(_radius(m, x[plane]).max()),
            R_contact=float(r_wall.max()) if r_wall.size else float("nan"),
            lip=float(x[m.face[np.argmax(_radius(m, x[m.face]))], -1]),
            peak_eps=float(forces.epo.max()), steps=self.step, wall_time=self.wall_time,
            cost_per_node_step=forces.seconds / (forces.calls * m.nodes),
            energy_error=float(abs(hist["err"][-1])),
            max_energy_error=float(np.abs(hist["err"]).max()),
            T0=self.T0, history=hist, profile=profile,
            eps_field=np.column_stack([xq, forces.epo.ravel()]), x=x,
            T_max=float(forces.To.max()), T_field=forces.To.ravel().copy(),
            thermal=bool(m.material.thermal), length=float(x[:, -1].max() - x[:, -1].min()),
            z_min=float(x[:, -1].min()), status=getattr(self, "status", "completed"),
            stop_time=getattr(self, "stop_time", float("nan")),
            stop_step=getattr(self, "stop_step", -1), stop_reason=getattr(self, "stop_reason", ""))


def simulate(model: Model, velocity, t_end: float | None = None, nsteps: int | None = None,
             wall: bool = True, fbar: bool = True, dt_every: int = 100, record_every: int = 10,
             label: str = "", fixed_dt: float | None = None, kernel: str = "fast") -> TaylorResult:
    """Central-difference run from the reference configuration with initial ``velocity``
    (nn, dim) up to ``t_end`` or ``nsteps`` steps (see :class:`Run`)."""
    run = Run(model, velocity, t_end, nsteps, wall, fbar, dt_every, record_every, label, fixed_dt,
              kernel)
    run.advance()
    return run.result()


def taylor_run(model: Model, v0=CASE_A["v0"], t_end=CASE_A["t_end"], **kw) -> Run:
    """A :class:`Run` of the Taylor impact (see :func:`run_taylor`)."""
    vel = np.zeros_like(model.X)
    vel[:, -1] = -v0
    return Run(model, vel, t_end=t_end, wall=True, **kw)


def run_taylor(model: Model, v0=CASE_A["v0"], t_end=CASE_A["t_end"], **kw) -> TaylorResult:
    """Taylor impact: the bar (z in [0, L0]) moves at ``-v0`` onto the wall ``z = 0``."""
    vel = np.zeros_like(model.X)
    vel[:, -1] = -v0
    return simulate(model, vel, t_end=t_end, wall=True, **kw)


def richardson(h, f):
    """Extrapolation from three results ``f`` on meshes ``h`` with a constant ratio:
    ``(f_extrapolated, observed order)``. If the differences change sign, returns the finest
    value and ``nan``."""
    h = np.asarray(h, float)
    f = np.asarray(f, float)
    ratio = h[0] / h[1]
    d1, d2 = f[0] - f[1], f[1] - f[2]
    if d1 * d2 <= 0 or d2 == 0:
        return float(f[2]), float("nan")
    p = math.log(d1 / d2) / math.log(ratio)
    return float(f[2] - d2 / (ratio ** p - 1.0)), p


# --------------------------------------------------------------------------------------------
# case A study
# --------------------------------------------------------------------------------------------
#: axisymmetric meshes nr x nz (near-square elements); 4/8/16 is the extrapolation triple, 6 x 60
#: the comparison for the 3 x 3 x 60 quarter bar; with 12 x 120 the radial element sizes 0.8, 0.53,
#: 0.4, 0.27, 0.2 mm of the spg spacings (verification/taylor.py, FE_MATCH)
AXI_MESHES = [(4, 40), (6, 60), (8, 80), (12, 120), (16, 160)]
#: quarter-bar O-grids: core elements per side, ring elements radially, layers; the radial
#: resolution (core + ring elements along a symmetry plane) matches the 4 x 40 and 6 x 60 meshes
HEX_MESHES = [(2, 2, 40), (3, 3, 60)]

FIELDS = ["model", "mesh", "nodes", "elements", "L_f_mm", "R_f_mm", "R_f_plane_mm", "R_contact_mm",
          "lip_mm", "peak_eps", "energy_error",
          "max_energy_error", "steps", "wall_time_s", "cost_per_node_step_us"]
#: the columns of a case with heating (the steel case): those of case A, then the footprint
#: diameter 2 R_f, the bar length z_max - z_min, the height z_min of its lowest node above the
#: wall (> 0: the bar has rebounded off the wall) and the largest Gauss-point temperature
THERMAL_FIELDS = FIELDS + ["D_f_mm", "length_mm", "z_min_mm", "T_max_K"]
#: quantities extrapolated (case A; the steel case also the temperature)
QUANTITIES = ("L_f", "R_f", "peak_eps")
THERMAL_QUANTITIES = ("L_f", "D_f", "length", "peak_eps", "T_max")


def _row(res: TaylorResult):
    row = dict(model=res.kind, mesh=res.label, nodes=res.nodes, elements=res.elements,
               L_f_mm=f"{res.L_f * 1e3:.4f}", R_f_mm=f"{res.R_f * 1e3:.4f}",
               R_f_plane_mm=f"{res.R_f_plane * 1e3:.4f}", R_contact_mm=f"{res.R_contact * 1e3:.4f}",
               lip_mm=f"{res.lip * 1e3:.4f}",
               peak_eps=f"{res.peak_eps:.4f}", energy_error=f"{res.energy_error:.3e}",
               max_energy_error=f"{res.max_energy_error:.3e}", steps=res.steps,
               wall_time_s=f"{res.wall_time:.1f}",
               cost_per_node_step_us=f"{res.cost_per_node_step * 1e6:.3f}")
    if res.thermal:
        row.update(D_f_mm=f"{res.D_f * 1e3:.4f}", length_mm=f"{res.length * 1e3:.4f}",
                   z_min_mm=f"{res.z_min * 1e3:.4f}", T_max_K=f"{res.T_max:.2f}")
    return row


def extrapolate(axi_results, quantities=QUANTITIES):
    """Richardson extrapolation of ``quantities`` (attributes of :class:`TaylorResult`) from the
    finest triple of axisymmetric meshes ``n x m``, ``2n x 2m``, ``4n x 4m`` among
    ``[(spec, TaylorResult)]``: ``{"L_f": (value, order, specs), ...}`` (empty without such a
    triple)."""
    by = {tuple(int(k) for k in spec.split("x")): (spec, r) for spec, r in axi_results}
    triples = [d for d in sorted(by) if (2 * d[0], 2 * d[1]) in by and (4 * d[0], 4 * d[1]) in by]
    if not triples:
        return {}
    d = triples[-1]
    chain = [by[d], by[(2 * d[0], 2 * d[1])], by[(4 * d[0], 4 * d[1])]]
    h = [1.0, 0.5, 0.25]
    out = {}
    for q in quantities:
        fx, p = richardson(h, [getattr(r, q) for _, r in chain])
        out[q] = (fx, p, [spec for spec, _ in chain])
    return out


def mesh_model(kind, spec, case=CASE_A):
    """The model of ``case`` (:data:`CASES`) on the mesh ``spec``: ``"nr x nz"`` (``kind``
    "axi") or ``"core x ring x layers"`` ("hex")."""
    dims = tuple(int(k) for k in spec.split("x"))
    kw = dict(R0=case["R0"], L0=case["L0"], material=case["material"])
    return axisymmetric_model(*dims, **kw) if kind == "axi" else quarter_model(*dims, **kw)


def main(argv=None):
    """Mesh study of a case (``--case A`` or ``steel``), resumable: each call advances the
    runs for at most ``--budget`` seconds, keeps unfinished runs as pickles in ``--work`` and
    exits with status 3 until all are done; then writes the tables and prints the
    extrapolation."""
    import os
    import pickle
    import sys
    ap = argparse.ArgumentParser(description="explicit FE Taylor bar, mesh study of a case")
    ap.add_argument("--case", default="A", choices=sorted(CASES), help="case A (copper, J2) or "
                    "steel (42CrMo4, Johnson-Cook with rate and heating)")
    ap.add_argument("--axi", nargs="*", default=[f"{a}x{b}" for a, b in AXI_MESHES],
                    help="axisymmetric meshes nr x nz (coarse to fine)")
    ap.add_argument("--hex", nargs="*", default=["x".join(map(str, m)) for m in HEX_MESHES],
                    help="quarter-bar O-grids core x ring x layers")
    ap.add_argument("--work", default="taylor_fe_work", help="directory for runs and results")
    ap.add_argument("--budget", type=float, default=None, help="seconds of stepping per call")
    ap.add_argument("--csv", default=None, help="summary table (history and profile tables next to it)")
    args = ap.parse_args(argv)
    case = CASES[args.case]
    thermal = case["material"].thermal
    os.makedirs(args.work, exist_ok=True)
    t_start = time.perf_counter()
    results = []
    for kind, spec in [("axi", s_) for s_ in args.axi] + [("hex", s_) for s_ in args.hex]:
        done_path = os.path.join(args.work, f"{args.case}-{kind}-{spec}.result.pkl")
        run_path = os.path.join(args.work, f"{args.case}-{kind}-{spec}.run.pkl")
        if os.path.exists(done_path):
            with open(done_path, "rb") as fh:
                results.append((kind, spec, pickle.load(fh)))
            continue
        if os.path.exists(run_path):
            with open(run_path, "rb") as fh:
                run = pickle.load(fh)
        else:
            run = taylor_run(mesh_model(kind, spec, case), v0=case["v0"], t_end=case["t_end"],
                             label=spec)
        left = None if args.budget is None else args.budget - (time.perf_counter() - t_start)
        if left is not None and left <= 0 or not run.advance(left):
            with open(run_path, "wb") as fh:
                pickle.dump(run, fh)
            print(f"{kind} {spec}: t = {run.t * 1e6:.2f} us, step {run.step}; call again", flush=True)
            sys.exit(3)
        res = run.result()
        with open(done_path, "wb") as fh:
            pickle.dump(res, fh)
        if os.path.exists(run_path):
            os.remove(run_path)
        print(_row(res), flush=True)
        results.append((kind, spec, res))
    quantities = THERMAL_QUANTITIES if thermal else QUANTITIES
    for q, (fx, p, triple) in extrapolate([(spec, r) for k, spec, r in results if k == "axi"],
                                          quantities).items():
        unit = (1e3, "mm") if q in ("L_f", "R_f", "D_f", "length") else (1.0, "K" if q == "T_max" else "")
        pub = PUBLISHED_CASE_A.get(q) if args.case == "A" else None
        print(f"{q}: extrapolated {fx * unit[0]:.4f} {unit[1]} (observed order {p:.2f}) from "
              f"{'/'.join(triple)}" + (f"; published {pub * 1e3:.2f} mm" if pub else ""))
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            wr = csv.DictWriter(fh, THERMAL_FIELDS if thermal else FIELDS)
            wr.writeheader()
            for _, _, r in results:
                wr.writerow(_row(r))
        base = args.csv[:-4] if args.csv.endswith(".csv") else args.csv
        t_us = case["t_end"] * 1e6
        with open(base + "_history.csv", "w", newline="") as fh:
            wr = csv.writer(fh)
            # wall_work_J: work of the wall impulses on the bar (negative: energy taken out)
            wr.writerow(["model", "mesh", "t_us", "L_f_mm", "R_f_mm", "kinetic_J", "elastic_J",
                         "plastic_J", "wall_work_J", "balance_error"] + (["T_max_K"] if thermal else []))
            for _, spec, r in results:
                hh = r.history
                idx = np.unique(np.r_[np.searchsorted(hh["t"], np.arange(0, t_us + 0.01, 1.0) * 1e-6),
                                      len(hh["t"]) - 1].clip(0, len(hh["t"]) - 1))
                for k in idx:
                    wr.writerow([r.kind, spec, f"{hh['t'][k] * 1e6:.3f}", f"{hh['L_f'][k] * 1e3:.4f}",
                                 f"{hh['R_f'][k] * 1e3:.4f}", f"{hh['T'][k]:.4f}",
                                 f"{hh['U_el'][k]:.4f}", f"{hh['W_p'][k]:.4f}",
                                 f"{-hh['W_c'][k]:.4f}", f"{hh['err'][k]:.3e}"]
                                + ([f"{hh['T_max'][k]:.2f}"] if thermal else []))
        with open(base + "_profile.csv", "w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(["model", "mesh", "z_mm", "r_mm"])
            for _, spec, r in results:
                for z, rr in r.profile:
                    wr.writerow([r.kind, spec, f"{z * 1e3:.4f}", f"{rr * 1e3:.4f}"])


if __name__ == "__main__":
    main()
