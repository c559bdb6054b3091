"""Explicit time integration: stable step, central difference, energy monitor, reset trigger.

* :func:`stable_step`: ``dt = safety * 2 / omega_max`` with ``omega_max^2`` the largest
  eigenvalue of ``M^-1 K`` from power iterations on ``M^-1/2 K M^-1/2`` (Rayleigh quotient),
  where ``K v`` is the central difference of the elastic-twin internal force about the current
  coefficients (so the current geometry and the reference gradients of the scheme enter, not
  a particle spacing). Warm-started from the last vector.
* :class:`CentralDifference`: the central-difference method in its velocity-Verlet form
  (Belytschko, Liu, Moran 2000, *Nonlinear Finite Elements*, sec. 6.2):
  ``v^{n+1/2} = v^{n-1/2} + (dt^{n-1/2} + dt^{n+1/2})/2 a^n``, ``d^{n+1} = d^n + dt v^{n+1/2}``,
  force, ``v^{n+1} = v^{n+1/2} + dt/2 a^{n+1}`` (output velocity); kinematic conditions (walls, symmetry, prescribed
  velocities) correct the mid-step velocity and the coefficients; the work of each
  correction is booked as external or contact work.
* :class:`EnergyMonitor`: energy balance of the same book (sec. 6.2.3): internal and
  stabilization work by the trapezoidal rule on the point stresses, external work by the
  trapezoidal rule on the coefficient displacements, and the balance error
  ``|K + W_int + W_stab + W_p - W_ext - W_contact - E_0| / max(E_0, |W_ext|, max K, W_contact)``
  (the contact work in the scale only where it is positive: a moving wall that presses the body).
* :class:`ResetTrigger`: incremental principal stretch outside ``[1/s, s]``, incremental J
  outside ``[J_min, J_max]`` or a step interval.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .kernels import explicit as nbx
from ..core.errors import InputError, SolverError

#: Safety factor on the stable step 2 / omega_max (default of :func:`stable_step`, :class:`spg.explicit.job.Job`
#: and the scenes' ``control.safety``).
#:
#: Why 0.8 and not the customary 0.9: ``omega_max`` here is the power-iteration estimate of the
#: assembled ``M^-1 K`` (within 0.1 % of the dense eigenvalue on the test bodies), not an
#: element-by-element bound that overestimates it, so ``safety`` is the real fraction of the
#: limit. The central difference conserves ``1/2 v^{n-1/2} M v^{n+1/2} + U`` exactly only for a
#: quadratic ``U``; with a nonlinear force (Hencky, finite rotation) the highest modes interact.
#: A mode of phase ``theta = 2 asin(omega dt / 2)`` per step and its products alias back into the
#: resolved band once ``3 theta_max > 2 pi`` (three-wave numerical resonance), i.e. for
#: ``omega_max dt > sqrt 3``, safety > 0.866. Measured on a free, jittered 8x8 plane-strain body
#: (tests/unit/test_dynamics.py::test_free_elastic_body_energy_1e4_steps, physical energy:
#: kinetic at the mid-step product plus the Hencky and stabilization energy of the state):
#: safety 0.9 drifts secularly (+0.21 % after 1e4 steps, linear in the step count, amplitude-
#: dependent: 0.2 % at 2 m/s, 0.06 % at 4 m/s, none at 1 m/s); 0.88 and below stays within
#: 2e-4 over 1e4 steps and 0.8 within 2e-4 over 1e5 steps, with no growth (at 0.8 the 1e4-step
#: error grows with the speed, roughly in proportion: 6e-5, 1e-4, 2e-4, 4e-4, 8e-4 at 0.5, 1, 2, 4,
#: 8 m/s; the elastic stabilization reading stays at 4e-5 at 2 m/s). 0.8 leaves margin
#: for the estimate's tolerance and for the step going stale between refreshes (``dt_every``).
#: The cost is 12 % more steps than 0.9.
SAFETY = 0.8


@dataclass
class StableStep:
    """Result of :func:`stable_step`: ``dt``, ``omega`` (rad/s), the vector and iterations used."""

    dt: float
    omega: float
    vector: np.ndarray
    iterations: int


def stable_step(body, d, vector=None, iterations: int = 200, min_iterations: int = 8, tol: float = 1e-4,
                safety: float = SAFETY, seed: int = 0) -> StableStep:
    """Stable time step of the current configuration by power iteration on ``M^-1 K``.

    Parameters
    ----------
    body : :class:`spg.explicit.body.Body`.
    d : (N, dim) current coefficients.
    vector : warm start (N, dim) (e.g. the previous result's ``vector``); random otherwise.
    iterations, min_iterations : bounds on the number of iterations (each costs two force
        evaluations); stops when the Rayleigh quotient changes by less than ``tol``.
    safety : factor on ``2 / omega_max``.
    """
    m = body.mass[:, None]
    sq = np.sqrt(m)
    N, dim = d.shape
    if vector is None:
        z = np.random.default_rng(seed).standard_normal((N, dim))
    else:
        z = np.array(vector, dtype=float, copy=True)
    z /= np.linalg.norm(z)
    h = float(np.min(body.cloud.spacing))
    lam_old = 0.0
    lam = 0.0
    it = 0
    for it in range(1, iterations + 1):
        u = z / sq
        eps = 1e-6 * h / max(float(np.abs(u).max()), 1e-300)
        Ku = (body.elastic_force(d + eps * u) - body.elastic_force(d - eps * u)) / (2.0 * eps)
        y = Ku / sq
        lam = float(np.sum(z * y))
        ny = float(np.linalg.norm(y))
        if ny == 0.0 and it == 1 and _no_stiffness(body, d):
            # no stiffness at all (every particle a free mass point after bond failure): any
            # step is stable; the caller keeps the step it has
            return StableStep(dt=np.inf, omega=0.0, vector=z, iterations=it)
        if not np.isfinite(ny) or ny == 0.0:
            raise SolverError(f"stable-step power iteration failed (|K v| = {ny})")
        z = y / ny
        if it >= min_iterations and abs(lam - lam_old) <= tol * abs(lam):
            break
        lam_old = lam
    if not lam > 0.0:
        raise SolverError(f"stable-step estimate found no positive eigenvalue of M^-1 K (got {lam})")
    omega = float(np.sqrt(lam))
    return StableStep(dt=safety * 2.0 / omega, omega=omega, vector=z, iterations=it)


def _no_stiffness(body, d) -> bool:
    """Whether the body's elastic force vanishes for every displacement (all trial gradients
    zero: every particle a free mass point)."""
    return not np.any(body.points.trial)


class CentralDifference:
    """State and step of the central difference on the coefficients (staggered form).

    Attributes: ``d`` (N, dim) at the integer step, ``u`` the mid-step velocity
    ``v^{n-1/2}`` that moved them, ``v`` the integer-step velocity ``u + dt/2 a`` (output),
    ``a``, ``f_int``, ``f_ext``, ``time``, ``step``. ``conditions`` are objects with
    ``apply(integ, dt, stage)`` (see :mod:`spg.explicit.conditions`): at stage "half" they correct ``u``
    and ``d`` (``d += dt * change of u``), at "full" the output velocity ``v``;
    ``external(t) -> (N, dim)`` the external force (or None); ``forces``: callables
    ``f(integ, t) -> (N, dim) array or None``, extra external forces (the effects' ``force``
    hooks, :mod:`spg.explicit.effects`), added after ``external`` in their order. With neither,
    the external force is zeros.

    ``start``: evaluate the forces at t = 0 now (default); ``start=False`` leaves that to
    :meth:`start` (a job builds its effects in between).

    The work of a correction ``D`` of the mid-step velocity is ``M D . (u^{n+1/2} + u^{n-1/2}) / 2``:
    with it, the kinetic energy ``1/2 u^{n-1/2} . M (u^{n-1/2} + dt a^n)`` and trapezoidal
    internal and external work, the energy balance of the scheme is exact for a conservative
    system (the balance error then measures round-off, the material's energy consistency and
    the conditions). Where the step changes from ``h_{n-1}`` to ``h_n`` that identity is off by
    ``1/4 (h_{n-1} - h_n) M a^n . (u^{n+1/2} - u^{n-1/2})``, which :meth:`advance` books
    (``step_change``), so the balance stays exact with variable steps.
    """

    def __init__(self, body, v0, conditions=(), external=None, forces=(), start: bool = True):
        self.body = body
        N, dim = body.n_particles, body.dim
        self.d = np.zeros((N, dim))
        self.v = np.array(v0, dtype=float).reshape(N, dim)
        self.u = None
        self.dt_prev = 0.0
        #: the energy of the changes of step (see :meth:`advance`), subtracted from :meth:`kinetic`
        self.step_change = 0.0
        self.time = 0.0
        self.step = 0
        self.conditions = list(conditions)
        self.external = external
        self.forces = list(forces)
        self.started = False
        if start:
            self.start()

    def start(self) -> None:
        """Forces and acceleration at t = 0 and the conditions' "start" stage (once)."""
        if self.started:
            return
        body = self.body
        self.f_ext = self._external(0.0)
        self.f_int, self.rec = body.internal_force(self.d, 0.0)
        body.commit()
        self.a = (self.f_ext - self.f_int) / body.mass[:, None]
        for c in self.conditions:
            c.apply(self, 0.0, "start")
        self.started = True

    def __getstate__(self) -> dict:
        """Pickle (checkpoint) without ``external`` and ``forces`` (callables of the run that a
        resumed job attaches again)."""
        state = dict(self.__dict__)
        state["external"] = None
        state["forces"] = []
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        state.setdefault("forces", [])
        state.setdefault("started", True)
        state.setdefault("step_change", 0.0)
        self.__dict__.update(state)

    def _external(self, t):
        """External force (N, dim) at time ``t``: ``external(t)`` plus the ``forces`` (in that
        order; one contribution is taken as it is, none gives zeros)."""
        N, dim = self.body.n_particles, self.body.dim
        parts = [] if self.external is None else [self.external(t)]
        for f in self.forces:
            r = f(self, t)
            if r is not None:
                r = np.asarray(r, dtype=float)
                if r.shape != (N, dim):
                    raise InputError(f"an effect's force at t = {t:.6g} s has shape {r.shape}, expected {(N, dim)}")
                parts.append(r)
        if not parts:
            return np.zeros((N, dim))
        out = parts[0]
        for r in parts[1:]:
            out = out + r
        return out

    def kinetic(self, dt: float | None = None) -> float:
        """Kinetic energy of the scheme at the current integer step (see the class docstring)."""
        m = self.body.mass[:, None]
        if self.u is None:
            h = 0.0 if dt is None else dt
            return float(0.5 * np.sum(m * self.v * self.v) - h * h / 8.0 * np.sum(m * self.a * self.a))
        return float(0.5 * np.sum(m * self.u * (self.u + self.dt_prev * self.a))) - self.step_change

    def advance(self, dt: float):
        """One step; returns ``(rec_old, rec_new, d_old, work)`` with ``work`` a dict of the
        condition works by kind ("external", "contact")."""
        body = self.body
        m = body.mass[:, None]
        work = {"external": 0.0, "contact": 0.0}
        if self.u is None:
            self.u = self.v - 0.5 * dt * self.a
            self.dt_prev = dt
        h_prev = self.dt_prev
        u_prev = self.u
        self.u = u_prev + 0.5 * (self.dt_prev + dt) * self.a
        d_old = self.d
        self.d = d_old + dt * self.u
        tc = time.perf_counter()
        changes = []
        for c in self.conditions:
            before = self.u.copy()
            c.apply(self, dt, "half")
            changes.append((c.kind, self.u - before))
        for kind, D in changes:
            work[kind] += float(np.sum(m * D * 0.5 * (self.u + u_prev)))
        if dt != h_prev:
            # a change of step breaks the exact balance of the kinetic energy below by
            # 1/4 (h_{n-1} - h_n) M a^n . (u^{n+1/2} - u^{n-1/2}) (the increment after the
            # conditions); booked here, so the balance stays exact with variable steps (a refreshed
            # stable step, the shortened last step)
            self.step_change += 0.25 * (h_prev - dt) * float(np.sum(m * self.a * (self.u - u_prev)))
        body.timings["contact"] = body.timings.get("contact", 0.0) + time.perf_counter() - tc
        t_new = self.time + dt
        f_ext_old = self.f_ext
        self.f_ext = self._external(t_new)
        rec_old = self.rec
        self.f_int, self.rec = body.internal_force(self.d, dt)
        body.commit()
        self.a = (self.f_ext - self.f_int) / m
        self.v = self.u + 0.5 * dt * self.a
        for c in self.conditions:
            c.apply(self, dt, "full")
        work["external"] += float(np.sum(0.5 * (f_ext_old + self.f_ext) * (self.d - d_old)))
        self.dt_prev = dt
        self.time = t_new
        self.step += 1
        return rec_old, self.rec, d_old, work

    def after_reset(self):
        """Coefficients after a reference reset: zero displacement, same velocities; forces of
        the new reference (equal to the old ones up to the change of quadrature)."""
        self.d = np.zeros_like(self.d)
        self.f_int, self.rec = self.body.internal_force(self.d, 0.0)
        self.body.commit()
        self.a = (self.f_ext - self.f_int) / self.body.mass[:, None]


