"""Connected parts of a body and whether each one is held by the essential conditions.

Two cells are connected when they share a node, so the parts are the connected components
of the particle graph whose edges are the cells' node sets. A part that the Dirichlet data
does not fix (leaves a rigid-body mode free) makes the stiffness singular; a direct solve
then returns displacements of 1e15 or so without failing, so :func:`check_components_constrained`
refuses such input before the solve.

Kernel supports may overlap across a narrow gap between two parts; the parts are still
separate bodies (the coupling through the kernel is an artefact), and each must be held.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .boundary import free_rigid_modes
from ..core.errors import SingularSystemError


def components(cloud) -> np.ndarray:
    """Label (N,) int64 of the connected part of every particle, 0..n_parts-1, numbered in
    the order of each part's lowest particle index. O(N + cells) time and memory."""
    cells = np.asarray(cloud.cells, dtype=np.int64)
    N = cloud.n
    E, nv = cells.shape
    # star graph per cell: node 0 of the cell joined to its other nodes
    rows = np.repeat(cells[:, 0], nv - 1)
    cols = cells[:, 1:].reshape(-1)
    A = sp.coo_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(N, N)).tocsr()
    _, labels = connected_components(A, directed=False)
    # renumber by first occurrence so that labels do not depend on scipy's traversal order
    _, first = np.unique(labels, return_index=True)
    order = np.argsort(first)
    remap = np.empty(order.size, dtype=np.int64)
    remap[order] = np.arange(order.size)
    return remap[labels]


def check_components_constrained(cloud, constrained_dofs) -> None:
    """Raise :class:`spg.SingularSystemError` if a connected part of the body has a free rigid-body mode.

    Parameters
    ----------
    cloud : ParticleCloud
    constrained_dofs : (m,) int
        Indices ``d * I + k`` of the DOFs fixed by Dirichlet data (as from
        :func:`spg.statics.boundary.dirichlet_dofs`).

    The message names the part (its index, particle count, bounding box and the free modes).
    A body of a single part is left to :func:`spg.statics.boundary.check_rigid_modes`. Periodic clouds
    have no rigid rotation; only their translations are checked, by that function, too, so
    they are skipped here.
    """
    if cloud.period is not None:
        return
    labels = components(cloud)
    nparts = int(labels.max()) + 1 if labels.size else 0
    if nparts <= 1:
        return
    d = cloud.dim
    dofs = np.asarray(constrained_dofs, dtype=np.int64).reshape(-1)
    owner = labels[dofs // d]
    for part in range(nparts):
        idx = np.flatnonzero(labels == part)
        # local DOF numbering of the part
        local = np.full(cloud.n, -1, dtype=np.int64)
        local[idx] = np.arange(idx.size)
        mine = dofs[owner == part]
        ldofs = d * local[mine // d] + mine % d
        free = free_rigid_modes(cloud.X[idx], ldofs)
        if free:
            lo, hi = cloud.X[idx].min(axis=0), cloud.X[idx].max(axis=0)
            raise SingularSystemError(
                f"the body has {nparts} disconnected parts and part {part} ({idx.size} particles, first particle "
                f"{idx[0]}, bounding box {np.array2string(lo, precision=6)} .. {np.array2string(hi, precision=6)}) "
                f"is not held: its {'; '.join(free)} {'is' if len(free) == 1 else 'are'} free. Add Dirichlet data "
                "on that part (or connect it to the rest through shared nodes)")


__all__ = ["components", "check_components_constrained"]
