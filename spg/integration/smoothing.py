"""Stabilized conforming nodal integration (SCNI) over the median-dual sub-cells.

The nodal domain Omega_I of particle I (its median-dual cell) is the union of its
*sub-cells*: in every source-mesh cell touching I, the part that belongs to I (the
multilinear image of a unit box whose corners are I, edge midpoints, face centroids and the
cell centroid; see :mod:`spg.geometry.dualcell`). Strains are smoothed over each sub-cell S and over
each nodal domain by the divergence theorem (Chen, Wu, Yoon, You 2001, IJNME 50:435):

    grad~Psi_J(S) = (1/|S|) int_{dS} Psi_J n dA,
    grad~Psi_J(I) = (1/|Omega_I|) int_{dOmega_I} Psi_J n dA,

with Gauss points on the faces (one per straight edge in 2D, 2 x 2 per bilinear face in 3D:
exact for the linear part of Psi, so linear fields give their exact gradient). Interior faces
are evaluated once and enter the two cells they separate with opposite signs, so
``sum_I |Omega_I| grad~Psi_J(I)`` equals the boundary integral of ``Psi_J n`` for every J:
the linear integration constraint (and the linear patch test) holds by construction on any
particle set, and the stiffness is symmetric.

The energy is (Puso, Chen, Zywicz, Elmer 2008, IJNME 74:416, modified SCNI, with the
multiple-stress-point idea of the SPG method):

    sum_I |Omega_I| eps~_I : C : eps~_I
      + beta sum_S |S| (eps~_S - eps~_I(S)) : C_stab : (eps~_S - eps~_I(S)),

so in the integration seam the nodal domains are consistency points and the sub-cells are
stabilization points anchored at their particle. Values at the nodal points (for mass and
body forces) are the shape functions at the nodal points of :func:`spg.integration.nodal_points`.
"""
from __future__ import annotations

import time
from functools import lru_cache

import numpy as np

from .kernels import faces as _nb_faces
from .kernels import smoothing as _nb_smoothing
from ..geometry.dualcell import (BOX_CORNERS, CELL_DIM, CELL_NV, LOCAL_FACES, box_shape, gauss_unit,
                                 subcell_corner_weights, unique_rows)
from .cells import cell_coordinates, wrap
from .points import IntegrationPoints, STABILIZATION
from ..core.errors import MeshError
from .rules import nodal_points
from ..approximation.shape import ShapeFunctions

#: Gauss points per direction on a sub-cell face: 2D edges are straight (1 point is exact for
#: linear integrands); 3D faces are bilinear patches (2 x 2 points integrate x n dA exactly).
FACE_ORDER = {2: 1, 3: 2}
#: A 3D sub-cell face counts as planar (one point at its area centroid) when its fourth corner
#: lies within this fraction of the face size (cubed, as a volume) of the plane of the others.
PLANAR_TOL = 1e-12


@lru_cache(maxsize=None)
def local_faces(cell_type: str):
    """Local face table of the sub-cells of one cell type.

    Returns
    -------
    interior : list of ((s, k, side), (s2, k2, side2)) pairs of sub-cell faces that coincide
        inside the cell (they separate the sub-cells of two different vertices).
    on_cell_face : dict (s, k, side) -> local cell face index (the sub-cell face lies on it).
    """
    d, nv = CELL_DIM[cell_type], CELL_NV[cell_type]
    W = subcell_corner_weights(cell_type)
    R = BOX_CORNERS[d]
    faces_of_cell = [set(f) for f in LOCAL_FACES[cell_type]]
    on_cell_face, interior_keys = {}, {}
    for s in range(nv):
        a0 = int(np.argmax(W[s, :, s]))  # the corner that is the vertex itself
        for k in range(d):
            for side in (0, 1):
                corners = np.flatnonzero(R[:, k] == side)
                rows = W[s, corners]
                if side == R[a0, k]:
                    support = set(np.flatnonzero(np.abs(rows).sum(axis=0) > 1e-12))
                    f = [i for i, fs in enumerate(faces_of_cell) if support <= fs]
                    if len(f) != 1:
                        raise AssertionError(f"sub-cell face of {cell_type} on {len(f)} cell faces")
                    on_cell_face[(s, k, side)] = f[0]
                else:
                    key = tuple(sorted(tuple(np.round(r * 6).astype(int)) for r in rows))
                    interior_keys.setdefault(key, []).append((s, k, side))
    interior = []
    for key, members in interior_keys.items():
        if len(members) != 2:
            raise AssertionError(f"interior sub-cell face of {cell_type} shared by {len(members)}")
        interior.append((members[0], members[1]))
    return interior, on_cell_face


