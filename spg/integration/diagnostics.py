"""Diagnostics of an integration scheme on the integration seam.

:func:`constraint_residual` measures the first-order integration constraint of Chen, Hillman
and Rueter (2013, IJNME 95:387): a Galerkin method with a linearly complete approximation
passes the linear patch test (and converges at optimal rates) when, for every particle J,

    sum_c w_c grad Psi_J(x_c) = int_Gamma Psi_J n dGamma      (consistency points c),

with the boundary integral taken by the facet Gauss rule of the cloud. The stabilization
part ``sum_s w_s (grad Psi_J(s) - grad Psi_J(anchor(s)))`` is reported beside it (it does not
enter the patch test: the stabilization vanishes on linear fields).
"""
from __future__ import annotations

import numpy as np


def boundary_integral(disc) -> np.ndarray:
    """(N, d): ``int_Gamma Psi_J n dGamma`` by the facet Gauss rule (zeros on a torus)."""
    cloud = disc.cloud
    N, d = cloud.n, cloud.dim
    out = np.zeros((N, d))
    F = cloud.facets
    if F.count == 0:
        return out
    fs = disc.facet_shape_functions
    q = F.points.shape[1]
    wn = F.weights.reshape(-1)[:, None] * np.repeat(F.normal, q, axis=0)
    rows = np.repeat(np.arange(fs.n_points), np.diff(fs.indptr))
    for k in range(d):
        out[:, k] = np.bincount(fs.indices, weights=fs.values * wn[rows, k], minlength=N)
    return out


def constraint_residual(disc, which: str = "trial"):
    """Nodal and stabilization parts of the integration-constraint residual, each (N, d).

    ``nodal[J] = sum_c w_c g_J(c) - int_Gamma Psi_J n`` with ``g`` the trial (or test) gradients;
    ``stab[J] = sum_s w_s (g_J(s) - g_J(anchor(s)))``. Units: length**(d-1).
    """
    p = disc.points
    N, d = p.n_particles, p.dim
    g = p.trial if which == "trial" else p.test
    rows = p.rows()
    w = p.weight[rows]
    cons = rows < p.n_consistency
    nodal = np.stack([np.bincount(p.indices[cons], weights=w[cons] * g[cons, k], minlength=N) for k in range(d)],
                     axis=1) - boundary_integral(disc)
    stab = np.zeros((N, d))
    if p.n_points > p.n_consistency:
        st = ~cons
        # sum_s w_s g_J(s) minus, for each stabilization point, its weight times the anchor's g_J
        stab = np.stack([np.bincount(p.indices[st], weights=w[st] * g[st, k], minlength=N) for k in range(d)], axis=1)
        sw = np.zeros(p.n_consistency)
        stab_pts = np.arange(p.n_consistency, p.n_points)
        np.add.at(sw, p.anchor[stab_pts], p.weight[stab_pts])
        wc = sw[rows[cons]]
        stab -= np.stack([np.bincount(p.indices[cons], weights=wc * g[cons, k], minlength=N) for k in range(d)],
                         axis=1)
    return nodal, stab
