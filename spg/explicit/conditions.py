"""Kinematic conditions on the coefficients: rigid planar wall, symmetry, prescribed velocity.

All conditions act on the particle coefficients ``d_J``, ``v_J`` (the default convex GMF
approximation has the weak Kronecker property on hull faces, so on a flat boundary face the
coefficients are the boundary values). They are applied by
:class:`spg.explicit.integrator.CentralDifference` after each half kick (``stage`` "half": after the
predictor ``d^{n+1} = d^n + dt v^{n+1/2}``, on ``integ.u`` and ``integ.d``; "full": on the
output velocity ``integ.v``; "start": on the initial velocity) as
corrections of the mid-step velocity; the integrator books their work by ``kind``
("contact" for walls, "external" for prescribed motion).

* :class:`RigidWall`: frictionless (default) or Coulomb unilateral constraint on the boundary
  particles: a coefficient that would end the step behind the plane is put back on it and
  its normal velocity set to the closing value ``-g / dt`` (the kinematic "defence node"
  treatment of a rigid wall); with friction the tangential velocity change is at most
  ``friction`` times the normal one (Coulomb).
* :class:`Prescribed`: components of the velocity prescribed on a set of particles (symmetry
  planes: the normal component zero; fixed: all components zero).
"""
from __future__ import annotations

import numpy as np

from ..core.errors import InputError


class RigidWall:
    """Rigid plane through ``point`` with unit ``normal`` pointing into the body.

    Attributes after each step: ``active`` (number of coefficients in contact in the last
    step), ``impulse`` (normal impulse of the last step, N s), ``force`` (impulse / dt).
    """

    kind = "contact"

    def __init__(self, point, normal, friction: float = 0.0, particles=None):
        n = np.asarray(normal, dtype=float)
        ln = float(np.linalg.norm(n))
        if not ln > 0.0 or not np.isfinite(ln):
            raise InputError(f"rigid wall normal must have non-zero finite length, got {list(normal)}")
        self.normal = n / ln
        self.point = np.asarray(point, dtype=float)
        self.friction = float(friction)
        self.particles = None if particles is None else np.asarray(particles, dtype=np.int64)
        self.active = 0
        self.impulse = 0.0
        self.force = 0.0

    def apply(self, integ, dt, stage):
        if self.particles is None:
            self.particles = np.asarray(integ.body.cloud.boundary_particles, dtype=np.int64)
        if stage != "half":
            return
        body = integ.body
        idx = self.particles
        n = self.normal
        x = body.cloud.X[idx] + integ.d[idx]
        g = (x - self.point) @ n
        hit = g < 0.0
        self.active = int(hit.sum())
        if not self.active:
            self.impulse = 0.0
            self.force = 0.0
            return
        j = idx[hit]
        m = body.mass[j]
        v_old = integ.u[j].copy()
        dvn = -g[hit] / dt  # normal velocity change that closes the gap
        v_new = v_old + dvn[:, None] * n
        if self.friction > 0.0:
            vn = v_new @ n
            vt = v_new - vn[:, None] * n
            st = np.linalg.norm(vt, axis=1)
            red = np.minimum(st, self.friction * dvn)
            scale = np.where(st > 0.0, red / np.where(st > 0.0, st, 1.0), 0.0)
            v_new = v_new - scale[:, None] * vt
        integ.u[j] = v_new
        integ.d[j] += dt * (v_new - v_old)
        self.impulse = float(np.sum(m * dvn))
        self.force = self.impulse / dt


class Prescribed:
    """Velocity components prescribed on particles ``particles``.

    ``components``: axes (ints) whose velocity is set to ``velocity[k]``; the coefficient
    displacement follows ``d += dt v``. ``position`` (symmetry planes: one coordinate per
    component, with zero velocity) also puts the coefficient position ``X + d`` of those
    components back on the plane at every step: a reference reset moves the particles to
    ``X + u^h(X)`` evaluated slightly inside the hull (see :class:`spg.explicit.body.Body`), which
    would otherwise leave them off the plane by that evaluation offset times the strain.
    """

    kind = "external"

    def __init__(self, particles, components, velocity, label: str = "velocity", position=None):
        self.particles = np.asarray(particles, dtype=np.int64)
        self.components = np.asarray(components, dtype=np.int64)
        self.velocity = np.asarray(velocity, dtype=float)
        self.label = label
        self.position = None if position is None else np.asarray(position, dtype=float).reshape(-1)

    def apply(self, integ, dt, stage):
        i, c = self.particles, self.components
        if i.size == 0:
            return
        target = self.velocity[c][None, :]
        if stage == "half":
            u_old = integ.u[np.ix_(i, c)]
            integ.u[np.ix_(i, c)] = target
            integ.d[np.ix_(i, c)] += dt * (target - u_old)
            if self.position is not None:
                X = integ.body.cloud.X
                integ.d[np.ix_(i, c)] = self.position[None, :] - X[np.ix_(i, c)]
        else:
            integ.v[np.ix_(i, c)] = target


def select(X: np.ndarray, axis: int, value: float, tol: float) -> np.ndarray:
    """Particles with ``|X[:, axis] - value| <= tol``."""
    return np.flatnonzero(np.abs(X[:, axis] - value) <= tol)


__all__ = ["Prescribed", "RigidWall", "select"]
