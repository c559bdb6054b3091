"""Scenes: a TOML (or dict) description of an explicit run -> validated objects -> a run.

>>> scene = spg.Scene.from_toml("verification/scenes/elastic_wave.toml")
>>> result = scene.run()
>>> result.history[["time", "kinetic", "energy_error"]]

SI units throughout. One validation pass reads every table before any work; unknown tables
and keys, unknown names, missing keys, wrong types and out-of-range values are refused with a
message naming the key, the value and what is allowed. Each section is read by its owner,
which declares its keys once (:class:`spg.core.schema.Key`):

``[scene]`` (this module): ``name`` (str), ``dim`` (2 = plane strain | 3), ``end_time`` (s, > 0),
``effects`` (list of names of :data:`spg.explicit.effects.EFFECTS`; ``"elasticity"`` is implied).

``[geometry]``: ``shape`` names a class of :data:`spg.geometry.shapes.SHAPES` ("box" |
"cylinder" | "mesh"), which owns the other keys (``lower``, ``upper``, ``radius``, ``length``,
``sector``, ``file``, ``scale``, ``spacing``, ``jitter``, ``seed``, ``cell``).

``[discretization]``: the keys of :class:`spg.Options`, ``stabilization_stress`` =
"elastic" (default) | "material" (the two readings of the stabilization, see
:mod:`spg.explicit.body`), ``stabilization_modulus`` = "tangent" (default) | "elastic" (reading
"elastic" only) and ``reset`` (table: the keys of :class:`spg.explicit.integrator.ResetTrigger`).

``[material]``: ``model`` names a class of :data:`spg.materials.MATERIALS` ("elastic" | "j2" |
"johnson_cook" | any registered model), which owns the other keys besides ``density`` (kg/m^3)
(its ``SCENE_KEYS``) and says which effects it needs (``scene_requirements``).

``[initial]``: ``velocity`` (vector, m/s), ``angular_velocity`` (vector, rad/s; 2D a scalar)
about ``center`` (default the centre of mass), ``temperature`` (K; needs ``thermal_softening``).

``[[boundary]]``: ``type`` names a class of :data:`spg.explicit.conditions.CONDITIONS`
("rigid_wall" | "symmetry" | "velocity" | "fixed"), which owns the other keys and the effects
they need.

Effect tables (``[body_force]``, or the table of any registered effect): read by the effect
that owns them; a table given without its effect in ``scene.effects`` is refused.

``[output]``: ``dir`` (without it nothing is written), ``every`` (s), ``fields`` (out of the
base fields of :data:`spg.explicit.output.FIELDS` and those the registered materials and
effects declare), ``checkpoint_every`` (steps).

``[control]``: ``energy_limit`` (0.05), ``energy_warning`` (0.02), ``dt_every`` (300),
``safety`` (:data:`spg.explicit.integrator.SAFETY`, 0.8: why in its docstring), ``threads`` (0: all
cores, see :class:`spg.explicit.job.Job`).

Effects: only what a scene names is built. A scene that uses something it did not name (a
wall without ``contact``, friction > 0 without ``friction``, a symmetry plane without
``symmetry``, a body force without ``body_force``, a Johnson-Cook rate term C > 0 without
``rate_dependence``, a plastic model without ``plasticity``) or names an effect its material
cannot supply is refused.
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
import re
import tomllib

import numpy as np

from ..core.errors import InputError, InputTypeError
from ..core.options import Options
from ..core.schema import Key, check_keys, fail, integer, real, string, table, vector
from ..explicit.body import Body
from ..explicit.stabilization import DEFAULT_STAB_READING, STAB_MODULI, STAB_READINGS, resolve_stabilization
from ..explicit.conditions import AXES, build_conditions, read_boundary  # noqa: F401 (AXES re-exported)
from ..explicit.effects import (EFFECTS, BodyForce, effect_fields, hook_effects,  # noqa: F401 (BodyForce re-exported)
                               material_effects, read_effects)
from ..explicit.integrator import SAFETY, ResetTrigger
from ..explicit.job import Job
from ..explicit.output import FIELDS, SeriesWriter
from ..geometry.shapes import SHAPES, build_cloud, disk, extrude, quarter_disk  # noqa: F401 (re-exported)
from ..materials import MATERIALS
from .checks import MAX_STEPS, check_cost, check_scene, estimate

#: tables every scene may have (effects add their own, see :func:`allowed_tables`)
CORE_TABLES = ("scene", "geometry", "discretization", "material", "initial", "boundary", "output", "control")
REQUIRED_TABLES = ("scene", "geometry", "material")

SCENE_KEYS = (
    Key("name", "str", default="scene", doc="run name (file stems of the output)"),
    Key("dim", "any", required=True, doc="2 (plane strain) or 3"),
    Key("end_time", "real", required=True, lo=0.0, lo_open=True, doc="end time (s)"),
    Key("effects", "any", default=(), doc="effects the scene needs (list of names)"),
)
DENSITY = Key("density", "real", required=True, lo=1e-6, hi=1e16, doc="mass density (kg/m^3; 1e-6 .. 1e16)")
INITIAL_KEYS = (
    Key("velocity", "vector", length="dim", doc="initial velocity (m/s)"),
    Key("angular_velocity", "any", doc="initial angular velocity (rad/s; a scalar in 2D)"),
    Key("center", "vector", length="dim", doc="centre of the rotation (m; default the centre of mass)"),
    Key("temperature", "real", lo=0.0, doc="initial temperature (K)"),
)
OUTPUT_KEYS = (
    Key("dir", "str", doc="output directory (nothing is written without it)"),
    Key("every", "real", lo=0.0, lo_open=True, doc="time between frames (s)"),
    Key("fields", "any", doc="fields to write"),
    Key("checkpoint_every", "int", lo=0, default=0, doc="steps between checkpoints (0: none)"),
)
CONTROL_KEYS = (
    Key("energy_limit", "real", lo=0.0, lo_open=True, default=0.05, doc="energy balance error that stops the run"),
    Key("energy_warning", "real", lo=0.0, lo_open=True, default=0.02, doc="energy balance error that warns"),
    Key("dt_every", "int", lo=0, default=300, doc="steps between stable-step refreshes"),
    Key("safety", "real", lo=0.0, lo_open=True, hi=1.0, default=SAFETY, doc="factor on the stable step"),
    Key("threads", "int", lo=0, default=0, doc="numba threads of the run (0: all the machine's cores, or SPG_THREADS)"),
    Key("max_steps", "int", lo=1, default=MAX_STEPS,
        doc="largest estimated step count a run starts with (spg.scene.checks.MAX_STEPS); raise it on purpose"),
    Key("progress_every", "real", lo=0.0, lo_open=True, default=10.0,
        doc="seconds of wall time between progress lines of spg run when the output is not a terminal"),
)
#: a scene name: the stem of every output file, so it stays inside output.dir
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}$")
DISCRETIZATION_EXTRA = ("stabilization_stress", "stabilization_modulus", "reset")


def effect_tables() -> dict:
    """Scene table -> the registered effect that owns it."""
    return {cls.TABLE: name for name, cls in EFFECTS.items() if getattr(cls, "TABLE", None)}


def allowed_tables() -> tuple:
    """Tables a scene may have: the core tables and those of the registered effects."""
    return CORE_TABLES + tuple(t for t in effect_tables() if t not in CORE_TABLES)


def output_fields(effects=()) -> tuple:
    """Field names ``output.fields`` may list: the base fields of :data:`FIELDS`, those the
    registered materials declare, and those of the named ``effects``."""
    names = list(FIELDS)
    for _, cls in MATERIALS.items():
        names += [f for f in getattr(cls, "FIELDS", ()) if f not in names]
    names += [f for f in effect_fields(effects) if f not in names]
    return tuple(names)


# -- the scene -----------------------------------------------------------------------------------
class Scene:
    """A validated scene (see the module docstring). Build with :meth:`from_toml` or
    :meth:`from_dict`; :meth:`run` builds the body and runs it."""

    def __init__(self, data: dict, source: str | None = None):
        self.raw = copy.deepcopy(data)
        self.source = source
        self.validate(self.raw)

    @classmethod
    def from_toml(cls, path) -> "Scene":
        if not isinstance(path, (str, bytes, os.PathLike)):
            raise InputTypeError(f"a scene file path must be a string or a path, got {type(path).__name__}")
        path = os.fsdecode(os.fspath(path))
        if "\x00" in path:
            raise InputError(f"scene file {path!r}: a path cannot contain a NUL byte")
        if not os.path.exists(path):
            raise InputError(f"scene file {path!r} does not exist")
        if os.path.isdir(path):
            raise InputError(f"scene file {path!r} is a directory, expected a TOML file")
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"scene file {path!r} is not valid TOML: {exc}") from None
        except UnicodeDecodeError as exc:
            raise InputError(f"scene file {path!r} is not UTF-8 text (TOML files are UTF-8): {exc}") from None
        except OSError as exc:
            raise InputError(f"scene file {path!r} cannot be read: {exc.strerror or exc}") from None
        base = os.path.dirname(os.path.abspath(path))
        geo = data.get("geometry", {})
        if isinstance(geo, dict) and isinstance(geo.get("file"), str) and not os.path.isabs(geo["file"]):
            geo["file"] = os.path.join(base, geo["file"])
        return cls(data, source=path)

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        if not isinstance(d, dict):
            raise InputTypeError(f"a scene must be a dict of tables, got {type(d).__name__}")
        return cls(d)

    # -- validation ------------------------------------------------------------------------------
    def validate(self, d: dict) -> None:
        """Read and check every table of ``d`` (one pass, no work): sets the attributes."""
        tables = allowed_tables()
        unknown = sorted(set(d) - set(tables))
        if unknown:
            raise InputError(f"unknown table(s) {unknown}; allowed: {sorted(tables)}")
        for t in REQUIRED_TABLES:
            if t not in d:
                raise InputError(f"missing table [{t}] (required: {list(REQUIRED_TABLES)})")
        self._read_scene(table(d, "scene"))
        self._read_geometry(table(d, "geometry"))
        self._read_discretization(dict(table(d, "discretization")))
        self._read_material(table(d, "material"))
        self._read_initial(table(d, "initial"))
        self._read_boundary(d.get("boundary", []))
        self._read_effects(d)
        self._read_output(table(d, "output"))
        self._read_control(table(d, "control"))
        check_scene(self)

    def check(self, out_dir: str | None = None, steps: int | bool = True) -> dict | None:
        """The checks that need the output directory and the cost (``spg check`` and the start of
        ``spg run``, before anything is allocated): checkpoint settings need a directory, the
        estimate (:func:`spg.scene.checks.estimate`) must fit in the available memory and, with
        ``steps`` True, its step count under ``control.max_steps`` (an int: the run stops after
        that many steps, which is what is checked; False: no step check, as for
        :meth:`build`, whose job may be run for a few steps only). Returns the estimate."""
        check_scene(self, out_dir, check_output=True)
        est = estimate(self)
        check_cost(self, est, steps)
        return est

    @property
    def fingerprint(self) -> str:
        """A hash of the tables that define the physics and the discretization (every table but
        ``[output]`` and ``[control]``, and ``scene.end_time``): a checkpoint carries it, and a
        resume into a scene with another fingerprint is refused."""
        return hashlib.sha256(json.dumps(_physics_tables(self.raw), sort_keys=True, default=str).encode()).hexdigest()

    def _read_scene(self, sc: dict) -> None:
        check_keys(sc, "scene", {k.name for k in SCENE_KEYS}, ("dim", "end_time"))
        self.name = string("scene.name", sc.get("name", "scene"))
        if not NAME_PATTERN.match(self.name):
            fail("scene.name", self.name, "expected 1 to 100 characters out of letters, digits and _ . + - (not "
                                          "starting with . + -): the name is the stem of the output files, which "
                                          "must stay inside output.dir")
        if sc["dim"] not in (2, 3) or isinstance(sc["dim"], bool):
            fail("scene.dim", sc["dim"], "expected 2 (plane strain) or 3")
        self.dim = int(sc["dim"])
        self.end_time = real("scene.end_time", sc["end_time"], 0.0, lo_open=True)
        eff = sc.get("effects", [])
        names = list(EFFECTS.names())
        if not isinstance(eff, list):
            fail("scene.effects", eff, f"expected a list out of {names}", InputTypeError)
        for e in eff:
            if not isinstance(e, str) or e not in EFFECTS:
                fail("scene.effects", e, f"expected effects out of {names}")
        self.effects = frozenset(eff) | {"elasticity"}

    def _read_geometry(self, g: dict) -> None:
        every = {"shape"}.union(*(cls.keys() for _, cls in SHAPES.items()))
        check_keys(g, "geometry", every, ("shape",))
        shape = SHAPES.get(g["shape"], "geometry.shape") if isinstance(g["shape"], str) else \
            string("geometry.shape", g["shape"], SHAPES.names())
        self.geometry = shape.read_scene(g, self.dim)

    def _read_discretization(self, disc: dict) -> None:
        check_keys(disc, "discretization", set(Options().to_dict()) | set(DISCRETIZATION_EXTRA))
        self.stabilization_stress = string("discretization.stabilization_stress",
                                           disc.pop("stabilization_stress", DEFAULT_STAB_READING), STAB_READINGS)
        modulus = disc.pop("stabilization_modulus", None)
        if modulus is not None:
            modulus = string("discretization.stabilization_modulus", modulus, STAB_MODULI)
        self.stabilization_modulus = resolve_stabilization(self.stabilization_stress, modulus, "discretization.")
        reset = disc.pop("reset", None)
        if reset is not None and not isinstance(reset, dict):
            fail("discretization.reset", reset, "expected a table of " + str(list(ResetTrigger.KEYS)), InputTypeError)
        try:
            self.reset = ResetTrigger.from_dict(reset)
            self.options = Options.from_dict(disc)
        except TypeError as exc:
            raise InputTypeError(f"[discretization]: {exc}") from None
        except InputError as exc:
            raise type(exc)(f"[discretization]: {exc}") from None

    def _read_material(self, m: dict) -> None:
        every = {"model", "density"}.union(*({k.name for k in cls.SCENE_KEYS} for _, cls in MATERIALS.items()))
        check_keys(m, "material", every, ("model", "density"))
        cls = MATERIALS.get(m["model"], "material.model") if isinstance(m["model"], str) else \
            string("material.model", m["model"], MATERIALS.names())
        model = cls.name
        own = {k.name for k in cls.SCENE_KEYS}
        unknown = sorted(set(m) - own - {"model", "density"})
        if unknown:
            raise InputError(f"[material]: model = {model!r} does not take {unknown}; it takes {sorted(own)}")
        check_keys(m, "material", own | {"model", "density"}, [k.name for k in cls.SCENE_KEYS if k.required])
        self.density = DENSITY.read(m["density"], "material.density")
        params = {k.name: k.read(m[k.name], f"material.{k.name}", self.dim) for k in cls.SCENE_KEYS if k.name in m}
        try:
            mat = cls.from_scene(params, self.dim, self.density)
        except InputError as exc:
            raise type(exc)(f"[material]: {exc}") from None
        self.material, self.model = mat, model
        for effect, reason, hint in mat.scene_requirements():
            if effect not in self.effects:
                raise InputError(f"{reason} but scene.effects does not name '{effect}'{hint}")
        self.material_effects = material_effects(self.effects)
        try:
            mat.check_effects(self.material_effects)
        except InputError as exc:
            raise InputError(f"scene.effects = {sorted(self.effects)}: {exc}") from None

    def _read_initial(self, ini: dict) -> None:
        check_keys(ini, "initial", {k.name for k in INITIAL_KEYS})
        dim = self.dim
        self.velocity = vector("initial.velocity", ini["velocity"], dim) if "velocity" in ini else np.zeros(dim)
        self.angular_velocity = None
        if "angular_velocity" in ini:
            w = ini["angular_velocity"]
            self.angular_velocity = (np.array([0.0, 0.0, real("initial.angular_velocity", w)]) if dim == 2
                                     else vector("initial.angular_velocity", w, 3))
        self.center = vector("initial.center", ini["center"], dim) if "center" in ini else None
        self.temperature = None
        if "temperature" in ini:
            if "thermal_softening" not in self.effects:
                raise InputError("initial.temperature is given but scene.effects does not name 'thermal_softening'")
            self.temperature = real("initial.temperature", ini["temperature"], 0.0)

    def _read_boundary(self, bnd) -> None:
        self.boundary = read_boundary(bnd, self.dim, self.effects)

    def _read_effects(self, d: dict) -> None:
        """The effects' tables (body force, any registered effect), read by their owners; the
        hook effects are built anew by every :meth:`build` from the checked parameters."""
        objs = read_effects(d, sorted(self.effects - {"elasticity"}), self.dim)
        for e in objs:
            e.check_scene(self)
        self.effect_specs = [(type(e), dict(e.params)) for e in hook_effects(objs)]
        bf = next((p for c, p in self.effect_specs if issubclass(c, BodyForce)), None)
        self.acceleration = None if not bf else bf["acceleration"]

    def _read_output(self, out: dict) -> None:
        check_keys(out, "output", {k.name for k in OUTPUT_KEYS})
        self.out_dir = string("output.dir", out["dir"]) if "dir" in out else None
        if self.out_dir is not None and (not self.out_dir.strip() or "\x00" in self.out_dir):
            fail("output.dir", self.out_dir, "expected a directory path (leave the key out to write nothing)")
        self.output_every = real("output.every", out["every"], 0.0, lo_open=True) if "every" in out else None
        allowed = output_fields(self.effects)
        fields = out.get("fields", list(allowed))
        if not isinstance(fields, list):
            fail("output.fields", fields, f"expected a list out of {list(allowed)}", InputTypeError)
        for f in fields:
            if not isinstance(f, str) or f not in allowed:
                fail("output.fields", f, f"expected fields out of {list(allowed)}")
        self.fields = fields
        self.checkpoint_every = integer("output.checkpoint_every", out.get("checkpoint_every", 0), 0)

    def _read_control(self, ctl: dict) -> None:
        check_keys(ctl, "control", {k.name for k in CONTROL_KEYS})
        for k in CONTROL_KEYS:
            setattr(self, k.name, k.read(ctl[k.name], f"control.{k.name}") if k.name in ctl else k.default)

    # -- build and run ---------------------------------------------------------------------------
    def effect_objects(self) -> list:
        """New instances of the hook effects the scene names, in registry order."""
        return [cls(dict(params), self.dim) for cls, params in self.effect_specs]

    def build(self, out_dir: str | None = None, estimate: dict | None = None) -> Job:
        """Particles, body, conditions, effects and the :class:`spg.explicit.job.Job` (no steps
        yet), after :meth:`check` without the step count (skipped when its ``estimate`` is passed
        in: :meth:`run` and ``spg run`` check the step count first)."""
        if estimate is None:
            self.check(out_dir, steps=False)
        out_dir = out_dir if out_dir is not None else self.out_dir
        if out_dir:
            _prepare_dir(out_dir, "output.dir" if out_dir == self.out_dir else "--out")
        cloud = build_cloud(self.geometry, self.dim)
        effects = self.effect_objects()
        body = Body(cloud, self.material, self.density, self.options, effects=self.material_effects,
                    stabilization_stress=self.stabilization_stress, temperature=self.temperature,
                    stabilization_modulus=self.stabilization_modulus, hooks=effects)
        X = cloud.X
        v = np.tile(self.velocity, (cloud.n, 1))
        if self.angular_velocity is not None:
            c = self.center if self.center is not None else (body.mass @ X) / body.mass.sum()
            r = np.zeros((cloud.n, 3))
            r[:, : self.dim] = X - c
            v += np.cross(self.angular_velocity, r)[:, : self.dim]
        size = float(np.max(X.max(0) - X.min(0)))
        tol = 1e-8 * size
        conds = build_conditions(self.boundary, X, self.dim, tol)
        writer = SeriesWriter(out_dir, self.name, cloud.X, self.fields) if out_dir else None
        return Job(body, v, self.end_time, conds, None, reset=self.reset, output_every=self.output_every,
                   writer=writer, checkpoint_every=self.checkpoint_every, checkpoint_dir=out_dir,
                   dt_every=self.dt_every, energy_limit=self.energy_limit, energy_warning=self.energy_warning,
                   name=self.name, safety=self.safety, effects=effects,
                   threads=self.threads or None, fingerprint=self.fingerprint, progress_every=self.progress_every)

    def run(self, progress=None, resume: bool = False, out: str | None = None, max_steps: int | None = None):
        """Check (the step count against ``control.max_steps``, or ``max_steps`` when given),
        build and run; returns :class:`spg.explicit.job.RunResult`."""
        est = self.check(out, steps=True if max_steps is None else int(max_steps))
        job = self.build(out, estimate=est)
        return job.run(progress=progress, resume=resume, max_steps=max_steps)


def _physics_tables(raw: dict) -> dict:
    d = {k: v for k, v in raw.items() if k not in ("output", "control")}
    sc = dict(d.get("scene", {}))
    sc.pop("end_time", None)
    sc.pop("name", None)
    d["scene"] = sc
    return d


def _prepare_dir(path: str, key: str) -> None:
    """Create the output directory (refusing a path that is a file or cannot be created, naming
    ``key``) before anything is built."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise InputError(f"{key} = {path!r} exists and is not a directory")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{key} = {path!r} cannot be created: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK):
        raise InputError(f"{key} = {path!r} is not writable")


__all__ = ["AXES", "CORE_TABLES", "EFFECTS", "BodyForce", "Scene", "allowed_tables", "build_cloud", "disk",
           "extrude", "output_fields", "quarter_disk"]