def _face_rule(d: int, k: int, side: int):
    """Parametric points (q, d) and reference weights (q,) on face (k, side) of the unit box."""
    x, w = gauss_unit(FACE_ORDER[d])
    others = [j for j in range(d) if j != k]
    grids = np.meshgrid(*([x] * (d - 1)), indexing="ij")
    wg = np.meshgrid(*([w] * (d - 1)), indexing="ij")
    xi = np.empty((grids[0].size, d))
    xi[:, k] = side
    for j, g in zip(others, grids):
        xi[:, j] = g.ravel()
    return xi, np.prod(np.stack([g.ravel() for g in wg], axis=1), axis=1)


def _face_points(Xsub: np.ndarray, k: int, side: int):
    """Gauss points (E, q, d) and area vectors n dA (E, q, d) of face (k, side) of sub-cells
    with corners Xsub (E, 2^d, d); outward for positively oriented sub-cells (numba kernel:
    ``x = sum_a N_a X_a``, ``J = sum_a X_a dN_a^T``, the cofactor of the face tangents)."""
    E, nb, d = Xsub.shape
    xi, w = _face_rule(d, k, side)
    N, dN = box_shape(xi, d)  # (q, nb), (q, d, nb)
    return _nb_faces.face_points(np.ascontiguousarray(Xsub), N, dN, k, side, w)


def _planar_faces(Xsub: np.ndarray, k: int, side: int) -> tuple[np.ndarray, np.ndarray]:
    """For 3D sub-cell faces: which are planar (E,), and the area centroid (E, d) (the caller
    sums the exact bilinear rule's area vectors for those). On a planar face one point at
    the area centroid integrates linear functions times n dA exactly. A face is planar when
    its fourth corner lies within :data:`PLANAR_TOL` times the size (cubed) of the plane of
    the others; the centroid is the area-weighted mean of the two triangles' centroids."""
    R = BOX_CORNERS[3]
    u, v = (k + 1) % 3, (k + 2) % 3
    corners = [int(np.flatnonzero((R[:, k] == side) & (R[:, u] == cu) & (R[:, v] == cv))[0])
               for cu, cv in ((0, 0), (1, 0), (1, 1), (0, 1))]
    planar, cen, A1, A2 = _nb_faces.planar_faces(np.ascontiguousarray(Xsub), np.array(corners, dtype=np.int64),
                                                 PLANAR_TOL)
    return planar, cen, corners, A1, A2


def _point_vertex_weights(Wc: np.ndarray, k: int, side: int, planar=None, corners=None, A1=None, A2=None):
    """Weights (E, q, nv) of the cell's vertices in the face points of :func:`_face_points` (and,
    on planar 3D faces, in the area centroid of :func:`_planar_faces` at slot 0): the same
    combinations that place the points, applied to the corner weights ``Wc`` (E, 2^d, nv) of
    the sub-cells. On a cell face only that face's vertices have non-zero weights: the point's
    multilinear (quad, hex) or barycentric (tri, tet) coordinates in the cell's facet."""
    E, nb, nv = Wc.shape
    d = {4: 2, 8: 3}[nb]
    xi, _ = _face_rule(d, k, side)
    N, _ = box_shape(xi, d)
    wts = np.einsum("qa,eab->eqb", N, Wc)
    if planar is not None and np.any(planar):
        a, b, c, e = (Wc[:, i] for i in corners)
        cw = ((a + b + c) * A1[:, None] + (a + c + e) * A2[:, None]) / (3.0 * np.maximum(A1 + A2, 1e-300)[:, None])
        wts[planar, 0] = cw[planar]
    return wts


