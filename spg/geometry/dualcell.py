"""Geometry kernels behind :mod:`spg.geometry.particles` (private).

Median-dual sub-cells of the four supported linear cell types, their exact moments, the
Jacobian checks used to validate cells, the per-particle nodal spacing, and the boundary
facets with their Gauss rules.

Conventions
-----------
Cell node orderings (the ones stored in :attr:`spg.geometry.particles.ParticleCloud.cells`):

* ``"tri"``  (3 nodes) and ``"tet"`` (4 nodes): any order; a cell is *positive* when
  ``det[x1 - x0, x2 - x0(, x3 - x0)] > 0``.
* ``"quad"`` (4 nodes): counter-clockwise, reference corners (0,0), (1,0), (1,1), (0,1)
  (scikit-fem and meshio/VTK agree).
* ``"hex"`` (8 nodes): meshio/VTK order, reference corners (0,0,0), (1,0,0), (1,1,0),
  (0,1,0), (0,0,1), (1,0,1), (1,1,1), (0,1,1).

Every median-dual sub-cell (the part of a cell that belongs to one of its vertices) is
represented as the bilinear (2D) / trilinear (3D) image of the unit square/cube whose
2**d corners are fixed convex combinations of the cell's vertices (vertex, edge midpoints,
face centroids, cell centroid). For quads/hexes this is the image of the reference
quadrant/octant under the cell's own multilinear map; for triangles/tetrahedra the image
is the planar-faced polygon/polyhedron ``{lambda_s >= lambda_j for all j}`` (barycentric
coordinates ``lambda``).

Exact moment computations (:func:`dual_moments`, ``method="auto"``):

* triangles/tetrahedra: the sub-cell is an affine image of a fixed reference sub-cell, so
  its moments are fixed linear/quadratic forms of the vertex coordinates (the constant
  forms come from :func:`simplex_reference`);
* quads: the sub-cells are planar quadrilaterals, integrated with the polygon (Green's
  theorem) moment formulas;
* hexes: 3 x 3 x 3 Gauss-Legendre points per octant (exact: the integrands have degree
  <= 4 per direction), with sum-factorised evaluation on the 6 x 6 x 6 tensor grid and
  det J interpolated exactly from its values at {0, 1/2, 1}^3.

``method="gauss"`` integrates every sub-cell directly with tensor Gauss-Legendre on its
multilinear map; it is slower and serves as an independent check.

All lengths are in the units of the input coordinates; volumes in length**d.
"""
from __future__ import annotations

from math import factorial

import numpy as np

CELL_DIM = {"tri": 2, "quad": 2, "tet": 3, "hex": 3}
CELL_NV = {"tri": 3, "quad": 4, "tet": 4, "hex": 8}
SIMPLEX = {"tri": True, "quad": False, "tet": True, "hex": False}

#: Local edges (for the nodal spacing): tri 3, quad 4 (no diagonals), tet 6, hex 12.
LOCAL_EDGES = {
    "tri": np.array([[0, 1], [1, 2], [2, 0]]),
    "quad": np.array([[0, 1], [1, 2], [2, 3], [3, 0]]),
    "tet": np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]),
    "hex": np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4],
                     [0, 4], [1, 5], [2, 6], [3, 7]]),
}

#: Local faces, ordered so that for a positive cell the right-hand rule gives the outward
#: normal (2D: edge (a, b) has outward normal rot(-90 deg)(x_b - x_a)).
LOCAL_FACES = {
    "tri": np.array([[0, 1], [1, 2], [2, 0]]),
    "quad": np.array([[0, 1], [1, 2], [2, 3], [3, 0]]),
    "tet": np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]),
    "hex": np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6],
                     [3, 0, 4, 7]]),
}

#: Node permutation that reverses the orientation of a cell.
FLIP = {
    "tri": np.array([0, 2, 1]),
    "quad": np.array([0, 3, 2, 1]),
    "tet": np.array([0, 1, 3, 2]),
    "hex": np.array([0, 3, 2, 1, 4, 7, 6, 5]),
}

BOX_CORNERS = {
    2: np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float),
    3: np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                 [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float),
}

#: Gauss-Legendre points per direction that integrate the sub-cell moments exactly: in 2D
#: the integrand (X - X_s)(X - X_s)^T det J has degree 3 per parametric direction, in 3D 4.
EXACT_ORDER = {2: 2, 3: 3}

# Degree-4, 6-point rule on a triangle (Dunavant 1985): barycentric points, weights sum to 1.
_A1, _W1 = 0.445948490915964886319, 0.223381589678011465944
_A2, _W2 = 0.091576213509770743460, 0.109951743655321867389
TRI_RULE_BARY = np.array([
    [_A1, _A1, 1 - 2 * _A1], [_A1, 1 - 2 * _A1, _A1], [1 - 2 * _A1, _A1, _A1],
    [_A2, _A2, 1 - 2 * _A2], [_A2, 1 - 2 * _A2, _A2], [1 - 2 * _A2, _A2, _A2],
])
TRI_RULE_W = np.array([_W1, _W1, _W1, _W2, _W2, _W2])


