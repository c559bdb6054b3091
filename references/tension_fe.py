"""Tension of a round bar to failure onset: axisymmetric explicit FE, the ends driven at a velocity.

Independent of :mod:`spg` (nothing imported from it). The element, material and time stepping
are those of the Taylor-bar reference :mod:`references.explicit_fe` (axisymmetric Q1 with F-bar on
a scikit-fem :class:`skfem.MeshQuad`, the numba J2 / Johnson-Cook Hencky return map, lumped mass,
central differences, the power-iteration stable step scaled with the shortest edge between
measurements); this module adds the pulled ends:

* the half length by symmetry: the mesh covers ``0 <= r <= R(Z)``, ``0 <= Z <= L / 2`` with ``Z``
  measured from the mid-length section; the nodes on ``Z = 0`` have ``v_z = 0``, those on the axis
  ``v_r = 0``; the nodes of the end face ``Z = L / 2`` have ``v_z = v_end`` (prescribed each step,
  radially free: a frictionless grip), so the two ends of the full bar move apart at ``2 v_end``;
* the imperfection that puts the neck at mid-length: the radius ``R(Z) = R0 (1 - delta (1 +
  cos(pi Z / w)) / 2)`` for ``|Z| < w``, ``R0`` beyond (:func:`radius_profile`; the nodes of the
  tensor mesh of the perfect bar mapped radially);
* the force: the internal force on the driven end nodes, ``F = sum f_z`` (the axisymmetric rings
  are full, so ``F`` is the force on the full bar; the prescribed velocity is constant, so this is
  the reaction of the grip); its mean over windows of the elongation (:func:`mean_force`);
* energy: kinetic ``1/2 v^{n-1/2} M v^{n+1/2}``, stored elastic energy and plastic work of the
  return map, the work of the prescribed velocity ``W_ext`` (the work of its velocity corrections on
  the mean of the velocities before and after each step, as the platen work of
  :mod:`references.upsetting_fe`); balance error ``(T + U + W_p - W_ext - T_0) / max(T_0, W_ext)``.

The initial velocity is the homogeneous elastic stretching field, ``v_z = v_end Z / (L / 2)``,
``v_r = -nu v_end r / (L / 2)`` (:func:`initial_velocity`), so the ends do not strike the bar (no
start-up wave of ``rho c v_end``, which at 10 m/s in steel is 400 MPa, at the yield stress).

No failure model: the run stops at the elongation asked for, at an inverted element (``J <= 0``)
or at a stable step below :data:`references.explicit_fe.DT_STOP_FRACTION` of the first.

Closed forms (a perfect bar, homogeneous, J2 with linear hardening ``sigma = sigma_y + H eps_p``,
``eps_p`` the logarithmic strain less the elastic one): the force ``F = sigma A0 exp(-eps)``,
``eps = ln(1 + e)`` at the engineering elongation ``e`` (:func:`homogeneous_force`), maximal at
Considere's strain ``eps_u = (H - sigma_y) / H`` (plus ``sigma / E``; :func:`considere_strain`).

Run one case from the command line (one thread)::

    PYTHONPATH=. NUMBA_NUM_THREADS=1 python -m references.tension_fe --mesh 8 --elongation 0.5
"""
from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field

import numpy as np
import skfem

from .explicit_fe import (DT_STOP_FRACTION, Forces, Material, _edges, _gauss_jmin, _min_edge, axisymmetric_mesh,
                          fe_model, stable_step)

__all__ = ["TENSION", "STEEL", "radius_profile", "tension_model", "initial_velocity", "TensionRun",
           "TensionResult", "run_tension", "mean_force", "homogeneous_force", "considere_strain"]

#: the material: a J2 steel with linear hardening (E 200 GPa, nu 0.3, rho 7850 kg/m3, sigma_y
#: 400 MPa, H 600 MPa); Considere's necking strain (H - sigma_y) / H = 1/3
STEEL = Material(rho=7850.0, E=200e9, nu=0.3, A=400e6, B=600e6, n=1.0)
#: the problem: a bar of 5 mm diameter and 20 mm length, ends pulled apart at 2 x 10 m/s; the
#: imperfection: 1 % of the radius at mid-length over a length of 2 w = 5 mm (one diameter)
TENSION = dict(R0=2.5e-3, L=20e-3, v_end=10.0, delta=0.01, w=2.5e-3, material=STEEL)


