"""The scene checks that need more than one key: contradictions between keys, the geometry against
the conditions, and the cost of the run, all before anything is allocated.

:meth:`spg.Scene.validate` reads every table with its owner's keys (types, ranges) and then
calls :func:`check_scene`; ``spg check`` and ``spg run`` share that one pass, so they give the same
verdict. :func:`estimate` is the cost estimate both print and :func:`check_cost` refuses on.

What is checked (each refusal is an :class:`spg.InputError` that names the key):

* contradictions: ``energy_warning`` above ``energy_limit``; ``initial.center`` without
  ``initial.angular_velocity``; ``checkpoint_every`` without an output directory (from the scene
  or ``--out``); an effect of kind "condition" (``contact``, ``friction``, ``symmetry``) that no
  ``[[boundary]]`` entry uses; two conditions that prescribe the same velocity component on the same
  face; ``approximation = "rk"`` (not interpolating at the boundary) with velocity, fixed or
  symmetry conditions, whose values would act on coefficients instead of the displacement;
  ``essential = "strong"`` with RK; ``integration = "gauss"`` (a statics reference: its points are
  not nodal, so the particle fields of a run would be empty);
* the geometry (through the shape's :meth:`spg.geometry.shapes.Shape.support`, exact for the
  built-in shapes, without building the cloud): ``spacing`` no larger than the body's smallest
  extent; each condition's own :meth:`spg.explicit.conditions.Condition.check_geometry` (a rigid wall
  may touch the body but no part of the body may lie behind it by more than :data:`TOUCH` of the
  body's size, so the body lies on the side the normal points to; a symmetry plane or a selection
  plane lies on a face of the body: the body on one side of it, touching it);
* the cost (:func:`estimate`): particles, memory, stable step, steps and wall time; refused when
  the memory estimate exceeds the memory the operating system reports available, or the step
  count exceeds ``control.max_steps`` (:data:`MAX_STEPS`), naming the keys that set it.
"""
from __future__ import annotations

import os

import numpy as np

from ..core.errors import InputError

#: a body may reach behind a wall, or off a plane, by this fraction of its size (round-off)
TOUCH = 1e-9
#: default of ``control.max_steps``: the largest step count a run starts with (a limit raised on purpose)
MAX_STEPS = 2_000_000
#: stable step over ``safety * h_min / c`` (``h_min`` the smallest cell size of the generated
#: particles, ``c`` the dilatational wave speed). The Taylor bar's SCNI run gives 0.14 (0.53 mm,
#: 9 988 steps for 80 us), 0.30 at 0.8 mm (3 290 steps); 0.12 is taken so that the estimate errs on
#: the side of more steps.
DT_FACTOR = 0.12
#: bytes per particle of a run (body, integration points, shape-function rows, material history,
#: integrator): the peak resident memory of a run grows by 33-37 kB per particle for the 3D Taylor
#: bar (SCNI, J2; 7 216 and 23 595 particles) and by 9.8 kB for a 2D bar (25 551 particles); the
#: estimate takes these with about 25 % margin
BYTES_PER_PARTICLE = {2: 12e3, 3: 45e3}
#: particle-steps per second and thread of the whole step (the Taylor bar, 3D J2 SCNI: 5.0 us per
#: particle-step on one thread, reports/dynamics_benchmark), 2D about three times faster
SECONDS_PER_PARTICLE_STEP = {2: 1.7e-6, 3: 5.0e-6}
#: speed-up of a run on two threads over one (measured 1.5 on the Taylor bar); more threads scale as
#: this to the power log2(threads)
THREAD_SPEEDUP = 1.5


