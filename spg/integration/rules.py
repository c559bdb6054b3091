"""Integration points: direct nodal integration and multiple nodal stress points (layer 4).

For every particle I the nodal point (weight ``V_I``) is the particle ``X_I`` if it is an
interior particle and the centroid ``c_I`` of its nodal domain if it is a boundary particle
(``nodal="centroid"``: centroids everywhere). The SPG scheme adds stress points that reproduce the nodal domain's volume, centroid
and second-moment tensor ``M_I`` (docs/method.md section 4; Wu, Wu, Liu, Wang 2018):

* ``layout="axis"``: 2d points ``c_I +/- r_k e_k`` along the principal axes ``e_k``
  of ``M_I`` with ``r_k = sqrt(d mu_k / V_I)`` and weight ``V_I / (2d)``;
* ``layout="corner"`` (LinearModel's default): 2^d points ``c_I + sum_k (+/-) sqrt(mu_k / V_I) e_k``, weight ``V_I / 2^d``.

In 3D the axis points of a boundary particle fall exactly on the body surface (``r = h/4`` =
the centroid's distance to the face), where the convex approximation is singular, and on
strongly irregular particles an interior particle's points can leave the body. Stress points
are therefore kept inside every nearby boundary facet plane by at least 10 % of the nodal
point's distance to that plane: the +/- pair along an axis (all corner points) is shortened
symmetrically when needed (it then reproduces ``M_I`` only approximately for those
particles; interior particles are unchanged). The stabilisation energy of the stress points is

    beta * sum_s w_s (B(x_s) - B(c_I))^T C_stab (B(x_s) - B(c_I)),

which vanishes for affine fields, so the patch test is decided by the nodal term alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.particles import ParticleCloud

SCHEMES = ("dni", "spg")
LAYOUTS = ("axis", "corner")
NODAL_POINTS = ("particle", "centroid")
INSIDE_FRACTION = 0.1


@dataclass(frozen=True, eq=False)
class IntegrationRule:
    """Nodal points and stress points of a particle cloud.

    Attributes
    ----------
    scheme : "dni" or "spg".
    layout : "axis" or "corner" (stress-point layout; irrelevant for dni).
    nodal_points : (N, d) nodal integration points (nodal-domain centroids).
    nodal_weights : (N,) nodal volumes V_I.
    stress_points : (N, s, d) stress points (s = 0 for dni).
    stress_weights : (N, s) their weights (sum V_I per particle).
    """

    scheme: str
    layout: str
    nodal_points: np.ndarray
    nodal_weights: np.ndarray
    stress_points: np.ndarray
    stress_weights: np.ndarray

    @property
    def n_particles(self) -> int:
        return int(self.nodal_points.shape[0])

    @property
    def stress_per_particle(self) -> int:
        return int(self.stress_points.shape[1])

    def all_points(self) -> np.ndarray:
        """(N (1 + s), d): nodal points first, then the stress points particle by particle."""
        d = self.nodal_points.shape[1]
        return np.concatenate([self.nodal_points, self.stress_points.reshape(-1, d)], axis=0)


def _principal_axes(cloud: ParticleCloud):
    """Eigenvalues (N, d) and eigenvectors (N, d, d, columns) of the nodal second moments.

    Off-diagonal round-off below 1e-12 of the trace is removed first: where the moment tensor
    is then diagonal (every cell of an axis-aligned grid) the principal axes are the coordinate
    axes. Without this, a degenerate (isotropic) tensor returns round-off-dependent rotated
    axes, and the stress points of a uniform grid would be rotated at random.
    """
    M = cloud.second_moment.copy()
    d = M.shape[1]
    tr = np.trace(M, axis1=1, axis2=2)[:, None, None]
    off = ~np.eye(d, dtype=bool)[None]
    M[(np.abs(M) < 1e-12 * tr) & off] = 0.0
    diag = np.all(M[:, off[0]] == 0.0, axis=1)
    mu = np.empty((M.shape[0], d))
    E = np.empty_like(M)
    mu[diag] = np.diagonal(M[diag], axis1=1, axis2=2)
    E[diag] = np.eye(d)
    if (~diag).any():
        mu[~diag], E[~diag] = np.linalg.eigh(M[~diag])
    return np.maximum(mu, 0.0), E


def _offsets(cloud: ParticleCloud, layout: str) -> np.ndarray:
    """Offsets (N, s, d) of the stress points from the centroid, before the inside check."""
    d = cloud.dim
    mu, E = _principal_axes(cloud)
    V = cloud.volume[:, None]
    if layout == "axis":
        r = np.sqrt(d * mu / V)  # (N, d)
        axes = E.transpose(0, 2, 1) * r[:, :, None]  # (N, d, d): row k = r_k e_k
        return np.concatenate([axes, -axes], axis=1)  # (N, 2d, d): +e_0..+e_d, -e_0..-e_d
    rho = np.sqrt(mu / V)
    signs = np.array(np.meshgrid(*([[-1.0, 1.0]] * d), indexing="ij")).reshape(d, -1).T  # (2^d, d)
    return np.einsum("sk,nk,nik->nsi", signs, rho, E)


def _inside_scale(cloud: ParticleCloud, x0: np.ndarray, offsets: np.ndarray, layout: str) -> np.ndarray:
    """Scale factors for the offsets so that stress points stay inside nearby facet planes.

    Every boundary facet whose bounding box meets the bounding box of a particle's stress
    points (found by the local query of :mod:`spg.geometry.facets`: O(N) memory, no padding by the
    largest facet of the mesh), and every facet incident to a boundary particle, limits the
    outward offset to 90 % of the nodal point's distance to the facet plane. Facets whose
    plane the nodal point does not lie inside of (concave corners) are ignored.
    """
    from ..geometry.facets import facets_near

    N, s, d = offsets.shape
    ngroups = s // 2 if layout == "axis" else 1
    scale = np.ones((N, ngroups))
    F = cloud.facets
    if F.count == 0:
        return scale
    # candidate facets: those whose bounding box meets the box of the particle's stress points
    # (local: each facet reaches only as far as its own extent, see spg.geometry.facets)
    below = np.maximum(-offsets.min(axis=1), 0.0)  # (N, d)
    above = np.maximum(offsets.max(axis=1), 0.0)
    tol = 1e-9 * float(np.linalg.norm(cloud.X.max(axis=0) - cloud.X.min(axis=0)))
    indptr, fac = facets_near(cloud, x0, below, above, pad=tol)
    par = np.repeat(np.arange(N), np.diff(indptr))
    inc_fac = np.repeat(np.arange(F.count), F.nodes.shape[1])
    inc_par = F.nodes.reshape(-1)
    par = np.concatenate([par, inc_par])
    fac = np.concatenate([fac, inc_fac])
    n = F.normal[fac]  # (m, d)
    dist0 = np.einsum("md,md->m", n, F.centroid[fac] - x0[par])  # > 0: nodal point inside the plane
    if layout == "axis":
        out = np.abs(np.einsum("md,mkd->mk", n, offsets[par, :ngroups, :]))  # (m, d)
    else:
        out = np.abs(np.einsum("md,mkd->mk", n, offsets[par])).max(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        limit = np.where((out > 0) & (dist0[:, None] > 0), (1.0 - INSIDE_FRACTION) * dist0[:, None] / out, np.inf)
    np.minimum.at(scale, par, np.minimum(limit, 1.0))
    return scale


def nodal_points(cloud: ParticleCloud, where: str = "particle") -> np.ndarray:
    """Nodal integration points (N, d).

    ``"centroid"``: the nodal-domain centroids c_I. ``"particle"``: the particle positions X_I
    for interior particles and c_I for boundary particles (which lie on the convex hull, where
    the convex approximation is singular).
    """
    if where not in NODAL_POINTS:
        raise ValueError(f"nodal_points must be one of {NODAL_POINTS}, got {where!r}")
    pts = cloud.centroid.copy()
    if where == "particle":
        inner = np.ones(cloud.n, dtype=bool)
        inner[cloud.boundary_particles] = False
        pts[inner] = cloud.X[inner]
    return pts


def build_rule(cloud: ParticleCloud, scheme: str = "spg", layout: str = "corner",
               nodal: str = "particle") -> IntegrationRule:
    """Integration rule of ``scheme`` ("dni" or "spg") for ``cloud``; ``nodal`` places the
    nodal points (see :func:`nodal_points`); stress points are offset from the nodal point."""
    if scheme not in SCHEMES:
        raise ValueError(f"integration must be one of {SCHEMES}, got {scheme!r}")
    if layout not in LAYOUTS:
        raise ValueError(f"stress_points must be one of {LAYOUTS}, got {layout!r}")
    N, d = cloud.n, cloud.dim
    x0 = nodal_points(cloud, nodal)
    if scheme == "dni":
        return IntegrationRule(scheme, layout, x0, cloud.volume.copy(), np.zeros((N, 0, d)), np.zeros((N, 0)))
    off = _offsets(cloud, layout)
    scale = _inside_scale(cloud, x0, off, layout)
    if layout == "axis":
        off = off * np.concatenate([scale, scale], axis=1)[:, :, None]
    else:
        off = off * scale[:, :, None]
    s = off.shape[1]
    pts = x0[:, None, :] + off
    w = np.repeat(cloud.volume[:, None] / s, s, axis=1)
    return IntegrationRule(scheme, layout, x0, cloud.volume.copy(), pts, w)


def facet_rule(cloud: ParticleCloud):
    """The facets' Gauss rule as a boundary quadrature ``(facet (Q,), x (Q, d), n (Q, d), w (Q,))``."""
    F = cloud.facets
    q = F.points.shape[1]
    return (np.repeat(np.arange(F.count), q), F.points.reshape(-1, cloud.dim), np.repeat(F.normal, q, axis=0),
            F.weights.reshape(-1))
