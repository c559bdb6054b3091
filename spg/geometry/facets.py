"""Local queries on the boundary facets of a body.

* :func:`box_pairs` - all (query box, facet box) pairs that overlap, by a uniform bucket grid
  whose cell size follows the median box extents per axis: memory O(P + F) and time
  O(P + F + pairs) for boxes of bounded size ratio. Each facet only reaches as far as its own
  bounding box (no global padding by the largest facet), so a body of aspect ratio 1e4 costs
  no more than a square one.
* :func:`facets_near` - candidate facets of given points within per-point (anisotropic) reach.
* :func:`point_facets` / :func:`boundary_normals` - the boundary facet(s) containing points
  (to evaluate the convex approximation on the boundary with the facet's outward normal).
* :func:`winding_numbers` - generalised winding number of the closed boundary surface at
  points (+1 inside the body, 0 outside, k where k cells overlap); brute force O(P F).
* :func:`hanging_nodes` - boundary particles that lie on a boundary facet they are not a
  vertex of (hanging nodes, non-conforming contact).
"""
from __future__ import annotations

import numpy as np
from numba import njit

# Bucket grids hold at most this many cells per (query box + facet box).
_CELLS_PER_ITEM = 2.0


# ------------------------------------------------------------------------------ kernels
@njit(cache=True)
def _cell_range(lo, hi, origin, cell, ncell, a, b):
    d = lo.shape[0]
    total = 1
    for k in range(d):
        ia = int(np.floor((lo[k] - origin[k]) / cell[k]))
        ib = int(np.floor((hi[k] - origin[k]) / cell[k]))
        ia = min(max(ia, 0), ncell[k] - 1)
        ib = min(max(ib, 0), ncell[k] - 1)
        a[k] = ia
        b[k] = ib
        total *= ib - ia + 1
    return total


@njit(cache=True)
def _flat_cell(a, b, t, ncell):
    """Linear id of the t-th cell of the index box [a, b] (first axis fastest)."""
    d = a.shape[0]
    cid = 0
    stride = 1
    for k in range(d):
        w = b[k] - a[k] + 1
        ik = a[k] + t % w
        t //= w
        cid += ik * stride
        stride *= ncell[k]
    return cid


@njit(cache=True)
def _point_cell(x, origin, cell, ncell):
    d = x.shape[0]
    cid = 0
    stride = 1
    for k in range(d):
        ik = int(np.floor((x[k] - origin[k]) / cell[k]))
        ik = min(max(ik, 0), ncell[k] - 1)
        cid += ik * stride
        stride *= ncell[k]
    return cid


@njit(cache=True)
def _box_pairs_kernel(plo, phi, flo, fhi, origin, cell, ncell):
    P, d = plo.shape
    F = flo.shape[0]
    ntot = 1
    for k in range(d):
        ntot *= ncell[k]
    a = np.empty(d, np.int64)
    b = np.empty(d, np.int64)
    start = np.zeros(ntot + 1, np.int64)
    for f in range(F):
        n = _cell_range(flo[f], fhi[f], origin, cell, ncell, a, b)
        for t in range(n):
            start[_flat_cell(a, b, t, ncell) + 1] += 1
    for c in range(ntot):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    bucket = np.empty(start[ntot], np.int64)
    for f in range(F):
        n = _cell_range(flo[f], fhi[f], origin, cell, ncell, a, b)
        for t in range(n):
            c = _flat_cell(a, b, t, ncell)
            bucket[fill[c]] = f
            fill[c] += 1
    m = np.empty(d)
    indptr = np.zeros(P + 1, np.int64)
    for sweep in range(2):
        if sweep == 1:
            for p in range(P):
                indptr[p + 1] += indptr[p]
            indices = np.empty(indptr[P], np.int64)
            pos = indptr[:-1].copy()
        else:
            indices = np.empty(0, np.int64)
            pos = np.empty(0, np.int64)
        for p in range(P):
            n = _cell_range(plo[p], phi[p], origin, cell, ncell, a, b)
            for t in range(n):
                c = _flat_cell(a, b, t, ncell)
                for j in range(start[c], start[c + 1]):
                    f = bucket[j]
                    ok = True
                    for k in range(d):
                        if plo[p, k] > fhi[f, k] or flo[f, k] > phi[p, k]:
                            ok = False
                            break
                    if not ok:
                        continue
                    # report the pair once: in the cell holding the lower corner of the overlap
                    for k in range(d):
                        m[k] = max(plo[p, k], flo[f, k])
                    if _point_cell(m, origin, cell, ncell) != c:
                        continue
                    if sweep == 0:
                        indptr[p + 1] += 1
                    else:
                        indices[pos[p]] = f
                        pos[p] += 1
    return indptr, indices