def available_memory() -> float | None:
    """Bytes the operating system reports available now (``MemAvailable`` of /proc/meminfo), or
    None where it cannot say."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


class BodyView:
    """What the checks know of the body before it is built: the support function of the shape
    (``(min, max)`` of ``n . x``), the bounding box and the size (largest extent)."""

    def __init__(self, shape, spec: dict, dim: int):
        self.shape, self.spec, self.dim = shape, spec, dim
        self.known = shape.support(spec, dim, np.eye(dim)[0]) is not None
        if self.known:
            ext = [shape.support(spec, dim, e) for e in np.eye(dim)]
            self.lower = np.array([a for a, _ in ext])
            self.upper = np.array([b for _, b in ext])
            self.size = float(np.max(self.upper - self.lower))
            self.tol = TOUCH * self.size

    def support(self, direction) -> tuple[float, float]:
        return self.shape.support(self.spec, self.dim, np.asarray(direction, float))


def check_scene(scene, out_dir: str | None = None, check_output: bool = False) -> None:
    """The cross-key and geometry checks of a read scene (see the module docstring).
    ``check_output``: also refuse checkpoint settings without a directory (``out_dir`` is the
    ``--out`` of a run; ``spg check`` passes the scene's own)."""
    from ..explicit.conditions import CONDITIONS
    from ..explicit.effects import EFFECTS
    from ..geometry.shapes import SHAPES

    if scene.energy_warning > scene.energy_limit:
        raise InputError(f"control.energy_warning = {scene.energy_warning!r} is above control.energy_limit = "
                         f"{scene.energy_limit!r}: the warning would never be given before the run stops")
    if scene.center is not None and scene.angular_velocity is None:
        raise InputError("initial.center is given without initial.angular_velocity: the centre of a rotation "
                         "needs the rotation")
    opts = scene.options
    if opts.essential == "strong" and opts.approximation == "rk":
        raise InputError("discretization.essential = 'strong' with discretization.approximation = 'rk': strong "
                         "imposition puts boundary values on the coefficients, which only works where the "
                         "approximation interpolates (GMF); use the default essential = 'auto' or approximation = 'gmf'")
    if opts.integration == "gauss":
        raise InputError("discretization.integration = 'gauss' is the statics reference (Gauss points of the "
                         "source mesh, no nodal points): explicit runs take 'scni', 'spg' or 'dni'")
    used = set()
    for i, spec in enumerate(scene.boundary):
        cls = CONDITIONS.get(spec["type"])
        used |= {e for e, _ in cls.scene_requirements(spec, f"boundary[{i}]")}
        if opts.approximation == "rk" and spec["type"] in ("velocity", "fixed", "symmetry"):
            raise InputError(f"boundary[{i}] type = {spec['type']!r} with discretization.approximation = 'rk': the "
                             "RK functions do not interpolate at the boundary, so the condition would hold the "
                             "coefficients, not the displacement (a 'fixed' end moves); use the default 'gmf'")
    for name in sorted(scene.effects):
        cls = EFFECTS.get(name)
        if cls.kind == "condition" and name not in used:
            raise InputError(f"scene.effects names {name!r} but no [[boundary]] entry uses it "
                             f"({_condition_hint(name)})")
    _check_faces(scene)
    shape = SHAPES.get(scene.geometry["shape"])
    body = BodyView(shape, scene.geometry, scene.dim)
    if body.known:
        h = scene.geometry.get("spacing")
        smallest = float(np.min(body.upper - body.lower))
        if h is not None and h > smallest * (1.0 + 1e-12):
            raise InputError(f"geometry.spacing = {h!r} is larger than the body's smallest extent {smallest:.4g}: "
                             "the body would be one particle thick (choose a spacing at most the smallest extent; "
                             "a few particles across it for a meaningful result)")
        for i, spec in enumerate(scene.boundary):
            CONDITIONS.get(spec["type"]).check_geometry(spec, f"boundary[{i}]", body)
    if check_output and scene.checkpoint_every and not (out_dir or scene.out_dir):
        raise InputError(f"output.checkpoint_every = {scene.checkpoint_every} but there is no output directory "
                         "(output.dir, or --out for spg run): the checkpoints would go nowhere")


def _condition_hint(name: str) -> str:
    return {"contact": "a rigid_wall needs it",
            "friction": "a rigid_wall with friction > 0 needs it",
            "symmetry": "a symmetry plane needs it"}.get(name, "remove it from scene.effects")


def _check_faces(scene) -> None:
    """Two conditions prescribing the same velocity component on the same selection plane."""
    seen = []
    for i, spec in enumerate(scene.boundary):
        t = spec["type"]
        if t == "symmetry":
            plane, comps = (spec["axis"], spec["position"]), {spec["axis"]}
        elif t == "fixed":
            plane, comps = (spec["axis"], spec["value"]), set(range(scene.dim))
        elif t == "velocity":
            plane, comps = (spec["axis"], spec["value"]), set(spec["components"])
        else:
            continue
        for j, p, c in seen:
            if p[0] == plane[0] and abs(p[1] - plane[1]) <= 1e-12 * max(1.0, abs(p[1])) and c & comps:
                axis = "xyz"[plane[0]]
                raise InputError(f"boundary[{j}] and boundary[{i}] both prescribe the velocity component(s) "
                                 f"{sorted('xyz'[k] for k in c & comps)} on the plane {axis} = {plane[1]!r}: "
                                 "one would silently win; keep one, or prescribe other components")
        seen.append((i, plane, comps))


# -- cost ------------------------------------------------------------------------------------------

def estimate(scene, threads: int | None = None) -> dict | None:
    """The cost of a scene before anything is built: ``particles``, ``memory_bytes``, ``dt`` (s),
    ``steps``, ``wall_s`` (on ``threads``, default all of numba's), ``h_min`` and ``wave_speed``;
    None for a shape that cannot estimate itself. Rough by design (see :data:`DT_FACTOR`,
    :data:`BYTES_PER_PARTICLE`, :data:`SECONDS_PER_PARTICLE_STEP`): a factor of two either way."""
    from ..geometry.shapes import SHAPES

    est = SHAPES.get(scene.geometry["shape"]).estimate(scene.geometry, scene.dim)
    if est is None:
        return None
    lam, mu = scene.material.elastic_moduli()
    c = float(np.sqrt((lam + 2.0 * mu) / scene.density))
    n, h = float(est["particles"]), float(est["h_min"])
    dt = DT_FACTOR * scene.safety * h / c
    steps = float(np.ceil(scene.end_time / dt)) if dt > 0 else float("inf")
    if threads is None:
        from ..explicit.job import default_threads

        threads = scene.threads or default_threads()
    speed = THREAD_SPEEDUP ** np.log2(max(1, threads))
    wall = n * steps * SECONDS_PER_PARTICLE_STEP[scene.dim] / speed
    return dict(particles=n, memory_bytes=n * BYTES_PER_PARTICLE[scene.dim], dt=dt, steps=steps, wall_s=wall,
                h_min=h, wave_speed=c, threads=int(threads))


def describe(est: dict | None) -> str:
    """One line for ``spg check`` and the start of ``spg run``."""
    if est is None:
        return "cost: not estimated (the shape cannot say without building its particles)"
    return (f"about {est['particles']:.3g} particles, {est['memory_bytes'] / 2**30:.2g} GiB, stable step "
            f"{est['dt']:.3g} s, {est['steps']:.3g} steps, {_duration(est['wall_s'])} on {est['threads']} "
            f"thread(s) (estimates)")


def _duration(s: float) -> str:
    if not np.isfinite(s):
        return "forever"
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


def check_cost(scene, est: dict | None, steps: int | bool = True) -> None:
    """Refuse before allocating: memory above what is available, or (``steps`` True) more steps
    than ``control.max_steps``; ``steps`` an int: the run stops after that many steps, so the
    smaller of it and the estimate is checked; False: no step check. The messages name the keys
    that drive the number."""
    if est is None:
        return
    avail = available_memory()
    if avail is not None and est["memory_bytes"] > avail:
        raise InputError(f"geometry.spacing = {scene.geometry.get('spacing')!r} gives about {est['particles']:.3g} "
                         f"particles, which need about {est['memory_bytes'] / 2**30:.3g} GiB; the machine has "
                         f"{avail / 2**30:.3g} GiB available now: choose a larger spacing (the memory goes as "
                         f"spacing^-{scene.dim})")
    if steps is False:
        return
    planned = est["steps"] if steps is True else min(est["steps"], float(steps))
    if planned > scene.max_steps:
        raise InputError(f"the run needs about {est['steps']:.3g} steps (scene.end_time = {scene.end_time!r} s over a "
                         f"stable step of about {est['dt']:.3g} s, set by geometry.spacing = "
                         f"{scene.geometry.get('spacing', 'the mesh')!r} (smallest cell {est['h_min']:.3g} m), "
                         f"control.safety = {scene.safety!r} and the wave speed {est['wave_speed']:.4g} m/s of "
                         f"material.E and material.density), more than control.max_steps = {scene.max_steps}; "
                         f"about {_duration(est['wall_s'])}: raise control.max_steps on purpose, or change those keys")


__all__ = ["BodyView", "DT_FACTOR", "MAX_STEPS", "TOUCH", "available_memory", "check_cost", "check_scene",
           "describe", "estimate"]
