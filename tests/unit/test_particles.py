"""Unit tests of spg.geometry.particles: exact median-dual nodal domains, facets, grids, validation.

The reference values are computed independently of spg.geometry.dualcell: analytic box moments,
polygon (shoelace) moments of explicitly built sub-cell polygons, tetrahedral
decompositions of the tetrahedron sub-cells, and whole-element Gauss quadrature.
"""
from __future__ import annotations

import itertools

import meshio
import numpy as np
import pytest
import skfem
from skfem.io.meshio import to_meshio

import spg.geometry.particles as particles
from spg.geometry.particles import BoundaryFacets, ParticleCloud

CELLS_2D = ["quad", "tri"]
CELLS_3D = ["hex", "tet"]
ALL_CELLS = CELLS_2D + CELLS_3D


# --------------------------------------------------------------------------------------
# independent reference computations
# --------------------------------------------------------------------------------------
def box_moments(lower, upper):
    """Volume, first moment (d,) and second moment about the origin (d, d) of a box."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    V = np.prod(upper - lower)
    c = 0.5 * (lower + upper)
    S2 = V * np.outer(c, c)
    for k in range(lower.size):
        S2[k, k] = V * (lower[k] ** 2 + lower[k] * upper[k] + upper[k] ** 2) / 3.0
    return V, V * c, S2


def cloud_body_moments(cloud):
    """Body volume, first and second moment (about the origin) from the nodal domains."""
    V = cloud.volume
    c = cloud.centroid
    S2 = (cloud.second_moment + V[:, None, None] * c[:, :, None] * c[:, None, :]).sum(axis=0)
    return V.sum(), (V[:, None] * c).sum(axis=0), S2


def polygon_moments(poly):
    """Area, int x (2,), int x x^T (2, 2) of a simple counter-clockwise polygon (k, 2)."""
    A = 0.0
    m = np.zeros(2)
    S = np.zeros((2, 2))
    for k in range(len(poly)):
        (x0, y0), (x1, y1) = poly[k], poly[(k + 1) % len(poly)]
        cr = x0 * y1 - x1 * y0
        A += cr / 2
        m += cr * np.array([x0 + x1, y0 + y1]) / 6
        S[0, 0] += cr * (x0 * x0 + x0 * x1 + x1 * x1) / 12
        S[1, 1] += cr * (y0 * y0 + y0 * y1 + y1 * y1) / 12
        S[0, 1] += cr * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0) / 24
    S[1, 0] = S[0, 1]
    return A, m, S


def tet_moments(v):
    """Volume, int x, int x x^T of the tetrahedron with vertices v (4, 3)."""
    vol = abs(np.linalg.det(np.array([v[1] - v[0], v[2] - v[0], v[3] - v[0]]))) / 6
    s = v.sum(axis=0)
    return vol, vol * s / 4, vol / 20 * (np.einsum("ai,aj->ij", v, v) + np.outer(s, s))


def finish(X, V, S1, S2):
    """Centroids and central second moments from moments about the origin."""
    c = S1 / V[:, None]
    return c, S2 - V[:, None, None] * c[:, :, None] * c[:, None, :]


def brute_dual_2d(X, cells, cell_type, unwrap_period=None):
    """Median-dual moments of a 2D mesh from explicit sub-cell polygons (Python loops).

    With ``unwrap_period`` the cells are unwrapped by the minimum image around their first
    node and each sub-cell is integrated relative to its own (unwrapped) vertex.
    """
    n = X.shape[0]
    V = np.zeros(n)
    S1 = np.zeros((n, 2))  # about the vertex
    S2 = np.zeros((n, 2, 2))
    for cell in cells:
        x = X[cell].copy()
        if unwrap_period is not None:
            x = x[0] + (x - x[0] + unwrap_period / 2) % unwrap_period - unwrap_period / 2
        e1, e2 = x[1] - x[0], x[2] - x[0]
        if cell_type == "tri" and e1[0] * e2[1] - e1[1] * e2[0] < 0:
            x = x[[0, 2, 1]]
            cell = cell[[0, 2, 1]]
        centre = x.mean(axis=0)
        nv = len(cell)
        for s in range(nv):
            poly = np.array([x[s], (x[s] + x[(s + 1) % nv]) / 2, centre, (x[s] + x[(s - 1) % nv]) / 2])
            A, m, S = polygon_moments(poly - x[s])
            V[cell[s]] += A
            S1[cell[s]] += m
            S2[cell[s]] += S
    c = S1 / V[:, None]
    return V, X + c, S2 - V[:, None, None] * c[:, :, None] * c[:, None, :]


def brute_dual_tet(X, cells):
    """Median-dual moments of a tet mesh: each sub-cell {lambda_s >= lambda_j} is cut into
    6 tetrahedra (apex at the vertex, bases the two halves of its 3 faces off the vertex)."""
    n = X.shape[0]
    V = np.zeros(n)
    S1 = np.zeros((n, 3))
    S2 = np.zeros((n, 3, 3))
    for cell in cells:
        x = X[cell]
        cen = x.mean(axis=0)
        for s in range(4):
            o = [j for j in range(4) if j != s]
            for j, k in itertools.combinations(o, 2):
                (l,) = [m for m in o if m not in (j, k)]
                # face lambda_s = lambda_l-free quad: (m_sl?) -> the face lambda_s >= .. off the
                # vertex with corners mid(s, l), face(s, j, l), centroid, face(s, k, l)
                m_sl = (x[s] + x[l]) / 2
                f_sjl = (x[s] + x[j] + x[l]) / 3
                f_skl = (x[s] + x[k] + x[l]) / 3
                for tri in ([m_sl, f_sjl, cen], [m_sl, cen, f_skl]):
                    vol, m1, m2 = tet_moments(np.array([x[s]] + tri))
                    V[cell[s]] += vol
                    S1[cell[s]] += m1
                    S2[cell[s]] += m2
    c, M = finish(X, V, S1, S2)
    return V, c, M


def element_moments_gauss(X, cells, cell_type, n=5):
    """Body moments by whole-element Gauss quadrature of the multilinear / affine map."""
    d = X.shape[1]
    g, w = np.polynomial.legendre.leggauss(n)
    g, w = (g + 1) / 2, w / 2
    if cell_type == "quad":
        ref = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    elif cell_type == "hex":
        ref = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    else:
        raise ValueError(cell_type)
    V, S1, S2 = 0.0, np.zeros(d), np.zeros((d, d))
    for idx in itertools.product(range(n), repeat=d):
        xi = g[list(idx)]
        wt = np.prod(w[list(idx)])
        f = np.where(ref == 1, xi, 1 - xi)
        N = f.prod(axis=1)
        dN = np.empty((d, ref.shape[0]))
        for k in range(d):
            dN[k] = np.where(ref[:, k] == 1, 1.0, -1.0) * np.prod(np.delete(f, k, axis=1), axis=1)
        xe = X[cells]  # (E, nv, d)
        pts = np.einsum("a,ead->ed", N, xe)
        J = np.einsum("ka,eai->eki", dN, xe)
        det = np.abs(np.linalg.det(J)) * wt
        V += det.sum()
        S1 += det @ pts
        S2 += np.einsum("e,ei,ej->ij", det, pts, pts)
    return V, S1, S2


def shoelace_cell_areas(X, cells):
    x = X[cells]
    return np.abs(0.5 * np.sum(x[:, :, 0] * np.roll(x[:, :, 1], -1, axis=1)
                               - np.roll(x[:, :, 0], -1, axis=1) * x[:, :, 1], axis=1))


def annulus_quad_mesh(nr=5, nt=7):
    m = skfem.MeshQuad.init_tensor(np.linspace(1.0, 2.0, nr), np.linspace(0.0, np.pi / 2, nt))
    r, t = m.p
    return skfem.MeshQuad(np.array([r * np.cos(t), r * np.sin(t)]), m.t)


def twisted_hex_mesh():
    """A curved hexahedral mesh with non-planar faces: a box twisted about z and bulged."""
    m = skfem.MeshHex.init_tensor(np.linspace(-1, 1, 4), np.linspace(-0.5, 0.5, 3), np.linspace(0, 2, 4))
    x, y, z = m.p
    a = 0.3 * z
    s = 1.0 + 0.1 * z * (2 - z)
    return skfem.MeshHex(np.array([s * (np.cos(a) * x - np.sin(a) * y), s * (np.sin(a) * x + np.cos(a) * y), z]), m.t)


def owner_centroids(cloud):
    """Centroid of the cell owning each boundary facet (found by brute force)."""
    cells = cloud.cells
    out = []
    for f in cloud.facets.nodes:
        mask = np.isin(cells, f).sum(axis=1) == len(f)
        (e,) = np.flatnonzero(mask)
        out.append(cloud.X[cells[e]].mean(axis=0))
    return np.array(out)


def box_grid(cell, jitter=0.0, shape=None, seed=0, periodic=False):
    d = 2 if cell in CELLS_2D else 3
    lower = np.array([0.5, -1.0, 0.25][:d])
    upper = np.array([2.5, 0.5, 1.25][:d])
    if shape is None:
        shape = [8, 6] if d == 2 else [4, 3, 3]
    return ParticleCloud.grid(lower, upper, shape, jitter=jitter, seed=seed, periodic=periodic, cell=cell), lower, upper


# --------------------------------------------------------------------------------------
# volumes and moments
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("cell", ALL_CELLS)
@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_box_moments_are_exact(cell, jitter):
    cloud, lower, upper = box_grid(cell, jitter)
    V, S1, S2 = box_moments(lower, upper)
    v, s1, s2 = cloud_body_moments(cloud)
    assert v == pytest.approx(V, rel=1e-14)
    assert cloud.total_volume == pytest.approx(V, rel=1e-14)
    np.testing.assert_allclose(s1, S1, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(s2, S2, rtol=1e-13, atol=1e-13)
    assert np.all(cloud.volume > 0)
    # every central second moment is symmetric positive definite
    np.testing.assert_array_equal(cloud.second_moment, cloud.second_moment.transpose(0, 2, 1))
    assert np.all(np.linalg.eigvalsh(cloud.second_moment) > 0)


@pytest.mark.parametrize("cell", ALL_CELLS)
def test_graded_axes(cell):
    d = 2 if cell in CELLS_2D else 3
    axes = [np.array([0.0, 0.1, 0.3, 0.7, 1.5]), np.array([-1.0, -0.2, 0.0, 0.5]), np.array([0.0, 0.4, 0.5, 1.0])][:d]
    for jitter in (0.0, 0.3):
        cloud = ParticleCloud.from_axes(axes, jitter=jitter, seed=3, cell=cell)
        lower = np.array([a[0] for a in axes])
        upper = np.array([a[-1] for a in axes])
        V, S1, S2 = box_moments(lower, upper)
        v, s1, s2 = cloud_body_moments(cloud)
        assert v == pytest.approx(V, rel=1e-14)
        np.testing.assert_allclose(s1, S1, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(s2, S2, rtol=1e-13, atol=1e-14)
    # unjittered graded grid: spacing is the larger adjacent interval on each axis
    cloud = ParticleCloud.from_axes(axes, cell="quad" if d == 2 else "hex")
    i = 1 + len(axes[0]) * (1 + (len(axes[1]) * 1 if d == 3 else 0))  # node (1, 1[, 1])
    expect = [max(np.diff(a)[0], np.diff(a)[1]) for a in axes]
    np.testing.assert_allclose(cloud.spacing[i], expect, rtol=1e-15)


def test_interior_particle_uniform_grid_quad_hex():
    h = np.array([0.25, 0.5])
    cloud = ParticleCloud.grid([0, 0], [2, 2], [8, 4])
    interior = np.setdiff1d(np.arange(cloud.n), cloud.boundary_particles)
    V = h.prod()
    np.testing.assert_allclose(cloud.volume[interior], V, rtol=1e-14)
    np.testing.assert_allclose(cloud.centroid[interior], cloud.X[interior], atol=1e-15)
    np.testing.assert_allclose(cloud.second_moment[interior], np.broadcast_to(V * np.diag(h ** 2) / 12, (interior.size, 2, 2)),
                               rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(cloud.spacing[interior], np.broadcast_to(h, (interior.size, 2)))

    h3 = np.array([0.5, 0.25, 1.0])
    cloud = ParticleCloud.grid([0, 0, 0], [2, 1, 3], [4, 4, 3], cell="hex")
    interior = np.setdiff1d(np.arange(cloud.n), cloud.boundary_particles)
    assert interior.size == 3 * 3 * 2
    V = h3.prod()
    np.testing.assert_allclose(cloud.volume[interior], V, rtol=1e-14)
    np.testing.assert_allclose(cloud.centroid[interior], cloud.X[interior], atol=1e-15)
    np.testing.assert_allclose(cloud.second_moment[interior], np.broadcast_to(V * np.diag(h3 ** 2) / 12, (interior.size, 3, 3)),
                               rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(cloud.spacing[interior], np.broadcast_to(h3, (interior.size, 3)))


@pytest.mark.parametrize("cell", ["tri", "tet"])
def test_interior_particle_uniform_grid_simplices(cell):
    # the diagonal splits are point-symmetric about every interior node: c = X, V = h^d
    d = 2 if cell == "tri" else 3
    cloud = ParticleCloud.grid(np.zeros(d), np.ones(d), [4] * d, cell=cell)
    interior = np.setdiff1d(np.arange(cloud.n), cloud.boundary_particles)
    np.testing.assert_allclose(cloud.volume[interior], 0.25 ** d, rtol=1e-13)
    np.testing.assert_allclose(cloud.centroid[interior], cloud.X[interior], atol=1e-15)
    np.testing.assert_allclose(cloud.spacing[interior], 0.25)


def test_corner_particle_unit_square():
    h = 0.125
    cloud = ParticleCloud.grid([0, 0], [1, 1], [8, 8])
    i = int(np.flatnonzero(np.all(cloud.X == 0.0, axis=1))[0])
    V = h * h / 4
    assert cloud.volume[i] == pytest.approx(V, rel=1e-14)
    np.testing.assert_allclose(cloud.centroid[i], cloud.X[i] + h / 4, rtol=1e-14)
    np.testing.assert_allclose(cloud.second_moment[i], V * (h / 2) ** 2 / 12 * np.eye(2), rtol=1e-12, atol=1e-20)
    # an edge (non-corner) particle: half a cell in y
    j = int(np.flatnonzero((cloud.X[:, 1] == 0.0) & np.isclose(cloud.X[:, 0], 0.5))[0])
    assert cloud.volume[j] == pytest.approx(h * h / 2, rel=1e-14)
    np.testing.assert_allclose(cloud.centroid[j], [0.5, h / 4], rtol=1e-14)


@pytest.mark.parametrize("cell", ["tri", "quad"])
def test_polygon_brute_force_2d(cell):
    cloud, _, _ = box_grid(cell, jitter=0.35, seed=11)
    V, c, M = brute_dual_2d(cloud.X, cloud.cells, cell)
    np.testing.assert_allclose(cloud.volume, V, rtol=1e-12)
    np.testing.assert_allclose(cloud.centroid, c, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cloud.second_moment, M, rtol=1e-10, atol=1e-16)


def test_polygon_brute_force_circle_mesh():
    mesh = skfem.MeshTri.init_circle(3)
    cloud = ParticleCloud.from_mesh(mesh)
    V, c, M = brute_dual_2d(cloud.X, cloud.cells, "tri")
    np.testing.assert_allclose(cloud.volume, V, rtol=1e-12)
    np.testing.assert_allclose(cloud.centroid, c, atol=1e-14)
    np.testing.assert_allclose(cloud.second_moment, M, rtol=1e-10, atol=1e-17)
    # curved boundary: the nodal volumes sum to the area of the cells
    areas = shoelace_cell_areas(cloud.X, cloud.cells)
    assert cloud.total_volume == pytest.approx(areas.sum(), rel=1e-14)
    assert cloud.total_volume == pytest.approx(np.pi, rel=2e-2)


def test_tet_decomposition_brute_force():
    cloud, _, _ = box_grid("tet", jitter=0.3, shape=[2, 2, 2], seed=5)
    V, c, M = brute_dual_tet(cloud.X, cloud.cells)
    np.testing.assert_allclose(cloud.volume, V, rtol=1e-12)
    np.testing.assert_allclose(cloud.centroid, c, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cloud.second_moment, M, rtol=1e-10, atol=1e-16)


def test_tet_mesh_from_skfem_brute_force():
    mesh = skfem.MeshTet.init_ball(1)
    cloud = ParticleCloud.from_mesh(mesh)
    V, c, M = brute_dual_tet(cloud.X, cloud.cells)
    np.testing.assert_allclose(cloud.volume, V, rtol=1e-12)
    np.testing.assert_allclose(cloud.centroid, c, atol=1e-14)
    np.testing.assert_allclose(cloud.second_moment, M, rtol=1e-10, atol=1e-17)


def test_curved_quad_and_hex_meshes_match_element_quadrature():
    for mesh, ct in ((annulus_quad_mesh(), "quad"), (twisted_hex_mesh(), "hex")):
        cloud = ParticleCloud.from_mesh(mesh)
        V, S1, S2 = element_moments_gauss(cloud.X, cloud.cells, ct)
        v, s1, s2 = cloud_body_moments(cloud)
        assert v == pytest.approx(V, rel=1e-13)
        np.testing.assert_allclose(s1, S1, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(s2, S2, rtol=1e-13, atol=1e-13)
    cloud = ParticleCloud.from_mesh(annulus_quad_mesh())
    assert cloud.total_volume == pytest.approx(shoelace_cell_areas(cloud.X, cloud.cells).sum(), rel=1e-14)
    V, c, M = brute_dual_2d(cloud.X, cloud.cells, "quad")
    np.testing.assert_allclose(cloud.volume, V, rtol=1e-12)
    np.testing.assert_allclose(cloud.second_moment, M, rtol=1e-10, atol=1e-17)


@pytest.mark.parametrize("cell", ALL_CELLS)
def test_closed_forms_agree_with_direct_subcell_gauss(cell):
    from spg.geometry import dualcell as _dualcell

    cloud, _, _ = box_grid(cell, jitter=0.45, seed=2)
    X = cloud.X + 10.0  # away from the origin: the vertex-relative integrals must not care
    auto = _dualcell.dual_moments(X, cloud.cells, cell)
    for order in (None, 5):
        ref = _dualcell.dual_moments(X, cloud.cells, cell, method="gauss", order=order)
        for a, b in zip(auto[:3], ref[:3]):
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-15)


def test_translation_invariance():
    cloud, lower, upper = box_grid("hex", jitter=0.3, seed=1)
    shift = np.array([1e3, -2e3, 5e2])
    moved = ParticleCloud.from_arrays(cloud.X + shift, cloud.cells, "hex")
    np.testing.assert_allclose(moved.volume, cloud.volume, rtol=1e-10)
    np.testing.assert_allclose(moved.centroid - shift, cloud.centroid, atol=1e-11)
    np.testing.assert_allclose(moved.second_moment, cloud.second_moment, rtol=1e-7, atol=1e-12)


# --------------------------------------------------------------------------------------
# spacing
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("cell", ALL_CELLS)
def test_spacing_brute_force(cell):
    cloud, _, _ = box_grid(cell, jitter=0.3, seed=4)
    edges = {"tri": [(0, 1), (1, 2), (2, 0)], "quad": [(0, 1), (1, 2), (2, 3), (3, 0)],
             "tet": list(itertools.combinations(range(4), 2)),
             "hex": [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]}[cell]
    h = np.zeros_like(cloud.X)
    for c in cloud.cells:
        for a, b in edges:
            dx = np.abs(cloud.X[c[a]] - cloud.X[c[b]])
            h[c[a]] = np.maximum(h[c[a]], dx)
            h[c[b]] = np.maximum(h[c[b]], dx)
    np.testing.assert_array_equal(cloud.spacing, h)


# --------------------------------------------------------------------------------------
# boundary facets
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("cell", ALL_CELLS)
@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_facets_of_a_box(cell, jitter):
    cloud, lower, upper = box_grid(cell, jitter)
    F = cloud.facets
    d = cloud.dim
    L = upper - lower
    # closed surface: area vectors cancel; total area; Gauss weights; unit outward normals
    np.testing.assert_allclose(np.linalg.norm(F.normal, axis=1), 1.0, rtol=1e-14)
    np.testing.assert_allclose((F.area[:, None] * F.normal).sum(axis=0), 0.0, atol=1e-13)
    np.testing.assert_allclose(F.weights.sum(axis=1), F.area, rtol=1e-14)
    surface = 2 * L.sum() if d == 2 else 2 * (L[0] * L[1] + L[1] * L[2] + L[0] * L[2])
    assert F.area.sum() == pytest.approx(surface, rel=1e-14)
    assert np.all(np.einsum("fd,fd->f", F.centroid - owner_centroids(cloud), F.normal) > 0)
    # on a box every facet lies in a face: the normal is +-e_k
    assert np.allclose(np.abs(F.normal).max(axis=1), 1.0)
    # divergence theorem: sum over facets of (x . n) w = d V
    flux = np.einsum("fqd,fd,fq->", F.points, F.normal, F.weights)
    assert flux == pytest.approx(d * np.prod(L), rel=1e-13)
    # integral of x_k^2 n_k over the boundary = 2 int x_k dV (checks the Gauss points)
    for k in range(d):
        val = np.einsum("fq,fq,f->", F.points[:, :, k] ** 2, F.weights, F.normal[:, k])
        assert val == pytest.approx(2 * box_moments(lower, upper)[1][k], rel=1e-12)
    assert F.points.shape == (F.count, {"quad": 3, "tri": 3, "tet": 6, "hex": 9}[cell], d)
    np.testing.assert_allclose(F.point_normals, np.broadcast_to(F.normal[:, None, :], F.points.shape), atol=1e-14)
    # boundary particles are exactly the nodes on the box faces
    on_face = np.any(np.isclose(cloud.X, lower) | np.isclose(cloud.X, upper), axis=1)
    np.testing.assert_array_equal(cloud.boundary_particles, np.flatnonzero(on_face))


def test_facets_match_skfem_boundary_facets():
    for mesh in (skfem.MeshTri.init_circle(2), annulus_quad_mesh(), skfem.MeshTet.init_ball(1), twisted_hex_mesh()):
        cloud = ParticleCloud.from_mesh(mesh)
        ours = {tuple(sorted(f)) for f in cloud.facets.nodes.tolist()}
        theirs = {tuple(sorted(f)) for f in mesh.facets[:, mesh.boundary_facets()].T.tolist()}
        assert ours == theirs
        assert np.all(np.einsum("fd,fd->f", cloud.facets.centroid - owner_centroids(cloud), cloud.facets.normal) > 0)


def test_curved_facets_divergence_theorem_and_closure():
    # non-planar bilinear facets: the point normals make both identities exact
    cloud = ParticleCloud.from_mesh(twisted_hex_mesh())
    F = cloud.facets
    pn = F.point_normals
    np.testing.assert_allclose(np.linalg.norm(pn, axis=2), 1.0, rtol=1e-14)
    np.testing.assert_allclose(np.einsum("fq,fqd->d", F.weights, pn), 0.0, atol=1e-13)
    flux = np.einsum("fqd,fqd,fq->", F.points, pn, F.weights)
    assert flux == pytest.approx(3 * cloud.total_volume, rel=1e-13)
    # the facet normal is the direction of the exact area vector
    av = np.einsum("fq,fqd->fd", F.weights, pn)
    np.testing.assert_allclose(av / np.linalg.norm(av, axis=1)[:, None], F.normal, atol=1e-14)
    # 2D and tet meshes with a curved (polygonal) boundary
    for mesh in (skfem.MeshTri.init_circle(2), annulus_quad_mesh(), skfem.MeshTet.init_ball(1)):
        cloud = ParticleCloud.from_mesh(mesh)
        F = cloud.facets
        flux = np.einsum("fqd,fd,fq->", F.points, F.normal, F.weights)
        assert flux == pytest.approx(cloud.dim * cloud.total_volume, rel=1e-13)
        np.testing.assert_allclose((F.area[:, None] * F.normal).sum(axis=0), 0.0, atol=1e-13)


def test_triangle_facet_rule_is_degree_4():
    # one tet: integrate monomials over its faces against exact triangle integrals
    X = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    cloud = ParticleCloud.from_arrays(X, [[0, 1, 2, 3]], "tet")
    F = cloud.facets
    (f,) = np.flatnonzero(np.isclose(F.normal[:, 2], -1.0))  # face z = 0 (unit right triangle)
    from math import factorial
    for a in range(5):
        for b in range(5 - a):
            exact = factorial(a) * factorial(b) / factorial(a + b + 2)
            val = np.sum(F.weights[f] * F.points[f, :, 0] ** a * F.points[f, :, 1] ** b)
            assert val == pytest.approx(exact, rel=1e-13, abs=1e-15)


# --------------------------------------------------------------------------------------
# periodic clouds
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("cell", ALL_CELLS)
def test_periodic_uniform(cell):
    d = 2 if cell in CELLS_2D else 3
    shape = [5, 4, 3][:d]
    lower = np.array([0.5, -1.0, 0.0][:d])
    upper = np.array([3.0, 1.0, 1.5][:d])
    h = (upper - lower) / shape
    cloud = ParticleCloud.grid(lower, upper, shape, periodic=True, cell=cell)
    assert cloud.n == np.prod(shape)
    assert cloud.periodic
    np.testing.assert_allclose(cloud.period, upper - lower)
    np.testing.assert_allclose(cloud.origin, lower)
    np.testing.assert_allclose(cloud.volume, np.prod(h), rtol=1e-13)
    np.testing.assert_allclose(cloud.centroid, cloud.X, atol=1e-14)
    np.testing.assert_allclose(cloud.spacing, np.broadcast_to(h, cloud.X.shape), rtol=1e-14)
    if cell in ("quad", "hex"):
        np.testing.assert_allclose(cloud.second_moment, np.broadcast_to(np.prod(h) * np.diag(h ** 2) / 12,
                                                                        (cloud.n, d, d)), rtol=1e-12, atol=1e-18)
    assert np.all(cloud.X >= lower) and np.all(cloud.X < upper)
    F = cloud.facets
    k = {"tri": 2, "quad": 2, "tet": 3, "hex": 4}[cell]
    q = {"tri": 3, "quad": 3, "tet": 6, "hex": 9}[cell]
    assert F.count == 0 and cloud.boundary_particles.size == 0
    assert F.nodes.shape == (0, k) and F.nodes.dtype == np.int64
    assert F.normal.shape == (0, d) and F.centroid.shape == (0, d)
    assert F.points.shape == (0, q, d) and F.weights.shape == (0, q)
    assert cloud.cells.max() < cloud.n and cloud.cells.dtype == np.int64
    lo, hi = cloud.bounding_box
    np.testing.assert_allclose(lo, lower)
    np.testing.assert_allclose(hi, upper)


@pytest.mark.parametrize("cell", ALL_CELLS)
def test_periodic_jittered(cell):
    d = 2 if cell in CELLS_2D else 3
    shape = [5, 4, 4][:d]
    lower = np.zeros(d)
    upper = np.array([2.0, 1.0, 1.0][:d])
    cloud = ParticleCloud.grid(lower, upper, shape, jitter=0.3, seed=7, periodic=True, cell=cell)
    assert cloud.total_volume == pytest.approx(np.prod(upper - lower), rel=1e-13)
    assert np.all(cloud.volume > 0)
    assert np.all(cloud.X >= lower) and np.all(cloud.X < upper)
    wrapped = lower + np.mod(cloud.centroid - lower, cloud.period)
    assert np.all((wrapped >= lower) & (wrapped < upper))
    h = (upper - lower) / shape
    assert np.all(np.abs(cloud.centroid - cloud.X) < h)
    assert np.all(cloud.spacing > 0) and np.all(cloud.spacing < 2 * h)
    # every particle moved (jitter is periodic, no fixed boundary)
    base = ParticleCloud.grid(lower, upper, shape, periodic=True, cell=cell)
    assert np.all(np.any(cloud.X != base.X, axis=1))


@pytest.mark.parametrize("cell", ["quad", "tri"])
def test_periodic_brute_force_2d(cell):
    period = np.array([2.0, 1.0])
    cloud = ParticleCloud.grid([0, 0], period, [5, 4], jitter=0.4, seed=9, periodic=True, cell=cell)
    V, c, M = brute_dual_2d(cloud.X, cloud.cells, cell, unwrap_period=period)
    np.testing.assert_allclose(cloud.volume, V, rtol=1e-12)
    np.testing.assert_allclose(cloud.centroid, c, atol=1e-13)
    np.testing.assert_allclose(cloud.second_moment, M, rtol=1e-10, atol=1e-16)


# --------------------------------------------------------------------------------------
# mesh inputs
# --------------------------------------------------------------------------------------
def assert_same_cloud(a, b):
    for name in ("X", "volume", "centroid", "second_moment", "spacing", "cells"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-14, atol=1e-15, err_msg=name)
    for name in ("nodes", "area", "normal", "centroid", "points", "weights"):
        np.testing.assert_allclose(getattr(a.facets, name), getattr(b.facets, name), rtol=1e-14, atol=1e-15,
                                   err_msg=name)
    assert a.cell_type == b.cell_type


@pytest.mark.parametrize("mesh_fn", [
    lambda: skfem.MeshTri.init_circle(2),
    annulus_quad_mesh,
    lambda: skfem.MeshTet.init_ball(1),
    twisted_hex_mesh,
])
def test_meshio_equals_skfem(mesh_fn):
    mesh = mesh_fn()
    a = ParticleCloud.from_mesh(mesh)
    m = to_meshio(mesh)
    # scikit-fem's simplices have sorted, orientation-free node lists
    b = ParticleCloud.from_mesh(m, orientation="any" if a.cell_type in ("tri", "tet") else None)
    assert_same_cloud(a, b)
    # a consistently oriented meshio mesh of the same cells
    assert_same_cloud(a, ParticleCloud.from_mesh(meshio.Mesh(a.X, [(m.cells[0].type, a.cells)])))
    if a.dim == 2:  # 2D meshio mesh with an all-zero z column, plus a boundary line block
        pts = np.hstack([m.points, np.zeros((m.points.shape[0], 1))])
        blocks = [(m.cells[0].type, a.cells), ("line", a.facets.nodes)]
        assert_same_cloud(a, ParticleCloud.from_mesh(meshio.Mesh(pts, blocks)))
    # round trips through the exporters
    assert_same_cloud(a, ParticleCloud.from_mesh(a.to_skfem()))
    assert_same_cloud(a, ParticleCloud.from_mesh(a.to_meshio()))


def test_skfem_hex_ordering_is_converted():
    mesh = skfem.MeshHex.init_tensor(np.linspace(0, 2, 3), np.linspace(0, 1, 2), np.linspace(0, 1, 3))
    cloud = ParticleCloud.from_mesh(mesh)
    # VTK order: a right-handed corner triad (x1 - x0, x3 - x0, x4 - x0) and, for boxes,
    # x2 = x1 + x3 - x0, x5 = x1 + x4 - x0, x6 = x2 + x4 - x0, x7 = x3 + x4 - x0
    x = cloud.X[cloud.cells]
    a, b, c = x[:, 1] - x[:, 0], x[:, 3] - x[:, 0], x[:, 4] - x[:, 0]
    assert np.all(np.einsum("ed,ed->e", np.cross(a, b), c) > 0)
    np.testing.assert_allclose(x[:, 2], x[:, 1] + b)
    np.testing.assert_allclose(x[:, 5], x[:, 1] + c)
    np.testing.assert_allclose(x[:, 6], x[:, 2] + c)
    np.testing.assert_allclose(x[:, 7], x[:, 3] + c)
    assert cloud.total_volume == pytest.approx(2.0)
    np.testing.assert_allclose(cloud.volume[np.all(cloud.X == 0, axis=1)], 1.0 * 1.0 * 0.5 / 8)


@pytest.mark.parametrize("cell", ALL_CELLS)
def test_negatively_oriented_mesh_is_reoriented(cell):
    cloud, _, _ = box_grid(cell, jitter=0.2)
    flip = {"tri": [0, 2, 1], "quad": [0, 3, 2, 1], "tet": [1, 0, 2, 3], "hex": [4, 5, 6, 7, 0, 1, 2, 3]}[cell]
    other = ParticleCloud.from_arrays(cloud.X, cloud.cells[:, flip], cell)
    np.testing.assert_allclose(other.volume, cloud.volume, rtol=1e-13)
    np.testing.assert_allclose(other.second_moment, cloud.second_moment, rtol=1e-11, atol=1e-17)
    np.testing.assert_allclose(other.facets.area.sum(), cloud.facets.area.sum(), rtol=1e-13)
    assert np.all(np.einsum("fd,fd->f", other.facets.centroid - owner_centroids(other), other.facets.normal) > 0)


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_rejects_bad_points():
    X = SQUARE.copy()
    X[2, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite coordinates at particle 2"):
        ParticleCloud.from_arrays(X, [[0, 1, 2, 3]], "quad")
    X = np.vstack([SQUARE, SQUARE[1] + 1e-15])
    with pytest.raises(ValueError, match="coincident particles 1 and 4"):
        ParticleCloud.from_arrays(X, [[0, 1, 2], [0, 2, 3], [4, 2, 1]], "tri")
    with pytest.raises(ValueError, match=r"shape \(N, 2\) or \(N, 3\)"):
        ParticleCloud.from_arrays(np.zeros((4, 4)), [[0, 1, 2, 3]], "quad")
    with pytest.raises(ValueError, match=r"shape \(N, 2\) or \(N, 3\)"):
        ParticleCloud.from_arrays(np.zeros(8), [[0, 1, 2, 3]], "quad")
    with pytest.raises(ValueError, match="needs 3D points"):
        ParticleCloud.from_arrays(SQUARE, [[0, 1, 2, 3]], "tet")
    with pytest.raises(ValueError, match="not referenced by any cell"):
        ParticleCloud.from_arrays(np.vstack([SQUARE, [[5.0, 5.0]]]), [[0, 1, 2, 3]], "quad")


def test_rejects_bad_connectivity():
    with pytest.raises(ValueError, match=r"must have shape \(E, 3\)"):
        ParticleCloud.from_arrays(SQUARE, [[0, 1, 2, 3]], "tri")
    with pytest.raises(ValueError, match="unknown cell type 'triangle'"):
        ParticleCloud.from_arrays(SQUARE, [[0, 1, 2]], "triangle")
    with pytest.raises(ValueError, match="cell 1 references a node outside"):
        ParticleCloud.from_arrays(SQUARE, [[0, 1, 2], [0, 2, 4]], "tri")
    with pytest.raises(ValueError, match="no cells"):
        ParticleCloud.from_arrays(SQUARE, np.zeros((0, 3), int), "tri")


def test_rejects_degenerate_and_inverted_cells():
    X = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="zero-volume .*tri cell 0"):
        ParticleCloud.from_arrays(X, [[0, 1, 2], [0, 2, 3]], "tri")
    # one triangle with the opposite orientation of the others
    X = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [2.0, 0.0], [2.0, 1.0]])
    with pytest.raises(ValueError, match="inverted tri cell 2"):
        ParticleCloud.from_arrays(X, [[0, 1, 2], [0, 2, 3], [1, 2, 4], [4, 5, 2]], "tri")
    # bow-tie quad (self-intersecting): det J changes sign inside
    with pytest.raises(ValueError, match="inverted or degenerate quad cell 0.*changes sign"):
        ParticleCloud.from_arrays(SQUARE, [[0, 2, 1, 3]], "quad")
    # non-convex quad (reflex corner)
    Xc = np.array([[0.0, 0.0], [1.0, 0.0], [0.3, 0.3], [0.0, 1.0]])
    with pytest.raises(ValueError, match="inverted or degenerate quad cell 0"):
        ParticleCloud.from_arrays(Xc, [[0, 1, 2, 3]], "quad")
    # inverted quad among positive ones
    X = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 1.0]])
    with pytest.raises(ValueError, match="inverted quad cell 1 .*opposite sign"):
        ParticleCloud.from_arrays(X, [[0, 1, 4, 3], [1, 4, 5, 2], [1, 2, 5, 4]], "quad")
    # flat tetrahedron and inverted hexahedron
    T = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    with pytest.raises(ValueError, match="zero-volume .*tet cell 0"):
        ParticleCloud.from_arrays(T, [[0, 1, 2, 3]], "tet")
    cloud = ParticleCloud.grid([0, 0, 0], [1, 1, 1], [2, 1, 1], cell="hex")
    cells = cloud.cells.copy()
    cells[1] = cells[1][[4, 5, 6, 7, 0, 1, 2, 3]]
    with pytest.raises(ValueError, match="inverted hex cell 1"):
        ParticleCloud.from_arrays(cloud.X, cells, "hex")
    X = cloud.X.copy()
    X[cloud.cells[0, 6]] = X[cloud.cells[0, 0]] + [0.05, 0.05, 0.05]  # corner pushed through the cell
    with pytest.raises(ValueError, match="hex cell 0"):
        ParticleCloud.from_arrays(X, cloud.cells, "hex")


def test_orientation_free_input_detects_fold_over():
    cloud = ParticleCloud.grid([0, 0], [2, 2], [2, 2], cell="tri")
    X = cloud.X.copy()
    centre = 4
    # mixed node orders are accepted with orientation="any" (scikit-fem style)
    cells = cloud.cells.copy()
    cells[::2] = cells[::2][:, [0, 2, 1]]
    ok = ParticleCloud.from_arrays(X, cells, "tri", orientation="any")
    np.testing.assert_allclose(ok.volume, cloud.volume, rtol=1e-14)
    with pytest.raises(ValueError, match="inverted tri cell 0 .*opposite sign"):
        ParticleCloud.from_arrays(X, cells, "tri")
    # moving the centre node outside its star folds the mesh over
    X[centre] = [2.6, 1.2]
    with pytest.raises(ValueError, match="inverted tri cell: cells .* same side of their shared face"):
        ParticleCloud.from_arrays(X, cells, "tri", orientation="any")
    with pytest.raises(ValueError, match="orientation must be"):
        ParticleCloud.from_arrays(X, cells, "tri", orientation="sorted")


def test_rejects_bad_grid_arguments():
    with pytest.raises(ValueError, match="same length"):
        ParticleCloud.grid([0, 0], [1, 1, 1], [2, 2])
    with pytest.raises(ValueError, match="same length"):
        ParticleCloud.grid([0, 0], [1, 1], [2, 2, 2])
    with pytest.raises(ValueError, match="lower must be a vector of 2 or 3 coordinates"):
        ParticleCloud.grid([0], [1], [2])
    with pytest.raises(ValueError, match="shape must have 2 or 3 entries"):
        ParticleCloud.grid([0, 0], [1, 1], [[2, 2]])
    with pytest.raises(ValueError, match=r"shape must be positive.*shape\[1\] = 0"):
        ParticleCloud.grid([0, 0], [1, 1], [2, 0])
    with pytest.raises(ValueError, match=r"upper must exceed lower.*lower\[0\]"):
        ParticleCloud.grid([1, 0], [1, 1], [2, 2])
    with pytest.raises(ValueError, match="unknown cell 'triangle'"):
        ParticleCloud.grid([0, 0], [1, 1], [2, 2], cell="triangle")
    with pytest.raises(ValueError, match="does not match the dimension 3"):
        ParticleCloud.grid([0, 0, 0], [1, 1, 1], [2, 2, 2], cell="quad")
    with pytest.raises(ValueError, match="does not match the dimension 2"):
        ParticleCloud.grid([0, 0], [1, 1], [2, 2], cell="tet")
    for j in (-0.1, 0.5, np.nan):
        with pytest.raises(ValueError, match=r"jitter must be in \[0, 0.5\)"):
            ParticleCloud.grid([0, 0], [1, 1], [2, 2], jitter=j)
    with pytest.raises(ValueError, match="shape must be integers"):
        ParticleCloud.grid([0, 0], [1, 1], [2.5, 2])
    with pytest.raises(ValueError, match=r"axes\[1\] must be strictly increasing"):
        ParticleCloud.from_axes([[0, 1, 2], [0, 1, 1]])
    with pytest.raises(ValueError, match=r"axes\[0\] must be a 1D array of at least 2"):
        ParticleCloud.from_axes([[0], [0, 1]])
    with pytest.raises(ValueError, match="2 or 3 coordinate arrays"):
        ParticleCloud.from_axes([[0, 1]])


def test_grid_reports_jitter_that_cannot_be_fixed(monkeypatch):
    from spg.geometry import jitter

    monkeypatch.setattr(jitter, "RESAMPLE_ROUNDS", 0)
    with pytest.raises(ValueError, match="inverted or flat tet cells.*smaller jitter"):
        ParticleCloud.grid([0, 0, 0], [1, 1, 1], [6, 6, 6], jitter=0.45, cell="tet")


def test_rejects_unsupported_meshes():
    with pytest.raises(ValueError, match="unsupported scikit-fem mesh type MeshTri2"):
        ParticleCloud.from_mesh(skfem.MeshTri2.init_circle(1))
    with pytest.raises(ValueError, match="unsupported scikit-fem mesh type MeshLine1"):
        ParticleCloud.from_mesh(skfem.MeshLine1())
    with pytest.raises(ValueError, match="unsupported mesh type"):
        ParticleCloud.from_mesh("mesh.msh")
    with pytest.raises(ValueError, match="unsupported mesh type"):
        ParticleCloud.from_mesh((SQUARE, [[0, 1, 2, 3]]))
    pts = np.vstack([SQUARE, [[2.0, 0.0]]])
    with pytest.raises(ValueError, match="mixes cell types"):
        ParticleCloud.from_mesh(meshio.Mesh(pts, [("quad", [[0, 1, 2, 3]]), ("triangle", [[1, 4, 2]])]))
    with pytest.raises(ValueError, match="no supported cells"):
        ParticleCloud.from_mesh(meshio.Mesh(SQUARE, [("line", [[0, 1]])]))
    with pytest.raises(ValueError, match="unsupported meshio cell type 'triangle6'"):
        ParticleCloud.from_mesh(meshio.Mesh(np.zeros((6, 2)), [("triangle6", [[0, 1, 2, 3, 4, 5]])]))
    with pytest.raises(ValueError, match="non-zero z coordinates .*point 2"):
        ParticleCloud.from_mesh(meshio.Mesh(np.c_[SQUARE, [0, 0, 1.0, 0]], [("quad", [[0, 1, 2, 3]])]))
    with pytest.raises(ValueError, match="need 3D points"):
        ParticleCloud.from_mesh(meshio.Mesh(np.zeros((4, 2)), [("tetra", [[0, 1, 2, 3]])]))


# --------------------------------------------------------------------------------------
# determinism and conveniences
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("cell", ALL_CELLS)
def test_determinism(cell):
    a, _, _ = box_grid(cell, jitter=0.3, seed=42)
    b, _, _ = box_grid(cell, jitter=0.3, seed=42)
    c, _, _ = box_grid(cell, jitter=0.3, seed=43)
    for name in ("X", "volume", "centroid", "second_moment", "spacing", "cells"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.facets.points, b.facets.points)
    assert not np.array_equal(a.X, c.X)
    # only interior nodes move
    base, _, _ = box_grid(cell)
    moved = np.any(a.X != base.X, axis=1)
    np.testing.assert_array_equal(np.flatnonzero(~moved), base.boundary_particles)
    d = a.dim
    h = (np.array([2.0, 1.5, 1.0][:d])) / (np.array([8, 6]) if d == 2 else np.array([4, 3, 3]))
    assert np.all(np.abs(a.X - base.X) <= 0.3 * h + 1e-15)


def test_conveniences():
    cloud = ParticleCloud.grid([0, -1], [2, 1], [4, 2], cell="tri")
    lo, hi = cloud.bounding_box
    np.testing.assert_array_equal(lo, [0, -1])
    np.testing.assert_array_equal(hi, [2, 1])
    assert cloud.total_volume == pytest.approx(4.0)
    assert cloud.n == 15 and cloud.dim == 2 and not cloud.periodic
    text = repr(cloud)
    assert "n=15" in text and "dim=2" in text and "'tri'" in text and "periodic=False" in text
    per = ParticleCloud.grid([0, 0, 0], [1, 1, 1], [2, 3, 2], periodic=True, cell="hex")
    assert "periodic=True" in repr(per) and "n=12" in repr(per)
    with pytest.raises(ValueError, match="periodic"):
        per.to_skfem()
    empty = BoundaryFacets.empty(3, 4, 9)
    assert empty.count == 0 and empty.points.shape == (0, 9, 3)
    assert cloud.cells.dtype == np.int64 and cloud.facets.nodes.dtype == np.int64


def test_moderately_large_grid_is_fast():
    import time

    t = time.perf_counter()
    cloud = ParticleCloud.grid([0, 0], [1, 1], [300, 300], jitter=0.3, cell="quad")
    assert cloud.total_volume == pytest.approx(1.0, rel=1e-13)
    assert time.perf_counter() - t < 10.0
