"""Upsetting of a cylinder between rigid platens with Coulomb friction: axisymmetric explicit FE.

Independent of :mod:`spg` (nothing imported from it). The element, material and time stepping
are those of the Taylor-bar reference :mod:`references.explicit_fe` (axisymmetric Q1 with F-bar on
a scikit-fem :class:`skfem.MeshQuad`, the numba J2 / Johnson-Cook Hencky return map, lumped mass,
central differences, the power-iteration stable step scaled with the shortest edge between
measurements); this module adds the platen:

* the half height by symmetry: the mesh covers ``0 <= r <= R0``, ``0 <= z <= H0 / 2``; the nodes
  on ``z = 0`` (the mid-plane) have ``v_z = 0``, those on the axis ``v_r = 0``;
* a rigid platen ``z = z_p(t) = H0 / 2 - v_p t`` (normal ``-z``, pointing into the body) moving
  down at the constant speed ``v_p``: penalty-free kinematic contact on every node (the nodes of the
  top face, and any node of the lateral surface that folds onto the platen): a node whose
  predicted ``z + dt v_z`` lies above the platen's position at the end of the step is put on it
  (``v_z = (z_p(t + dt) - z) / dt``, normal velocity change ``dv_n > 0``); Coulomb friction as a
  stick / slip correction of the radial velocity relative to the platen (the platen does not move
  radially): ``|dv_r| = min(|v_r|, mu dv_n)`` against ``v_r`` (stick if the whole radial velocity
  can be removed, slip otherwise). This is the treatment of spg's moving ``rigid_wall``, written
  independently on the FE nodes;
* the press force: the normal impulse of a step over the step, ``F = sum m dv_n / dt`` (the masses
  of the axisymmetric model are those of the full rings, so ``F`` is the force on the full
  cylinder; the half model carries the same force as the full one);
* energy: kinetic ``1/2 v^{n-1/2} M v^{n+1/2}``, stored elastic energy and plastic work of the
  return map, the platen's work ``W_c`` (the work of its velocity corrections on the mean of the
  velocities before and after each step, as in :mod:`references.explicit_fe`); balance error
  ``(T + U + W_p - W_c - T_0) / max(T_0, W_c)``.

The initial velocity is the homogeneous compression field of the half model, ``v_z = -v_p z /
(H0 / 2)``, ``v_r = v_p r / H0`` (incompressible flow; :func:`initial_velocity`), so the platen
does not strike the body (no start-up shock of ``rho c v_p``); a frictionless upsetting then stays
homogeneous.

Closed form (frictionless, homogeneous, rigid-plastic volume with the elastic strain of the
flow stress): at height ``H = H0 - 2 s`` (platen displacement ``s``) the logarithmic strain is
``eps = ln(H0 / H)``, the true stress ``sigma = (sigma_y + K_h eps) / (1 + K_h / E)`` (linear
hardening ``K_h`` in the plastic strain ``eps - sigma / E``) and the force ``F = sigma pi R0^2
H0 / H`` (:func:`frictionless_force`). With friction, Siebel's estimate of the mean pressure,
``p = sigma (1 + 2 mu R / (3 H))`` (R, H the current radius and full height of the homogeneous
cylinder), is a sanity band (:func:`siebel_force`), not a reference.

Run one case from the command line (one thread: 4 s for 16 x 16, 30 s for 32 x 32)::

    PYTHONPATH=. NUMBA_NUM_THREADS=1 python -m references.upsetting_fe --mesh 16 --friction 0.3
"""
from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .explicit_fe import (CASE_A, Forces, Material, _edges, _min_edge, axisymmetric_mesh, fe_model,
                          stable_step)
import skfem

__all__ = ["UPSET", "UpsetResult", "upset_model", "initial_velocity", "UpsetRun", "run_upsetting",
           "frictionless_force", "siebel_force", "mean_force"]

#: the problem: copper-like J2 of the Taylor case A (E 117 GPa, nu 0.35, sigma_y 400 MPa, linear
#: hardening 100 MPa, rho 8930 kg/m3); cylinder D0 = H0 = 10 mm; platen speed 10 m/s relative to
#: the mid-plane (the two platens close at 20 m/s); to 50 % of the height (s = H0 / 4)
UPSET = dict(R0=5e-3, H0=10e-3, v_p=10.0, reduction=0.5, material=CASE_A["material"])


def upset_model(nr: int, nz: int, R0: float = UPSET["R0"], H0: float = UPSET["H0"],
                material: Material = UPSET["material"]):
    """Axisymmetric Q1 model of the half cylinder ``[0, R0] x [0, H0/2]`` (``nr x nz`` elements),
    with the symmetry conditions on the axis and on the mid-plane ``z = 0``."""
    m = fe_model("axisymmetric", axisymmetric_mesh(nr, nz, R0, 0.5 * H0), skfem.ElementQuad1(),
                 material, R0, 0.5 * H0, 1.0)
    m.fixed[:, 1] = np.abs(m.X[:, 1]) < 1e-9 * H0
    return m