# --------------------------------------------------------------------------------------
# reference-element building blocks
# --------------------------------------------------------------------------------------
def gauss_unit(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre rule on [0, 1].

    Returns
    -------
    x, w : (n,) float64
        Points and weights (``w.sum() == 1``).
    """
    x, w = np.polynomial.legendre.leggauss(int(n))
    return 0.5 * (x + 1.0), 0.5 * w


def gauss_box(n: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss-Legendre rule on the unit square/cube.

    Returns
    -------
    xi : (n**d, d) float64
        Points (first coordinate fastest).
    w : (n**d,) float64
        Weights (sum 1).
    """
    x, w = gauss_unit(n)
    grids = np.meshgrid(*([x] * d), indexing="ij")
    wgrids = np.meshgrid(*([w] * d), indexing="ij")
    xi = np.stack([g.ravel(order="F") for g in grids], axis=1)
    ww = np.prod(np.stack([g.ravel(order="F") for g in wgrids], axis=1), axis=1)
    return xi, ww


def box_shape(xi: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Multilinear shape functions of the unit square/cube in the standard corner order.

    Parameters
    ----------
    xi : (G, d) float64
        Parametric points in [0, 1]**d.
    d : int
        Dimension (2 or 3).

    Returns
    -------
    N : (G, 2**d) float64
        Shape function values.
    dN : (G, d, 2**d) float64
        ``dN[g, k, a] = dN_a / dxi_k``.
    """
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    r = BOX_CORNERS[d]
    f = np.where(r[None, :, :] == 1, xi[:, None, :], 1.0 - xi[:, None, :])  # (G, nb, d)
    sgn = np.where(r == 1, 1.0, -1.0)  # (nb, d)
    N = np.prod(f, axis=2)
    dN = np.empty((xi.shape[0], d, r.shape[0]))
    for k in range(d):
        others = np.prod(np.delete(f, k, axis=2), axis=2)
        dN[:, k, :] = sgn[None, :, k] * others
    return N, dN


def _parity(perm) -> int:
    perm = list(perm)
    sign = 1
    for i in range(len(perm)):
        while perm[i] != i:
            j = perm[i]
            perm[i], perm[j] = perm[j], perm[i]
            sign = -sign
    return sign


def subcell_corner_weights(cell_type: str) -> np.ndarray:
    """Sub-cell corners as convex combinations of the cell's vertices.

    Returns
    -------
    W : (nv, 2**d, nv) float64
        ``W[s, a, b]``: weight of cell vertex ``b`` in corner ``a`` (standard box order) of
        the sub-cell of vertex ``s``. For a positive cell every sub-cell map is positive.
    """
    d, nv = CELL_DIM[cell_type], CELL_NV[cell_type]
    W = np.empty((nv, 2 ** d, nv))
    if not SIMPLEX[cell_type]:
        R = BOX_CORNERS[d]
        for s in range(nv):
            lower = 0.5 * R[s]  # sub-box [lower, lower + 1/2]^d of the reference cell
            W[s] = box_shape(lower + 0.5 * R, d)[0]
        return W
    E = np.eye(nv)
    for s in range(nv):
        others = [v for v in range(nv) if v != s]
        if _parity([s] + others) < 0:
            others[-2], others[-1] = others[-1], others[-2]
        if d == 2:
            j, k = others
            rows = [E[s], (E[s] + E[j]) / 2, np.full(nv, 1.0 / 3.0), (E[s] + E[k]) / 2]
        else:
            j, k, l = others
            rows = [E[s], (E[s] + E[j]) / 2, (E[s] + E[j] + E[k]) / 3, (E[s] + E[k]) / 2,
                    (E[s] + E[l]) / 2, (E[s] + E[j] + E[l]) / 3, np.full(nv, 0.25),
                    (E[s] + E[k] + E[l]) / 3]
        W[s] = np.array(rows)
    return W


def subcell_quadrature(cell_type: str, order: int):
    """Gauss rule on every sub-cell expressed through the cell's vertices.

    Returns
    -------
    w : (G,) float64
        Weights on the unit box (G = order**d).
    WX : (nv, G, nv) float64
        ``X(s, g) = sum_b WX[s, g, b] x_b`` is Gauss point ``g`` of the sub-cell of ``s``.
    WD : (nv, G, d, nv) float64
        ``dX/dxi_k (s, g) = sum_b WD[s, g, k, b] x_b`` (sub-cell Jacobian columns).
    """
    d = CELL_DIM[cell_type]
    xi, w = gauss_box(order, d)
    N, dN = box_shape(xi, d)
    W = subcell_corner_weights(cell_type)
    WX = np.einsum("ga,sab->sgb", N, W)
    WD = np.einsum("gka,sab->sgkb", dN, W)
    return w, WX, WD


def _det(J: np.ndarray, d: int) -> np.ndarray:
    """Determinant over the two axes ``J[k, i, ...]`` (first two axes)."""
    if d == 2:
        return J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    return (J[0, 0] * (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1])
            - J[0, 1] * (J[1, 0] * J[2, 2] - J[1, 2] * J[2, 0])
            + J[0, 2] * (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]))


_SIMPLEX_REF: dict = {}


def simplex_reference(cell_type: str):
    """Moments of the sub-cells of the reference simplex, per unit cell volume.

    Returns
    -------
    v : (nv,) float64
        ``|Omega_s| / |T|`` (= 1/(d+1)).
    p : (nv, nv) float64
        ``p[s, a] = int_{Omega_s} lambda_a / |T|``.
    Q : (nv, nv, nv) float64
        ``Q[s, a, b] = int_{Omega_s} lambda_a lambda_b / |T|``.
    """
    if cell_type in _SIMPLEX_REF:
        return _SIMPLEX_REF[cell_type]
    d, nv = CELL_DIM[cell_type], CELL_NV[cell_type]
    xref = np.vstack([np.zeros(d), np.eye(d)])  # (nv, d)
    w, WX, WD = subcell_quadrature(cell_type, 3)
    J = np.einsum("sgkb,bi->kisg", WD, xref)
    wdet = w[None, :] * _det(J, d)  # (nv, G), positive
    vol_ref = 1.0 / factorial(d)
    v = wdet.sum(axis=1) / vol_ref
    p = np.einsum("sg,sga->sa", wdet, WX) / vol_ref
    Q = np.einsum("sg,sga,sgb->sab", wdet, WX, WX) / vol_ref
    _SIMPLEX_REF[cell_type] = (v, p, Q)
    return _SIMPLEX_REF[cell_type]


# --------------------------------------------------------------------------------------
# accumulation helpers
# --------------------------------------------------------------------------------------
def _accumulate(out: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """``out[index[i]] += values[i]`` (1D ``out``), with a bincount over the index range."""
    if index.size == 0:
        return
    lo = int(index.min())
    hi = int(index.max()) + 1
    out[lo:hi] += np.bincount(index - lo, weights=values, minlength=hi - lo)


def _sym_pairs(d: int):
    return [(i, j) for i in range(d) for j in range(i, d)]


# --------------------------------------------------------------------------------------
# dual-cell moments
# --------------------------------------------------------------------------------------
def simplex_signed_volumes(x: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed volumes of triangles/tetrahedra.

    Parameters
    ----------
    x : (N, d) float64
        Node coordinates.
    cells : (E, d+1) int
        Connectivity.

    Returns
    -------
    (E,) float64
        ``det[x1 - x0, ..., xd - x0] / d!`` (length**d).
    """
    d = x.shape[1]
    x0 = x[cells[:, 0]]
    A = [x[cells[:, k + 1]] - x0 for k in range(d)]  # A[k] (E, d)
    J = np.array([[A[k][:, i] for i in range(d)] for k in range(d)])
    return _det(J, d) / factorial(d)


_CORNER_NEIGHBOURS = {
    # right-handed neighbour triples / pairs of each corner of the reference box
    2: np.array([[1, 3], [2, 0], [3, 1], [0, 2]]),
    3: np.array([[1, 3, 4], [2, 0, 5], [3, 1, 6], [0, 2, 7],
                 [7, 5, 0], [4, 6, 1], [5, 7, 2], [6, 4, 3]]),
}


def box_corner_dets(x: np.ndarray, cells: np.ndarray, d: int) -> np.ndarray:
    """Jacobian determinants of the bilinear/trilinear map at the cell corners.

    Parameters
    ----------
    x : (N, d) float64
        Node coordinates (length).
    cells : (E, 2**d) int
        Quad (counter-clockwise) or hex (VTK order) connectivity.
    d : int
        Dimension.

    Returns
    -------
    (E, 2**d) float64
        ``det dX/dxi`` at each reference corner (length**d per unit parametric volume);
        all positive for a valid, positively oriented cell.
    """
    nbr = _CORNER_NEIGHBOURS[d]
    xc = [np.ascontiguousarray(x[:, i])[cells] for i in range(d)]  # d x (E, nb)
    out = np.empty((cells.shape[0], 2 ** d))
    for a in range(2 ** d):
        e = [[xc[i][:, nbr[a, k]] - xc[i][:, a] for i in range(d)] for k in range(d)]  # e[k][i]
        if d == 2:
            out[:, a] = e[0][0] * e[1][1] - e[0][1] * e[1][0]
        else:
            out[:, a] = (e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1])
                         - e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0])
                         + e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]))
    return out


