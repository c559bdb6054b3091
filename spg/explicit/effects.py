"""Effects: the physics a scene names in ``scene.effects``, each one class with optional hooks.

An effect is registered in :data:`EFFECTS` under the name a scene uses and declares what it
owns; the engine calls its hooks at fixed places of a run. A new effect is one module outside
:mod:`spg` that subclasses :class:`Effect` and registers itself; no edit of :mod:`spg` is needed::

    from spg.core.schema import Key
    from spg.explicit.effects import EFFECTS, Effect

    @EFFECTS.register("damping")
    class Damping(Effect):
        TABLE = "damping"
        SCENE_KEYS = (Key("alpha", "real", required=True, lo=0.0, doc="mass damping rate (1/s)"),)

        def force(self, integ, t):
            u = integ.v if integ.u is None else integ.u
            return -self.params["alpha"] * integ.body.mass[:, None] * u

Kinds (:attr:`Effect.kind`):

* ``"material"``: supplied by the material (``elasticity``, ``plasticity``, ``rate_dependence``,
  ``thermal_softening``): the material's update reads them (:class:`spg.explicit.body.Body`
  ``effects``); no hooks;
* ``"condition"``: gates kinematic conditions (``contact``, ``friction``, ``symmetry``): a
  ``[[boundary]]`` entry that needs one is refused unless the scene names it
  (:meth:`spg.explicit.conditions.Condition.scene_requirements`); no hooks;
* ``"hook"``: acts through its hooks (``body_force``).

Hooks (all optional; the base class's are no-ops) and where they are called:

* :meth:`Effect.build` — :meth:`spg.explicit.job.Job.start` (and on resume
  :meth:`spg.explicit.job.Job.load_checkpoint`), once;
* :meth:`Effect.force` — :meth:`spg.explicit.integrator.CentralDifference._external`, where the
  external force is evaluated (at t = 0 and after every predictor);
* :meth:`Effect.step` — :meth:`spg.explicit.job.Job.run` after every accepted step;
* :meth:`Effect.fields` — :meth:`spg.explicit.job.Job.fields` (output frames) and
  :meth:`spg.explicit.job.Job.final`;
* :meth:`Effect.reset` — end of :meth:`spg.explicit.body.Body.reset`;
* :meth:`Effect.reference_cells` — start of :meth:`spg.explicit.body.Body.reset`, before the new
  reference is built (which source-mesh cells it keeps);
* :meth:`Effect.approximation` — :meth:`spg.integration.discretization.Discretization.neighbors`
  after the visibility filter (as one of its ``pair_filters``);
* :meth:`Effect.state` / :meth:`Effect.load_state` — :meth:`spg.explicit.job.Job.save_checkpoint`
  / :meth:`spg.explicit.job.Job.load_checkpoint`.

Which object gets which hooks: :class:`spg.explicit.body.Body` ``hooks=`` (approximation,
reference_cells and reset; needed when the body is built) and :class:`spg.explicit.job.Job` ``effects=`` (build,
force, step, fields, state); a job adds its effects to its body's hooks and takes the body's
hooks as effects too, so an effect passed to either gets all its hooks called.

Scene helpers: :func:`read_effects` (the effects a scene names, with their tables read),
:func:`material_effects`, :func:`effect_fields`.
"""
from __future__ import annotations

import numpy as np

from ..core import schema
from ..core.errors import InputError
from ..core.registry import Registry
from ..core.schema import Key

#: Effects by scene name (``scene.effects``), built-ins first in this order: "elasticity",
#: "plasticity", "rate_dependence", "thermal_softening", "contact", "friction", "symmetry",
#: "body_force".
EFFECTS = Registry("effect", "scene.effects")

KINDS = ("material", "condition", "hook")
HOOKS = ("build", "force", "step", "fields", "reset", "reference_cells", "approximation", "state", "load_state")


