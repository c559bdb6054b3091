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
  ``friction`` times the normal one (Coulomb). A wall with a ``velocity`` moves rigidly
  (the plane through ``point + velocity t``): the gap is taken to the plane at the end of the
  step and the friction acts on the tangential velocity relative to the wall (a platen).
* :class:`Prescribed`: components of the velocity prescribed on a set of particles (symmetry
  planes: the normal component zero; fixed: all components zero).

Scene types (``[[boundary]] type``), registered in :data:`CONDITIONS`: "rigid_wall"
(:class:`RigidWall`), "symmetry" (:class:`SymmetryPlane`), "velocity"
(:class:`PrescribedVelocity`), "fixed" (:class:`Fixed`). Each declares the keys of its
``[[boundary]]`` table and reads, checks and builds itself (:class:`Condition`); a scene calls
:func:`read_boundary` and :func:`build_conditions`.
"""
from __future__ import annotations

import numpy as np

from ..core.errors import InputError, InputTypeError
from ..core.registry import Registry
from ..core.schema import Key, check_keys, fail, real, string, vector

#: Kinematic conditions by scene name (``[[boundary]] type``).
CONDITIONS = Registry("boundary condition", "boundary[].type")

AXES = {"x": 0, "y": 1, "z": 2}


class Condition:
    """Base class of the kinematic conditions.

    Class attributes: ``name`` (the registered scene type, set by ``CONDITIONS.register``),
    ``kind`` (how the integrator books the work of its corrections: "contact" or "external"),
    ``SCENE_KEYS`` (the keys of its ``[[boundary]]`` table besides ``type``, tuple of
    :class:`spg.core.schema.Key`).

    An instance is applied by :class:`spg.explicit.integrator.CentralDifference` through
    :meth:`apply` (see the module docstring).
    """

    name: str = ""
    kind: str = "external"
    SCENE_KEYS: tuple = ()

    # -- scene --------------------------------------------------------------------------------
    @classmethod
    def check_scene_keys(cls, table: dict, key: str) -> None:
        """Refuse unknown and missing keys of the table ``key`` (e.g. "boundary[0]")."""
        names = {"type"} | {k.name for k in cls.SCENE_KEYS}
        required = sorted(k.name for k in cls.SCENE_KEYS if k.required)
        check_keys(table, f"{key} (type = {cls.name!r})", names, tuple(required))

    @classmethod
    def read_scene(cls, table: dict, key: str, dim: int) -> dict:
        """Check the ``[[boundary]]`` table ``table`` (``key`` like "boundary[0]" names it in the
        messages) and return the spec (a dict with ``type`` and the checked values) that
        :meth:`from_scene` builds from."""
        cls.check_scene_keys(table, key)
        return {"type": cls.name}

    @classmethod
    def scene_requirements(cls, spec: dict, key: str) -> list:
        """``(effect, message)`` pairs: the scene refuses the condition with ``message`` if it
        does not name ``effect`` in ``scene.effects``."""
        return []

    @classmethod
    def check_geometry(cls, spec: dict, key: str, body) -> None:
        """Refuse a condition that does not fit the body, before the body is built (``body`` a
        :class:`spg.scene.checks.BodyView`: ``support(n)``, ``lower``, ``upper``, ``tol``); the
        default checks nothing. Called by :func:`spg.scene.checks.check_scene`."""

    @classmethod
    def from_scene(cls, spec: dict, X: np.ndarray, dim: int, tol: float):
        """The condition of ``spec`` on the particles ``X`` (N, dim) (``tol``: distance within
        which a particle lies on a selection plane); InputError if it selects no particle."""
        raise NotImplementedError

    def apply(self, integ, dt: float, stage: str) -> None:  # pragma: no cover - interface
        """Correct ``integ`` at ``stage`` ("start", "half", "full"; see the module docstring)."""
        raise NotImplementedError


@CONDITIONS.register("rigid_wall")
class RigidWall(Condition):
    """Rigid plane through ``point`` with unit ``normal`` pointing into the body; with a
    ``velocity`` (m/s, length dim) the plane moves rigidly: at time t it passes through
    ``point + velocity t`` (a platen; only the normal component moves the plane, the
    tangential one is the wall's sliding velocity that friction acts against).

    The correction at stage "half" of the step ``t -> t + dt``: a coefficient whose predicted
    position ``x = X + d^{n+1}`` lies behind the plane at ``t + dt`` (gap ``g < 0``) is put back
    on it (normal velocity change ``-g / dt``); with friction the tangential velocity relative
    to the wall, ``(u - w) - ((u - w) . n) n``, is reduced by at most ``friction`` times the normal
    change (stick when it can be removed, slip otherwise). Without ``velocity`` this is the fixed
    wall, computed exactly as before the key existed.

    Attributes after each step: ``active`` (number of coefficients in contact in the last
    step), ``impulse`` (normal impulse of the last step on the body, N s), ``force``
    (impulse / dt), ``impulse_vector`` (the whole impulse of the last step on the body, normal
    and friction, (dim,) N s), ``total_impulse`` (its sum over the run, (dim,) N s), ``time``
    (the end of the last step, s). The press force of a study is ``force`` (per step) or the
    change of ``total_impulse`` over a window divided by its length.
    """

    kind = "contact"
    SCENE_KEYS = (
        Key("point", "vector", required=True, length="dim", doc="a point of the wall plane at t = 0 (m)"),
        Key("normal", "vector", required=True, length="dim", doc="wall normal into the body (non-zero)"),
        Key("friction", "real", default=0.0, lo=0.0, doc="Coulomb friction coefficient (needs 'friction' if > 0)"),
        Key("velocity", "vector", length="dim",
            doc="constant wall velocity (m/s; default zero): the plane through point + velocity t, friction on "
                "the velocity relative to the wall"),
    )

    @classmethod
    def read_scene(cls, table, key, dim):
        cls.check_scene_keys(table, key)
        spec = {"type": cls.name, "point": vector(f"{key}.point", table["point"], dim)}
        nrm = vector(f"{key}.normal", table["normal"], dim)
        if not np.linalg.norm(nrm) > 0:
            fail(f"{key}.normal", table["normal"], "the wall normal must have non-zero length")
        spec["normal"] = nrm
        spec["friction"] = real(f"{key}.friction", table.get("friction", 0.0), 0.0)
        if "velocity" in table:
            spec["velocity"] = vector(f"{key}.velocity", table["velocity"], dim)
        return spec

    @classmethod
    def scene_requirements(cls, spec, key):
        return contact_requirements(cls.name, spec, key)

    @classmethod
    def check_geometry(cls, spec, key, body):
        """The wall may touch the body, but no part of the body lies behind it (by more than
        ``body.tol``): the body is on the side the normal points to. A moving wall is checked
        at its position at t = 0 (``point``)."""
        n = spec["normal"] / np.linalg.norm(spec["normal"])
        lo, hi = body.support(n)
        off = float(n @ spec["point"])
        lo, hi = lo - off, hi - off
        if lo >= -body.tol:
            return
        if hi <= body.tol:
            raise InputError(f"{key}.normal = {spec['normal'].tolist()}: the body lies behind the wall (on the side "
                             f"opposite the normal, up to {-lo:.4g} m): the normal must point into the body "
                             f"(flip it?) and the body must start in front of the wall")
        raise InputError(f"{key}: the wall through point = {spec['point'].tolist()} with normal = "
                         f"{spec['normal'].tolist()} cuts the body ({-lo:.4g} m of it lies behind the wall, "
                         f"{hi:.4g} m in front): a wall may touch the body but not cut it; move {key}.point")

    @classmethod
    def from_scene(cls, spec, X, dim, tol):
        return cls(spec["point"], spec["normal"], spec["friction"], velocity=spec.get("velocity"))

    def __init__(self, point, normal, friction: float = 0.0, particles=None, velocity=None):
        n = np.asarray(normal, dtype=float)
        ln = float(np.linalg.norm(n))
        if not ln > 0.0 or not np.isfinite(ln):
            raise InputError(f"rigid wall normal must have non-zero finite length, got {list(normal)}")
        self.normal = n / ln
        self.point = np.asarray(point, dtype=float)
        if self.point.shape != n.shape or not np.all(np.isfinite(self.point)):
            raise InputError(f"rigid wall point must be {n.size} finite numbers, got {list(np.ravel(point))}")
        self.friction = float(friction)
        if not (np.isfinite(self.friction) and self.friction >= 0.0):
            raise InputError(f"rigid wall friction must be a finite number >= 0, got {friction!r}")
        if velocity is None:
            self.velocity = None
        else:
            w = np.asarray(velocity, dtype=float)
            if w.shape != n.shape or not np.all(np.isfinite(w)):
                raise InputError(f"rigid wall velocity must be {n.size} finite numbers (m/s), got "
                                 f"{list(np.ravel(velocity))}")
            self.velocity = w
        self.particles = None if particles is None else np.asarray(particles, dtype=np.int64)
        self.active = 0
        self.impulse = 0.0
        self.force = 0.0
        self.impulse_vector = np.zeros(n.size)
        self.total_impulse = np.zeros(n.size)
        self.time = 0.0

    def __setstate__(self, state: dict) -> None:
        """Unpickle (checkpoint), also one written before the moving wall existed."""
        dim = np.asarray(state["normal"]).size
        state = dict(state)
        state.setdefault("velocity", None)
        state.setdefault("impulse_vector", np.zeros(dim))
        state.setdefault("total_impulse", np.zeros(dim))
        state.setdefault("time", 0.0)
        self.__dict__.update(state)

    def position(self, t: float) -> np.ndarray:
        """A point of the plane at time ``t`` (s)."""
        return self.point if self.velocity is None else self.point + self.velocity * t

    def apply(self, integ, dt, stage):
        if self.particles is None:
            self.particles = np.asarray(integ.body.cloud.boundary_particles, dtype=np.int64)
        if stage != "half":
            return
        body = integ.body
        idx = self.particles
        n = self.normal
        moving = self.velocity is not None
        self.time = integ.time + dt
        x = body.cloud.X[idx] + integ.d[idx]
        g = (x - (self.position(self.time) if moving else self.point)) @ n
        hit = g < 0.0
        self.active = int(hit.sum())
        if not self.active:
            self.impulse = 0.0
            self.force = 0.0
            self.impulse_vector = np.zeros(n.size)
            return
        j = idx[hit]
        dvn = -g[hit] / dt  # normal velocity change that closes the gap
        book_contact(self, integ, j, dvn, n, self.velocity if moving else None, dt)


class Prescribed(Condition):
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


    @classmethod
    def check_geometry(cls, spec, key, body):
        """The plane (a symmetry plane or a ``where`` selection) is a face of the body: the body
        lies on one side of it and touches it."""
        a = spec["axis"]
        name, v = (f"{key}.position", spec["position"]) if "position" in spec else (f"{key}.where.value",
                                                                                   spec["value"])
        lo, hi = float(body.lower[a]), float(body.upper[a])
        if abs(v - lo) <= body.tol or abs(v - hi) <= body.tol:
            return
        axis = "xyz"[a]
        where = "cuts through the body" if lo < v < hi else "misses the body"
        raise InputError(f"{name} = {v!r}: the plane {axis} = {v!r} {where}, which spans {axis} = {lo:.6g} .. "
                         f"{hi:.6g}; a {spec['type']} plane must be a face of the body ({axis} = {lo:.6g} or "
                         f"{hi:.6g})")

    @classmethod
    def _selected(cls, cond, spec):
        if cond.particles.size == 0:
            raise InputError(f"boundary {spec['type']!r} selects no particle (axis {'xyz'[spec['axis']]} = "
                             f"{spec.get('value', spec.get('position'))})")
        return cond

    @classmethod
    def _read_where(cls, table, key, dim, spec):
        w = table["where"]
        if not isinstance(w, dict):
            fail(f"{key}.where", w, "expected a table {axis = 'x'|'y'|'z', value = number}", InputTypeError)
        check_keys(w, f"{key}.where", {"axis", "value"}, ("axis", "value"))
        spec["axis"] = AXES[string(f"{key}.where.axis", w["axis"], tuple("xyz"[:dim]))]
        spec["value"] = real(f"{key}.where.value", w["value"])
        return spec


@CONDITIONS.register("symmetry")
class SymmetryPlane(Prescribed):
    """Symmetry plane ``X[axis] = position``: zero normal velocity, the coefficients held on the
    plane (scene type "symmetry", needs the effect "symmetry")."""

    SCENE_KEYS = (
        Key("plane", "str", required=True, choices=("x", "y", "z"), doc="axis normal to the plane"),
        Key("position", "real", default=0.0, doc="coordinate of the plane (m)"),
    )

    @classmethod
    def read_scene(cls, table, key, dim):
        cls.check_scene_keys(table, key)
        return {"type": cls.name, "axis": AXES[string(f"{key}.plane", table["plane"], tuple("xyz"[:dim]))],
                "position": real(f"{key}.position", table.get("position", 0.0))}

    @classmethod
    def scene_requirements(cls, spec, key):
        return [("symmetry", f"[{key}] type = 'symmetry' needs 'symmetry' in scene.effects")]

    @classmethod
    def from_scene(cls, spec, X, dim, tol):
        a = spec["axis"]
        return cls._selected(cls(select(X, a, spec["position"], tol), [a], np.zeros(dim), label="symmetry",
                                 position=[spec["position"]]), spec)


@CONDITIONS.register("velocity")
class PrescribedVelocity(Prescribed):
    """Velocity components prescribed on the particles of a plane ``X[axis] = value`` (scene
    type "velocity")."""

    SCENE_KEYS = (
        Key("where", "table", required=True, doc="{axis = 'x'|'y'|'z', value = number}: the selection plane"),
        Key("velocity", "vector", required=True, length="dim", doc="velocity (m/s)"),
        Key("components", "strings", choices=("x", "y", "z"), doc="the prescribed components (default all)"),
    )

    @classmethod
    def read_scene(cls, table, key, dim):
        cls.check_scene_keys(table, key)
        spec = cls._read_where(table, key, dim, {"type": cls.name})
        spec["velocity"] = vector(f"{key}.velocity", table["velocity"], dim)
        comps = table.get("components", list("xyz"[:dim]))
        if not isinstance(comps, list) or not comps:
            fail(f"{key}.components", comps, f"expected a list out of {list('xyz'[:dim])}", InputTypeError)
        spec["components"] = [AXES[string(f"{key}.components", c, tuple("xyz"[:dim]))] for c in comps]
        return spec

    @classmethod
    def from_scene(cls, spec, X, dim, tol):
        return cls._selected(cls(select(X, spec["axis"], spec["value"], tol), spec["components"],
                                 spec["velocity"]), spec)


@CONDITIONS.register("fixed")
class Fixed(Prescribed):
    """All velocity components zero on the particles of a plane ``X[axis] = value`` (scene type
    "fixed")."""

    SCENE_KEYS = (
        Key("where", "table", required=True, doc="{axis = 'x'|'y'|'z', value = number}: the selection plane"),
    )

    @classmethod
    def read_scene(cls, table, key, dim):
        cls.check_scene_keys(table, key)
        return cls._read_where(table, key, dim, {"type": cls.name})

    @classmethod
    def from_scene(cls, spec, X, dim, tol):
        return cls._selected(cls(select(X, spec["axis"], spec["value"], tol), list(range(dim)), np.zeros(dim),
                                 label="fixed"), spec)


def contact_velocity(v_old: np.ndarray, dvn: np.ndarray, n: np.ndarray, w, friction: float) -> np.ndarray:
    """The velocities (A, dim) of the coefficients in contact after the correction: the normal
    change ``dvn`` (A,) along ``n`` (one normal (dim,), or one per coefficient (A, dim)), and with
    ``friction`` > 0 the tangential velocity relative to the obstacle's velocity ``w`` ((dim,) or
    None: at rest) reduced by at most ``friction * dvn`` (Coulomb: stick or slip)."""
    v_new = v_old + dvn[:, None] * n
    if friction > 0.0:
        rel = v_new - w if w is not None else v_new
        vn = rel @ n if n.ndim == 1 else np.sum(rel * n, axis=1)
        vt = rel - vn[:, None] * n
        st = np.linalg.norm(vt, axis=1)
        red = np.minimum(st, friction * dvn)
        scale = np.where(st > 0.0, red / np.where(st > 0.0, st, 1.0), 0.0)
        v_new = v_new - scale[:, None] * vt
    return v_new


def book_contact(cond, integ, j: np.ndarray, dvn: np.ndarray, n: np.ndarray, w, dt: float) -> None:
    """Apply :func:`contact_velocity` to the coefficients ``j`` of ``integ`` (the mid-step
    velocity and the displacement) and record on the contact condition ``cond`` its ``impulse``,
    ``force``, ``impulse_vector`` and ``total_impulse`` of the step."""
    m = integ.body.mass[j]
    v_old = integ.u[j].copy()
    v_new = contact_velocity(v_old, dvn, n, w, cond.friction)
    integ.u[j] = v_new
    integ.d[j] += dt * (v_new - v_old)
    cond.impulse = float(np.sum(m * dvn))
    cond.force = cond.impulse / dt
    cond.impulse_vector = m @ (v_new - v_old)
    cond.total_impulse = cond.total_impulse + cond.impulse_vector


def contact_requirements(name: str, spec: dict, key: str) -> list:
    """The effects a contact condition of scene type ``name`` needs: ``contact``, and ``friction``
    when its ``friction`` is positive (``(effect, reason)`` pairs, as ``scene_requirements``)."""
    out = [("contact", f"[{key}] type = '{name}' needs 'contact' in scene.effects")]
    fr = spec["friction"]
    if fr > 0:
        out.append(("friction", f"{key}.friction = {fr!r} > 0 needs 'friction' in scene.effects"))
    return out


def select(X: np.ndarray, axis: int, value: float, tol: float) -> np.ndarray:
    """Particles with ``|X[:, axis] - value| <= tol``."""
    return np.flatnonzero(np.abs(X[:, axis] - value) <= tol)


# -- scene helpers -----------------------------------------------------------------------------
def read_boundary(entries, dim: int, effects) -> list:
    """Read a scene's ``[[boundary]]`` array (a list of tables, or one table) into specs.

    Each entry: a table with ``type`` out of :data:`CONDITIONS`, read by the type's
    :meth:`Condition.read_scene`; then the effects it needs (:meth:`Condition.scene_requirements`)
    must be in ``effects`` (the names of ``scene.effects``). Returns the specs (dicts with
    ``type``) in order; :func:`build_conditions` builds them.
    """
    if isinstance(entries, dict):
        entries = [entries]
    if not isinstance(entries, list):
        fail("boundary", entries, "expected an array of tables [[boundary]]", InputTypeError)
    specs = []
    for i, b in enumerate(entries):
        key = f"boundary[{i}]"
        if not isinstance(b, dict):
            fail(key, b, "expected a table", InputTypeError)
        if "type" not in b:
            raise InputError(f"[{key}]: missing key 'type' (one of {list(CONDITIONS.names())})")
        cls = CONDITIONS.get(b["type"], f"{key}.type")
        spec = cls.read_scene(b, key, dim)
        for effect, message in cls.scene_requirements(spec, key):
            if effect not in effects:
                raise InputError(message)
        specs.append(spec)
    return specs


def build_conditions(specs, X: np.ndarray, dim: int, tol: float) -> list:
    """The conditions of the specs of :func:`read_boundary` on the particles ``X`` (N, dim);
    ``tol``: the selection distance (the scenes use 1e-8 of the body's largest extent)."""
    return [CONDITIONS.get(s["type"]).from_scene(s, X, dim, tol) for s in specs]


__all__ = ["AXES", "CONDITIONS", "Condition", "book_contact", "contact_requirements", "contact_velocity", "Fixed", "Prescribed", "PrescribedVelocity", "RigidWall",
           "SymmetryPlane", "build_conditions", "read_boundary", "select"]