def _lagrange2(t: np.ndarray, j: int) -> np.ndarray:
    """Quadratic Lagrange polynomial of node j of {0, 1/2, 1} on [0, 1]."""
    if j == 0:
        return 2.0 * (t - 0.5) * (t - 1.0)
    if j == 1:
        return -4.0 * t * (t - 1.0)
    return 2.0 * t * (t - 0.5)


def dual_moments(x: np.ndarray, cells: np.ndarray, cell_type: str, index: np.ndarray | None = None,
                 n_out: int | None = None, method: str = "auto", order: int | None = None):
    """Exact moments of the median-dual nodal domains, accumulated per (folded) node.

    For every vertex ``s`` of every cell the integrals over its sub-cell of ``1``,
    ``(X - x_s)`` and ``(X - x_s)(X - x_s)^T`` (relative to the vertex's own position, so
    the result is translation invariant) are added to node ``index[e, s]``. Integrals use
    the *signed* Jacobian: they come out negative for negatively oriented cells (the caller
    validates the orientation and negates for a consistently negative mesh).

    Parameters
    ----------
    x : (N, d) float64
        Node coordinates (length).
    cells : (E, nv) int
        Connectivity (see module docstring for the orderings).
    cell_type : str
        ``"tri"``, ``"quad"``, ``"tet"`` or ``"hex"``.
    index : (E, nv) int, optional
        Node that receives each sub-cell (default ``cells``; a folded map for periodic clouds).
    n_out : int, optional
        Number of output nodes (default ``N``).
    method : {"auto", "gauss"}
        ``"auto"``: closed forms for triangles/tetrahedra (fixed quadratic forms of the
        vertex coordinates) and quads (polygon moment formulas of the planar sub-quads);
        for hexes 3x3x3 Gauss points per octant with det J interpolated exactly from 27
        nodal values (see :func:`hex_reference`). ``"gauss"``: direct tensor Gauss-Legendre
        quadrature on the multilinear map of every sub-cell for every cell type (slower; an
        independent check).
    order : int, optional
        Gauss-Legendre points per direction for ``method="gauss"`` (default: the exact
        order, 2 in 2D, 3 in 3D).

    Returns
    -------
    V : (n_out,) float64
        Volumes (length**d).
    S1 : (n_out, d) float64
        First moments about the node (length**(d+1)).
    S2 : (n_out, d, d) float64
        Second moments about the node (length**(d+2)).
    jac_min, jac_max : (E,) float64
        Smallest and largest signed Jacobian determinant seen in each cell. Simplices: the
        signed cell volume. Quads: ``det dX/dxi`` at the corners (exact extremes: it is
        bilinear). Hexes: ``det dX/dxi`` at the corners, edge midpoints, face centres,
        centre and the sub-cell Gauss points (``method="gauss"``: corners and sub-cell Gauss
        points).
    """
    x = np.asarray(x, dtype=float)
    cells = np.asarray(cells)
    d = CELL_DIM[cell_type]
    if index is None:
        index = cells
    if n_out is None:
        n_out = x.shape[0]
    V = np.zeros(n_out)
    S1 = np.zeros((n_out, d))
    S2 = np.zeros((n_out, d, d))
    if cells.shape[0] == 0:
        return V, S1, S2, np.zeros(0), np.zeros(0)
    if method == "gauss":
        out = _gauss_moments(x, cells, cell_type, index, V, S1, S2, order)
    elif method != "auto":
        raise ValueError(f"unknown method {method!r}")
    elif SIMPLEX[cell_type]:
        out = _simplex_moments(x, cells, cell_type, index, V, S1, S2)
    elif cell_type == "quad":
        out = _quad_moments(x, cells, index, V, S1, S2)
    else:
        out = _hex_moments(x, cells, index, V, S1, S2)
    _symmetrize(S2)
    return out


