"""Visibility criterion for kernel supports that would reach across the outside of the body.

A support that covers two parts of a body separated by a narrow gap, or both faces of a thin
slit, couples displacements that the body does not couple. The visibility criterion (Organ,
Fleming, Terry & Belytschko 1996, Comput. Mech. 18:225-235; Belytschko, Krongauz, Fleming,
Organ & Liu 1996, J. Comput. Appl. Math. 74:111-126) treats the boundary as opaque: particle
J does not contribute at point x if the segment from x to X_J crosses a boundary facet. A
segment that ends on a facet (a boundary particle, a point on the boundary) or runs along it
is not blocked by that facet, unless it leaves the body there (points outward of the facet:
e.g. from a point on one face of a gap straight across it).

:func:`visible` filters a neighbour list accordingly. Cost: O(nnz + candidate pairs), the
candidates being the boundary facets whose bounding box meets the segment's (found by the
local bucket query of :mod:`spg.geometry.facets`), so only pairs near the boundary do any work.

A segment through a boundary vertex (2D) is blocked only if it leaves the body there, judged
by the vertex's tangent cone (a re-entrant corner sees its 270 degrees). In 3D a segment
through a facet edge or vertex is blocked (conservative: this also drops the measure-zero
set of segments grazing a re-entrant edge from inside).

Not wired into the shape functions: the filtered supports are no longer convex sets, so a
point may lose too many neighbours near a slit tip, where the criterion is known to give
discontinuous shape functions along the line through the tip (Organ et al. 1996).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..geometry.facets import box_pairs, facet_boxes
from .neighbors import Neighbors


@njit(cache=True)
def _blocked_2d(a, b, sptr, sfac, X, nodes, tol, vptr, vfac, normal, centroid):
    """Segments a -> b crossing the interior of a boundary edge, or passing through a boundary
    vertex where they leave the body (outside the vertex's tangent cone on either side)."""
    m = a.shape[0]
    out = np.zeros(m, np.bool_)
    for i in range(m):
        ax, ay = a[i, 0], a[i, 1]
        rx, ry = b[i, 0] - ax, b[i, 1] - ay
        for j in range(sptr[i], sptr[i + 1]):
            f = sfac[j]
            px, py = X[nodes[f, 0], 0], X[nodes[f, 0], 1]
            qx, qy = X[nodes[f, 1], 0] - px, X[nodes[f, 1], 1] - py
            den = rx * qy - ry * qx
            scale = np.sqrt((rx * rx + ry * ry) * (qx * qx + qy * qy))
            if abs(den) <= tol * scale:  # parallel: runs along the facet or misses it
                continue
            wx, wy = px - ax, py - ay
            s = (wx * qy - wy * qx) / den  # along the segment
            t = (wx * ry - wy * rx) / den  # along the facet
            if not (s > tol and s < 1.0 - tol) or t < -tol or t > 1.0 + tol:
                continue
            if t > tol and t < 1.0 - tol:
                out[i] = True
                break
            v = nodes[f, 0] if t <= tol else nodes[f, 1]  # through a vertex of the boundary
            if (_leaves(v, rx, ry, 0.0, vptr, vfac, normal, centroid, X, nodes, tol)
                    or _leaves(v, -rx, -ry, 0.0, vptr, vfac, normal, centroid, X, nodes, tol)):
                out[i] = True
                break
    return out


@njit(cache=True)
def _blocked_3d(a, b, sptr, sfac, X, nodes, tol):
    m = a.shape[0]
    k = nodes.shape[1]
    out = np.zeros(m, np.bool_)
    for i in range(m):
        ox, oy, oz = a[i, 0], a[i, 1], a[i, 2]
        rx, ry, rz = b[i, 0] - ox, b[i, 1] - oy, b[i, 2] - oz
        lr = np.sqrt(rx * rx + ry * ry + rz * rz)
        for j in range(sptr[i], sptr[i + 1]):
            f = sfac[j]
            ntri = 1 if k == 3 else 2
            hit = False
            for tr in range(ntri):
                i0 = nodes[f, 0]
                i1 = nodes[f, 1 + tr]
                i2 = nodes[f, 2 + tr]
                e1x, e1y, e1z = X[i1, 0] - X[i0, 0], X[i1, 1] - X[i0, 1], X[i1, 2] - X[i0, 2]
                e2x, e2y, e2z = X[i2, 0] - X[i0, 0], X[i2, 1] - X[i0, 1], X[i2, 2] - X[i0, 2]
                # Moller-Trumbore
                px, py, pz = ry * e2z - rz * e2y, rz * e2x - rx * e2z, rx * e2y - ry * e2x
                det = e1x * px + e1y * py + e1z * pz
                l1 = np.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
                l2 = np.sqrt(e2x * e2x + e2y * e2y + e2z * e2z)
                if abs(det) <= tol * lr * l1 * l2:
                    continue
                inv = 1.0 / det
                tx, ty, tz = ox - X[i0, 0], oy - X[i0, 1], oz - X[i0, 2]
                u = (tx * px + ty * py + tz * pz) * inv
                if u < -tol or u > 1.0 + tol:
                    continue
                qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x
                v = (rx * qx + ry * qy + rz * qz) * inv
                if v < -tol or u + v > 1.0 + tol:
                    continue
                s = (e2x * qx + e2y * qy + e2z * qz) * inv
                if s > tol and s < 1.0 - tol:
                    hit = True
                    break
            if hit:
                out[i] = True
                break
    return out


@njit(cache=True)
def _leaves(e, rx, ry, rz, ptr, fac, normal, centroid, X, nodes, tol):
    """Does the segment leave the body at its endpoint ``e`` (direction r into the segment)?

    ``ptr/fac``: facets containing each endpoint. On one facet: it leaves if r points outward
    (r . n > 0). On an edge or vertex (several facets): if the incident facets form a convex
    fan, it leaves when r points outward of any of them; otherwise (a re-entrant corner or
    saddle) only when it points outward of all of them.
    """
    a, b = ptr[e], ptr[e + 1]
    if a == b:
        return False
    d = normal.shape[1]
    lr = np.sqrt(rx * rx + ry * ry + rz * rz)
    if lr == 0.0:
        return False
    n_out = 0
    for j in range(a, b):
        f = fac[j]
        dot = rx * normal[f, 0] + ry * normal[f, 1] + (rz * normal[f, 2] if d == 3 else 0.0)
        if dot > tol * lr:
            n_out += 1
    if n_out == 0:
        return False
    if b - a == 1 or n_out == b - a:
        return True
    # several facets, r outward of some only: convex fan?
    k = nodes.shape[1]
    for j in range(a, b):
        f = fac[j]
        for i in range(a, b):
            g = fac[i]
            if g == f:
                continue
            for m in range(k):
                v = nodes[g, m]
                h = 0.0
                for c in range(d):
                    h += normal[f, c] * (X[v, c] - centroid[f, c])
                scale = 0.0
                for c in range(d):
                    scale += (X[v, c] - centroid[f, c]) ** 2
                if h > 1e-9 * np.sqrt(scale):  # a vertex of g outside f's plane: not convex
                    return False
    return True


@njit(cache=True)
def _exits(a, b, prow, pcol, blocked, pfacets, cfacets, geometry, tol):
    """Also block the segments a -> b that leave the body where they start (at the point
    ``prow``, facets ``pfacets = (pptr, pfac)``) or end (particle ``pcol``, ``cfacets = (cptr,
    cfac)``); ``geometry = (normal, centroid, X, nodes)`` of the facets (see :func:`_leaves`)."""
    pptr, pfac = pfacets
    cptr, cfac = cfacets
    normal, centroid, X, nodes = geometry
    m = a.shape[0]
    d = a.shape[1]
    for i in range(m):
        if blocked[i]:
            continue
        rx, ry = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1]
        rz = b[i, 2] - a[i, 2] if d == 3 else 0.0
        if _leaves(prow[i], rx, ry, rz, pptr, pfac, normal, centroid, X, nodes, tol):
            blocked[i] = True
        elif _leaves(pcol[i], -rx, -ry, -rz, cptr, cfac, normal, centroid, X, nodes, tol):
            blocked[i] = True
    return blocked