class EnergyMonitor:
    """Running energy book of a run (all energies in J for SI input).

    ``kinetic`` (at integer steps, :meth:`CentralDifference.kinetic`), ``internal`` (consistency work minus plastic work: the
    stored elastic energy), ``plastic_work``, ``stabilization``, ``external_work``,
    ``contact_work``; ``error()`` is the balance error (see the module docstring).
    """

    def __init__(self, mass, kinetic0: float):
        self.mass = mass
        self.kinetic = float(kinetic0)
        self.initial_total = self.kinetic
        self.peak_kinetic = self.kinetic
        self.cons_work = 0.0
        self.plastic_work = 0.0
        self.stabilization = 0.0
        self.external_work = 0.0
        self.contact_work = 0.0
        #: change of the scheme's kinetic energy K^n = 1/2 u^{n-1/2} M (u^{n-1/2} + h a^n) when a
        #: reference reset replaces the acceleration a^n of the same state by that of the new
        #: reference (the force of another quadrature, or of shape functions without broken
        #: bonds): booked, so that the balance stays exact through resets
        self.reset_work = 0.0

    @property
    def internal(self) -> float:
        return self.cons_work - self.plastic_work

    def update(self, body, rec_old, rec_new, kinetic, work):
        cons, stab, plastic = body.energies(rec_old, rec_new)
        self.cons_work += cons
        self.stabilization += stab
        self.plastic_work += plastic
        self.external_work += work["external"]
        self.contact_work += work["contact"]
        self.kinetic = float(kinetic)
        self.peak_kinetic = max(self.peak_kinetic, self.kinetic)

    def error(self) -> float:
        bal = (self.kinetic + self.internal + self.stabilization + self.plastic_work - self.external_work
               - self.contact_work - self.reset_work - self.initial_total)
        # a moving wall (a platen) feeds energy in as contact work: the positive contact work is
        # part of the scale like the external work (a fixed wall only takes energy out, its
        # contact work is negative and the scale is what it was before moving walls existed)
        scale = max(self.initial_total, abs(self.external_work), self.peak_kinetic, self.contact_work)
        return abs(bal) / scale if scale > 0 else 0.0

    def row(self):
        return dict(kinetic=self.kinetic, internal=self.internal, plastic_work=self.plastic_work,
                    stabilization=self.stabilization, external_work=self.external_work,
                    contact_work=self.contact_work, reset_work=self.reset_work, energy_error=self.error())

    def to_dict(self):
        return dict(kinetic=self.kinetic, initial_total=self.initial_total, peak_kinetic=self.peak_kinetic,
                    cons_work=self.cons_work, plastic_work=self.plastic_work, stabilization=self.stabilization,
                    external_work=self.external_work, contact_work=self.contact_work, reset_work=self.reset_work)

    def load(self, d):
        for k, v in d.items():
            setattr(self, k, float(v))