def _chunks(E: int, per_elem: int):
    """Element ranges of bounded working memory (about 4e6 doubles per temporary)."""
    chunk = max(256, int(4_000_000 // max(per_elem, 1)))
    for start in range(0, E, chunk):
        yield start, min(E, start + chunk)


def _local_coords(x: np.ndarray, cells: np.ndarray):
    """Vertex coordinates relative to the cell's vertex mean, component-major.

    Returns
    -------
    (nv, d, Ec) float64
        ``y[a, i, e] = x[cells[e, a], i] - mean_b x[cells[e, b], i]`` (length).
    """
    xe = x[cells]  # (Ec, nv, d)
    y = xe - xe.mean(axis=1, keepdims=True)
    return np.ascontiguousarray(y.transpose(1, 2, 0))


def _add_shifted(V, S1, S2, idx, v, m1, m2, y):
    """Shift sub-cell moments from the cell's vertex mean to the vertex and accumulate.

    ``v`` (nv, Ec), ``m1`` (nv, d, Ec) and ``m2[(i, j)]`` (nv, Ec) are moments about the
    vertex mean; ``y`` (nv, d, Ec) the vertices relative to it; ``idx`` (nv * Ec,) targets.
    """
    d = y.shape[1]
    _accumulate(V, idx, v.ravel())
    for i in range(d):
        _accumulate(S1[:, i], idx, (m1[:, i] - v * y[:, i]).ravel())
    for i, j in _sym_pairs(d):
        val = m2[(i, j)] - m1[:, i] * y[:, j] - y[:, i] * m1[:, j] + v * y[:, i] * y[:, j]
        _accumulate(S2[:, i, j], idx, val.ravel())


def _simplex_moments(x, cells, cell_type, index, V, S1, S2):
    d, nv = CELL_DIM[cell_type], CELL_NV[cell_type]
    vref, p, Q = simplex_reference(cell_type)
    Qm = Q.reshape(nv, nv * nv)
    E = cells.shape[0]
    vol_all = np.empty(E)
    for start, stop in _chunks(E, nv * d * 12 + nv * nv * 6):
        c = cells[start:stop]
        y = _local_coords(x, c)  # (nv, d, Ec), X - xbar = sum_a lambda_a y_a
        A = y[1:] - y[:1]  # (d, d, Ec): rows x_k - x_0
        vol = _det(A, d) / factorial(d)
        vol_all[start:stop] = vol
        v = vref[:, None] * vol[None, :]  # (nv, Ec)
        m1 = np.einsum("sa,aie->sie", p, y) * vol  # (nv, d, Ec)
        m2 = {}
        for i, j in _sym_pairs(d):
            outer = (y[:, None, i, :] * y[None, :, j, :]).reshape(nv * nv, -1)  # (a b, Ec)
            m2[(i, j)] = np.einsum("sq,qe->se", Qm, outer) * vol
        idx = index[start:stop].T.ravel()
        _add_shifted(V, S1, S2, idx, v, m1, m2, y)
    return V, S1, S2, vol_all, vol_all.copy()


def _polygon_moments(q):
    """Moments of simple polygons about the origin (Green's theorem / shoelace).

    Parameters
    ----------
    q : (nc, 2, ...) float64
        Vertices in counter-clockwise order (length).

    Returns
    -------
    A : (...) float64
        Signed area.
    m1 : (2, ...) float64
        ``int x``, ``int y``.
    m2 : dict {(0, 0), (0, 1), (1, 1)} -> (...) float64
        ``int x^2``, ``int x y``, ``int y^2``.
    """
    nc = q.shape[0]
    A = 0.0
    mx = my = ixx = ixy = iyy = 0.0
    for k in range(nc):
        x0, y0 = q[k, 0], q[k, 1]
        x1, y1 = q[(k + 1) % nc, 0], q[(k + 1) % nc, 1]
        cr = x0 * y1 - x1 * y0
        A = A + cr
        mx = mx + cr * (x0 + x1)
        my = my + cr * (y0 + y1)
        ixx = ixx + cr * (x0 * x0 + x0 * x1 + x1 * x1)
        iyy = iyy + cr * (y0 * y0 + y0 * y1 + y1 * y1)
        ixy = ixy + cr * (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0)
    return A / 2.0, np.stack([mx / 6.0, my / 6.0]), {(0, 0): ixx / 12.0, (0, 1): ixy / 24.0, (1, 1): iyy / 12.0}


def _quad_moments(x, cells, index, V, S1, S2):
    E = cells.shape[0]
    jmin = np.empty(E)
    jmax = np.empty(E)
    for start, stop in _chunks(E, 80):
        c = cells[start:stop]
        y = _local_coords(x, c)  # (4, 2, Ec) relative to the centre (image of (1/2, 1/2))
        # sub-quad of vertex s: (x_s, mid(s, s+1), centre, mid(s, s-1)), counter-clockwise
        ys = y
        yn = np.roll(y, -1, axis=0)
        yp = np.roll(y, 1, axis=0)
        corners = np.stack([ys, 0.5 * (ys + yn), np.zeros_like(ys), 0.5 * (ys + yp)])  # (4, s, 2, Ec)
        A, m1, m2 = _polygon_moments(corners.transpose(0, 2, 1, 3))  # about the centre
        idx = index[start:stop].T.ravel()
        _add_shifted(V, S1, S2, idx, A, m1.transpose(1, 0, 2), m2, y)
        # corner Jacobians (det of the bilinear map is bilinear: extremes at the corners)
        ex, ey = yn - ys, yp - ys
        dc = ex[:, 0] * ey[:, 1] - ex[:, 1] * ey[:, 0]  # (4, Ec)
        jmin[start:stop] = dc.min(axis=0)
        jmax[start:stop] = dc.max(axis=0)
    return V, S1, S2, jmin, jmax


# tensor (i, j, l) index of the VTK hexahedron corners: _HEX_TENSOR[i, j, l] = VTK node at
# reference corner (xi, eta, zeta) = (i, j, l)
_HEX_TENSOR = np.array([0, 4, 3, 7, 1, 5, 2, 6]).reshape(2, 2, 2)
_HEX_REF: dict = {}


def hex_reference():
    """1D tables of the exact, sum-factorised hexahedron sub-cell quadrature.

    Along each parametric direction the six points are the 3-point Gauss-Legendre points
    of [0, 1/2] followed by those of [1/2, 1]; the octant of a point is thus its pair of
    halves. det J of a trilinear map has degree <= 2 per direction, so it is interpolated
    exactly from its values at {0, 1/2, 1}^3 by quadratic Lagrange polynomials; the octant
    integrands ``det J * {1, X, X X^T}`` have degree <= 4 per direction and are integrated
    exactly.

    Returns
    -------
    lin : (6, 2) float64
        Linear shape functions (1 - t, t) at the six points.
    quad : (6, 3) float64
        Quadratic Lagrange polynomials of {0, 1/2, 1} at the six points.
    w : (6,) float64
        1D weights (each half sums to 1/2).
    """
    if "hex" not in _HEX_REF:
        g, gw = gauss_unit(3)
        t = np.concatenate([0.5 * g, 0.5 + 0.5 * g])
        w = np.concatenate([0.5 * gw, 0.5 * gw])
        lin = np.stack([1.0 - t, t], axis=1)
        quad = np.stack([_lagrange2(t, j) for j in range(3)], axis=1)
        _HEX_REF["hex"] = (lin, quad, w)
    return _HEX_REF["hex"]


def _mode(A: np.ndarray, M: np.ndarray, axis: int) -> np.ndarray:
    """Apply the small matrix ``M`` (m, n) along ``axis`` (length n) of ``A``."""
    A = np.moveaxis(A, axis, 0)
    out = M[:, 0].reshape((-1,) + (1,) * (A.ndim - 1)) * A[0]
    for q in range(1, M.shape[1]):
        out = out + M[:, q].reshape((-1,) + (1,) * (A.ndim - 1)) * A[q]
    return np.moveaxis(out, 0, axis)


def _hex_det_fields(Y: np.ndarray):
    """det J of trilinear maps at the 27 nodes {0, 1/2, 1}^3 and at the 216 octant Gauss points.

    Parameters
    ----------
    Y : (2, 2, 2, 3, Ec) float64
        Cell vertices in tensor order ``Y[i, j, l]`` = corner (i, j, l).

    Returns
    -------
    det27 : (3, 3, 3, Ec) float64
    detg : (6, 6, 6, Ec) float64
        Exact (Lagrange interpolation of degree 2 per direction).
    """
    _, quad, _ = hex_reference()
    half = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])  # linear interpolation to {0, 1/2, 1}
    # Jacobian columns at the 27 nodes (each is bilinear in the two other directions)
    Xi = _mode(_mode(Y[1] - Y[0], half, 0), half, 1)  # (3j, 3l, 3, Ec)
    Xe = _mode(_mode(Y[:, 1] - Y[:, 0], half, 0), half, 1)  # (3i, 3l, 3, Ec)
    Xz = _mode(_mode(Y[:, :, 1] - Y[:, :, 0], half, 0), half, 1)  # (3i, 3j, 3, Ec)
    a = Xi[None, :, :]  # (1, j, l, c, e)
    b = Xe[:, None, :]  # (i, 1, l, c, e)
    c = Xz[:, :, None]  # (i, j, 1, c, e)
    det27 = (a[..., 0, :] * (b[..., 1, :] * c[..., 2, :] - b[..., 2, :] * c[..., 1, :])
             + a[..., 1, :] * (b[..., 2, :] * c[..., 0, :] - b[..., 0, :] * c[..., 2, :])
             + a[..., 2, :] * (b[..., 0, :] * c[..., 1, :] - b[..., 1, :] * c[..., 0, :]))
    detg = _mode(_mode(_mode(det27, quad, 0), quad, 1), quad, 2)
    return det27, detg


