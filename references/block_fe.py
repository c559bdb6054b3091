"""Plane-strain blocks in large-strain flow: explicit hexahedral FE, one element layer.

Independent of :mod:`spg` (nothing imported from it). The reference of the inhomogeneous flows
of ``verification/flows.py``: a square J2 block ``S x S`` (plane strain) either compressed between
sticking platens or clamped at its base and sheared at its top. The element, material and time
stepping are those of the Taylor-bar reference :mod:`references.explicit_fe` (F-bar hexahedra
on a scikit-fem :class:`skfem.MeshHex`, the numba J2 Hencky return map, lumped mass, central
differences, the power-iteration stable step scaled with the shortest edge between
measurements); this module adds the block and its conditions:

* plane strain as one layer of ``n x n x 1`` cubic hexahedra with the out-of-plane displacement
  held at zero at every node, so ``F_zz = 1`` and ``F_xz = F_yz = 0`` throughout; the F-bar
  modification acts on the whole ``F`` (``(J_e / J)^(1/3)``), which with ``F_zz = 1`` is still a
  mean-dilatation element of the plane-strain kinematics. Volume weights are divided by the layer
  thickness: masses, forces and energies are per metre of thickness;
* ``case = "compression"``: the bottom nodes held (both in-plane components, sticking), the top
  nodes moving at ``(0, -v)`` (sticking platen), the initial velocity ``v_y = -v y / S``;
  ``case = "shear"``: the bottom nodes held, the top nodes moving at ``(v, 0)``, the initial
  velocity ``v_x = v y / S``;
* the platen force (per metre): the internal force on the top nodes along the motion
  (compression: ``-sum f_y``, positive in compression; shear: ``sum f_x``);
* stops (as :mod:`references.explicit_fe`): a Gauss point with ``J <= 0`` or a non-finite value,
  or a stable step below ``DT_STOP_FRACTION`` of the first; each is reported with its time.

The block, material and speeds are those of ``verification/flows.py`` (E 200 GPa, nu 0.3, yield
400 MPa, linear hardening 1 GPa, density 7800 kg/m3; S = 10 mm; compression to 20 % of the
height, shear to gamma = 5).

Run one case (one thread)::

    PYTHONPATH=. NUMBA_NUM_THREADS=1 python -m references.block_fe --case shear --n 8 --speed 50
"""
from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, field

import numpy as np
import skfem

from .explicit_fe import DT_STOP_FRACTION, Forces, Material, _edges, _gauss_jmin, _min_edge, fe_model, stable_step

__all__ = ["BLOCK", "BLOCK_STEEL", "CASES", "block_model", "BlockRun", "BlockResult", "run_block"]

#: the block material: J2 with linear hardening (sigma_y 400 MPa, H 1 GPa), as verification/flows.py
BLOCK_STEEL = Material(rho=7800.0, E=200e9, nu=0.3, A=400e6, B=1e9, n=1.0)
#: the block edge (m) and the target of each case (height reduction, shear gamma)
BLOCK = dict(S=0.01, target={"compression": 0.8, "shear": 5.0})
CASES = ("compression", "shear")


