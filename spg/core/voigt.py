"""Voigt notation helpers (engineering shear; 2D order xx, yy, xy; 3D xx, yy, zz, yz, xz, xy)."""
from __future__ import annotations

import numpy as np

PAIRS_3D = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]


def strain_tensor(G: np.ndarray) -> np.ndarray:
    """Small strain (P, d, d) from displacement gradients (P, d, d)."""
    return 0.5 * (G + np.swapaxes(G, 1, 2))


def voigt_to_tensor(v: np.ndarray, dim: int) -> np.ndarray:
    """Stress in Voigt order (P, nv) to full tensors (P, d, d)."""
    T = np.empty((v.shape[0], dim, dim))
    if dim == 2:
        T[:, 0, 0], T[:, 1, 1] = v[:, 0], v[:, 1]
        T[:, 0, 1] = T[:, 1, 0] = v[:, 2]
    else:
        for a, (i, j) in enumerate(PAIRS_3D):
            T[:, i, j] = T[:, j, i] = v[:, a]
    return T


def tensor_to_voigt_strain(e: np.ndarray) -> np.ndarray:
    """Strain tensors (P, d, d) to Voigt with engineering shear (P, nv)."""
    d = e.shape[1]
    if d == 2:
        return np.stack([e[:, 0, 0], e[:, 1, 1], 2 * e[:, 0, 1]], axis=1)
    return np.stack([e[:, 0, 0], e[:, 1, 1], e[:, 2, 2], 2 * e[:, 1, 2], 2 * e[:, 0, 2], 2 * e[:, 0, 1]], axis=1)