@njit(cache=True)
def _winding_kernel(points, verts, tri):
    """Sum of signed angles (2D, edges verts[f, 0] -> verts[f, 1]) or solid angles (3D, triangles
    ``tri`` (T, 3) of vertex ids into verts.reshape(-1, 3)) over 2 pi or 4 pi."""
    P, d = points.shape
    out = np.zeros(P)
    if d == 2:
        for p in range(P):
            s = 0.0
            for f in range(verts.shape[0]):
                ax = verts[f, 0, 0] - points[p, 0]
                ay = verts[f, 0, 1] - points[p, 1]
                bx = verts[f, 1, 0] - points[p, 0]
                by = verts[f, 1, 1] - points[p, 1]
                s += np.arctan2(ax * by - ay * bx, ax * bx + ay * by)
            out[p] = s / (2.0 * np.pi)
        return out
    flat = verts.reshape(-1, 3)
    for p in range(P):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        s = 0.0
        for t in range(tri.shape[0]):
            i, j, k = tri[t, 0], tri[t, 1], tri[t, 2]
            ax, ay, az = flat[i, 0] - px, flat[i, 1] - py, flat[i, 2] - pz
            bx, by, bz = flat[j, 0] - px, flat[j, 1] - py, flat[j, 2] - pz
            cx, cy, cz = flat[k, 0] - px, flat[k, 1] - py, flat[k, 2] - pz
            la = np.sqrt(ax * ax + ay * ay + az * az)
            lb = np.sqrt(bx * bx + by * by + bz * bz)
            lc = np.sqrt(cx * cx + cy * cy + cz * cz)
            num = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
            den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc + (ax * cx + ay * cy + az * cz) * lb
                   + (bx * cx + by * cy + bz * cz) * la)
            s += 2.0 * np.arctan2(num, den)  # Van Oosterom & Strackee (1983)
        out[p] = s / (4.0 * np.pi)
    return out


# ------------------------------------------------------------------------------ Python API
def facet_boxes(cloud) -> tuple[np.ndarray, np.ndarray]:
    """Bounding boxes (lo, hi), each (F, d), of the boundary facets' vertices."""
    verts = cloud.X[cloud.facets.nodes]
    return verts.min(axis=1), verts.max(axis=1)


def facet_radius(cloud) -> np.ndarray:
    """Per-facet radius (F,): largest distance of a vertex from the facet centroid."""
    F = cloud.facets
    return np.linalg.norm(cloud.X[F.nodes] - F.centroid[:, None, :], axis=2).max(axis=1)


def _grid_for(lo_all: np.ndarray, hi_all: np.ndarray, ext_p: np.ndarray, ext_f: np.ndarray, n_items: int):
    d = lo_all.shape[0]
    span = np.maximum(hi_all - lo_all, 0.0)
    scale = float(span.max()) if span.size and span.max() > 0 else 1.0
    cell = np.empty(d)
    for k in range(d):
        med = max(float(np.median(ext_p[:, k])) if ext_p.size else 0.0,
                  float(np.median(ext_f[:, k])) if ext_f.size else 0.0)
        if not med > 0:  # every box flat along k: fall back to an even split of the span
            med = span[k] / max(n_items, 1) ** (1.0 / d) if span[k] > 0 else scale
        cell[k] = max(med, 1e-12 * scale)
    limit = _CELLS_PER_ITEM * max(n_items, 1) + 64
    while True:
        ncell = np.maximum(1, np.floor(span / cell).astype(np.int64) + 1)
        total = float(np.prod(ncell.astype(float)))
        if total <= limit:
            return cell, ncell
        cell = cell * max((total / limit) ** (1.0 / d), 1.01)