class Effect:
    """Base class of the effects (see the module docstring).

    Parameters
    ----------
    params : dict of the checked values of the effect's scene table (:meth:`read_scene`);
        empty for effects without a table.
    dim : spatial dimension of the scene (2: plane strain, 3).

    Class attributes
    ----------------
    name : the registered name (set by ``EFFECTS.register``).
    kind : "material", "condition" or "hook" (see the module docstring).
    TABLE : the scene table the effect owns (e.g. "body_force"), or None.
    SCENE_KEYS : tuple of :class:`spg.core.schema.Key`, the keys of ``TABLE``.
    FIELDS : names of the particle fields :meth:`fields` adds to the output.
    requires : names of the effects this one needs in ``scene.effects``.
    implied : True for an effect every scene has (``elasticity``), not passed to the material.
    """

    name: str = ""
    kind: str = "hook"
    TABLE: str | None = None
    SCENE_KEYS: tuple = ()
    FIELDS: tuple = ()
    requires: tuple = ()
    implied: bool = False

    def __init__(self, params: dict | None = None, dim: int | None = None):
        self.params = {} if params is None else dict(params)
        self.dim = dim

    # -- scene --------------------------------------------------------------------------------
    @classmethod
    def read_scene(cls, table: dict, where: str, dim: int) -> dict:
        """Check the effect's table ``table`` (called ``[where]`` in messages, normally
        :attr:`TABLE`) against :attr:`SCENE_KEYS` and return the checked values
        (:func:`spg.core.schema.read`). Unknown keys, missing required keys and values out of
        range are refused with an :class:`spg.InputError` naming ``where.key``."""
        return schema.read(table, cls.SCENE_KEYS, where, dim)

    def check_scene(self, scene) -> None:
        """Cross-table checks of a scene that names the effect, before any work (called by
        :class:`spg.Scene` after all tables are read: ``scene.effects``, ``scene.options``,
        ``scene.material``, ...); raise :class:`spg.InputError` naming the key. No-op here."""

    # -- hooks --------------------------------------------------------------------------------
    def build(self, job) -> None:
        """Once per run, after the body (``job.body``) and the integrator's state
        (``job.integ``: coefficients ``d`` (N, dim) = 0 and velocities ``v`` (N, dim)) exist and
        before the first force evaluation (the forces at t = 0, ``job.dt`` and the energy book
        do not exist yet) and the first step. On resume it is called on the restored job
        (body and integrator from the checkpoint), followed by :meth:`load_state`."""

    def force(self, integ, t: float):
        """Extra external force on the coefficients at time ``t`` (s): an (N, dim) array
        (force units, e.g. N; N = ``integ.body.n_particles``) or None (nothing).

        Called wherever the external force is evaluated
        (:meth:`spg.explicit.integrator.CentralDifference._external`): at t = 0 (``integ.u`` is
        None then, the velocity is ``integ.v``) and in every step at ``t = t_{n+1}`` after the
        predictor ``d^{n+1} = d^n + dt u^{n+1/2}`` and the kinematic conditions, before the
        internal force (``integ.d`` is ``d^{n+1}``, ``integ.u`` the mid-step velocity
        ``u^{n+1/2}``, ``integ.time`` still ``t_n``). The result is added to the external force of
        the central difference (after the ``external`` callable and the other effects', in their
        order), so its work is booked as external work by the trapezoidal rule
        ``1/2 (f^n + f^{n+1}) . (d^{n+1} - d^n)``."""
        return None

    def step(self, job) -> None:
        """After every accepted step (the energy book updated and the stop checks passed), before
        the reset check, the output and the checkpoint of that step."""

    def fields(self, job) -> dict:
        """Particle fields of the current state for the output: a dict name -> (N, ...) array,
        the names out of :attr:`FIELDS`. Written to the output frames (VTU) when the writer writes
        them and returned in :meth:`spg.explicit.job.Job.fields` and ``RunResult.final``."""
        return {}

    def reset(self, body, remap) -> None:
        """At the end of a reference reset (:meth:`spg.explicit.body.Body.reset`), after the
        body's new reference, material history and ``F_acc`` are in place and before the
        integrator sets its coefficients to zero. ``remap`` is a
        :class:`spg.explicit.body.PointRemap`: ``perm`` (P,) the point map new -> old (the
        identity where the points kept their order), ``old_points`` / ``new_points``
        (:class:`spg.IntegrationPoints`), ``old_cloud`` / ``new_cloud`` (the particles before and
        after; the particle order is kept)."""

    def reference_cells(self, body):
        """Which source-mesh cells the next reference keeps: an (E,) bool array over
        ``body.cloud.cells`` (True: kept), or None (all of them). Called at the start of
        :meth:`spg.explicit.body.Body.reset`, before the new reference is built at the moved
        particles; the body keeps the cells that every hook keeps. A cell left out stays out
        at every later reset (it is no longer in ``body.cloud.cells``); its material is carried
        by its vertices (:mod:`spg.geometry.cut`). While no hook leaves a cell out, the reset
        is the plain rebuild on the whole mesh (bit for bit)."""
        return None

    def approximation(self, disc, points, neighbors, owners=None):
        """Pair filter of the approximation: return ``neighbors``
        (:class:`spg.approximation.neighbors.Neighbors` of the evaluation points ``points`` (P, d)
        among the particles ``disc.cloud.X``) with pairs dropped (a dropped pair's kernel weight
        is zero: the shape function of that particle vanishes at that point and the others
        still form a partition of unity). ``owners`` (P,) int or None: the particle each point
        belongs to where the caller knows it (an override may leave the keyword out and is then
        called without it). Called by
        :meth:`spg.integration.discretization.Discretization.neighbors` after the visibility
        filter, so every shape-function evaluation of the body sees it, also the rebuild of a
        reference reset. An effect that changes its pair set during a run calls
        :meth:`spg.explicit.body.Body.rebuild_approximation`. Must not add pairs."""
        return neighbors

    def state(self) -> dict:
        """The effect's evolving state for a checkpoint (picklable values)."""
        return {}

    def load_state(self, state: dict) -> None:
        """Restore :meth:`state` on resume (after :meth:`build`)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


def hook(obj, name: str):
    """The bound hook ``name`` of ``obj``, or None where it is the base class's no-op (or absent)."""
    fn = getattr(obj, name, None)
    if fn is None:
        return None
    base = getattr(Effect, name, None)
    if base is not None and getattr(type(obj), name, None) is base:
        return None
    return fn