def hex_jacobian_extremes(x: np.ndarray, cells: np.ndarray):
    """Smallest and largest det J of each hexahedron over its corners, edge midpoints, face
    centres, centre and sub-cell Gauss points.

    Parameters
    ----------
    x : (N, 3) float64
        Node coordinates (length).
    cells : (E, 8) int
        VTK-ordered connectivity.

    Returns
    -------
    jmin, jmax : (E,) float64
        Extremes of ``det dX/dxi`` (length**3 per unit parametric volume).
    """
    E = cells.shape[0]
    lo = np.empty(E)
    hi = np.empty(E)
    vtk = _HEX_TENSOR.ravel()
    for start, stop in _chunks(E, 216 * 4):
        y = _local_coords(x, cells[start:stop])
        det27, detg = _hex_det_fields(y[vtk].reshape(2, 2, 2, 3, stop - start))
        lo[start:stop] = np.minimum(det27.reshape(27, -1).min(axis=0), detg.reshape(216, -1).min(axis=0))
        hi[start:stop] = np.maximum(det27.reshape(27, -1).max(axis=0), detg.reshape(216, -1).max(axis=0))
    return lo, hi


def _hex_moments(x, cells, index, V, S1, S2):
    lin, _, w = hex_reference()
    w3 = (w[:, None, None] * w[None, :, None] * w[None, None, :])[..., None]  # (6, 6, 6, 1)
    E = cells.shape[0]
    jmin = np.empty(E)
    jmax = np.empty(E)
    vtk = _HEX_TENSOR.ravel()
    pairs = _sym_pairs(3)
    for start, stop in _chunks(E, 216 * 16):
        c = cells[start:stop]
        Ec = stop - start
        y = _local_coords(x, c)  # (8, 3, Ec), VTK order
        Y = y[vtk].reshape(2, 2, 2, 3, Ec)  # Y[i, j, l, comp, e]
        det27, detg = _hex_det_fields(Y)
        jmin[start:stop] = np.minimum(det27.reshape(27, Ec).min(axis=0), detg.reshape(216, Ec).min(axis=0))
        jmax[start:stop] = np.maximum(det27.reshape(27, Ec).max(axis=0), detg.reshape(216, Ec).max(axis=0))
        Xg = _mode(_mode(_mode(Y, lin, 0), lin, 1), lin, 2)  # (6, 6, 6, 3, Ec): X - xbar
        wd = detg * w3

        def octant_sum(f):  # (6, 6, 6, Ec) -> (8, Ec) in VTK corner order
            o = f.reshape(2, 3, 2, 3, 2, 3, Ec).sum(axis=(1, 3, 5)).reshape(8, Ec)
            out = np.empty_like(o)
            out[vtk] = o
            return out

        v = octant_sum(wd)
        wx = [wd * Xg[:, :, :, i] for i in range(3)]
        m1 = np.stack([octant_sum(f) for f in wx], axis=1)  # (8, 3, Ec)
        m2 = {(i, j): octant_sum(wx[i] * Xg[:, :, :, j]) for i, j in pairs}
        idx = index[start:stop].T.ravel()
        _add_shifted(V, S1, S2, idx, v, m1, m2, y)
    return V, S1, S2, jmin, jmax