def box_pairs(query_lo, query_hi, facet_lo, facet_hi):
    """Overlapping (query box, facet box) pairs in CSR layout.

    Parameters
    ----------
    query_lo, query_hi : (P, d) corners of the query boxes.
    facet_lo, facet_hi : (F, d) corners of the facet boxes.

    Returns
    -------
    indptr : (P+1,) int64
    indices : (nnz,) int64 facet ids, each overlapping pair exactly once (not sorted).
    """
    plo = np.ascontiguousarray(query_lo, dtype=float)
    phi = np.ascontiguousarray(query_hi, dtype=float)
    flo = np.ascontiguousarray(facet_lo, dtype=float)
    fhi = np.ascontiguousarray(facet_hi, dtype=float)
    P, d = plo.shape
    if P == 0 or flo.shape[0] == 0:
        return np.zeros(P + 1, np.int64), np.zeros(0, np.int64)
    lo_all = np.minimum(plo.min(axis=0), flo.min(axis=0))
    hi_all = np.maximum(phi.max(axis=0), fhi.max(axis=0))
    cell, ncell = _grid_for(lo_all, hi_all, phi - plo, fhi - flo, P + flo.shape[0])
    return _box_pairs_kernel(plo, phi, flo, fhi, lo_all, cell, ncell)


def facets_near(cloud, points, reach_lo, reach_hi=None, pad: float = 0.0):
    """Boundary facets whose bounding box meets the box ``[points - reach_lo, points + reach_hi]``.

    Parameters
    ----------
    cloud : ParticleCloud
    points : (P, d)
    reach_lo, reach_hi : (P, d) or (P,) non-negative reach below / above each point
        (``reach_hi`` defaults to ``reach_lo``).
    pad : absolute padding added to every facet box.

    Returns
    -------
    indptr (P+1,), indices (nnz,) as :func:`box_pairs`.
    """
    pts = np.asarray(points, dtype=float)
    rl = np.asarray(reach_lo, dtype=float)
    rh = rl if reach_hi is None else np.asarray(reach_hi, dtype=float)
    if rl.ndim == 1:
        rl = rl[:, None]
    if rh.ndim == 1:
        rh = rh[:, None]
    flo, fhi = facet_boxes(cloud)
    return box_pairs(pts - rl, pts + rh, flo - pad, fhi + pad)


def _tolerance(cloud) -> float:
    lo, hi = cloud.X.min(axis=0), cloud.X.max(axis=0)
    return 1e-9 * float(np.linalg.norm(hi - lo))


def _on_facet(cloud, points: np.ndarray, p: np.ndarray, f: np.ndarray, tol: float) -> np.ndarray:
    """For candidate pairs (point p, facet f): does the point lie on the facet (within tol)?"""
    F = cloud.facets
    X = cloud.X
    x = points[p]
    if cloud.dim == 2:
        a = X[F.nodes[f, 0]]
        b = X[F.nodes[f, 1]]
        t = b - a
        L2 = np.einsum("md,md->m", t, t)
        s = np.einsum("md,md->m", x - a, t) / L2
        dist = np.abs((x - a)[:, 0] * t[:, 1] - (x - a)[:, 1] * t[:, 0]) / np.sqrt(L2)
        L = np.sqrt(L2)
        return (dist <= tol) & (s >= -tol / L) & (s <= 1 + tol / L)
    k = F.nodes.shape[1]
    tris = [(0, 1, 2)] if k == 3 else [(0, 1, 2), (0, 2, 3)]
    hit = np.zeros(p.size, dtype=bool)
    for (i, j, l) in tris:
        a, b, c = X[F.nodes[f, i]], X[F.nodes[f, j]], X[F.nodes[f, l]]
        n = np.cross(b - a, c - a)
        nn = np.linalg.norm(n, axis=1)
        dist = np.abs(np.einsum("md,md->m", x - a, n)) / nn
        # barycentric coordinates in the triangle's plane
        v0, v1, v2 = b - a, c - a, x - a
        d00 = np.einsum("md,md->m", v0, v0)
        d01 = np.einsum("md,md->m", v0, v1)
        d11 = np.einsum("md,md->m", v1, v1)
        d20 = np.einsum("md,md->m", v2, v0)
        d21 = np.einsum("md,md->m", v2, v1)
        den = d00 * d11 - d01 * d01
        beta = (d11 * d20 - d01 * d21) / den
        gamma = (d00 * d21 - d01 * d20) / den
        eps = tol / np.sqrt(nn)
        hit |= (dist <= tol) & (beta >= -eps) & (gamma >= -eps) & (beta + gamma <= 1 + eps)
    return hit