def effect_name(obj) -> str:
    return getattr(obj, "name", "") or type(obj).__name__


# -- built-in effects --------------------------------------------------------------------------
@EFFECTS.register("elasticity")
class Elasticity(Effect):
    """Elastic response of the material (every scene has it)."""

    kind = "material"
    implied = True


@EFFECTS.register("plasticity")
class Plasticity(Effect):
    """Plastic flow of the material (its return map and plastic state)."""

    kind = "material"


@EFFECTS.register("rate_dependence")
class RateDependence(Effect):
    """Strain-rate dependence of the flow stress (Johnson-Cook C term)."""

    kind = "material"


@EFFECTS.register("thermal_softening")
class ThermalSoftening(Effect):
    """Adiabatic heating and thermal softening (material temperature state)."""

    kind = "material"


@EFFECTS.register("contact")
class Contact(Effect):
    """Rigid-wall contact (``[[boundary]] type = "rigid_wall"``)."""

    kind = "condition"


@EFFECTS.register("friction")
class Friction(Effect):
    """Coulomb friction on rigid walls (``friction > 0``)."""

    kind = "condition"


@EFFECTS.register("symmetry")
class Symmetry(Effect):
    """Symmetry planes (``[[boundary]] type = "symmetry"``)."""

    kind = "condition"