def blocked_pairs(neighbors: Neighbors, points, centers, cloud, tol: float = 1e-9) -> np.ndarray:
    """Boolean (nnz,): the segment from the point to the particle crosses a boundary facet, or
    leaves the body where it starts or ends on the boundary (e.g. straight into a gap)."""
    from ..geometry.facets import point_facets

    nnz = neighbors.indices.shape[0]
    F = cloud.facets
    if F.count == 0 or nnz == 0:
        return np.zeros(nnz, dtype=bool)
    pts = np.ascontiguousarray(points, dtype=float)
    ctr = np.ascontiguousarray(centers, dtype=float)
    rows = np.repeat(np.arange(pts.shape[0]), np.diff(neighbors.indptr))
    cols = np.ascontiguousarray(neighbors.indices, dtype=np.int64)
    a = np.ascontiguousarray(pts[rows])
    b = np.ascontiguousarray(ctr[cols])
    size = float(np.linalg.norm(cloud.X.max(axis=0) - cloud.X.min(axis=0)))
    pad = tol * size
    flo, fhi = facet_boxes(cloud)
    sptr, sfac = box_pairs(np.minimum(a, b), np.maximum(a, b), flo - pad, fhi + pad)
    X = np.ascontiguousarray(cloud.X)
    nodes = np.ascontiguousarray(F.nodes, dtype=np.int64)
    normal = np.ascontiguousarray(F.normal)
    centroid = np.ascontiguousarray(F.centroid)
    if cloud.dim == 2:
        vptr, vfac = point_facets(cloud, X, pad)  # facets at each particle (vertex)
        blocked = _blocked_2d(a, b, sptr, sfac, X, nodes, tol, vptr, vfac, normal, centroid)
    else:
        blocked = _blocked_3d(a, b, sptr, sfac, X, nodes, tol)
    # segments that start or end on the boundary and run outside from there
    pptr, pfac = point_facets(cloud, pts, pad)
    cptr, cfac = point_facets(cloud, ctr, pad)
    return _exits(a, b, rows.astype(np.int64), cols, blocked, (pptr, pfac), (cptr, cfac), (normal, centroid, X, nodes),
                  tol)


def visible(neighbors: Neighbors, points, centers, cloud, tol: float = 1e-9) -> Neighbors:
    """The neighbour list without the pairs (point, particle) that cannot see each other.

    Parameters
    ----------
    neighbors : Neighbors of ``points`` among ``centers`` (as from :func:`spg.find_neighbors`).
    points : (P, d) evaluation points.
    centers : (N, d) particle coordinates (``cloud.X``).
    cloud : ParticleCloud whose boundary facets are opaque (periodic clouds: unchanged).
    tol : relative tolerance for "ends on the facet" / "runs along the facet".

    Returns
    -------
    Neighbors with the blocked entries removed (row order and sorting kept).
    """
    blocked = blocked_pairs(neighbors, points, centers, cloud, tol)
    if not blocked.any():
        return neighbors
    keep = ~blocked
    P = neighbors.indptr.shape[0] - 1
    rows = np.repeat(np.arange(P), np.diff(neighbors.indptr))
    counts = np.bincount(rows[keep], minlength=P)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return Neighbors(indptr, neighbors.indices[keep], neighbors.dx[keep])


__all__ = ["visible", "blocked_pairs"]
