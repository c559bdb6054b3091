"""Kernel supports and neighbour search (layer 2 of spg).

The support of particle I along axis k is ``a_Ik = D_k * h_Ik``: the normalised dilation
``D_k`` (LS-DYNA DX/DY/DZ) times the particle's nodal spacing along that axis.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .kernels import neighbors as _nb_neighbors
from .kernels.window import BOX, SPHERE
from ..core.errors import InputError, InputTypeError

SUPPORT_SHAPES = {"box": BOX, "sphere": SPHERE}


# Cost bound on the dilation. The stencil of a particle (the particles whose supports cover
# one of its integration points) holds about prod_k (2 D_k + 1) particles, and its stiffness
# block d^2 stencil^2 COO triplets: the assembly cost grows like D^(2d). Measured on a 30 x 30
# grid (2D, 2 shared cores): D = 3: 4.5 s, D = 5: 15 s, D = 8: 46 s (D = 1.5: under 1 s).
# Refused above MAX_STENCIL_TRIPLETS per particle (isotropic 2D: D > 7.77, 3D: D > 2.34),
# warned above WARN_STENCIL_TRIPLETS (2D: D > 4.79, 3D: D > 1.60).
MAX_STENCIL_TRIPLETS = 3e5
WARN_STENCIL_TRIPLETS = 5e4


def stencil_triplets(dilation: np.ndarray) -> float:
    """Estimated stiffness triplets per particle, ``(d prod_k (2 D_k + 1))^2``."""
    dil = np.asarray(dilation, dtype=float)
    return float((dil.size * np.prod(2.0 * dil + 1.0)) ** 2)


def max_dilation(dim: int, limit: float = MAX_STENCIL_TRIPLETS) -> float:
    """Largest isotropic dilation whose :func:`stencil_triplets` stays within ``limit``."""
    return float(((np.sqrt(limit) / dim) ** (1.0 / dim) - 1.0) / 2.0)


def dilation_vector(dilation, dim: int, warn: bool = True) -> np.ndarray:
    """Normalised dilation as a (dim,) array; a scalar applies to every axis.

    Raises ``InputError`` (a ``ValueError``) for a dilation below 1.0 (too small a support
    for a linear approximation), for one whose estimated assembly cost exceeds
    :data:`MAX_STENCIL_TRIPLETS` per particle (isotropic: D > 7.77 in 2D, D > 2.34 in 3D), or of
    the wrong length; ``InputTypeError`` for a boolean, string or None. Warns
    (``UserWarning``, unless ``warn=False``) above :data:`WARN_STENCIL_TRIPLETS`.
    """
    if dilation is None or isinstance(dilation, (str, bytes, bool, np.bool_)):
        raise InputTypeError(f"dilation must be a float or {dim} floats (one per axis), got {dilation!r}")
    try:
        raw = np.asarray(dilation)
        if raw.dtype == bool or raw.dtype.kind not in "iuf":
            raise TypeError
        dil = raw.astype(float)
    except (TypeError, ValueError):
        raise InputTypeError(f"dilation must be a float or {dim} floats (one per axis), got {dilation!r}") from None
    if dil.ndim == 0:
        dil = np.full(dim, float(dil))
    if dil.shape != (dim,):
        raise InputError(f"dilation must be a float or {dim} values (one per axis), got shape {dil.shape}")
    if not np.all(np.isfinite(dil)) or np.any(dil < 1.0):
        raise InputError(f"normalised dilation must be >= 1.0 on every axis (1.4-1.8 recommended), got {dil}")
    cost = stencil_triplets(dil)
    stencil = float(np.prod(2.0 * dil + 1.0))
    if cost > MAX_STENCIL_TRIPLETS:
        raise InputError(f"dilation {dil} is too large (1.4-1.8 recommended; at most {max_dilation(dim):.3g} on every "
                         f"axis in {dim}D): each particle's stiffness block would couple about {stencil:.0f} "
                         f"particles ({cost:.2g} triplets, limit {MAX_STENCIL_TRIPLETS:g}) and the assembly cost "
                         f"grows like D^{2 * dim}")
    if warn and cost > WARN_STENCIL_TRIPLETS:
        ratio = cost / stencil_triplets(np.full(dim, 1.5))
        warnings.warn(f"dilation {dil} is large (1.4-1.8 recommended): each particle couples about {stencil:.0f} "
                      f"particles, {ratio:.1f}x the assembly work of dilation 1.5 ({cost:.2g} stiffness triplets per "
                      "particle)", UserWarning, stacklevel=3)
    return dil


def support_sizes(spacing: np.ndarray, dilation) -> np.ndarray:
    """Support half-widths ``a`` (N, d) = dilation (d,) * nodal spacing (N, d)."""
    spacing = np.asarray(spacing, dtype=float)
    return spacing * dilation_vector(dilation, spacing.shape[1], warn=False)[None, :]


@dataclass(frozen=True, eq=False)
class Neighbors:
    """Particles whose support covers each point, in CSR layout.

    Attributes
    ----------
    indptr : (P+1,) int64
    indices : (nnz,) int64   particle indices, sorted within each row
    dx : (nnz, d) float64    x_p - X_J (minimum image for periodic clouds)
    cut : (P,) bool or None  points that a pair filter has cut off from some of their particles
        (a failure effect's broken bonds); :func:`spg.approximation.shape.evaluate` with
        ``degenerate="nearest"`` evaluates them with the linear RK approximation
    """

    indptr: np.ndarray
    indices: np.ndarray
    dx: np.ndarray
    cut: np.ndarray | None = None

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.indptr)


def find_neighbors(points, centers, support, shape: str = "box", period=None) -> Neighbors:
    """All particles J with ``points[p]`` inside ``supp(w_J)``, by an O(N) cell list.

    Parameters
    ----------
    points : (P, d) evaluation points.
    centers : (N, d) particle coordinates.
    support : (N, d) support half-widths per particle and axis.
    shape : "box" (tensor product, LS-DYNA ISPLINE=0) or "sphere" (ISPLINE=2).
    period : (d,) box lengths of a periodic cloud, or None.
    """
    points = np.ascontiguousarray(points, dtype=float)
    centers = np.ascontiguousarray(centers, dtype=float)
    support = np.ascontiguousarray(support, dtype=float)
    if points.ndim != 2 or centers.ndim != 2 or points.shape[1] != centers.shape[1]:
        raise InputError(f"points {points.shape} and centers {centers.shape} must be (P, d) and (N, d)")
    if support.shape != centers.shape:
        raise InputError(f"support must have the shape of centers {centers.shape}, got {support.shape}")
    if shape not in SUPPORT_SHAPES:
        raise InputError(f"support shape must be one of {sorted(SUPPORT_SHAPES)}, got {shape!r}")
    if support.size and not (np.all(np.isfinite(support)) and np.all(support > 0)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(support) & (support > 0), axis=1))[0])
        raise InputError(f"support sizes must be positive and finite; particle {bad} has {support[bad]}")
    d = centers.shape[1]
    cell = support.max(axis=0)
    if period is None:
        lower = np.minimum(centers.min(axis=0), points.min(axis=0) if len(points) else np.inf)
        upper = np.maximum(centers.max(axis=0), points.max(axis=0) if len(points) else -np.inf)
        ncell = np.maximum(1, np.floor((upper - lower) / cell).astype(np.int64) + 1)
        per = np.zeros(d)
    else:
        per = np.asarray(period, dtype=float)
        if per.shape != (d,) or not np.all(per > 0):
            raise InputError(f"period must be {d} positive box lengths, got {period!r}")
        if np.any(2.0 * cell >= per):
            raise InputError(f"supports {cell} must be smaller than half the period {per} (minimum image)")
        lower = centers.min(axis=0)
        ncell = np.maximum(1, np.floor(per / cell).astype(np.int64))
        cell = per / ncell
    indptr, indices, dx = _nb_neighbors.neighbor_csr(points, centers, support, SUPPORT_SHAPES[shape],
                                                     lower, cell, ncell, per)
    return Neighbors(indptr, indices, dx)