class _Records:
    """Face records with a variable number of points each (flat arrays + offsets)."""

    def __init__(self):
        self.x, self.nda, self.boundary, self.length, self.count, self.npts = [], [], [], [], 0, 0
        self.b_pt, self.b_vert, self.b_w = [], [], []

    def add(self, x: np.ndarray, nda: np.ndarray, Xsub: np.ndarray, k: int, side: int, boundary,
            Wc: np.ndarray | None = None, verts: np.ndarray | None = None) -> np.ndarray:
        """Add E faces (points x, area vectors nda, (E, q, d)); planar 3D faces get one point.
        With the sub-cells' corner weights ``Wc`` (E, 2^d, nv) and cell vertices ``verts`` (E, nv),
        the vertex weights of the points of the boundary faces are kept (:meth:`facet_weights`).
        Returns the record ids (E,)."""
        E, q, d = x.shape
        length = np.full(E, q)
        planar = corners = A1 = A2 = None
        if d == 3:
            planar, cen, corners, A1, A2 = _planar_faces(Xsub, k, side)
            length[planar] = 1
            x = x.copy()
            x[planar, 0] = cen[planar]
            nda = nda.copy()
            nda[planar, 0] = nda[planar].sum(axis=1)
        keep = np.arange(q)[None, :] < length[:, None]
        bnd = np.broadcast_to(boundary, (E,))
        if Wc is not None and bnd.any():
            sel = np.flatnonzero(bnd)
            wts = _point_vertex_weights(Wc[sel], k, side, None if planar is None else planar[sel], corners,
                                        None if A1 is None else A1[sel], None if A2 is None else A2[sel])
            kb = keep[sel]
            start = self.npts + np.concatenate([[0], np.cumsum(length)])[sel]
            self.b_pt.append((start[:, None] + np.arange(q)[None, :])[kb])
            self.b_w.append(wts[kb])
            self.b_vert.append(np.broadcast_to(verts[sel][:, None, :], wts.shape)[kb])
        self.x.append(x[keep])
        self.nda.append(nda[keep])
        self.boundary.append(np.repeat(bnd, length))
        self.length.append(length)
        ids = self.count + np.arange(E)
        self.count += E
        self.npts += int(length.sum())
        return ids

    def arrays(self):
        length = np.concatenate(self.length)
        ptr = np.concatenate([[0], np.cumsum(length)]).astype(np.int64)
        return np.concatenate(self.x), np.concatenate(self.nda), np.concatenate(self.boundary), ptr

    def facet_weights(self, nv: int):
        """Boundary face points (Qb,) with their cell's vertices (Qb, nv) and weights (Qb, nv)."""
        if not self.b_pt:
            return np.zeros(0, np.int64), np.zeros((0, nv), np.int64), np.zeros((0, nv))
        return (np.concatenate(self.b_pt).astype(np.int64), np.concatenate(self.b_vert).astype(np.int64),
                np.concatenate(self.b_w))


def expand(rec: np.ndarray, ptr: np.ndarray):
    """Point indices of the records ``rec`` (flat) and the record slot of each point."""
    length = ptr[rec + 1] - ptr[rec]
    slot = np.repeat(np.arange(rec.size), length)
    start = np.repeat(ptr[rec] - np.concatenate([[0], np.cumsum(length)[:-1]]), length)
    return start + np.arange(slot.size), slot