@dataclass(frozen=True)
class ResetTrigger:
    """When to make the current configuration the reference.

    ``stretch``: incremental principal stretches must stay in ``[1/stretch, stretch]``;
    ``J_min``, ``J_max``: bounds of the incremental J; ``interval``: reset every that many
    steps (0: never by count); ``check_every``: steps between checks of the stretch
    criteria; ``enabled``: False turns resets off (pure Total Lagrangian).

    ``conditioning`` (None: off, the default; else a number in (0, 1)): a trigger on the
    conditioning of the shape-function systems in the current configuration. Per particle
    ``I`` the unweighted moment matrix of its reference neighbours ``J`` (the pattern of
    ``Psi_J(X_I)``) at the current positions, ``sum_J H_J H_J^T`` with ``H_J = [1, (x_J - x_I) /
    a_I]`` (``a_I`` the mean reference distance to the neighbours), has the eigenvalue ratio
    ``r_I = lambda_min / lambda_max``; the reference is reset when ``min_I r_I / r_I^0 <
    conditioning`` (``r_I^0`` at the reference). Under a locally affine motion this measures the
    incremental stretch (a rotation leaves it at 1); where the neighbours move non-affinely
    (folding, a shear band across a support) it sees the distortion of the sets themselves,
    which the stretch of the points' ``F`` does not. See :func:`moment_ratios`.
    """

    enabled: bool = True
    stretch: float = 1.5
    J_min: float = 0.7
    J_max: float = 1.4
    interval: int = 0
    check_every: int = 10
    conditioning: float | None = None

    KEYS = ("enabled", "stretch", "J_min", "J_max", "interval", "check_every", "conditioning")

    @classmethod
    def from_dict(cls, d: dict | None) -> "ResetTrigger":
        d = {} if d is None else dict(d)
        unknown = sorted(set(d) - set(cls.KEYS))
        if unknown:
            raise InputError(f"discretization.reset: unknown key(s) {unknown}; allowed: {list(cls.KEYS)}")
        t = cls(**d)
        if not isinstance(t.enabled, bool):
            raise InputError(f"discretization.reset.enabled must be true or false, got {t.enabled!r}")
        if not (isinstance(t.stretch, (int, float)) and t.stretch > 1.0):
            raise InputError(f"discretization.reset.stretch must be a number > 1, got {t.stretch!r}")
        if not (isinstance(t.J_min, (int, float)) and isinstance(t.J_max, (int, float)) and 0 < t.J_min < 1 < t.J_max):
            raise InputError(f"discretization.reset needs 0 < J_min < 1 < J_max, got J_min={t.J_min!r}, "
                             f"J_max={t.J_max!r}")
        c = t.conditioning
        if c is not None and (isinstance(c, bool) or not isinstance(c, (int, float)) or not 0.0 < c < 1.0):
            raise InputError(f"discretization.reset.conditioning must be a number in (0, 1) (the smallest allowed "
                             f"ratio of a moment matrix's eigenvalue ratio to its reference value), got {c!r}")
        for k in ("interval", "check_every"):
            v = getattr(t, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "interval" else 1):
                raise InputError(f"discretization.reset.{k} must be an integer >= {0 if k == 'interval' else 1}, "
                                 f"got {v!r}")
        return t

    def due(self, step: int, steps_since: int, F: np.ndarray, dim: int, body=None, d=None) -> str | None:
        """Reason for a reset now (a string) or None. ``body`` and the coefficient displacements
        ``d`` are read by the ``conditioning`` criterion only."""
        if not self.enabled:
            return None
        if self.interval and steps_since >= self.interval:
            return f"interval of {self.interval} steps"
        if step % self.check_every:
            return None
        st = np.empty((F.shape[0], 2))
        J = np.empty(F.shape[0])
        nbx.incremental_stretch(F, dim, st, J)
        lo, hi = float(st[:, 0].min()), float(st[:, 1].max())
        if lo < 1.0 / self.stretch or hi > self.stretch:
            return f"incremental principal stretch {lo:.3f}..{hi:.3f} outside [{1 / self.stretch:.3f}, {self.stretch}]"
        jl, jh = float(J.min()), float(J.max())
        if jl < self.J_min or jh > self.J_max:
            return f"incremental J {jl:.3f}..{jh:.3f} outside [{self.J_min}, {self.J_max}]"
        cond = getattr(self, "conditioning", None)  # a trigger unpickled from before the key existed
        if cond is not None and body is not None and d is not None:
            worst, i = conditioning_loss(body, d)
            if worst < cond:
                return (f"conditioning of particle {i}'s neighbour set fell to {worst:.3g} of its reference value "
                        f"(below {cond})")
        return None