def initial_velocity(X, v_p: float, H0: float) -> np.ndarray:
    """Homogeneous compression of the half model (``X`` (n, 2) in (r, z), or (n, 3) in (x, y, z)):
    ``v_z = -2 v_p z / H0`` and the radial velocity ``v_p r / H0`` (incompressible)."""
    X = np.asarray(X, float)
    v = X * (v_p / H0)
    v[:, -1] = -2.0 * v_p * X[:, -1] / H0
    return v


@njit(cache=True)
def _kick_drift_platen(x, v, vb, f, mass, fixed, dt, dt_prev, first, zp, mu, out):
    """One central-difference update in place with the platen at ``zp`` (its position at the end
    of the step): ``a = -f / m`` (0 on the fixed components), ``vb`` the velocity before the
    update, ``v += (dt_prev + dt)/2 a``; a node above the platen is put on it and its radial
    velocity reduced by at most ``mu`` times its normal velocity change; ``x += dt v``.
    ``out[0]``: normal impulse of the step on the body (> 0 downwards, N s); ``out[1]``: work of the
    platen's corrections (J); ``out[2]``: nodes in contact; ``out[3]``: the sum of the nodes' friction
    impulses (their magnitudes, N s)."""
    nn = x.shape[0]
    h = 0.5 * (dt_prev + dt)
    hb = 0.5 * dt
    imp = 0.0
    wc = 0.0
    fr = 0.0
    nact = 0
    for k in range(nn):
        for i in range(2):
            a = -f[k, i] / mass[k]
            if fixed[k, i]:
                a = 0.0
            vb[k, i] = v[k, i] - hb * a if first else v[k, i]
            v[k, i] = v[k, i] + h * a
        hit = False
        z = x[k, 1]
        vz = v[k, 1]
        if z + dt * vz > zp:
            hit = True
            nact += 1
            vn = (zp - z) / dt
            dvn = vz - vn              # > 0: the platen pushes the node down
            wc += mass[k] * (vn - vz) * 0.5 * (vn + vb[k, 1])
            imp += mass[k] * dvn
            v[k, 1] = vn
            if mu > 0.0 and not fixed[k, 0]:
                vr = v[k, 0]
                red = min(abs(vr), mu * dvn)
                vr_new = vr - red if vr > 0.0 else vr + red
                wc += mass[k] * (vr_new - vr) * 0.5 * (vr_new + vb[k, 0])
                fr += mass[k] * abs(vr_new - vr)
                v[k, 0] = vr_new
        for i in range(2):
            x[k, i] = x[k, i] + dt * v[k, i]
        if hit:
            x[k, 1] = zp
    out[0] = imp
    out[1] = wc
    out[2] = nact
    out[3] = fr


@dataclass
class UpsetResult:
    label: str
    nr: int
    nz: int
    nodes: int
    friction: float
    v_p: float
    steps: int
    wall_time: float
    energy_error: float                   # final |balance| / max(T0, W_c)
    max_energy_error: float
    peak_eps: float
    R_max: float                          # largest radius of the reference lateral surface (m)
    R_top: float                          # radius of the lateral-surface node at the platen corner
    R_mid: float                          # radius of the lateral-surface node on the mid-plane
    R_contact: float                      # largest radius of the nodes on the platen
    W_c: float                            # platen work (J)
    W_p: float                            # plastic work (J)
    history: dict = field(repr=False, default_factory=dict)   # per step: t, impulse, dt; records
    profile: np.ndarray = field(repr=False, default=None)     # (k, 2): z, r of the lateral surface

    @property
    def barrel(self) -> float:
        """``R_max - R_top`` (m): how much the free surface bulges beyond the platen corner."""
        return self.R_max - self.R_top


