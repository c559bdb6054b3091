"""Gauss quadrature on the source-mesh cells: the integration-error-free reference.

``integration="gauss"`` integrates the Galerkin energy of the same meshfree approximation
with tensor Gauss-Legendre rules on every median-dual sub-cell of every source-mesh cell
(``gauss_order`` points per direction and sub-cell: 2 gives 12 points per triangle, 16 per
quad). Each cell is one group of the integration seam with consistency points only; points
have no parent particle, so the lumped mass is the row sum ``rho sum_p w_p Psi_J(x_p)``.
This is what a nodal scheme gives up: compare its error with this one on the same particles.
"""
from __future__ import annotations

import numpy as np

from ..geometry.dualcell import CELL_DIM, CELL_NV, subcell_quadrature
from .cells import cell_coordinates, wrap
from .points import IntegrationPoints, from_shape_functions


def gauss_rule(cloud, order: int):
    """Points (E*G, d) and weights (E*G,) of the sub-cell Gauss rule, cell by cell."""
    ct = cloud.cell_type
    d, nv = CELL_DIM[ct], CELL_NV[ct]
    w, WX, WD = subcell_quadrature(ct, order)
    Xc = cell_coordinates(cloud)  # (E, nv, d)
    x = np.einsum("sgb,ebi->esgi", WX, Xc)
    J = np.einsum("sgkb,ebi->esgik", WD, Xc)
    det = np.linalg.det(J)
    E = Xc.shape[0]
    return x.reshape(E * nv * len(w), d), (det * w[None, None, :]).reshape(-1), nv * len(w)


def gauss_points(disc) -> IntegrationPoints:
    """The Gauss-quadrature integration seam of a discretization."""
    cloud = disc.cloud
    x, weight, per_cell = gauss_rule(cloud, disc.options.gauss_order)
    E = cloud.cells.shape[0]
    sf = disc.timed_evaluate(wrap(cloud, x))
    P = x.shape[0]
    cons_ptr = per_cell * np.arange(E + 1, dtype=np.int64)
    stab_ptr = np.zeros(E + 1, dtype=np.int64)
    return from_shape_functions(x, weight, cons_ptr, stab_ptr, np.arange(P), np.full(P, -1), sf)