def moment_ratios(P, X, indptr, indices) -> np.ndarray:
    """Eigenvalue ratio ``lambda_min / lambda_max`` of the unweighted moment matrix of every row
    (see :class:`ResetTrigger`): row ``I`` has the neighbours ``indices[indptr[I]:indptr[I+1]]``,
    ``P`` (N, d) the positions they are taken at, ``X`` (N, d) the reference positions that set
    the scale ``a_I`` (the mean reference distance). (N,) float; 0 for rows of fewer than d + 1
    neighbours."""
    N, dim = P.shape
    counts = np.diff(indptr)
    rows = np.repeat(np.arange(N), counts)
    dref = np.linalg.norm(X[indices] - X[rows], axis=1)
    a = np.bincount(rows, weights=dref, minlength=N) / np.maximum(counts, 1)
    a = np.where(a > 0.0, a, 1.0)
    H = np.ones((indices.size, dim + 1))
    H[:, 1:] = (P[indices] - P[rows]) / a[rows, None]
    M = np.zeros((N, dim + 1, dim + 1))
    np.add.at(M, rows, H[:, :, None] * H[:, None, :])
    w = np.linalg.eigvalsh(M)
    ratio = np.where(w[:, -1] > 0.0, w[:, 0] / np.where(w[:, -1] > 0.0, w[:, -1], 1.0), 0.0)
    return np.where(counts > dim, np.maximum(ratio, 0.0), 0.0)


def conditioning_loss(body, d) -> tuple[float, int]:
    """``(min_I r_I / r_I^0, I)`` of :class:`ResetTrigger`'s ``conditioning`` criterion: the
    moment ratios of the particles' reference neighbour sets at the current positions over those
    at the reference (kept on the body per reference; rows without a reference ratio are skipped)."""
    pv = body.particle_values
    X = body.cloud.X
    ref = getattr(body, "_moment_ratios_ref", None)
    if ref is None or ref[0] is not pv:
        ref = (pv, moment_ratios(X, X, pv.indptr, pv.indices))
        body._moment_ratios_ref = ref
    r0 = ref[1]
    r = moment_ratios(body.positions(d), X, pv.indptr, pv.indices)
    ok = r0 > 0.0
    if not ok.any():
        return 1.0, -1
    q = np.full(r.shape, np.inf)
    q[ok] = r[ok] / r0[ok]
    i = int(np.argmin(q))
    return float(q[i]), i


__all__ = ["CentralDifference", "EnergyMonitor", "ResetTrigger", "SAFETY", "StableStep", "conditioning_loss",
           "moment_ratios", "stable_step"]