def smoothing_geometry(cloud):
    """Face records and sub-cells of the cloud's median-dual decomposition.

    Returns a dict with ``xq`` (Q, d) face points and ``nda`` (Q, d) their area vectors,
    ``rec_ptr`` (R+1,) the points of every face record, ``boundary`` (Q,) bool (point on the
    physical boundary), ``sub_rec`` / ``sub_sign`` (S, 2d) the face records of every sub-cell
    (sub-cell ``c * nv + s``) with their orientation, ``sub_parent`` (S,), ``sub_volume`` (S,),
    ``sub_center`` (S, d), ``nodal`` = (particle, record, sign) of the faces on the boundary
    of each nodal domain, and ``facet_point`` (Qb,) the boundary face points with their cell's
    vertices ``facet_vertices`` (Qb, nv) and weights ``facet_weights`` (Qb, nv) (non-zero on the
    facet's vertices only; ``sum w X = x_q``), used by :func:`facet_fallback`.
    """
    ct = cloud.cell_type
    d, nv = CELL_DIM[ct], CELL_NV[ct]
    cells = cloud.cells
    E = cells.shape[0]
    W = subcell_corner_weights(ct)
    Xc = cell_coordinates(cloud)
    Xsub = _nb_faces.subcell_corners(W, np.ascontiguousarray(Xc))  # (E, nv, 2^d, d)
    interior, on_cell_face = local_faces(ct)
    nface = 2 * d
    sub_rec = np.full((E, nv, nface), -1, dtype=np.int64)
    sub_sign = np.zeros((E, nv, nface))
    recs = _Records()
    nodal_par, nodal_rec, nodal_sgn = [], [], []
    # interior faces: one record per cell and pair, + for the first sub-cell, - for the second
    for (s, k, side), (s2, k2, side2) in interior:
        x, nda = _face_points(Xsub[:, s], k, side)
        rec = recs.add(x, nda, Xsub[:, s], k, side, False)
        sub_rec[:, s, 2 * k + side] = rec
        sub_sign[:, s, 2 * k + side] = 1.0
        sub_rec[:, s2, 2 * k2 + side2] = rec
        sub_sign[:, s2, 2 * k2 + side2] = -1.0
        nodal_par += [cells[:, s], cells[:, s2]]
        nodal_rec += [rec, rec]
        nodal_sgn += [np.ones(E), -np.ones(E)]
    # faces on the cells' faces: matched across cells by (global face, vertex)
    lf = LOCAL_FACES[ct]
    keys = sorted(on_cell_face)
    gnodes = np.sort(cells[:, lf], axis=2).reshape(E * lf.shape[0], -1)  # (E*F, k)
    faces, gface = unique_rows(gnodes, return_inverse=True)
    gface = gface.reshape(E, lf.shape[0])
    sub_keys = np.stack([gface[:, on_cell_face[key]] * cloud.n + cells[:, key[0]] for key in keys], axis=1)
    flat = sub_keys.reshape(-1)  # order: cell-major, then local key
    uniq, first, inverse, counts = np.unique(flat, return_index=True, return_inverse=True, return_counts=True)
    if counts.max(initial=0) > 2:
        raise MeshError("a cell face is shared by more than two cells (non-manifold mesh); the median-dual "
                        "sub-cells cannot be matched")
    c_first, j_first = np.divmod(first, len(keys))
    rec_of_unique = np.empty(uniq.size, dtype=np.int64)
    rec_face = []
    for j, (s, k, side) in enumerate(keys):
        sel = np.flatnonzero(j_first == j)
        if sel.size == 0:
            continue
        Xs = Xsub[c_first[sel], s]
        x, nda = _face_points(Xs, k, side)
        rec_of_unique[sel] = recs.add(x, nda, Xs, k, side, counts[sel] == 1,
                                      Wc=np.broadcast_to(W[s], (sel.size,) + W[s].shape), verts=cells[c_first[sel]])
        rec_face.append((rec_of_unique[sel], uniq[sel] // cloud.n))
    owner = np.zeros(flat.size, dtype=bool)
    owner[first] = True
    rec_all = rec_of_unique[inverse].reshape(E, len(keys))
    sgn_all = np.where(owner, 1.0, -1.0).reshape(E, len(keys))
    for j, (s, k, side) in enumerate(keys):
        sub_rec[:, s, 2 * k + side] = rec_all[:, j]
        sub_sign[:, s, 2 * k + side] = sgn_all[:, j]
    xq, nda, boundary, rec_ptr = recs.arrays()
    once = counts == 1
    nodal_par.append(cells[:, [k[0] for k in keys]].reshape(-1)[first[once]])
    nodal_rec.append(rec_of_unique[once])
    nodal_sgn.append(np.ones(int(once.sum())))
    sub_rec = sub_rec.reshape(E * nv, nface)
    sub_sign = sub_sign.reshape(E * nv, nface)
    # sub-cell volumes by the divergence theorem with the same face rule (exact), relative to
    # the sub-cell's vertex to limit round-off
    xv = Xc.reshape(E * nv, d)
    pts, slot = expand(sub_rec.reshape(-1), rec_ptr)
    sc = slot // nface
    rel = xq[pts] - xv[sc]
    if cloud.period is not None:  # a shared face may have been built from the other image of the torus
        rel -= cloud.period * np.round(rel / cloud.period)
    contrib = np.einsum("pd,pd->p", rel, nda[pts]) * sub_sign.reshape(-1)[slot]
    vol = np.bincount(sc, weights=contrib, minlength=E * nv) / d
    if np.any(vol <= 0):
        bad = int(np.flatnonzero(vol <= 0)[0])
        raise MeshError(f"median-dual sub-cell {bad % nv} of cell {bad // nv} has non-positive volume {vol[bad]:.3e}")
    b_pt, b_vert, b_w = recs.facet_weights(nv)
    face_of_rec = np.full(recs.count, -1, dtype=np.int64)
    for r, f in rec_face:
        face_of_rec[r] = f
    return {
        "faces": faces, "face_of_rec": face_of_rec, "facet_point": b_pt, "facet_vertices": b_vert,
        "facet_weights": b_w,
        "xq": xq, "nda": nda, "rec_ptr": rec_ptr, "boundary": boundary, "sub_rec": sub_rec,
        "sub_sign": sub_sign, "sub_parent": cells.reshape(-1).astype(np.int64), "sub_volume": vol,
        "sub_center": Xsub.mean(axis=2).reshape(E * nv, d),
        "nodal": (np.concatenate(nodal_par).astype(np.int64), np.concatenate(nodal_rec),
                  np.concatenate(nodal_sgn)),
    }


def facet_fallback(sf, g):
    """Replace the rows of the boundary face points where the GMF facet evaluation failed by the
    facet's own interpolation of its vertex particles (bilinear on a quad facet, barycentric on
    a triangle, linear on a 2D edge: the weights of :func:`smoothing_geometry`).

    A facet point of a warped (non-planar) deformed boundary quad can lie outside the local hull
    of its neighbours with none of them in its tangent plane, and the convex approximation has
    no solution there. The facet weights are non-negative, sum to one and reproduce the point
    (``sum_a w_a X_a = x_q`` to round-off), so the smoothed gradients built from them keep linear
    exactness, and the divergence identity holds whatever the values. Points where GMF succeeded
    keep their rows bit for bit. Returns ``(sf, number of replaced points)``."""
    status = sf.status
    fp = g["facet_point"]
    failed = np.flatnonzero(status[fp] != 0) if status is not None else np.zeros(0, np.int64)
    sf = ShapeFunctions(sf.indptr, sf.indices, sf.values, sf.gradients, sf.n_particles)
    if failed.size == 0:
        return sf, 0
    failed = failed[np.argsort(fp[failed], kind="stable")]  # rows in increasing order
    rows = fp[failed]
    verts, wts = g["facet_vertices"][failed], g["facet_weights"][failed]
    nz = wts != 0.0
    order = np.argsort(np.where(nz, verts, np.iinfo(np.int64).max), axis=1, kind="stable")
    verts = np.take_along_axis(verts, order, axis=1)
    wts = np.take_along_axis(wts, order, axis=1)
    nz = np.take_along_axis(nz, order, axis=1)
    P = sf.n_points
    length = np.diff(sf.indptr)
    new_len = length.copy()
    new_len[rows] = nz.sum(axis=1)
    indptr = np.concatenate([[0], np.cumsum(new_len)]).astype(np.int64)
    keep_row = np.ones(P, dtype=bool)
    keep_row[rows] = False
    old_mask = np.repeat(keep_row, length)
    new_mask = np.repeat(keep_row, new_len)
    indices = np.empty(int(indptr[-1]), dtype=np.int64)
    values = np.empty(int(indptr[-1]))
    indices[new_mask] = sf.indices[old_mask]
    values[new_mask] = sf.values[old_mask]
    indices[~new_mask] = verts[nz]  # rows in increasing order, each row's entries sorted
    values[~new_mask] = wts[nz]
    if sf.gradients.shape[0]:
        raise AssertionError("facet fallback needs a values-only evaluation")
    return ShapeFunctions(indptr, indices, values, sf.gradients, sf.n_particles), int(rows.size)


def smoothed_points(disc) -> IntegrationPoints:
    """The SCNI integration seam of a discretization (see the module docstring)."""
    cloud = disc.cloud
    N, d = cloud.n, cloud.dim
    t0 = time.perf_counter()
    g = disc.smoothing_geometry
    xq, nda, rec_ptr = g["xq"], g["nda"], g["rec_ptr"]
    Q = xq.shape[0]
    t1 = time.perf_counter()
    # shape-function values at the face points and the nodal points (no gradients needed)
    x0 = nodal_points(cloud, disc.options.nodal_points)
    pts = np.concatenate([xq, x0], axis=0)
    nrm = np.zeros_like(pts)
    b = g["boundary"]
    nrm[:Q][b] = nda[b] / np.linalg.norm(nda[b], axis=1)[:, None]
    tol = np.zeros(pts.shape[0], dtype=bool)
    tol[g["facet_point"]] = True
    sf = disc.timed_evaluate(wrap(cloud, pts), gradients=False, normals=nrm, tolerate=tol)
    sf, n_fallback = facet_fallback(sf, g)
    t2 = time.perf_counter()
    Vsub = g["sub_volume"]
    V = np.bincount(g["sub_parent"], weights=Vsub, minlength=N)
    # nodal targets: the value point, then the points of the faces on the nodal domain's boundary
    par, rec, sgn = g["nodal"]
    order = np.argsort(par, kind="stable")
    par, rec, sgn = par[order], rec[order], sgn[order]
    fpts, fslot = expand(rec, rec_ptr)
    fpar = par[fslot]
    n_face = np.bincount(fpar, minlength=N)
    nod_ptr = np.concatenate([[0], np.cumsum(n_face + 1)]).astype(np.int64)
    n_ent = int(nod_ptr[-1])
    e_pt = np.empty(n_ent, dtype=np.int64)
    e_w = np.zeros((n_ent, d))
    e_c = np.zeros(n_ent)
    e_pt[nod_ptr[:-1]] = Q + np.arange(N)
    e_c[nod_ptr[:-1]] = 1.0
    face_slots = np.ones(n_ent, dtype=bool)
    face_slots[nod_ptr[:-1]] = False
    e_pt[face_slots] = fpts  # fpar is sorted, so the face entries fill the slots in order
    e_w[face_slots] = sgn[fslot, None] * nda[fpts] / V[fpar, None]
    # sub-cell targets, sorted by particle
    sorder = np.argsort(g["sub_parent"], kind="stable")
    srec = g["sub_rec"][sorder]
    ssgn = g["sub_sign"][sorder]
    S = srec.shape[0]
    spts, sslot = expand(srec.reshape(-1), rec_ptr)
    ssub = sslot // srec.shape[1]
    s_w = ssgn.reshape(-1)[sslot, None] * nda[spts] / Vsub[sorder][ssub, None]
    s_ptr = n_ent + np.concatenate([[0], np.cumsum(np.bincount(ssub, minlength=S))])
    t_ptr = np.concatenate([nod_ptr, s_ptr[1:]]).astype(np.int64)
    t_pt = np.concatenate([e_pt, spts]).astype(np.int64)
    t_w = np.ascontiguousarray(np.concatenate([e_w, s_w]))
    t_c = np.concatenate([e_c, np.zeros(spts.size)])
    indptr, indices, values, grads = _nb_smoothing.smoothed_rows(t_ptr, t_pt, t_w, t_c, sf.indptr, sf.indices,
                                                                  sf.values)
    t3 = time.perf_counter()
    disc.timings["smoothing_geometry"] = t1 - t0
    disc.timings["smoothing"] = t3 - t2
    disc.counts["face_points"] = int(Q)
    disc.counts["facet_fallback_points"] = int(n_fallback)
    sub_parent = g["sub_parent"][sorder]
    P = N + S
    role = np.zeros(P, dtype=np.int8)
    role[N:] = STABILIZATION
    parent = np.concatenate([np.arange(N), sub_parent])
    return IntegrationPoints(
        x=np.concatenate([x0, g["sub_center"][sorder]]), weight=np.concatenate([V, Vsub[sorder]]), role=role,
        parent=parent, anchor=parent.copy(), cons_ptr=np.arange(N + 1, dtype=np.int64),
        stab_ptr=np.concatenate([[0], np.cumsum(np.bincount(sub_parent, minlength=N))]).astype(np.int64),
        indptr=indptr, indices=indices, values=values, trial=grads, test=grads, petrov=False,
        stab_values=False, n_particles=N)


def boundary_rule(disc):
    """The smoothing's own quadrature of the physical boundary: ``(facet, x, n, w)`` with the
    boundary facet index of every point (Q,), the points (Q, d), unit outward normals (Q, d)
    and weights (Q,) (areas). Loads integrated with it are consistent with the smoothed
    gradients, so the traction patch test passes to round-off."""
    cloud = disc.cloud
    g = disc.smoothing_geometry
    d = cloud.dim
    rec = np.flatnonzero(g["face_of_rec"] >= 0)
    pts, slot = expand(rec, g["rec_ptr"])
    keep = g["boundary"][pts]
    pts, slot = pts[keep], slot[keep]
    face_rows = g["faces"][g["face_of_rec"][rec[slot]]]
    F = cloud.facets
    fac_rows = np.sort(F.nodes, axis=1)
    allrows = np.concatenate([fac_rows, face_rows], axis=0)
    _, inv = unique_rows(allrows, return_inverse=True)
    inv = inv.reshape(-1)
    lookup = np.full(inv.max(initial=-1) + 1, -1, dtype=np.int64)
    lookup[inv[: F.count]] = np.arange(F.count)
    facet = lookup[inv[F.count:]]
    if np.any(facet < 0):
        raise MeshError("a boundary sub-face of the smoothing lies on no boundary facet of the cloud")
    nda = g["nda"][pts]
    w = np.linalg.norm(nda, axis=1)
    return facet, wrap(cloud, g["xq"][pts]), nda / w[:, None], w
