"""The explicit run loop: steps, stable-step refresh, resets, energy history, output,
checkpoints and resume, progress, and the stop conditions.

:class:`Job` owns a :class:`spg.explicit.body.Body`, the central-difference state, the kinematic
conditions and the energy monitor. :meth:`Job.run` advances to ``end_time`` and returns a
:class:`RunResult` with ``history`` (pandas DataFrame, one row per output step), ``final``
(particle arrays), ``wall_time``, ``steps`` and ``resets``.

Stop conditions (:class:`RunError`, naming the particle, the time and the quantity): a
non-finite coefficient, force or velocity; J <= 0 at an integration point; an energy
balance error above ``energy_limit`` (default 5 %, a warning at ``energy_warning``, 2 %).

Checkpoints (``checkpoint_every`` steps, into ``checkpoint_dir``) hold the complete state
(body, material history, coefficients, energy book, history rows, stable-step vector, the
effects' ``state()``), so ``run(resume=True)`` continues with bit-identical results. A
checkpoint carries :data:`CHECKPOINT_VERSION`; one written by an earlier spg layout (or of
another version) is refused with a message saying how to run again.

Effects (:mod:`spg.explicit.effects`): the job calls their ``build`` (:meth:`Job.start`),
``force`` (through the integrator's external force), ``step`` (after every accepted step),
``fields`` (:meth:`Job.fields`, :meth:`Job.final`) and ``state`` / ``load_state`` (checkpoints).
"""
from __future__ import annotations

import os
import pickle
import sys
import time
import warnings
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pandas as pd

from .effects import effect_name, hook
from .integrator import SAFETY, CentralDifference, EnergyMonitor, ResetTrigger, stable_step
from ..core.errors import InputError, SolverError

HISTORY_COLUMNS = ("time", "dt", "kinetic", "internal", "plastic_work", "stabilization", "external_work",
                   "contact_work", "reset_work", "energy_error")
CHECKPOINT_NAME = "checkpoint.pkl"
#: Format of the checkpoint dict (key "version"); checkpoints of another format are refused.
#: 2: the package layout of spg.core / spg.explicit / ... with effects' state.
CHECKPOINT_VERSION = 2
#: Steps before a failed reference reset is tried again.
RESET_RETRY = 200


class RunError(SolverError):
    """A run stopped: non-finite values, J <= 0, or an energy balance error above the limit."""


@dataclass
class RunResult:
    """Result of :meth:`Job.run`."""

    history: pd.DataFrame
    final: SimpleNamespace
    wall_time: float
    steps: int
    resets: int
    info: dict = field(default_factory=dict)


def _progress_default() -> bool:
    if os.environ.get("CI") or os.environ.get("PYTEST_CURRENT_TEST"):
        return False
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


