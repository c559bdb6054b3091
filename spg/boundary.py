"""Boundary conditions and loads: Dirichlet data on particle coefficients, facet tractions.

With the convex (GMF) approximation the weak Kronecker property holds on boundary faces,
so prescribing the coefficients of the boundary particles prescribes the displacement on
the face (exactly for data that is linear along the face). The reproducing kernel (RK) is
not interpolating; Dirichlet data with RK is refused.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .particles import ParticleCloud


@dataclass(frozen=True)
class Dirichlet:
    """Prescribed displacement on boundary particles.

    Parameters
    ----------
    where : callable ``where(X) -> bool (N,)`` over the particle reference coordinates (N, d).
    value : a constant (scalar or (d,)) or a callable ``value(X) -> (n, d)`` of the selected
        particles' coordinates.
    components : indices of the constrained components (default all).
    """

    where: Callable[[np.ndarray], np.ndarray]
    value: object = 0.0
    components: Sequence[int] | None = None


@dataclass(frozen=True)
class Traction:
    """Surface traction on boundary facets.

    Parameters
    ----------
    where : callable ``where(x) -> bool (F,)`` over the facet centroids (F, d).
    value : a constant (d,) or a callable ``value(x, n) -> (q, d)`` of Gauss points (q, d) and
        outward unit normals (q, d) (force per unit area, or per unit length in 2D).
    """

    where: Callable[[np.ndarray], np.ndarray]
    value: object


def _mask(where, coords: np.ndarray, what: str) -> np.ndarray:
    mask = np.asarray(where(coords))
    if mask.dtype != bool or mask.shape != (coords.shape[0],):
        raise ValueError(f"{what} selector must return a boolean array of shape ({coords.shape[0]},), "
                         f"got dtype {mask.dtype} and shape {mask.shape}")
    return mask


def _values(value, coords: np.ndarray, d: int, *extra) -> np.ndarray:
    v = value(coords, *extra) if callable(value) else np.broadcast_to(np.asarray(value, float), (coords.shape[0], d))
    v = np.asarray(v, dtype=float)
    if v.shape != (coords.shape[0], d):
        raise ValueError(f"prescribed value must have shape ({coords.shape[0]}, {d}), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("prescribed value contains non-finite numbers")
    return v


def dirichlet_dofs(cloud: ParticleCloud, conditions: Sequence[Dirichlet], approximation: str):
    """Constrained DOF indices (sorted, unique) and their values (later conditions win)."""
    d = cloud.dim
    if conditions and approximation != "gmf":
        raise ValueError(f"Dirichlet data cannot be imposed on coefficients with the {approximation!r} "
                         "approximation (it does not interpolate); use approximation='gmf'")
    boundary = np.zeros(cloud.n, dtype=bool)
    boundary[cloud.boundary_particles] = True
    values = np.full(d * cloud.n, np.nan)
    for i, bc in enumerate(conditions):
        if not isinstance(bc, Dirichlet):
            raise TypeError(f"dirichlet[{i}] must be a spg.Dirichlet, got {type(bc).__name__}")
        mask = _mask(bc.where, cloud.X, f"dirichlet[{i}]")
        if not mask.any():
            raise ValueError(f"dirichlet[{i}] selects no particle")
        inner = np.flatnonzero(mask & ~boundary)
        if inner.size:
            raise ValueError(f"dirichlet[{i}] selects {inner.size} interior particles (first: {inner[0]} at "
                             f"{cloud.X[inner[0]]}); essential conditions go on boundary particles only")
        comps = list(range(d)) if bc.components is None else [int(c) for c in bc.components]
        if any(c < 0 or c >= d for c in comps):
            raise ValueError(f"dirichlet[{i}] components {comps} out of range for dimension {d}")
        sel = np.flatnonzero(mask)
        v = _values(bc.value, cloud.X[sel], d)
        for c in comps:
            values[d * sel + c] = v[:, c]
    dofs = np.flatnonzero(~np.isnan(values))
    return dofs, values[dofs]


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


def check_rigid_modes(X: np.ndarray, dofs: np.ndarray) -> None:
    """Raise ValueError naming the rigid-body modes that the constrained DOFs leave free.

    Valid for linearly reproducing approximations: a rigid motion is represented exactly by
    coefficients equal to the motion at the particles.
    """
    R, names = rigid_modes(X)
    R = R / np.linalg.norm(R, axis=0)
    Rc = R[dofs]
    if Rc.shape[0] == 0:
        free = names
    else:
        _, s, vt = np.linalg.svd(Rc, full_matrices=True)
        rank = int(np.sum(s > 1e-9 * s[0]))
        free = []
        for v in vt[rank:]:
            big = np.flatnonzero(np.abs(v) > 0.3)
            free.append(names[big[0]] if big.size == 1 else "combination of " + ", ".join(names[j] for j in big))
    if free:
        raise ValueError("the system is singular: the Dirichlet data leaves rigid-body modes free ("
                         + "; ".join(free) + "); constrain more displacement components")


def traction_points(cloud: ParticleCloud, conditions: Sequence[Traction]):
    """Gauss points (q, d), normals (q, d) and weighted tractions (q, d) of all traction loads."""
    F = cloud.facets
    d = cloud.dim
    pts, nrm, tw = [], [], []
    for i, tr in enumerate(conditions):
        if not isinstance(tr, Traction):
            raise TypeError(f"traction[{i}] must be a spg.Traction, got {type(tr).__name__}")
        if F.count == 0:
            raise ValueError("the cloud has no boundary facets (periodic): tractions cannot be applied")
        mask = _mask(tr.where, F.centroid, f"traction[{i}]")
        if not mask.any():
            raise ValueError(f"traction[{i}] selects no boundary facet")
        x = F.points[mask].reshape(-1, d)
        n = np.repeat(F.normal[mask], F.points.shape[1], axis=0)
        w = F.weights[mask].reshape(-1)
        t = _values(tr.value, x, d, n) if callable(tr.value) else _values(tr.value, x, d)
        pts.append(x)
        nrm.append(n)
        tw.append(t * w[:, None])
    if not pts:
        return np.zeros((0, d)), np.zeros((0, d)), np.zeros((0, d))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(tw)