class UpsetRun:
    """The explicit run of one upsetting case (see the module docstring)."""

    def __init__(self, nr: int, nz: int | None = None, friction: float = 0.0, v_p: float = UPSET["v_p"],
                 reduction: float = UPSET["reduction"], R0: float = UPSET["R0"], H0: float = UPSET["H0"],
                 material: Material = UPSET["material"], dt_every: int = 100, record_every: int = 20,
                 fbar: bool = True):
        nz = nr if nz is None else nz
        if not 0.0 < reduction < 1.0:
            raise ValueError(f"reduction must be in (0, 1), got {reduction!r}")
        if friction < 0 or not math.isfinite(friction):
            raise ValueError(f"friction must be finite and >= 0, got {friction!r}")
        m = self.model = upset_model(nr, nz, R0, H0, material)
        self.nr, self.nz, self.mu, self.v_p, self.R0, self.H0 = nr, nz, float(friction), float(v_p), R0, H0
        self.t_end = 0.5 * reduction * H0 / v_p    # the platen moves reduction * H0 / 2
        self.dt_every, self.record_every = dt_every, record_every
        self.x = m.X.copy()
        self.v = initial_velocity(m.X, v_p, H0)
        self.v[m.fixed] = 0.0
        self.forces = Forces(m, fbar)
        self.f, self.U = self.forces.step(self.x)
        self.T0 = 0.5 * float(np.sum(m.mass[:, None] * self.v * self.v))
        self.Wc = 0.0
        self.friction_impulse = 0.0
        self.t = 0.0
        self.step = 0
        self.wall_time = 0.0
        t0 = time.perf_counter()
        self.dt, _, self.evec = stable_step(self.forces, self.x, m.mass, m.fixed, iterations=100, f0=self.f)
        self.edges = _edges(m)
        self.dt_meas, self.h_meas = self.dt, _min_edge(self.x, self.edges)
        self.dt_prev = 0.0
        self.wall_time += time.perf_counter() - t0
        self.steps_t, self.steps_imp, self.steps_dt = [], [], []
        self.rec = {k: [] for k in ("t", "T", "U_el", "W_p", "W_c", "err", "active")}
        self.top = np.flatnonzero(np.abs(m.X[:, 1] - 0.5 * H0) < 1e-9 * H0)
        self.corner = int(np.flatnonzero((np.abs(m.X[:, 1] - 0.5 * H0) < 1e-9 * H0)
                                         & (np.abs(m.X[:, 0] - R0) < 1e-9 * R0))[0])
        self.midnode = int(np.flatnonzero((np.abs(m.X[:, 1]) < 1e-9 * H0) & (np.abs(m.X[:, 0] - R0) < 1e-9 * R0))[0])

    def platen(self, t: float) -> float:
        return 0.5 * self.H0 - self.v_p * t

    @property
    def done(self) -> bool:
        return self.t >= self.t_end * (1 - 1e-12)

    def advance(self):
        t_start = time.perf_counter()
        m, forces = self.model, self.forces
        mm = m.mass[:, None]
        x, v, f = self.x, self.v, self.f
        vb = np.empty_like(v)
        out = np.zeros(4)
        while not self.done:
            h_now = _min_edge(x, self.edges)
            if self.step > 0 and self.step % self.dt_every == 0:
                self.dt_meas, _, self.evec = stable_step(forces, x, m.mass, m.fixed, v0=self.evec,
                                                         iterations=12, f0=f)
                self.h_meas = h_now
            dt = min(self.dt_meas * min(1.0, h_now / self.h_meas), self.t_end - self.t)
            self.dt = dt
            _kick_drift_platen(x, v, vb, f, m.mass, m.fixed, dt, self.dt_prev, self.step == 0,
                               self.platen(self.t + dt), self.mu, out)
            self.Wc += float(out[1])
            self.friction_impulse += float(out[3])
            if self.step % self.record_every == 0:
                self._record(0.5 * float(np.sum(mm * vb * v)), int(out[2]))
            f, self.U = forces.step(x, dt)
            self.f = f
            self.t += dt
            self.step += 1
            self.dt_prev = dt
            self.steps_t.append(self.t)
            self.steps_imp.append(float(out[0]))
            self.steps_dt.append(dt)
        self._record(0.5 * float(np.sum(mm * v * (v - self.dt_prev * f / mm * ~m.fixed))), int(out[2]))
        self.wall_time += time.perf_counter() - t_start
        return True

    def _record(self, T, active):
        r = self.rec
        scale = max(self.T0, self.Wc)
        r["t"].append(self.t)
        r["T"].append(T)
        r["U_el"].append(self.U)
        r["W_p"].append(self.forces.Wp)
        r["W_c"].append(self.Wc)
        r["err"].append((T + self.U + self.forces.Wp - self.Wc - self.T0) / scale)
        r["active"].append(active)

    def result(self, label: str = "") -> UpsetResult:
        m, x = self.model, self.x
        outer = m.outer[np.argsort(x[m.outer, 1])]
        on = np.abs(x[:, 1] - self.platen(self.t)) <= 1e-9 * self.H0
        err = np.abs(np.asarray(self.rec["err"]))
        hist = dict(t=np.asarray(self.steps_t), impulse=np.asarray(self.steps_imp), dt=np.asarray(self.steps_dt),
                    **{f"rec_{k}": np.asarray(v) for k, v in self.rec.items()})
        return UpsetResult(label=label or f"{self.nr}x{self.nz}", nr=self.nr, nz=self.nz, nodes=m.nodes,
                           friction=self.mu, v_p=self.v_p, steps=self.step, wall_time=self.wall_time,
                           energy_error=float(err[-1]), max_energy_error=float(err.max()),
                           peak_eps=float(self.forces.epo.max()), R_max=float(x[m.outer, 0].max()),
                           R_top=float(x[self.corner, 0]), R_mid=float(x[self.midnode, 0]),
                           R_contact=float(x[on, 0].max()), W_c=self.Wc, W_p=float(self.forces.Wp),
                           history=hist, profile=np.column_stack([x[outer, 1], x[outer, 0]]))