def radius_profile(Z, R0: float = TENSION["R0"], delta: float = TENSION["delta"], w: float = TENSION["w"]):
    """The radius of the imperfect bar at the distance ``Z`` from the mid-length section (m)."""
    Z = np.abs(np.asarray(Z, float))
    bump = np.where(Z < w, 0.5 * (1.0 + np.cos(np.pi * np.minimum(Z, w) / w)), 0.0)
    return R0 * (1.0 - delta * bump)


def tension_model(nr: int, nz: int, R0: float = TENSION["R0"], L: float = TENSION["L"],
                  delta: float = TENSION["delta"], w: float = TENSION["w"], material: Material = STEEL):
    """Axisymmetric Q1 model of the half bar ``0 <= Z <= L / 2`` (``nr x nz`` elements, the nodes
    mapped radially onto :func:`radius_profile`), with the symmetry conditions on the axis and on
    ``Z = 0`` and the end face ``Z = L / 2`` fixed in z (its velocity is prescribed by the run).
    Returns ``(model, end, outer)``: the end-face nodes and the lateral-surface nodes."""
    base = axisymmetric_mesh(nr, nz, R0, 0.5 * L)
    p = base.p.copy()
    outer0 = np.abs(p[0] - R0) < 1e-9 * R0
    p[0] = p[0] * radius_profile(p[1], R0, delta, w) / R0
    mesh = skfem.MeshQuad(p, base.t)
    m = fe_model("axisymmetric", mesh, skfem.ElementQuad1(), material, R0, 0.5 * L, 1.0)
    mid = np.abs(m.X[:, 1]) < 1e-9 * L
    end = np.flatnonzero(np.abs(m.X[:, 1] - 0.5 * L) < 1e-9 * L)
    m.fixed[:, 1] = mid
    m.fixed[end, 1] = True
    outer = np.flatnonzero(outer0)
    outer = outer[np.argsort(m.X[outer, 1])]
    m.outer = outer
    return m, end, outer


def initial_velocity(X, v_end: float, L: float, nu: float) -> np.ndarray:
    """Homogeneous elastic stretching (``X`` (n, 2) in (r, Z) with Z from the mid-length section, or
    (n, 3) in (x, y, Z)): ``v_z = 2 v_end Z / L``, lateral ``-nu 2 v_end / L`` times (x, y)."""
    X = np.asarray(X, float)
    rate = 2.0 * v_end / L
    v = -nu * rate * X
    v[:, -1] = rate * X[:, -1]
    return v


@dataclass
class TensionResult:
    label: str
    nr: int
    nz: int
    nodes: int
    v_end: float
    steps: int
    wall_time: float
    status: str                           # "completed" or "stopped: <reason>"
    elongation: float                     # reached engineering elongation of the full bar (-)
    energy_error: float
    max_energy_error: float
    peak_eps: float
    W_ext: float
    W_p: float
    history: dict = field(repr=False, default_factory=dict)   # per step: t, F, dt; records
    profiles: dict = field(repr=False, default_factory=dict)  # elongation -> (Z, r) of the lateral surface


