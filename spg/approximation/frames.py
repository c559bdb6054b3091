"""Supports in per-particle frames: the adaptive anisotropic Lagrangian kernel.

With ``Options.kernel = "adaptive"`` the support of particle J is the image of the unit box
(or sphere) under a matrix ``A_J`` (d, d): x is inside when ``r = A_J^-1 (x - X_J)`` is inside the
unit box, and the window is the unit window of r (:data:`spg.approximation.kernels.window.BOX_FRAME`).
The frame turns with the material and is sized by the current particle arrangement:

    A_J = R_J diag(D_k h_J,k),    h_J,k = max over the mesh edges e at J of |e . R_J e_k|,

where ``R_J`` is the rotation of the polar decomposition ``F = R U`` of the particle's total
deformation from the original configuration (the mean of its consistency points' ``F F_acc``)
and ``D`` the dilation. At the first reference R = I and the supports are the axis-aligned ones
of ``kernel = "axes"`` (the same shape functions to round-off). After a reset each support is a
box with its axes along the material's rotated axes, each half-width the nodal spacing along
that axis: anisotropic where the particles are (a flattened arrangement gets a flattened box),
with no history to accumulate, so the supports cannot thin or grow beyond the spacing.

Under a rigid rotation Q of the body, ``R_J <- Q R_J`` and the edges turn with it, so ``A_J <-
Q A_J``: the windows, hence the RK and GMF shape functions (whose linear bases are rotation
invariant), are the rotated ones, and the forces after a reset rotate with the body (tested in
``tests/unit/test_frames.py``). The axis-aligned supports of ``kernel = "axes"`` are resized from
the spacing along the coordinate axes and are not invariant (measured there: 8 to 13 % of the
largest force at 0.3 rad on a tetrahedral set).

Neighbours: the cell-list search of :func:`spg.approximation.neighbors.find_neighbors` with the
frame's axis-aligned bounding box, then the exact window test (:func:`inside`).
"""
from __future__ import annotations

import numpy as np

from .neighbors import Neighbors

#: frame shapes of the shape-function kernels, by support shape
FRAME_SHAPES = {"box": "box_frame", "sphere": "sphere_frame"}


def initial_frames(support: np.ndarray) -> np.ndarray:
    """``diag(a_J)`` (N, d, d) from axis-aligned half-widths ``support`` (N, d)."""
    N, d = support.shape
    A = np.zeros((N, d, d))
    A[:, np.arange(d), np.arange(d)] = support
    return A


def bounding(A: np.ndarray) -> np.ndarray:
    """Half-widths (N, d) of the axis-aligned box around the image of the unit box under each
    ``A_J``: ``sum_k |A_J,ik|`` (it also contains the image of the unit sphere)."""
    return np.abs(A).sum(axis=2)


def kernel_support(A: np.ndarray) -> np.ndarray:
    """The ``support`` array of the frame kernels (N, d + d * d): bounding half-widths, then
    ``A_J^-1`` row by row."""
    N, d, _ = A.shape
    return np.ascontiguousarray(np.concatenate([bounding(A), np.linalg.inv(A).reshape(N, d * d)], axis=1))


def inside(nb: Neighbors, A_inv: np.ndarray, shape: str) -> Neighbors:
    """``nb`` (found with the bounding boxes) less the pairs outside the frame windows."""
    if nb.indices.size == 0:
        return nb
    r = np.einsum("nij,nj->ni", A_inv[nb.indices], nb.dx)
    keep = (np.abs(r).max(axis=1) < 1.0) if shape == "box" else (np.einsum("ni,ni->n", r, r) < 1.0)
    if keep.all():
        return nb
    P = nb.indptr.shape[0] - 1
    rows = np.repeat(np.arange(P), np.diff(nb.indptr))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[keep], minlength=P))]).astype(np.int64)
    return Neighbors(indptr, nb.indices[keep], nb.dx[keep], None if nb.cut is None else nb.cut)


def rotations(F: np.ndarray) -> np.ndarray:
    """Rotations R (N, d, d) of the polar decompositions F = R U (det F > 0)."""
    W, _, Vt = np.linalg.svd(F)
    R = W @ Vt
    if np.any(np.linalg.det(R) <= 0):
        raise ValueError("rotations: a deformation gradient with det <= 0")
    return R


def corotated_spacing(X: np.ndarray, cells: np.ndarray, cell_type: str, R: np.ndarray) -> np.ndarray:
    """``h[J, k] = max |e . R_J e_k|`` (N, d) over the mesh edges e incident to particle J: the
    nodal spacing along the particle's rotated axes (:func:`spg.geometry.dualcell.nodal_spacing`
    with R = I)."""
    from ..geometry.dualcell import LOCAL_EDGES

    ed = LOCAL_EDGES[cell_type]
    a = cells[:, ed[:, 0]].ravel()
    b = cells[:, ed[:, 1]].ravel()
    e = X[a] - X[b]
    h = np.zeros(X.shape)
    for end in (a, b):
        proj = np.abs(np.einsum("nk,nkj->nj", e, R[end]))  # e . R_J[:, j]
        np.maximum.at(h, end, proj)
    return h


def corotated_frames(cloud, F: np.ndarray, dilation: np.ndarray) -> np.ndarray:
    """The frames ``A_J = R_J diag(D h_J)`` (N, d, d) of the cloud (the current reference) for the
    particles' total deformations ``F`` (N, d, d) (see the module docstring)."""
    R = rotations(F)
    h = corotated_spacing(cloud.X, cloud.cells, cloud.cell_type, R)
    return R * (np.asarray(dilation, dtype=float)[None, None, :] * h[:, None, :])


__all__ = ["bounding", "corotated_frames", "corotated_spacing", "initial_frames", "inside", "kernel_support",
           "rotations"]