class Job:
    """An explicit dynamics run of one body.

    Parameters
    ----------
    body : :class:`spg.explicit.body.Body`.
    velocity : (N, dim) initial velocity coefficients.
    end_time : end time (s).
    conditions : kinematic conditions (:mod:`spg.explicit.conditions`).
    external : ``f(t) -> (N, dim)`` external force, or None.
    reset : :class:`spg.explicit.integrator.ResetTrigger` (None: no resets).
    output_every : time between history rows / output frames (default end_time / 100).
    writer : an output writer (:class:`spg.explicit.output.SeriesWriter`) or None.
    checkpoint_every : steps between checkpoints (0: none); ``checkpoint_dir`` where.
    dt_every : steps between warm-started stable-step refreshes (3 to 10 iterations).
    energy_limit, energy_warning : balance-error stop and warning levels.
    callback : ``callback(job)`` after every step (diagnostics, tests).
    threads : numba threads during the run (default: the environment variable ``SPG_THREADS``,
        else all the threads numba has, ``numba.config.NUMBA_NUM_THREADS``, which is the
        machine's core count unless ``NUMBA_NUM_THREADS`` says otherwise). Every kernel of the
        step is parallel and its result does not depend on the thread count.
    effects : effect objects (:mod:`spg.explicit.effects`) whose hooks the job calls (build,
        force, step, fields, state); they are added to the body's hooks (approximation, reset),
        and the body's hooks are effects of the job too (after these, in the body's order).
    fingerprint : a string that identifies the problem (:attr:`spg.Scene.fingerprint`): saved in
        checkpoints; a resume from a checkpoint with another fingerprint is refused.
    progress_every : seconds between progress lines when the output is not a terminal (on a
        terminal: every 2 s).

    Attributes
    ----------
    initial_velocity : (N, dim) the initial velocity coefficients (may be replaced before
        :meth:`start`).
    effects : the effect objects of the run, in the order their hooks are called.
    """

    def __init__(self, body, velocity, end_time: float, conditions=(), external=None, reset=None,
                 output_every: float | None = None, writer=None, checkpoint_every: int = 0,
                 checkpoint_dir: str | None = None, dt_every: int = 300, energy_limit: float = 0.05,
                 energy_warning: float = 0.02, callback=None, name: str = "run", safety: float = SAFETY,
                 threads: int | None = None, effects=(), fingerprint: str | None = None,
                 progress_every: float = 10.0):
        self.body = body
        self.end_time = float(end_time)
        self.conditions = list(conditions)
        self.external = external
        self.reset_trigger = reset if reset is not None else ResetTrigger(enabled=False)
        self.output_every = float(output_every) if output_every else self.end_time / 100.0
        self.writer = writer
        self.checkpoint_every = int(checkpoint_every)
        self.checkpoint_dir = checkpoint_dir
        self.dt_every = int(dt_every)
        self.energy_limit = float(energy_limit)
        self.energy_warning = float(energy_warning)
        self.callback = callback
        self.name = name
        self.safety = float(safety)
        self.threads = default_threads() if threads is None else int(threads)
        if self.threads < 1:
            raise InputError(f"threads must be at least 1, got {self.threads}")
        self.fingerprint = fingerprint
        self.progress_every = float(progress_every)
        self.initial_velocity = np.asarray(velocity, dtype=float)
        self.effects = []
        for e in list(effects) + list(body.hooks):  # once each (by identity), the job's first
            if all(e is not g for g in self.effects):
                self.effects.append(e)
        body.add_hooks(self.effects)
        if writer is not None and getattr(writer, "default_fields", False):
            writer.add_fields([f for e in self.effects for f in getattr(e, "FIELDS", ())])
        self._started = False
        self._reset_request = None

    # -- effects -------------------------------------------------------------------------------
    def request_reset(self, reason: str) -> None:
        """Ask for a reference reset after the current step (an effect's ``step`` hook: e.g. the
        failure effect, whose broken bonds enter the shape functions at a reset). Done after the
        step's hooks, whatever the reset trigger says; if the reset fails the run goes on in the
        old reference (``resets`` does not grow, which the effect can see)."""
        self._reset_request = str(reason)

    def _hooks(self, name: str) -> list:
        return [f for f in (hook(e, name) for e in self.effects) if f is not None]

    # -- state ---------------------------------------------------------------------------------
    def start(self) -> None:
        """Set up the run state: the integrator at t = 0 (coefficients zero, the initial velocity
        :attr:`initial_velocity`), the effects' ``build`` hooks, the forces at t = 0, the stable
        step (``dt``), the energy book and the first history row. :meth:`run` calls it when the
        job has not started; call it before to read ``dt`` or the integrator first (calling it
        again starts over)."""
        body = self.body
        self.integ = CentralDifference(body, self.initial_velocity, self.conditions, self.external,
                                       forces=self._hooks("force"), start=False)
        for build in self._hooks("build"):
            build(self)
        self.integ.start()
        self.stable = stable_step(body, self.integ.d, safety=self.safety)
        if not np.isfinite(self.stable.dt):
            raise InputError(f"{self.name}: the body has no stiffness (no shape-function gradient), so there is no "
                             f"stable step to start from")
        self.dt = self.stable.dt
        self.monitor = EnergyMonitor(body.mass, self.integ.kinetic(self.dt))
        self.dt_estimates = [(0.0, self.stable.dt, self.stable.iterations)]
        self.rows = []
        self.resets = 0
        self.steps_since_reset = 0
        self.next_output = 0.0
        self.frame = 0
        self.warned = False
        self.reset_failures = 0
        self.reset_blocked_until = 0
        self.wall_before = 0.0
        self._record()
        self._started = True

    def _record(self):
        row = dict(time=self.integ.time, dt=self.dt)
        row.update(self.monitor.row())
        self.rows.append(row)
        if self.writer is not None:
            self.writer.write(self.frame, self.integ.time, self.fields())
        self.frame += 1
        self.next_output = self.frame * self.output_every

    def fields(self) -> dict:
        """Particle fields of the current state (point data for the output)."""
        body, integ = self.body, self.integ
        rec = integ.rec
        out = {"displacement": body.displacement(integ.d), "velocity": body.particle_values @ integ.v,
               "coefficient_velocity": integ.v.copy()}
        # the full 3x3 Cauchy stress (2D plane strain: sigma_zz too), written as a 9-component tensor
        out["stress"] = body.particle_average(rec["sigma"][: body.n_cons])
        out["J"] = body.particle_average(rec["J"][: body.n_cons])
        for name, values in body.material.fields(body.state).items():  # per material point
            out[name] = body.particle_average(values[: body.n_cons])
        out.update(self._effect_fields())
        return out

    def _effect_fields(self) -> dict:
        out = {}
        for fields in self._hooks("fields"):
            out.update(fields(self))
        return out

    # -- checkpoint ----------------------------------------------------------------------------
    def _checkpoint_path(self):
        return os.path.join(self.checkpoint_dir, CHECKPOINT_NAME)

    def save_checkpoint(self, wall):
        os.makedirs(self.checkpoint_dir, exist_ok=True)
        tmp = self._checkpoint_path() + ".tmp"
        data = dict(body=self.body, integ=self.integ, monitor=self.monitor, stable=self.stable, dt=self.dt,
                    dt_estimates=self.dt_estimates, rows=self.rows, resets=self.resets,
                    steps_since_reset=self.steps_since_reset, next_output=self.next_output, frame=self.frame,
                    warned=self.warned, reset_failures=self.reset_failures,
                    reset_blocked_until=self.reset_blocked_until, wall=wall, frames=None if self.writer is None else list(self.writer.frames),
                    version=CHECKPOINT_VERSION, effects=[(effect_name(e), self._state(e)) for e in self.effects],
                    fingerprint=self.fingerprint, n_particles=self.body.n_particles, dim=self.body.dim)
        with open(tmp, "wb") as fh:
            pickle.dump(data, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, self._checkpoint_path())

    @staticmethod
    def _state(effect) -> dict:
        fn = hook(effect, "state")
        return {} if fn is None else fn()

    def load_checkpoint(self):
        """Restore the state of :meth:`save_checkpoint` (``run(resume=True)``). The body and
        the integrator come from the checkpoint; this job's effects are attached to them,
        built (``build``) and given their saved ``state()`` (``load_state``). A checkpoint of
        an earlier spg layout or of another :data:`CHECKPOINT_VERSION`, or one saved with other
        effects, is refused (InputError)."""
        path = self._checkpoint_path()
        if not os.path.exists(path):
            raise InputError(f"--resume: no checkpoint at {path}")
        if os.path.isdir(path):
            raise InputError(f"--resume: {path} is a directory, not a checkpoint file")
        fresh = f"run again without --resume (or delete {path}) to start over"
        try:
            with open(path, "rb") as fh:
                data = pickle.load(fh)
        except (ImportError, AttributeError) as exc:
            raise InputError(_old_checkpoint(path, f"it refers to code that no longer exists: {exc}")) from None
        except Exception as exc:  # garbage, truncated, empty: pickle raises many kinds
            raise InputError(f"checkpoint {path} cannot be read ({type(exc).__name__}: {str(exc)[:200]}): it is "
                             f"damaged or not an spg checkpoint; {fresh}") from None
        if not isinstance(data, dict):
            raise InputError(f"checkpoint {path} is not an spg checkpoint (it holds a {type(data).__name__}); {fresh}")
        version = data.get("version")
        if version != CHECKPOINT_VERSION:
            raise InputError(_old_checkpoint(path, "checkpoint format " + ("without a version" if version is None
                                                                         else f"{version!r}")))
        missing = [k for k in ("body", "integ", "effects", "rows", "monitor") if k not in data]
        if missing:
            raise InputError(f"checkpoint {path} lacks {missing}: damaged or not an spg checkpoint; {fresh}")
        if self.fingerprint is not None and data.get("fingerprint") not in (None, self.fingerprint):
            raise InputError(f"checkpoint {path} was written by another scene (its geometry, material, conditions, "
                             f"effects or discretization differ from this scene's); {fresh}")
        for what, mine in (("dim", self.body.dim), ("n_particles", self.body.n_particles)):
            if data.get(what, mine) != mine:
                raise InputError(f"checkpoint {path} has {what} = {data[what]} but this scene has {mine}; {fresh}")
        saved = [n for n, _ in data["effects"]]
        names = [effect_name(e) for e in self.effects]
        if saved != names:
            raise InputError(f"checkpoint {path} was saved with the effects {saved} but this run has {names}: "
                             f"{fresh}")
        t_saved = float(getattr(data["integ"], "time", 0.0))
        if t_saved > self.end_time * (1.0 + 1e-12):
            raise InputError(f"checkpoint {path} is at t = {t_saved:.6g} s, past this scene's scene.end_time = "
                             f"{self.end_time:.6g} s: raise scene.end_time to continue, or {fresh}")
        hooks = self.body.hooks
        self.body = data["body"]
        self.body.set_hooks(hooks)
        self.integ = data["integ"]
        self.integ.conditions = self.conditions = list(self.integ.conditions)
        self.integ.external = self.external
        self.integ.forces = self._hooks("force")
        for k in ("monitor", "stable", "dt", "dt_estimates", "rows", "resets", "steps_since_reset", "next_output",
                  "frame", "warned", "reset_failures", "reset_blocked_until"):
            setattr(self, k, data[k])
        self.wall_before = data["wall"]
        if self.writer is not None and data.get("frames") is not None:
            self.writer.frames = list(data["frames"])
        for build in self._hooks("build"):
            build(self)
        for e, (_, st) in zip(self.effects, data["effects"]):
            fn = hook(e, "load_state")
            if fn is not None:
                fn(st)
        self._started = True

    # -- checks --------------------------------------------------------------------------------
    def _check(self):
        integ, body = self.integ, self.body
        t = integ.time
        for name, arr in (("displacement coefficient", integ.d), ("velocity coefficient", integ.v),
                          ("internal force", integ.f_int)):
            bad = ~np.isfinite(arr)
            if bad.any():
                J = int(np.flatnonzero(bad.any(axis=1))[0])
                raise RunError(f"{self.name}: non-finite {name} at particle {J} at t = {t:.6g} s "
                               f"(step {integ.step})")
        badJ = np.flatnonzero(integ.rec["bad"])
        if badJ.size:
            p = int(badJ[0])
            par = int(body.points.parent[p])
            raise RunError(f"{self.name}: J = {integ.rec['J'][p]:.4g} <= 0 (or not finite) at integration point {p} "
                           f"of particle {par} at t = {t:.6g} s (step {integ.step}); {badJ.size} point(s)")
        err = self.monitor.error()
        if err > self.energy_limit:
            raise RunError(f"{self.name}: energy balance error {100 * err:.3g} % exceeds the limit "
                           f"{100 * self.energy_limit:.3g} % at t = {t:.6g} s (step {integ.step}); "
                           f"particle with the largest velocity: {int(np.argmax(np.abs(integ.v).max(axis=1)))}")
        if err > self.energy_warning and not self.warned:
            self.warned = True
            warnings.warn(f"{self.name}: energy balance error {100 * err:.3g} % above "
                          f"{100 * self.energy_warning:.3g} % at t = {t:.6g} s", RuntimeWarning, stacklevel=3)

    # -- loop ----------------------------------------------------------------------------------
    def run(self, progress=None, resume: bool = False, max_steps: int | None = None) -> RunResult:
        """Advance to ``end_time`` (``max_steps``: stop early after that many steps of this call,
        e.g. to test a resume). The last step is shortened to end on ``end_time``.

        ``progress``: None (default: on a terminal, none in CI or under pytest), True (on a
        terminal a bar redrawn every 0.5 s, else a line every ``progress_every`` s) or False."""
        import numba

        old = numba.get_num_threads()
        numba.set_num_threads(max(1, min(self.threads, numba.config.NUMBA_NUM_THREADS)))
        try:
            return self._run(progress, resume, max_steps)
        finally:
            numba.set_num_threads(old)

    def _run(self, progress, resume, max_steps) -> RunResult:
        if progress is None:
            progress = _progress_default()
        if resume:
            if not self.checkpoint_dir:
                raise InputError("resume needs a checkpoint directory (output.dir)")
            self.load_checkpoint()
        elif not self._started:
            self.start()
        integ, body = self.integ, self.body
        t0 = time.perf_counter()
        last_print = t0
        tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
        interval = 0.5 if tty else self.progress_every
        drew = False
        steps_here = 0
        eps_t = 1e-12 * self.end_time
        while integ.time < self.end_time - eps_t:
            if max_steps is not None and steps_here >= max_steps:
                break
            # the last step is shortened so that the run ends on end_time
            dt = min(self.dt, self.end_time - integ.time)
            try:
                rec_old, rec_new, d_old, work = integ.advance(dt)
            except (InputError, SolverError) as exc:  # J <= 0, a material that cannot return, ...
                raise RunError(f"{self.name}: step {integ.step + 1} from t = {integ.time:.6g} s failed: {exc}") from None
            self.monitor.update(body, rec_old, rec_new, integ.kinetic(), work)
            steps_here += 1
            self.steps_since_reset += 1
            self._check()
            try:
                for step in self._hooks("step"):
                    step(self)
            except (InputError, SolverError) as exc:  # an effect's rebuild that cannot be made
                raise RunError(f"{self.name}: after step {integ.step} at t = {integ.time:.6g} s an effect "
                               f"failed: {exc}") from None
            if self.callback is not None:
                self.callback(self)
            reason = self.reset_trigger.due(integ.step, self.steps_since_reset, rec_new["F"], body.dim, body, integ.d)
            if reason is not None and integ.step < self.reset_blocked_until:
                reason = None
            requested, self._reset_request = self._reset_request, None
            if requested is not None:  # an effect's request is not blocked by failed trigger resets
                reason = requested
            reset_done = False
            if reason is not None:
                try:
                    body.reset(integ.d)
                    reset_done = True
                except (InputError, ValueError) as exc:
                    # keep going Total Lagrangian; retry only after RESET_RETRY steps
                    self.reset_failures += 1
                    self.reset_blocked_until = integ.step + RESET_RETRY
                    if self.reset_failures == 1:
                        warnings.warn(f"{self.name}: reference reset at t = {integ.time:.6g} s ({reason}) "
                                      f"failed, continuing in the old reference: {str(exc)[:300]}",
                                      RuntimeWarning, stacklevel=3)
            if reset_done:
                k_before = integ.kinetic()
                integ.after_reset()
                self.monitor.reset_work += integ.kinetic() - k_before
                self.monitor.kinetic = integ.kinetic()
                self.resets += 1
                self.steps_since_reset = 0
                self.stable = stable_step(body, integ.d, vector=self.stable.vector, safety=self.safety)
                self.dt = self.stable.dt if np.isfinite(self.stable.dt) else self.dt
                self.dt_estimates.append((integ.time, self.dt, self.stable.iterations))
            elif self.dt_every and integ.step % self.dt_every == 0:
                self.stable = stable_step(body, integ.d, vector=self.stable.vector, iterations=10,
                                          min_iterations=3, safety=self.safety)
                self.dt = self.stable.dt if np.isfinite(self.stable.dt) else self.dt
                self.dt_estimates.append((integ.time, self.dt, self.stable.iterations))
            if integ.time >= self.next_output - eps_t or integ.time >= self.end_time - eps_t:
                self._record()
            if self.checkpoint_every and self.checkpoint_dir and integ.step % self.checkpoint_every == 0:
                self.save_checkpoint(self.wall_before + time.perf_counter() - t0)
            if progress:
                now = time.perf_counter()
                if now - last_print > interval:
                    last_print = now
                    rate = steps_here / (now - t0)
                    left = (self.end_time - integ.time) / max(self.dt, 1e-300) / max(rate, 1e-300)
                    line = (f"[{self.name}] step {integ.step}  t = {integ.time:.4e} s  dt = {self.dt:.3e} s  "
                            f"energy error {100 * self.monitor.error():.3f} %  {rate:.1f} steps/s  ETA {left:.0f} s")
                    if tty:  # a bar that redraws itself in place
                        frac = min(1.0, integ.time / self.end_time)
                        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
                        print(f"\r[{bar}] {100 * frac:5.1f} % " + line, end="", file=sys.stderr, flush=True)
                        drew = True
                    else:
                        print(line, file=sys.stderr, flush=True)
        if drew:
            print(file=sys.stderr, flush=True)
        wall = self.wall_before + time.perf_counter() - t0
        if self.writer is not None:
            self.writer.close(pd.DataFrame(self.rows, columns=list(HISTORY_COLUMNS)))
        return RunResult(history=pd.DataFrame(self.rows, columns=list(HISTORY_COLUMNS)), final=self.final(),
                         wall_time=wall, steps=integ.step, resets=self.resets,
                         info=dict(dt_estimates=list(self.dt_estimates), timings=dict(body.timings),
                                   completed=integ.time >= self.end_time - eps_t,
                                   reset_failures=self.reset_failures))

    def final(self) -> SimpleNamespace:
        """Particle arrays of the current state: ``X``, ``x``, ``u``, ``v``, ``mass``, ``stress``,
        ``J``, ``time`` (``stress`` (N, dim, dim): the in-plane components in 2D), the material's fields (``plastic_strain`` / ``temperature`` when it has
        them, :meth:`spg.materials.Material.fields`) and the effects' fields."""
        body, integ = self.body, self.integ
        f = self.fields()
        x = body.positions(integ.d)
        dim = body.dim
        out = dict(X=body.X0.copy(), x=x, u=x - body.X0, v=integ.v.copy(), mass=body.mass.copy(),
                   stress=f["stress"][:, :dim, :dim], J=f["J"], time=integ.time)
        for k, v in f.items():  # the material's and the effects' fields
            if k not in ("displacement", "velocity", "coefficient_velocity"):
                out.setdefault(k, v)
        return SimpleNamespace(**out)


def default_threads() -> int:
    """Threads of a run when none are given: ``SPG_THREADS`` if set, else all of numba's."""
    import numba

    env = os.environ.get("SPG_THREADS")
    return int(env) if env else int(numba.config.NUMBA_NUM_THREADS)


def _old_checkpoint(path: str, why: str) -> str:
    return (f"checkpoint {path} was written by an earlier spg layout ({why}; this spg writes checkpoint format "
            f"{CHECKPOINT_VERSION}) and cannot be resumed: run again without --resume, or delete {path} "
            f"to start over")


__all__ = ["CHECKPOINT_VERSION", "HISTORY_COLUMNS", "Job", "RunError", "RunResult"]