def point_facets(cloud, points, tol: float | None = None):
    """Boundary facets containing each point (within ``tol``, default 1e-9 of the body size).

    Returns
    -------
    indptr (P+1,), indices (nnz,) int64: facet ids per point, sorted within each row.
    """
    pts = np.ascontiguousarray(points, dtype=float)
    P = pts.shape[0]
    if cloud.facets.count == 0 or P == 0:
        return np.zeros(P + 1, np.int64), np.zeros(0, np.int64)
    tol = _tolerance(cloud) if tol is None else float(tol)
    indptr, cand = facets_near(cloud, pts, np.zeros(P), pad=tol)
    p = np.repeat(np.arange(P), np.diff(indptr))
    keep = _on_facet(cloud, pts, p, cand, tol)
    p, f = p[keep], cand[keep]
    order = np.lexsort((f, p))
    p, f = p[order], f[order]
    out_ptr = np.zeros(P + 1, np.int64)
    np.add.at(out_ptr, p + 1, 1)
    return np.cumsum(out_ptr), f


def boundary_normals(cloud, points, tol: float | None = None) -> np.ndarray | None:
    """Outward unit normal (P, d) of a boundary facet containing each point; zeros for points
    on no facet; ``None`` for a cloud without facets (periodic). Where a point lies on several
    facets (an edge or corner) the facet of largest index is used."""
    if cloud.facets.count == 0:
        return None
    pts = np.ascontiguousarray(points, dtype=float)
    indptr, f = point_facets(cloud, pts, tol)
    normals = np.zeros_like(pts)
    has = np.diff(indptr) > 0
    last = indptr[1:][has] - 1
    normals[has] = cloud.facets.normal[f[last]]
    return normals


def winding_numbers(cloud, points) -> np.ndarray:
    """Generalised winding number (P,) of the boundary surface at points: 1 inside a valid body,
    0 outside, and the number of covering cells where cells overlap. Cost O(P F)."""
    F = cloud.facets
    pts = np.ascontiguousarray(points, dtype=float)
    verts = cloud.X[F.nodes]
    k = F.nodes.shape[1]
    if cloud.dim == 2:
        tri = np.zeros((0, 3), np.int64)
    elif k == 3:
        tri = np.arange(3 * F.count, dtype=np.int64).reshape(-1, 3)
    else:
        # a (possibly non-planar) bilinear quadrilateral as a fan of 4 triangles around its
        # centre point, which lies on the bilinear surface
        verts = np.concatenate([verts, verts.mean(axis=1, keepdims=True)], axis=1)  # (F, 5, 3)
        base = np.arange(F.count, dtype=np.int64)[:, None, None] * 5
        local = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]], dtype=np.int64)
        tri = (base + local[None, :, :]).reshape(-1, 3)
    return _winding_kernel(pts, np.ascontiguousarray(verts), tri)


def hanging_nodes(cloud, tol: float | None = None):
    """Boundary particles lying on a boundary facet that they are not a vertex of.

    Returns
    -------
    particles : (m,) int64 and facets : (m,) int64, one pair per finding (sorted by particle).
    """
    F = cloud.facets
    if F.count == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    bp = cloud.boundary_particles
    indptr, f = point_facets(cloud, cloud.X[bp], tol)
    p = np.repeat(bp, np.diff(indptr))
    incident = np.any(F.nodes[f] == p[:, None], axis=1)
    return p[~incident], f[~incident]


__all__ = ["box_pairs", "facets_near", "point_facets", "boundary_normals", "winding_numbers", "hanging_nodes",
           "facet_boxes", "facet_radius"]
