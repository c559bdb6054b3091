"""Boundary conditions and loads: Dirichlet data on particle coefficients, facet tractions.

With the convex (GMF) approximation the weak Kronecker property holds on boundary faces,
so prescribing the coefficients of the boundary particles prescribes the displacement on
the face (exactly for data that is linear along the face). Where that is not exact (concave
faces; the reproducing kernel, which interpolates nowhere) :mod:`spg.statics.nitsche` imposes the data
weakly (``Options.essential = "auto"``).
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..core import validate as _val
from ..core.errors import InputError, InputTypeError
from ..geometry.particles import ParticleCloud
from ..integration.rules import facet_rule

_AXES = {"x": 0, "y": 1, "z": 2}


def _check_where(owner: str, where) -> None:
    if callable(where):
        return
    if isinstance(where, np.ndarray) and where.dtype == bool and where.ndim == 1:
        return
    if isinstance(where, (list, tuple)) and len(where) and all(isinstance(v, (bool, np.bool_)) for v in where):
        return
    raise InputTypeError(f"{owner}.where must be a callable where(X) -> bool array, or a boolean mask (one entry "
                         f"per {'particle' if owner == 'Dirichlet' else 'boundary facet'}); got "
                         f"{_val.show(where)} ({type(where).__name__})")


def _canonical_components(components):
    """None, an int, an axis name ('x', 'y', 'z'), or a sequence of those -> tuple of ints."""
    if components is None:
        return None
    name = "Dirichlet.components"
    if isinstance(components, str):
        items = [components] if components in _AXES else list(components)
        if not all(c in _AXES for c in items):
            raise InputError(f"{name} must be component indices (0, 1, 2) or axis names 'x', 'y', 'z', got "
                             f"{components!r}")
        return tuple(sorted({_AXES[c] for c in items}))
    if isinstance(components, (bool, np.bool_)):
        raise InputTypeError(f"{name} must be component indices (e.g. [0] or [0, 1]) or axis names, got the "
                             f"boolean {components!r}")
    if isinstance(components, (int, np.integer)):
        items = [components]
    else:
        try:
            items = list(components)
        except TypeError:
            raise InputTypeError(f"{name} must be an int, an axis name or a sequence of them, got "
                                 f"{_val.show(components)} ({type(components).__name__})") from None
    if not items:
        raise InputError(f"{name} is empty: give at least one component (or None for all)")
    out = []
    for j, c in enumerate(items):
        if isinstance(c, str) and c in _AXES:
            out.append(_AXES[c])
        elif isinstance(c, (bool, np.bool_)):
            raise InputTypeError(f"{name}[{j}] must be a component index (0, 1, 2) or an axis name, got the "
                                 f"boolean {c!r} (a mask such as [True, False] is not accepted: list the "
                                 "indices, e.g. [0])")
        elif isinstance(c, (int, np.integer)):
            out.append(int(c))
        else:
            raise InputTypeError(f"{name}[{j}] must be a component index (an int 0, 1, 2) or an axis name "
                                 f"('x', 'y', 'z'), got {c!r} ({type(c).__name__})")
    bad = [c for c in out if c < 0 or c > 2]
    if bad:
        raise InputError(f"{name} must be in 0..2 (x, y, z), got {bad[0]}")
    return tuple(sorted(set(out)))


def _check_value(owner: str, value) -> None:
    if callable(value):
        return
    try:
        a = _val.finite_array(f"{owner}.value", value)
    except (InputError, InputTypeError) as exc:
        raise type(exc)(f"{exc} (a constant or a callable is allowed)") from None
    if a.ndim > 1:
        raise InputError(f"{owner}.value must be a scalar, a (d,) vector or a callable, got an array of shape "
                         f"{a.shape}")


def _arity(func, owner: str) -> int:
    """How many positional arguments (1 or 2) a value callable takes (2 if unknown)."""
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return 2
    for n in (2, 1):
        try:
            sig.bind(*range(n))
            return n
        except TypeError:
            continue
    raise InputTypeError(f"{owner}.value must be a callable value(x, n) (or value(x)), but {func!r} accepts "
                         f"neither one nor two positional arguments: {sig}")


@dataclass(frozen=True)
class Dirichlet:
    """Prescribed displacement on boundary particles.

    Parameters
    ----------
    where : callable ``where(X) -> bool (N,)`` over the particle reference coordinates (N, d),
        or a boolean mask (N,) over the particles.
    value : a constant (scalar or (d,)) or a callable ``value(X) -> (n, d)`` of the selected
        particles' coordinates.
    components : the constrained components (default all): an index (0, 1, 2), an axis name
        ('x', 'y', 'z'), or a sequence of those (e.g. ``[0]``, ``"xy"``). Booleans and
        non-integral numbers are refused.
    """

    where: Callable[[np.ndarray], np.ndarray]
    value: object = 0.0
    components: Sequence[int] | None = None

    def __post_init__(self):
        _check_where("Dirichlet", self.where)
        _check_value("Dirichlet", self.value)
        object.__setattr__(self, "components", _canonical_components(self.components))


@dataclass(frozen=True)
class Traction:
    """Surface traction on boundary facets.

    Parameters
    ----------
    where : callable ``where(x) -> bool (F,)`` over the facet centroids (F, d), or a boolean
        mask (F,) over the boundary facets.
    value : a constant vector (d,), or a callable ``value(x, n) -> (q, d)`` of Gauss points
        (q, d) and outward unit normals (q, d), or ``value(x) -> (q, d)`` (force per unit
        area, or per unit length in 2D). A scalar is refused (it would be ambiguous); for a
        normal pressure use :meth:`Traction.pressure`.
    """

    where: Callable[[np.ndarray], np.ndarray]
    value: object

    def __post_init__(self):
        _check_where("Traction", self.where)
        if callable(self.value):
            _arity(self.value, "Traction")
            return
        _check_value("Traction", self.value)
        if np.ndim(self.value) == 0:
            raise InputError(f"Traction.value must be a traction vector (one entry per axis) or a callable "
                             f"value(x, n), got the scalar {self.value!r}; for a pressure p normal to the surface "
                             "use spg.Traction.pressure(where, p) (traction -p n)")

    @classmethod
    def pressure(cls, where, p) -> "Traction":
        """A normal pressure: traction ``-p n`` (``p > 0`` pushes into the body).

        ``p`` is a constant or a callable ``p(x) -> (q,)`` of the Gauss points.
        """
        if callable(p):
            def value(x, n):
                pv = np.asarray(p(x), dtype=float)
                if pv.shape != (x.shape[0],):
                    raise InputError(f"pressure p(x) must return shape ({x.shape[0]},), got {pv.shape}")
                return -pv[:, None] * n
        else:
            pc = _val.real_float("pressure p", p)

            def value(x, n):
                return -pc * n
        return cls(where, value)


def as_conditions(conditions, cls, name: str) -> list:
    """A list of ``cls`` conditions from a list, a tuple, a single condition or None.

    Raises InputTypeError naming ``name[i]`` for an entry of another type.
    """
    if conditions is None:
        return []
    if isinstance(conditions, (Dirichlet, Traction)):
        conditions = [conditions]
    if isinstance(conditions, (str, bytes, dict)) or callable(conditions) or not hasattr(conditions, "__iter__"):
        raise InputTypeError(f"{name} must be a spg.{cls.__name__} or a list of them, got "
                             f"{_val.show(conditions)} ({type(conditions).__name__})")
    out = list(conditions)
    for i, bc in enumerate(out):
        if not isinstance(bc, cls):
            raise InputTypeError(f"{name}[{i}] must be a spg.{cls.__name__}, got {type(bc).__name__}")
    return out


def body_force_values(body_force, x: np.ndarray) -> np.ndarray:
    """Body force (P, d) at points x (P, d) from a constant (d,) vector or a callable ``b(x)``.

    For :meth:`LinearModel.body_force_vector`: a constant such as ``(0, -9.81)`` is
    broadcast; a callable must return finite values of shape (P, d) (NaN or inf are refused
    here, before they reach the solver).
    """
    P, d = x.shape
    if callable(body_force):
        b = body_force(x)
        try:
            b = _val.finite_array("body_force(x)", b)
        except InputError as exc:
            raise InputError(f"{exc}; body_force(x) must return finite values of shape ({P}, {d})") from None
        if b.shape != (P, d):
            raise InputError(f"body_force(x) must return shape ({P}, {d}), got {b.shape}")
        return b
    b = _val.finite_array("body_force", body_force)
    if b.shape != (d,):
        raise InputError(f"body_force must be a callable b(x) -> (q, {d}) or a constant vector of {d} components, "
                         f"got {_val.show(body_force)} (shape {b.shape})")
    return np.broadcast_to(b, (P, d)).copy()


def _mask(where, coords: np.ndarray, what: str) -> np.ndarray:
    if callable(where):
        mask = np.asarray(where(coords))
    else:
        mask = np.asarray(where)
    if mask.dtype != bool or mask.shape != (coords.shape[0],):
        raise InputError(f"{what} selector must return a boolean array of shape ({coords.shape[0]},), "
                         f"got dtype {mask.dtype} and shape {mask.shape}")
    return mask


def _values(value, coords: np.ndarray, d: int, *extra, what: str = "prescribed value") -> np.ndarray:
    if callable(value):
        v = value(coords, *extra)
    else:
        c = np.asarray(value, float)
        if c.ndim > 1 or (c.ndim == 1 and c.shape[0] != d):
            raise InputError(f"{what} must be a scalar or a vector of {d} components (the cloud is {d}D), got "
                             f"{_val.show(value)} (shape {c.shape})")
        v = np.broadcast_to(c, (coords.shape[0], d))
    v = np.asarray(v, dtype=float)
    if v.shape != (coords.shape[0], d):
        raise InputError(f"{what} must have shape ({coords.shape[0]}, {d}), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{what} contains non-finite numbers")
    return v


def dirichlet_table(cloud: ParticleCloud, conditions):
    """Prescribed values (N, d) (NaN where free) and the index of the condition that set each
    one (N, d) (-1 where free); later conditions win. ``conditions``: a list of
    :class:`Dirichlet`, a single one, or None."""
    d = cloud.dim
    conditions = as_conditions(conditions, Dirichlet, "dirichlet")
    boundary = np.zeros(cloud.n, dtype=bool)
    boundary[cloud.boundary_particles] = True
    values = np.full((cloud.n, d), np.nan)
    source = np.full((cloud.n, d), -1, dtype=np.int64)
    for i, bc in enumerate(conditions):
        mask = _mask(bc.where, cloud.X, f"dirichlet[{i}]")
        if not mask.any():
            raise InputError(f"dirichlet[{i}] selects no particle")
        inner = np.flatnonzero(mask & ~boundary)
        if inner.size:
            raise InputError(f"dirichlet[{i}] selects {inner.size} interior particles (first: {inner[0]} at "
                             f"{cloud.X[inner[0]]}); essential conditions go on boundary particles only")
        comps = list(range(d)) if bc.components is None else list(bc.components)
        if any(c < 0 or c >= d for c in comps):
            raise InputError(f"dirichlet[{i}].components {comps} out of range for dimension {d} (allowed: 0..{d - 1}, "
                             f"{', '.join(repr(a) for a in 'xyz'[:d])})")
        sel = np.flatnonzero(mask)
        v = _values(bc.value, cloud.X[sel], d, what=f"dirichlet[{i}].value")
        for c in comps:
            values[sel, c] = v[:, c]
            source[sel, c] = i
    return values, source


def dirichlet_dofs(cloud: ParticleCloud, conditions, approximation: str = "gmf", essential: str = "strong"):
    """Constrained DOF indices (sorted, unique) and their values (later conditions win).

    ``conditions`` is a list of :class:`Dirichlet`, a single one, or None. With
    ``essential="strong"`` (data on coefficients only) a non-interpolating approximation is
    refused; with ``"auto"`` the caller imposes the data weakly where needed
    (:mod:`spg.statics.nitsche`).
    """
    conditions = as_conditions(conditions, Dirichlet, "dirichlet")
    if conditions and approximation != "gmf" and essential == "strong":
        raise InputError(f"Dirichlet data cannot be imposed on coefficients with the {approximation!r} "
                         "approximation (it does not interpolate); use approximation='gmf', or "
                         "essential='auto' (Nitsche's method where coefficients do not interpolate)")
    values, _ = dirichlet_table(cloud, conditions)
    values = values.reshape(-1)
    dofs = np.flatnonzero(~np.isnan(values))
    return dofs, values[dofs]


def condition_values(conditions, x: np.ndarray, source: np.ndarray) -> np.ndarray:
    """Prescribed values (Q, d) at points x (Q, d), component c from condition ``source[q, c]``
    (NaN where -1). A callable value is evaluated at the points themselves."""
    conditions = as_conditions(conditions, Dirichlet, "dirichlet")
    Q, d = source.shape
    out = np.full((Q, d), np.nan)
    for i, bc in enumerate(conditions):
        rows = np.flatnonzero((source == i).any(axis=1))
        if rows.size == 0:
            continue
        v = _values(bc.value, x[rows], d, what=f"dirichlet[{i}].value (at boundary quadrature points)")
        out[rows] = np.where(source[rows] == i, v, out[rows])
    return out


def rigid_modes(X: np.ndarray):
    """Rigid-body modes evaluated at coordinates X (N, d): matrix (d N, r) and their names."""
    N, d = X.shape
    c = X - X.mean(axis=0)
    cols, names = [], []
    for k in range(d):
        m = np.zeros((N, d))
        m[:, k] = 1.0
        cols.append(m.reshape(-1))
        names.append(f"translation {'xyz'[k]}")
    pairs = [(0, 1)] if d == 2 else [(1, 2), (2, 0), (0, 1)]
    for (a, b) in pairs:
        m = np.zeros((N, d))
        m[:, a] = -c[:, b]
        m[:, b] = c[:, a]
        cols.append(m.reshape(-1))
        names.append("rotation" if d == 2 else f"rotation about {'xyz'[3 - a - b]}")
    return np.stack(cols, axis=1), names


def free_rigid_modes(X: np.ndarray, dofs: np.ndarray) -> list[str]:
    """Names of the rigid-body modes of particles X (N, d) that the constrained DOFs leave free.

    Valid for linearly reproducing approximations: a rigid motion is represented exactly by
    coefficients equal to the motion at the particles.
    """
    R, names = rigid_modes(X)
    R = R / np.linalg.norm(R, axis=0)
    Rc = R[dofs]
    if Rc.shape[0] == 0:
        return list(names)
    _, s, vt = np.linalg.svd(Rc, full_matrices=True)
    rank = int(np.sum(s > 1e-9 * s[0])) if s.size else 0
    free = []
    for v in vt[rank:]:
        big = np.flatnonzero(np.abs(v) > 0.3)
        free.append(names[big[0]] if big.size == 1 else "combination of " + ", ".join(names[j] for j in big))
    return free


def check_rigid_modes(X: np.ndarray, dofs: np.ndarray) -> None:
    """Raise InputError naming the rigid-body modes that the constrained DOFs leave free."""
    free = free_rigid_modes(X, dofs)
    if free:
        raise InputError("the system is singular: the Dirichlet data leaves rigid-body modes free ("
                         + "; ".join(free) + "); constrain more displacement components")


def traction_points(cloud: ParticleCloud, conditions, rule=None):
    """Gauss points (q, d), normals (q, d) and weighted tractions (q, d) of all traction loads.

    ``conditions`` is a list of :class:`Traction`, a single one, or None. ``rule`` is a boundary
    quadrature ``(facet (Q,), x (Q, d), n (Q, d), w (Q,))`` (default: the facets' Gauss points).
    """
    F = cloud.facets
    d = cloud.dim
    if rule is None and F.count:
        rule = facet_rule(cloud)
    conditions = as_conditions(conditions, Traction, "traction")
    pts, nrm, tw = [], [], []
    for i, tr in enumerate(conditions):
        if F.count == 0:
            raise InputError("the cloud has no boundary facets (periodic): tractions cannot be applied")
        mask = _mask(tr.where, F.centroid, f"traction[{i}]")
        if not mask.any():
            raise InputError(f"traction[{i}] selects no boundary facet")
        sel = mask[rule[0]]
        x, n, w = rule[1][sel], rule[2][sel], rule[3][sel]
        what = f"traction[{i}].value"
        if callable(tr.value):
            t = _values(tr.value, x, d, *((n,) if _arity(tr.value, "Traction") == 2 else ()), what=what)
        else:
            t = _values(tr.value, x, d, what=what)
        pts.append(x)
        nrm.append(n)
        tw.append(t * w[:, None])
    if not pts:
        return np.zeros((0, d)), np.zeros((0, d)), np.zeros((0, d))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(tw)