def run_upsetting(nr: int, nz: int | None = None, friction: float = 0.0, **kw) -> UpsetResult:
    """One upsetting case on an ``nr x nz`` mesh of the half cylinder (``nz`` default ``nr``:
    square elements for ``H0 = 2 R0``)."""
    run = UpsetRun(nr, nz, friction, **kw)
    run.advance()
    return run.result()


def mean_force(t, impulse, t0: float, t1: float) -> float:
    """Mean press force (N) over the window ``(t0, t1]``: the impulses of the steps ending in it
    over the time they cover (``t`` the end times of the steps, increasing)."""
    t = np.asarray(t, float)
    impulse = np.asarray(impulse, float)
    k = np.flatnonzero((t > t0) & (t <= t1))
    if k.size < 2:
        return float("nan")
    start = t[k[0] - 1] if k[0] > 0 else 0.0
    return float(impulse[k].sum() / (t[k[-1]] - start))


def frictionless_force(s, R0: float = UPSET["R0"], H0: float = UPSET["H0"], material: Material = UPSET["material"]):
    """Homogeneous frictionless upsetting: press force (N) at platen displacement ``s`` (m, each
    platen towards the mid-plane; the height is ``H0 - 2 s``). J2 with linear hardening
    (``material.A`` the yield stress, ``material.B`` the modulus, ``n = 1``)."""
    s = np.asarray(s, float)
    H = H0 - 2.0 * s
    eps = np.log(H0 / H)
    sig = (material.A + material.B * eps) / (1.0 + material.B / material.E)
    return sig * np.pi * R0 ** 2 * H0 / H


def siebel_force(s, friction: float, R0: float = UPSET["R0"], H0: float = UPSET["H0"],
                 material: Material = UPSET["material"]):
    """Siebel's estimate with friction: the frictionless force times ``1 + 2 mu R / (3 H)`` with
    ``R = R0 sqrt(H0 / H)`` the radius of the homogeneous cylinder and ``H`` its height."""
    s = np.asarray(s, float)
    H = H0 - 2.0 * s
    R = R0 * np.sqrt(H0 / H)
    return frictionless_force(s, R0, H0, material) * (1.0 + 2.0 * friction * R / (3.0 * H))


def main(argv=None):
    ap = argparse.ArgumentParser(description="axisymmetric explicit FE upsetting with Coulomb friction")
    ap.add_argument("--mesh", type=int, default=16, help="nr = nz elements of the half cylinder")
    ap.add_argument("--friction", type=float, default=0.0)
    ap.add_argument("--speed", type=float, default=UPSET["v_p"], help="platen speed (m/s)")
    a = ap.parse_args(argv)
    res = run_upsetting(a.mesh, friction=a.friction, v_p=a.speed)
    h = res.history
    print(f"{res.label} mu={res.friction}: {res.nodes} nodes, {res.steps} steps, {res.wall_time:.1f} s, "
          f"energy error {res.energy_error:.2e} (max {res.max_energy_error:.2e}), peak eps {res.peak_eps:.3f}")
    print(f"R_max {res.R_max * 1e3:.4f} mm, R_top {res.R_top * 1e3:.4f}, R_mid {res.R_mid * 1e3:.4f}, "
          f"R_contact {res.R_contact * 1e3:.4f}, barrel {res.barrel * 1e3:.4f} mm")
    H0, v = UPSET["H0"], res.v_p
    for red in (0.1, 0.2, 0.3, 0.4, 0.5):
        s1 = red * H0 / 2
        t1 = s1 / v
        t0 = (red - 0.02) * H0 / 2 / v
        F = mean_force(h["t"], h["impulse"], t0, t1)
        sm = 0.5 * (t0 + t1) * v
        print(f"reduction {red:.2f}: F {F / 1e3:.3f} kN (mean over {100 * (red - 0.02):.0f}..{100 * red:.0f} %), "
              f"frictionless closed form {frictionless_force(sm) / 1e3:.3f}, Siebel {siebel_force(sm, res.friction) / 1e3:.3f}")


if __name__ == "__main__":
    main()