@EFFECTS.register("body_force")
class BodyForce(Effect):
    """Constant body force ``m_J g`` on the coefficients (lumped, as the mass).

    Scene table ``[body_force]``: ``acceleration`` (vector of length dim, m/s^2, required when
    the table is given). Named without its table it is refused: an effect that would do nothing.
    """

    kind = "hook"
    TABLE = "body_force"
    SCENE_KEYS = (Key("acceleration", "vector", required=True, length="dim", doc="gravity-like acceleration (m/s^2)"),)

    def __init__(self, params: dict | None = None, dim: int | None = None):
        super().__init__(params, dim)
        g = self.params.get("acceleration")
        self.g = None if g is None else np.asarray(g, dtype=float)
        self.mass = None

    @classmethod
    def read_scene(cls, table: dict, where: str, dim: int) -> dict:
        if not table:
            raise InputError(f"scene.effects names 'body_force' but the table [{where}] is missing or empty: give "
                             f"[{where}] acceleration = [...] (m/s^2), or remove 'body_force' from scene.effects")
        return super().read_scene(table, where, dim)

    def build(self, job) -> None:
        self.mass = job.body.mass

    def force(self, integ, t):
        if self.g is None:
            return None
        if self.mass is None:
            self.mass = integ.body.mass
        return self.mass[:, None] * self.g[None, :]


# -- scene helpers -----------------------------------------------------------------------------
def read_effects(data: dict, names, dim: int) -> list:
    """The effects a scene names, built from their tables.

    ``data``: the scene dict; ``names``: the names of ``scene.effects`` (each checked against
    :data:`EFFECTS`, message ``scene.effects = ... is not allowed: expected one of [...]``);
    ``dim``: the scene's dimension. Refuses a table owned by an effect the scene does not name
    (``[body_force] is given but scene.effects does not name 'body_force'``) and an effect
    whose :attr:`Effect.requires` are not named. Returns the effect objects in registry order
    (built-ins first), one per named effect (``"elasticity"`` always).
    """
    named = set(names) | {n for n, c in EFFECTS.items() if c.implied}
    for n in names:
        EFFECTS.get(n)
    for n, cls in EFFECTS.items():
        if cls.TABLE is None or n in named:
            continue
        table = schema.table(data, cls.TABLE)
        if table:  # its keys first, then the effect it needs (as the scenes always did)
            schema.check_keys(table, cls.TABLE, schema.key_names(cls.SCENE_KEYS),
                              [k.name for k in cls.SCENE_KEYS if k.required])
            raise InputError(f"[{cls.TABLE}] is given but scene.effects does not name '{n}'")
    out = []
    for n, cls in EFFECTS.items():
        if n not in named:
            continue
        for r in cls.requires:
            if r not in named:
                raise InputError(f"scene.effects names {n!r}, which needs {r!r} in scene.effects")
        table = schema.table(data, cls.TABLE) if cls.TABLE is not None else {}
        out.append(cls(cls.read_scene(table, cls.TABLE, dim) if cls.TABLE is not None else {}, dim))
    return out


def material_effects(names) -> frozenset:
    """The names out of ``names`` that the material must supply (kind "material", not implied):
    the ``effects`` of :class:`spg.explicit.body.Body`."""
    return frozenset(n for n in names if n in EFFECTS and EFFECTS.get(n).kind == "material"
                     and not EFFECTS.get(n).implied)


def hook_effects(effects) -> list:
    """The effect objects of kind "hook" (those a :class:`spg.explicit.job.Job` takes)."""
    return [e for e in effects if getattr(e, "kind", "hook") == "hook"]


def effect_fields(names) -> tuple:
    """Output field names the named effects can add (their :attr:`Effect.FIELDS`, registry order)."""
    out = []
    for n, cls in EFFECTS.items():
        if n in names:
            out += [f for f in cls.FIELDS if f not in out]
    return tuple(out)


__all__ = ["BodyForce", "EFFECTS", "Effect", "HOOKS", "KINDS", "effect_fields", "hook", "hook_effects",
           "material_effects", "read_effects"]