class TensionRun:
    """The explicit run of one tension case (see the module docstring). ``profile_at``: the
    elongations (engineering, full bar) at which the lateral surface is stored."""

    def __init__(self, nr: int, nz: int | None = None, elongation: float = 0.5, v_end: float = TENSION["v_end"],
                 R0: float = TENSION["R0"], L: float = TENSION["L"], delta: float = TENSION["delta"],
                 w: float = TENSION["w"], material: Material = STEEL, dt_every: int = 100,
                 record_every: int = 20, jcheck_every: int = 20, profile_at=(), fbar: bool = True):
        nz = int(round(nr * 0.5 * L / R0)) if nz is None else nz
        if not elongation > 0.0:
            raise ValueError(f"elongation must be > 0, got {elongation!r}")
        if not (v_end > 0.0 and math.isfinite(v_end)):
            raise ValueError(f"v_end must be finite and > 0, got {v_end!r}")
        m, self.end, self.outer = tension_model(nr, nz, R0, L, delta, w, material)
        self.model = m
        self.nr, self.nz, self.v_end, self.R0, self.L = nr, nz, float(v_end), R0, L
        self.t_end = elongation * L / (2.0 * v_end)
        self.dt_every, self.record_every, self.jcheck_every = dt_every, record_every, jcheck_every
        self.x = m.X.copy()
        self.v = initial_velocity(m.X, v_end, L, material.nu)
        self.v[m.fixed] = 0.0
        self.v[self.end, 1] = v_end
        self.forces = Forces(m, fbar)
        self.f, self.U = self.forces.step(self.x)
        self.T0 = 0.5 * float(np.sum(m.mass[:, None] * self.v * self.v))
        self.W_ext = 0.0
        self.t = 0.0
        self.step = 0
        self.wall_time = 0.0
        t0 = time.perf_counter()
        self.dt, _, self.evec = stable_step(self.forces, self.x, m.mass, m.fixed, iterations=100, f0=self.f)
        self.dt_first = self.dt
        self.edges = _edges(m)
        self.dt_meas, self.h_meas = self.dt, _min_edge(self.x, self.edges)
        self.dt_prev = 0.0
        self.wall_time += time.perf_counter() - t0
        self.steps_t, self.steps_F, self.steps_dt = [], [], []
        self.rec = {k: [] for k in ("t", "elongation", "F", "r_neck", "T", "U_el", "W_p", "W_ext", "err")}
        self.mid_outer = int(self.outer[0])
        self.profile_at = sorted(float(e) for e in profile_at)
        self.profiles = {}
        self.status = "running"

    def elongation(self, t: float | None = None) -> float:
        """Engineering elongation of the full bar at time ``t`` (default now)."""
        return 2.0 * self.v_end * (self.t if t is None else t) / self.L

    @property
    def done(self) -> bool:
        return self.status != "running" or self.t >= self.t_end * (1 - 1e-12)

    def advance(self):
        t_start = time.perf_counter()
        m, forces = self.model, self.forces
        mm = m.mass[:, None]
        fixed, end, ve = m.fixed, self.end, self.v_end
        held = fixed.copy()  # the zero-velocity components: the end face's z is prescribed below instead
        held[end, 1] = False
        x, v, f = self.x, self.v, self.f
        while not self.done:
            h_now = _min_edge(x, self.edges)
            if self.step > 0 and self.step % self.dt_every == 0:
                self.dt_meas, lam, self.evec = stable_step(forces, x, m.mass, fixed, v0=self.evec,
                                                           iterations=12, f0=f)
                self.h_meas = h_now
            dt = min(self.dt_meas * min(1.0, h_now / self.h_meas), self.t_end - self.t)
            if not (dt > DT_STOP_FRACTION * self.dt_first) and self.t_end - self.t > DT_STOP_FRACTION * self.dt_first:
                self.status = f"stopped: stable step {dt:.3g} s below {DT_STOP_FRACTION:g} of the first"
                break
            a = -f / mm
            a[held] = 0.0
            vb = v - 0.5 * dt * a if self.step == 0 else v.copy()
            v += 0.5 * (self.dt_prev + dt) * a
            vz = v[end, 1].copy()
            v[end, 1] = ve
            self.W_ext += float(np.sum(m.mass[end] * (ve - vz) * 0.5 * (ve + vb[end, 1])))
            x += dt * v
            if self.step % self.record_every == 0:
                self._record(0.5 * float(np.sum(mm * vb * v)))
            f, self.U = forces.step(x, dt)
            self.f = f
            self.t += dt
            self.step += 1
            self.dt_prev = dt
            self.steps_t.append(self.t)
            self.steps_F.append(float(f[end, 1].sum()))
            self.steps_dt.append(dt)
            while self.profile_at and self.elongation() >= self.profile_at[0] * (1 - 1e-12):
                e = self.profile_at.pop(0)
                self.profiles[e] = np.column_stack([x[self.outer, 1], x[self.outer, 0]])
            if not np.isfinite(self.U) or (self.step % self.jcheck_every == 0
                                           and not _gauss_jmin(x, m.conn, m.N, m.dNdX, m.Rg, True)[0] > 0.0):
                self.status = f"stopped: J <= 0 or non-finite at t = {self.t:.6g} s"
                break
        self._record(0.5 * float(np.sum(mm * v * v)))
        if self.status == "running":
            self.status = "completed"
        self.wall_time += time.perf_counter() - t_start
        return True

    def _record(self, T):
        r = self.rec
        scale = max(self.T0, abs(self.W_ext))
        r["t"].append(self.t)
        r["elongation"].append(self.elongation())
        r["F"].append(float(self.f[self.end, 1].sum()))
        r["r_neck"].append(float(self.x[self.mid_outer, 0]))
        r["T"].append(T)
        r["U_el"].append(self.U)
        r["W_p"].append(self.forces.Wp)
        r["W_ext"].append(self.W_ext)
        r["err"].append((T + self.U + self.forces.Wp - self.W_ext - self.T0) / scale)

    def result(self, label: str = "") -> TensionResult:
        err = np.abs(np.asarray(self.rec["err"][1:] or [0.0]))
        hist = dict(t=np.asarray(self.steps_t), F=np.asarray(self.steps_F), dt=np.asarray(self.steps_dt),
                    **{f"rec_{k}": np.asarray(v) for k, v in self.rec.items()})
        return TensionResult(label=label or f"{self.nr}x{self.nz}", nr=self.nr, nz=self.nz, nodes=self.model.nodes,
                             v_end=self.v_end, steps=self.step, wall_time=self.wall_time, status=self.status,
                             elongation=self.elongation(), energy_error=float(err[-1]),
                             max_energy_error=float(err.max()), peak_eps=float(self.forces.epo.max()),
                             W_ext=self.W_ext, W_p=float(self.forces.Wp), history=hist, profiles=dict(self.profiles))


