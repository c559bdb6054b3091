"""Reference finite-strain J2 / Johnson-Cook return map, one material point at a time.

This module is deliberately independent of :mod:`spg` (no import, no shared code): it is the
cross-check of ``spg.materials`` and the material law of the finite-element references.

Formulation (Simo 1992, CMAME 99:61, boxes 1-2; Simo & Hughes 1998, *Computational
Inelasticity*, section 9.2), written here in Simo's original incremental form, which differs on
purpose from spg's (spg stores ``Cp^-1`` and uses ``be_tr = F Cp^-1 F^T``):

* history per point: the deformation gradient ``F_n`` of the last converged step, the elastic
  left Cauchy-Green tensor ``be_n``, the equivalent plastic strain ``ep_n`` and the
  temperature ``T_n``;
* relative deformation gradient ``f = F_{n+1} F_n^-1``, trial ``be_tr = f be_n f^T``;
* ``numpy.linalg.eigh`` of ``be_tr``; principal elastic log strains ``e_a = ln(lam_a)``;
* Kirchhoff stress ``tau_a = K tr(e) + 2 G dev(e)_a`` (bulk and shear moduli);
* Mises trial stress ``q_tr``; if above the flow stress, the plastic increment ``dg`` solves
  ``q_tr - 3 G dg = sigma_f(ep_n + dg, dg / dt, T_n)`` (closed form for linear hardening,
  ``scipy.optimize.brentq`` otherwise) and the deviatoric principal stresses are scaled by
  ``1 - 3 G dg / q_tr``;
* plastic work ``dw = sum_a tau_a d eps^p_a`` with ``d eps^p_a = 3/2 dg s_a^tr / q_tr``;
  temperature ``T_{n+1} = T_n + taylor_quinney dw / (rho c)`` (flow stress at ``T_n``).

Flow stress (Johnson & Cook 1983): ``(A + B ep^n)(1 + C ln(max(epdot / eps_dot0, 1)))
(1 - T*^m)``, ``T* = clip((T - T_room)/(T_melt - T_room), 0, 1)``; the rate factor only with
``rate=True``, the softening only with ``thermal=True``. Linear isotropic hardening is
``A = sigma_y, B = H, n = 1``.

Units: any consistent set (stresses and ``dw`` in one unit, absolute temperatures).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

__all__ = ["FlowLaw", "PointState", "initial_point", "return_map", "run_path"]


@dataclass(frozen=True)
class FlowLaw:
    """Hencky elasticity (E, nu) and a Johnson-Cook flow stress.

    ``linear=True`` (with ``n = 1``, no rate, no thermal) uses the closed-form return of linear
    hardening. ``heat`` is ``taylor_quinney / (density * heat_capacity)``.
    """

    E: float
    nu: float
    A: float
    B: float = 0.0
    n: float = 1.0
    C: float = 0.0
    eps_dot0: float = 1.0
    m: float = 1.0
    T_room: float = 293.0
    T_melt: float = 1793.0
    heat: float = 0.0
    rate: bool = False
    thermal: bool = False
    linear: bool = False

    @property
    def K(self) -> float:
        return self.E / (3.0 * (1.0 - 2.0 * self.nu))

    @property
    def G(self) -> float:
        return self.E / (2.0 * (1.0 + self.nu))

    def flow_stress(self, ep: float, epdot: float, T: float) -> float:
        hard = self.A + self.B * (1.0 if self.n == 0.0 else ep ** self.n)
        rate = 1.0
        if self.rate:
            rate = 1.0 + self.C * np.log(max(epdot / self.eps_dot0, 1.0))
        soft = 1.0
        if self.thermal:
            Tstar = min(max((T - self.T_room) / (self.T_melt - self.T_room), 0.0), 1.0)
            soft = 1.0 - Tstar ** self.m
        return hard * rate * soft


@dataclass(frozen=True)
class PointState:
    F: np.ndarray    # (3, 3) deformation gradient of the last step
    be: np.ndarray   # (3, 3) elastic left Cauchy-Green tensor
    ep: float        # equivalent plastic strain
    T: float         # temperature


def initial_point(T0: float = 293.0) -> PointState:
    return PointState(np.eye(3), np.eye(3), 0.0, T0)


def return_map(law: FlowLaw, F_new: np.ndarray, s: PointState, dt: float):
    """One step at one point: ``(tau (3, 3), new PointState, dw)``."""
    f = F_new @ np.linalg.inv(s.F)
    be_tr = f @ s.be @ f.T
    be_tr = 0.5 * (be_tr + be_tr.T)
    lam2, Q = np.linalg.eigh(be_tr)
    e = 0.5 * np.log(lam2)
    vol = e.sum()
    s_tr = 2.0 * law.G * (e - vol / 3.0)
    q_tr = np.sqrt(1.5) * np.linalg.norm(s_tr)
    press = law.K * vol
    f_tr = q_tr - law.flow_stress(s.ep, 0.0, s.T)
    dg = 0.0
    if f_tr > 0.0:
        if law.linear:
            dg = f_tr / (3.0 * law.G + law.B)
        else:
            def g(x):
                return q_tr - 3.0 * law.G * x - law.flow_stress(s.ep + x, x / dt if law.rate else 0.0, s.T)
            hi = f_tr / (3.0 * law.G)
            dg = hi if g(hi) >= 0.0 else brentq(g, 0.0, hi, xtol=1e-300, rtol=1e-15, maxiter=500)
    scale = 1.0 - 3.0 * law.G * dg / q_tr if dg > 0.0 else 1.0
    tau_p = press + scale * s_tr
    tau = (Q * tau_p) @ Q.T
    deps_p = 1.5 * dg * s_tr / q_tr if dg > 0.0 else np.zeros(3)
    dw = float(tau_p @ deps_p)
    e_el = e - deps_p
    be_new = (Q * np.exp(2.0 * e_el)) @ Q.T
    T_new = s.T + law.heat * dw if law.thermal else s.T
    return tau, PointState(F_new.copy(), be_new, s.ep + dg, T_new), dw


def run_path(law: FlowLaw, Fs: np.ndarray, dt: float, T0: float = 293.0):
    """Drive points along ``Fs`` (steps, P, 3, 3). Returns per step and point the Kirchhoff
    stress (steps, P, 3, 3), plastic strain, temperature, plastic work increment (steps, P) and
    ``Cp^-1 = F^-1 be F^-T`` (steps, P, 3, 3)."""
    Fs = np.asarray(Fs, dtype=float)
    nsteps, P = Fs.shape[:2]
    tau = np.zeros((nsteps, P, 3, 3))
    ep = np.zeros((nsteps, P))
    T = np.zeros((nsteps, P))
    dw = np.zeros((nsteps, P))
    Cp_inv = np.zeros((nsteps, P, 3, 3))
    for p in range(P):
        st = initial_point(T0)
        for k in range(nsteps):
            tau[k, p], st, dw[k, p] = return_map(law, Fs[k, p], st, dt)
            ep[k, p], T[k, p] = st.ep, st.T
            Finv = np.linalg.inv(st.F)
            Cp_inv[k, p] = Finv @ st.be @ Finv.T
    return tau, ep, T, dw, Cp_inv
