"""Source-mesh cell helpers shared by the cell-based schemes (smoothing, Gauss quadrature)."""
from __future__ import annotations

import numpy as np


def cell_coordinates(cloud) -> np.ndarray:
    """Vertex coordinates per cell (E, nv, d), unwrapped across the period for a torus."""
    Xc = cloud.X[cloud.cells]
    if cloud.period is not None:
        rel = Xc - Xc[:, :1]
        rel -= cloud.period * np.round(rel / cloud.period)
        Xc = Xc[:, :1] + rel
    return Xc


def wrap(cloud, x: np.ndarray) -> np.ndarray:
    """Points ``x`` (P, d) mapped into the periodic box of a torus cloud (unchanged otherwise)."""
    if cloud.period is None:
        return x
    lo = np.zeros(cloud.dim) if cloud.origin is None else np.asarray(cloud.origin, float)
    return lo + np.mod(x - lo, cloud.period)


__all__ = ["cell_coordinates", "wrap"]