def _gauss_moments(x, cells, cell_type, index, V, S1, S2, order):
    d, nv = CELL_DIM[cell_type], CELL_NV[cell_type]
    pairs = _sym_pairs(d)
    if order is None:
        order = EXACT_ORDER[d]
    w, WX, WD = subcell_quadrature(cell_type, order)
    G = w.size
    CY = (WX - np.eye(nv)[:, None, :]).reshape(nv * G, nv)  # Y = X - x_s
    CD = WD.reshape(nv * G * d, nv)
    E = cells.shape[0]
    jac_min = np.empty(E)
    jac_max = np.empty(E)
    box = not SIMPLEX[cell_type]
    chunk = max(256, int(4_000_000 // (nv * G * d * d)))
    for start in range(0, E, chunk):
        stop = min(E, start + chunk)
        xe = x[cells[start:stop]]  # (Ec, nv, d)
        Ec = stop - start
        Y = np.tensordot(CY, xe, axes=([1], [1])).reshape(nv, G, Ec, d)
        J = np.tensordot(CD, xe, axes=([1], [1])).reshape(nv, G, d, Ec, d)
        J = J.transpose(2, 4, 0, 1, 3)  # (k, i, s, g, e)
        det = _det(J, d)  # (nv, G, Ec); quads/hexes: cell Jacobian / 2**d
        if box:
            jmin = det.min(axis=(0, 1)) * 2 ** d
            jmax = det.max(axis=(0, 1)) * 2 ** d
            dc = box_corner_dets(x, cells[start:stop], d)
            jmin = np.minimum(jmin, dc.min(axis=1))
            jmax = np.maximum(jmax, dc.max(axis=1))
        else:
            jmin = simplex_signed_volumes(x, cells[start:stop])
            jmax = jmin.copy()
        jac_min[start:stop] = jmin
        jac_max[start:stop] = jmax
        sign = np.where(jmax < 0, -1.0, 1.0)  # signed integrals, like the "auto" path
        wdet = np.abs(det) * w[None, :, None] * sign[None, None, :]
        idx = index[start:stop].T  # (nv, Ec)
        idx_flat = idx.ravel()
        _accumulate(V, idx_flat, wdet.sum(axis=1).ravel())
        for i in range(d):
            _accumulate(S1[:, i], idx_flat, np.einsum("sge,sge->se", wdet, Y[..., i]).ravel())
        for i, j in pairs:
            val = np.einsum("sge,sge,sge->se", wdet, Y[..., i], Y[..., j])
            _accumulate(S2[:, i, j], idx_flat, val.ravel())
    _symmetrize(S2)
    return V, S1, S2, jac_min, jac_max


def _symmetrize(S2: np.ndarray) -> None:
    d = S2.shape[1]
    for i in range(d):
        for j in range(i + 1, d):
            S2[:, j, i] = S2[:, i, j]


# --------------------------------------------------------------------------------------
# spacing
# --------------------------------------------------------------------------------------
def nodal_spacing(x: np.ndarray, cells: np.ndarray, cell_type: str, index: np.ndarray | None = None,
                  n_out: int | None = None) -> np.ndarray:
    """Largest per-axis edge extent at each node.

    Parameters
    ----------
    x : (N, d) float64
        Node coordinates (length).
    cells : (E, nv) int
        Connectivity.
    cell_type : str
        Cell type (selects the edges: tri 3, quad 4, tet 6, hex 12 per cell).
    index, n_out
        Optional folded node map, as in :func:`dual_moments`.

    Returns
    -------
    (n_out, d) float64
        ``h[I, k] = max |x_a,k - x_b,k|`` over the mesh edges (a, b) incident to node I.
    """
    if index is None:
        index = cells
    if n_out is None:
        n_out = x.shape[0]
    d = x.shape[1]
    nv = cells.shape[1]
    ed = LOCAL_EDGES[cell_type]
    h = np.zeros((n_out, d))
    for k in range(d):
        xk = x[:, k][cells]  # (E, nv)
        delta = np.abs(xk[:, ed[:, 0]] - xk[:, ed[:, 1]])  # (E, ne)
        # per local vertex: max over its incident local edges, then one scatter per vertex
        m = np.zeros((nv, cells.shape[0]))
        for e_, (a, b) in enumerate(ed):
            np.maximum(m[a], delta[:, e_], out=m[a])
            np.maximum(m[b], delta[:, e_], out=m[b])
        col = np.zeros(n_out)
        np.maximum.at(col, index.T.ravel(), m.ravel())
        h[:, k] = col
    return h


# --------------------------------------------------------------------------------------
# boundary facets
# --------------------------------------------------------------------------------------
def boundary_faces(cells: np.ndarray, cell_type: str, n_nodes: int):
    """Faces that belong to exactly one cell.

    Parameters
    ----------
    cells : (E, nv) int
        Positive-oriented connectivity.
    cell_type : str
        Cell type.
    n_nodes : int
        Number of nodes (for packing sort keys).

    Returns
    -------
    faces : (F, k) int64
        Boundary faces, node order giving the outward normal by the right-hand rule,
        sorted by (owning cell, local face).
    owner : (F,) int64
        Owning cell of each face.
    bad : int or None
        Index of a cell with a face shared by more than two cells (non-manifold mesh), or
        ``None``.
    interior : (P, 2) int64
        Pairs of local-face ids ``e * nf + local`` that are the same interior face.
    """
    lf = LOCAL_FACES[cell_type]
    nf, k = lf.shape
    E = cells.shape[0]
    faces = cells[:, lf].reshape(E * nf, k).astype(np.int64)
    srt = np.sort(faces, axis=1)
    n = np.int64(max(n_nodes, 1))
    if k == 2:
        keys = [srt[:, 0] * n + srt[:, 1]]
    elif k == 3:
        keys = [srt[:, 0] * n + srt[:, 1], srt[:, 2]]
    else:
        keys = [srt[:, 0] * n + srt[:, 1], srt[:, 2] * n + srt[:, 3]]
    if len(keys) == 1:
        order = np.argsort(keys[0], kind="stable")
    else:
        order = np.lexsort(keys[::-1])
    ks = [key[order] for key in keys]
    m = faces.shape[0]
    same = np.ones(max(m - 1, 0), dtype=bool)
    for key in ks:
        same &= key[1:] == key[:-1]
    # run starts
    start = np.concatenate([[True], ~same]) if m else np.zeros(0, bool)
    run_id = np.cumsum(start) - 1
    run_len = np.bincount(run_id)
    bad = None
    if np.any(run_len > 2):
        r = int(np.flatnonzero(run_len > 2)[0])
        members = order[run_id == r]
        bad = int(members.min() // nf)
    single = run_len[run_id] == 1
    fid = np.sort(order[single])
    first = np.flatnonzero(same & (run_len[run_id[:-1]] == 2))
    interior = np.stack([order[first], order[first + 1]], axis=1).astype(np.int64)
    return faces[fid], (fid // nf).astype(np.int64), bad, interior


def folded_faces(x: np.ndarray, cells: np.ndarray, cell_type: str, interior: np.ndarray) -> np.ndarray:
    """Interior faces whose two cells lie on the same side of the face (a fold-over).

    Parameters
    ----------
    x : (N, d) float64
        Node coordinates.
    cells : (E, nv) int
        Connectivity.
    cell_type : str
        Cell type.
    interior : (P, 2) int64
        Interior face pairs from :func:`boundary_faces`.

    Returns
    -------
    (P,) bool
        ``True`` where the vertex means of both cells are on the same side of the plane
        through the face centroid normal to the face's area vector.
    """
    lf = LOCAL_FACES[cell_type]
    nf = lf.shape[0]
    e1, e2 = interior[:, 0] // nf, interior[:, 1] // nf
    fn = cells[e1[:, None], lf[interior[:, 0] % nf]]  # (P, k)
    xf = x[fn]
    if xf.shape[1] == 2:
        t = xf[:, 1] - xf[:, 0]
        n = np.stack([t[:, 1], -t[:, 0]], axis=1)
    elif xf.shape[1] == 3:
        n = np.cross(xf[:, 1] - xf[:, 0], xf[:, 2] - xf[:, 0])
    else:
        n = np.cross(xf[:, 2] - xf[:, 0], xf[:, 3] - xf[:, 1])
    xc = xf.mean(axis=1)
    s1 = np.einsum("pd,pd->p", x[cells[e1]].mean(axis=1) - xc, n)
    s2 = np.einsum("pd,pd->p", x[cells[e2]].mean(axis=1) - xc, n)
    return s1 * s2 >= 0.0


def facet_geometry(x: np.ndarray, faces: np.ndarray):
    """Area, normal, centroid and Gauss rule of boundary facets.

    Parameters
    ----------
    x : (N, d) float64
        Node coordinates (length).
    faces : (F, k) int
        Facet nodes in right-hand-rule order (outward): k = 2 (2D edges), 3 (triangles),
        4 (bilinear quadrilaterals).

    Returns
    -------
    area : (F,) float64
        Length (2D) or area (3D); equals ``weights.sum(1)``.
    normal : (F, d) float64
        Outward unit normal (for a non-planar quad: direction of its exact area vector).
    centroid : (F, d) float64
        Facet centroid.
    points : (F, q, d) float64
        Gauss points (q = 3 for edges, 6 for triangles (degree 4), 9 for quads (3x3)).
    weights : (F, q) float64
        Gauss weights (length**(d-1)).
    point_normals : (F, q, d) float64
        Outward unit normal at each Gauss point; ``sum_q weights * point_normals`` is the
        exact area vector of the facet.
    """
    d = x.shape[1]
    F, k = faces.shape
    xf = x[faces]  # (F, k, d)
    if k == 2:
        g, gw = gauss_unit(3)
        t = xf[:, 1] - xf[:, 0]
        L = np.linalg.norm(t, axis=1)
        n = np.stack([t[:, 1], -t[:, 0]], axis=1) / _safe(L)[:, None]
        pts = xf[:, None, 0, :] + g[None, :, None] * t[:, None, :]
        w = gw[None, :] * L[:, None]
        cen = 0.5 * (xf[:, 0] + xf[:, 1])
        pn = np.repeat(n[:, None, :], g.size, axis=1)
        return L, n, cen, pts, w, pn
    if k == 3:
        av = 0.5 * np.cross(xf[:, 1] - xf[:, 0], xf[:, 2] - xf[:, 0])
        A = np.linalg.norm(av, axis=1)
        n = av / _safe(A)[:, None]
        pts = np.einsum("qa,fad->fqd", TRI_RULE_BARY, xf)
        w = TRI_RULE_W[None, :] * A[:, None]
        cen = xf.mean(axis=1)
        pn = np.repeat(n[:, None, :], TRI_RULE_W.size, axis=1)
        return A, n, cen, pts, w, pn
    # bilinear quadrilateral patch, 3x3 Gauss with the surface Jacobian
    xi, gw = gauss_box(3, 2)
    N, dN = box_shape(xi, 2)  # (9, 4), (9, 2, 4)
    pts = np.einsum("qa,fad->fqd", N, xf)
    Xu = np.einsum("qa,fad->fqd", dN[:, 0, :], xf)
    Xv = np.einsum("qa,fad->fqd", dN[:, 1, :], xf)
    cr = np.cross(Xu, Xv)  # (F, 9, 3)
    jac = np.linalg.norm(cr, axis=2)
    w = gw[None, :] * jac
    A = w.sum(axis=1)
    av = 0.5 * np.cross(xf[:, 2] - xf[:, 0], xf[:, 3] - xf[:, 1])
    n = av / _safe(np.linalg.norm(av, axis=1))[:, None]
    cen = np.einsum("fq,fqd->fd", w, pts) / _safe(A)[:, None]
    pn = cr / _safe(jac)[:, :, None]
    return A, n, cen, pts, w, pn


def _safe(a: np.ndarray) -> np.ndarray:
    return np.where(a > 0, a, 1.0)


def unique_rows(a: np.ndarray, return_index: bool = False, return_inverse: bool = False,
                return_counts: bool = False):
    """``np.unique(a, axis=0, ...)`` for an (n, k) integer array, without the structured-dtype
    sort: rows are encoded as one int64 key when their range allows it (else ``np.lexsort``),
    and sorted stably, so the unique rows (lexicographic order), the first-occurrence indices,
    the inverse and the counts are those of ``np.unique``."""
    a = np.asarray(a)
    if a.ndim != 2 or a.dtype.kind not in "iu" or a.shape[0] == 0:
        return np.unique(a, axis=0, return_index=return_index, return_inverse=return_inverse,
                         return_counts=return_counts)
    n, k = a.shape
    lo, hi = int(a.min()), int(a.max())
    if lo >= 0 and (hi + 1) ** k < 2 ** 62:
        key = np.zeros(n, dtype=np.int64)
        for j in range(k):
            key = key * (hi + 1) + a[:, j].astype(np.int64)
        order = np.argsort(key, kind="stable")
        ks = key[order]
        flag = np.empty(n, dtype=bool)
        flag[0] = True
        np.not_equal(ks[1:], ks[:-1], out=flag[1:])
    else:
        order = np.lexsort(a.T[::-1])
        s = a[order]
        flag = np.empty(n, dtype=bool)
        flag[0] = True
        np.any(s[1:] != s[:-1], axis=1, out=flag[1:])
    start = np.flatnonzero(flag)
    out = [a[order[start]]]
    if return_index:
        out.append(order[start])
    if return_inverse:
        inv = np.empty(n, dtype=np.int64)
        inv[order] = np.cumsum(flag) - 1
        out.append(inv)
    if return_counts:
        out.append(np.diff(np.append(start, n)))
    return tuple(out) if len(out) > 1 else out[0]