def run_tension(nr: int, nz: int | None = None, **kw) -> TensionResult:
    """One tension case on ``nr x nz`` elements of the half bar (``nz`` default: square elements)."""
    run = TensionRun(nr, nz, **kw)
    run.advance()
    return run.result()


def mean_force(t_steps, F_steps, e0: float, e1: float, v_end: float = TENSION["v_end"],
               L: float = TENSION["L"]) -> float:
    """Mean force (N) over the elongation window ``(e0, e1]``: the per-step forces weighted by their
    steps (``t_steps`` the end times of the steps, ``F_steps`` the force at them)."""
    t = np.asarray(t_steps, float)
    F = np.asarray(F_steps, float)
    t0, t1 = e0 * L / (2 * v_end), e1 * L / (2 * v_end)
    k = np.flatnonzero((t > t0 * (1 + 1e-12)) & (t <= t1 * (1 + 1e-12)))
    if k.size < 2:
        return float("nan")
    dt = np.diff(np.concatenate([[t[k[0] - 1] if k[0] > 0 else 0.0], t[k]]))
    return float(np.sum(F[k] * dt) / dt.sum())


def homogeneous_force(e, R0: float = TENSION["R0"], material: Material = STEEL):
    """Force (N) of the perfect bar stretched homogeneously to the engineering elongation ``e``
    (J2, linear hardening, Hencky elasticity: the plastic strain ``eps - sigma / E`` solved for the
    flow stress)."""
    eps = np.log1p(np.asarray(e, float))
    E, sy, H = material.E, material.A, material.B
    sig = np.minimum(E * eps, (sy + H * eps) / (1.0 + H / E))
    return sig * np.pi * R0 ** 2 * np.exp(-eps)


def considere_strain(material: Material = STEEL) -> float:
    """Logarithmic strain at the force maximum of the homogeneous bar: ``dsigma / deps = sigma``
    with ``sigma = (sigma_y + H eps) / (1 + H / E)`` gives ``eps_u = (H - sigma_y) / H``."""
    return (material.B - material.A) / material.B


def main(argv=None):
    ap = argparse.ArgumentParser(description="axisymmetric explicit FE tension of a round bar")
    ap.add_argument("--mesh", type=int, default=8, help="nr elements over the radius (square elements)")
    ap.add_argument("--elongation", type=float, default=0.5, help="engineering elongation to stop at")
    ap.add_argument("--speed", type=float, default=TENSION["v_end"], help="end velocity (m/s, each end)")
    a = ap.parse_args(argv)
    res = run_tension(a.mesh, elongation=a.elongation, v_end=a.speed)
    h = res.history
    print(f"{res.label}: {res.nodes} nodes, {res.steps} steps, {res.wall_time:.1f} s, {res.status}, energy error "
          f"{res.energy_error:.2e} (max {res.max_energy_error:.2e}), peak eps {res.peak_eps:.3f}")
    for e in np.arange(0.05, res.elongation + 1e-9, 0.05):
        F = mean_force(h["t"], h["F"], e - 0.01, e, res.v_end)
        k = int(np.argmin(np.abs(h["rec_elongation"] - e)))
        print(f"elongation {e:.2f}: F {F / 1e3:.3f} kN (homogeneous {homogeneous_force(e - 0.005) / 1e3:.3f}), "
              f"neck radius {h['rec_r_neck'][k] * 1e3:.4f} mm")


if __name__ == "__main__":
    main()