def block_model(n: int, S: float = BLOCK["S"], material: Material = BLOCK_STEEL):
    """One layer of ``n x n x 1`` hexahedra (thickness ``S / n``) with the out-of-plane
    component held everywhere and the bottom face held. Returns ``(model, top, bottom)``."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n must be a positive integer, got {n!r}")
    t = S / n
    g = np.linspace(0.0, S, n + 1)
    mesh = skfem.MeshHex.init_tensor(g, g, np.array([0.0, t]))
    m = fe_model("3d", mesh, skfem.ElementHex1(), material, S, S, 1.0 / t)
    X = m.X
    tol = 1e-9 * S
    bottom = np.flatnonzero(np.abs(X[:, 1]) < tol)
    top = np.flatnonzero(np.abs(X[:, 1] - S) < tol)
    m.fixed[:] = False
    m.fixed[:, 2] = True
    m.fixed[bottom, :2] = True
    m.face = top
    return m, top, bottom


@dataclass
class BlockResult:
    case: str
    n: int
    speed: float
    nodes: int
    steps: int
    wall_time: float
    status: str                     # "completed" or "stopped: <reason> at t = ..."
    reached: float                  # nominal height reduction (compression) or gamma (shear) at the end
    time: float                     # s
    J_min: float                    # smallest Gauss-point J seen at the checks
    energy_error: float
    max_energy_error: float
    peak_eps: float
    history: dict = field(repr=False, default_factory=dict)  # "reached", "F" (N/m) every record_every steps


class BlockRun:
    """The explicit run of one block case (see the module docstring): ``n x n`` elements, the
    platen ``speed`` (m/s), to the nominal reduction or shear ``target`` (default: that of
    :data:`BLOCK`); force and energy records every ``record_every`` steps."""

    def __init__(self, case: str, n: int, speed: float, S: float = BLOCK["S"], material: Material = BLOCK_STEEL,
                 dt_every: int = 100, record_every: int = 10, jcheck_every: int = 10, fbar: bool = True,
                 target: float | None = None):
        if case not in CASES:
            raise ValueError(f"case must be one of {CASES}, got {case!r}")
        if not (speed > 0.0 and math.isfinite(speed)):
            raise ValueError(f"speed must be finite and > 0, got {speed!r}")
        m, self.top, self.bottom = block_model(n, S, material)
        self.model, self.case, self.n, self.speed, self.S = m, case, int(n), float(speed), S
        target = BLOCK["target"][case] if target is None else float(target)
        if not target > 0.0:
            raise ValueError(f"target must be > 0, got {target!r}")
        self.t_end = target * S / speed
        self.axis = 1 if case == "compression" else 0
        self.v_top = np.array([0.0, -speed, 0.0]) if case == "compression" else np.array([speed, 0.0, 0.0])
        self.dt_every, self.record_every, self.jcheck_every = dt_every, record_every, jcheck_every
        self.x = m.X.copy()
        v = np.zeros_like(m.X)
        if case == "compression":
            v[:, 1] = -speed * m.X[:, 1] / S
        else:
            v[:, 0] = speed * m.X[:, 1] / S
        v[m.fixed] = 0.0
        v[self.top, :2] = self.v_top[:2]
        self.v = v
        self.forces = Forces(m, fbar)
        self.f, self.U = self.forces.step(self.x)
        self.T0 = 0.5 * float(np.sum(m.mass[:, None] * v * v))
        self.W_ext = 0.0
        self.t, self.step, self.dt_prev = 0.0, 0, 0.0
        t0 = time.perf_counter()
        held = m.fixed.copy()
        held[self.top, :2] = True  # prescribed: no free motion in the stable-step estimate
        self.held = held
        self.dt, _, self.evec = stable_step(self.forces, self.x, m.mass, held, iterations=100, f0=self.f)
        self.dt_first = self.dt
        self.edges = _edges(m)
        self.dt_meas, self.h_meas = self.dt, _min_edge(self.x, self.edges)
        self.wall_time = time.perf_counter() - t0
        self.J_min = 1.0
        self.err = []
        self.hist = {"reached": [], "F": []}
        self.status = "running"

    def reached(self, t: float | None = None) -> float:
        return self.speed * (self.t if t is None else t) / self.S

    def platen_force(self) -> float:
        """Force (N per metre of thickness) of the top face along its motion."""
        f = float(self.f[self.top, self.axis].sum())
        return -f if self.case == "compression" else f

    @property
    def done(self) -> bool:
        return self.status != "running" or self.t >= self.t_end * (1 - 1e-12)

    def advance(self):
        t_start = time.perf_counter()
        m, forces = self.model, self.forces
        mm = m.mass[:, None]
        top, vt = self.top, self.v_top
        x, v, f = self.x, self.v, self.f
        fixed = m.fixed
        while not self.done:
            h_now = _min_edge(x, self.edges)
            if self.step > 0 and self.step % self.dt_every == 0:
                self.dt_meas, _, self.evec = stable_step(forces, x, m.mass, self.held, v0=self.evec, iterations=12,
                                                         f0=f)
                self.h_meas = h_now
            dt = min(self.dt_meas * min(1.0, h_now / self.h_meas), self.t_end - self.t)
            if not (dt > DT_STOP_FRACTION * self.dt_first) and self.t_end - self.t > DT_STOP_FRACTION * self.dt_first:
                self.status = (f"stopped: stable step {dt:.3g} s below {DT_STOP_FRACTION:g} of the first at "
                               f"t = {self.t:.6g} s")
                break
            a = -f / mm
            a[fixed] = 0.0
            vb = v - 0.5 * dt * a if self.step == 0 else v.copy()
            v += 0.5 * (self.dt_prev + dt) * a
            v[fixed] = 0.0
            before = v[top, :2].copy()
            v[top, :2] = vt[:2]
            self.W_ext += float(np.sum(m.mass[top, None] * (vt[:2] - before) * 0.5 * (vt[:2] + vb[top, :2])))
            x += dt * v
            if self.step % self.record_every == 0:
                # T^n = 1/2 v^{n-1/2} M v^{n+1/2} with the stored energy and plastic work of x^n
                # (the last evaluation) and the prescribed-velocity work up to this kick
                T = 0.5 * float(np.sum(mm * vb * v))
                self.hist["reached"].append(self.reached())
                self.hist["F"].append(self.platen_force())
                scale = max(self.T0, abs(self.W_ext))
                self.err.append(abs(T + self.U + forces.Wp - self.W_ext - self.T0) / scale)
            f, self.U = forces.step(x, dt)
            self.f = f
            self.t += dt
            self.step += 1
            self.dt_prev = dt
            if not np.isfinite(self.U) or not np.all(np.isfinite(f)):
                self.status = f"stopped: non-finite force at t = {self.t:.6g} s"
                break
            if self.step % self.jcheck_every == 0:
                jmin = float(_gauss_jmin(x, m.conn, m.N, m.dNdX, m.Rg, False)[0])
                self.J_min = min(self.J_min, jmin)
                if not jmin > 0.0:
                    self.status = f"stopped: J = {jmin:.3g} <= 0 at a Gauss point at t = {self.t:.6g} s"
                    break
        if self.status == "running":
            self.status = "completed"
        self.wall_time += time.perf_counter() - t_start

    def result(self) -> BlockResult:
        err = np.asarray(self.err or [0.0])
        return BlockResult(case=self.case, n=self.n, speed=self.speed, nodes=self.model.nodes, steps=self.step,
                           wall_time=self.wall_time, status=self.status, reached=self.reached(), time=self.t,
                           J_min=self.J_min, energy_error=float(err[-1]), max_energy_error=float(err.max()),
                           peak_eps=float(self.forces.epo.max()),
                           history={k: np.asarray(v) for k, v in self.hist.items()})


def run_block(case: str, n: int, speed: float, **kw) -> BlockResult:
    """One block case on ``n x n`` elements (see :class:`BlockRun`)."""
    run = BlockRun(case, n, speed, **kw)
    run.advance()
    return run.result()


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m references.block_fe", description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=CASES, default="compression")
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--speed", type=float, default=50.0)
    a = ap.parse_args(argv)
    r = run_block(a.case, a.n, a.speed)
    print(f"{r.case} n = {r.n} v = {r.speed:g} m/s: {r.status}; reached {r.reached:.3f}, {r.steps} steps, "
          f"J_min {r.J_min:.3g}, energy error {r.max_energy_error:.2e}, peak eps {r.peak_eps:.3f}, "
          f"{r.wall_time:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
