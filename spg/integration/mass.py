"""Lumped mass over the integration seam (statics' mass matrix and the explicit engine's mass)."""
from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from .points import IntegrationPoints


def lumped_mass(points: IntegrationPoints, density: float) -> np.ndarray:
    """Lumped mass per particle (N,): ``m_J = density * sum of the consistency weights of J's
    own points`` (the nodal volume V_J for nodal schemes); points without a parent particle
    (Gauss points) are lumped by row sum, ``density * sum_p w_p Psi_J(x_p)``. Mass units."""
    if isinstance(density, bool) or not np.isfinite(density) or density <= 0:
        raise InputError(f"density must be a positive finite number, got {density!r}")
    nc = points.n_consistency
    par = points.parent[:nc]
    w = points.weight[:nc]
    own = par >= 0
    m = np.bincount(par[own], weights=w[own], minlength=points.n_particles).astype(float)
    if (~own).any():
        Phi = points.value_matrix()
        m += Phi[np.flatnonzero(~own)].T @ w[~own]
    return density * m


__all__ = ["lumped_mass"]
