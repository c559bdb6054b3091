"""spg.approximation.visibility: the boundary is opaque to kernel supports (Organ et al. 1996)."""
import numpy as np
import pytest
from matplotlib.path import Path

import spg
from spg.approximation.neighbors import find_neighbors, support_sizes
from spg.approximation.visibility import blocked_pairs, visible


def pairs(nb):
    rows = np.repeat(np.arange(nb.indptr.size - 1), np.diff(nb.indptr))
    return rows, nb.indices


def test_convex_body_keeps_every_pair():
    cloud = spg.ParticleCloud.grid((0, 0), (1, 1), (6, 6), jitter=0.3)
    rng = np.random.default_rng(0)
    pts = np.concatenate([rng.uniform(0, 1, (200, 2)), cloud.facets.points.reshape(-1, 2), cloud.X])
    nb = find_neighbors(pts, cloud.X, support_sizes(cloud.spacing, 2.0))
    out = visible(nb, pts, cloud.X, cloud)
    assert np.array_equal(out.indices, nb.indices) and np.array_equal(out.indptr, nb.indptr)


@pytest.mark.parametrize("d", [2, 3])
def test_two_bodies_a_gap_apart_do_not_see_each_other(d):
    gap = 1e-3
    cell = "quad" if d == 2 else "hex"
    a = spg.ParticleCloud.grid((0.0,) * d, (1.0,) * d, (4,) * d, cell=cell)
    shift = np.zeros(d)
    shift[0] = 1.0 + gap
    X = np.concatenate([a.X, a.X + shift])
    both = spg.ParticleCloud.from_arrays(X, np.concatenate([a.cells, a.cells + a.n]), cell)
    rng = np.random.default_rng(1)
    lo = np.zeros(d)
    hi = np.ones(d)
    hi[0] = 2.0 + gap
    pts = rng.uniform(lo, hi, (400, d))
    pts = pts[np.abs(pts[:, 0] - 1.0 - gap / 2) > gap]  # inside one of the bodies
    # and points on the boundary: facet Gauss points and the particles themselves (a segment
    # from a face straight across the gap crosses no facet, but leaves the body where it starts)
    pts = np.concatenate([pts, both.facets.points.reshape(-1, d), both.X])
    nb = find_neighbors(pts, both.X, support_sizes(both.spacing, 1.5))
    p, j = pairs(nb)
    side_p = pts[p, 0] > 1.0 + gap / 2
    side_j = j >= a.n
    assert np.any(side_p != side_j)  # the supports do reach across the gap
    out = visible(nb, pts, both.X, both)
    p2, j2 = pairs(out)
    assert np.all((pts[p2, 0] > 1.0 + gap / 2) == (j2 >= a.n))  # no pair across the gap is left
    assert out.indices.size == int(np.sum(side_p == side_j))  # and every pair within a body is kept
    np.testing.assert_array_equal(out.dx, pts[p2] - both.X[j2])


def slit_square():
    """Unit square with a thin notch from x = 0 to the tip (0.5, 0.5): upper face y = 0.5,
    lower face y = 0.5 - 1e-3 (x <= 0.25) rising to the tip."""
    w = 1e-3
    xs = np.linspace(0, 1, 5)
    pts, index = [], {}

    def node(key, xy):
        if key not in index:
            index[key] = len(pts)
            pts.append(xy)
        return index[key]

    cells = []
    for j in range(4):
        for i in range(4):
            ids = []
            for (di, dj) in ((0, 0), (1, 0), (1, 1), (0, 1)):
                ii, jj = i + di, j + dj
                x, y = xs[ii], xs[jj]
                if jj == 2 and ii < 2 and j == 1:  # lower cells: the lower face of the notch
                    ids.append(node(("low", ii), (x, y - w)))
                else:
                    ids.append(node((ii, jj), (x, y)))
            cells.append(ids)
    X = np.array(pts, float)
    notch = Path([(0, 0.5), (0.25, 0.5), (0.5, 0.5), (0.25, 0.5 - w), (0, 0.5 - w)])
    return spg.ParticleCloud.from_arrays(X, cells, "quad"), notch


def test_thin_slit_blocks_exactly_the_segments_through_the_notch():
    cloud, notch = slit_square()
    assert cloud.total_volume == pytest.approx(1.0 - 0.5 * 1e-3 * 0.25 - 1e-3 * 0.25, rel=1e-12)
    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 1, (600, 2))
    pts = pts[~notch.contains_points(pts, radius=1e-9)]
    nb = find_neighbors(pts, cloud.X, support_sizes(cloud.spacing, 2.0))
    blocked = blocked_pairs(nb, pts, cloud.X, cloud)
    # independent oracle: matplotlib's segment / filled-polygon intersection, on the segment
    # shortened by 1e-7 at both ends (a segment that only ends on the notch face is not blocked)
    p, j = pairs(nb)
    a, b = pts[p], cloud.X[j]
    a2, b2 = a + 1e-7 * (b - a), b - 1e-7 * (b - a)
    inside = np.array([Path([u, v]).intersects_path(notch, filled=True) for u, v in zip(a2, b2)])
    assert inside.sum() > 20  # the test exercises the slit
    assert np.array_equal(blocked, inside)
    # and visible() drops exactly those pairs
    out = visible(nb, pts, cloud.X, cloud)
    assert out.indices.size == nb.indices.size - int(inside.sum())


def test_gap_model_with_visibility_solves_like_one_square():
    """Two squares 1e-3 apart (less than a support): without the visibility option the kernels
    couple them; with it (Options.visibility) each solves like the single square, to round-off."""
    gap = 1e-3
    a = spg.ParticleCloud.grid((0, 0), (1, 1), (4, 4))
    both = spg.ParticleCloud.from_arrays(np.concatenate([a.X, a.X + [1 + gap, 0]]),
                                         np.concatenate([a.cells, a.cells + a.n]), "quad")
    mat = spg.LinearElastic(1.0, 0.3, plane="strain")
    xb = 1 + gap
    kw = dict(dirichlet=[spg.Dirichlet(lambda X: (X[:, 0] == 0) | (X[:, 0] == xb), 0.0)],
              traction=[spg.Traction(lambda x: np.isclose(x[:, 0], 1) | np.isclose(x[:, 0], xb + 1), (1.0, 0.3))])
    for integration in ("scni", "spg"):
        ref = spg.LinearModel(a, mat, integration=integration).solve(
            dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0, 0.0)],
            traction=[spg.Traction(lambda x: np.isclose(x[:, 0], 1), (1.0, 0.3))]).coefficients
        coupled = spg.LinearModel(both, mat, integration=integration).solve(**kw).coefficients
        assert np.abs(coupled[a.n:] - ref).max() > 0.1 * np.abs(ref).max()  # the kernel couples the squares
        sol = spg.LinearModel(both, mat, integration=integration, visibility=True).solve(**kw).coefficients
        np.testing.assert_allclose(sol[: a.n], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        np.testing.assert_allclose(sol[a.n:], ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_l_shape_re_entrant_corner():
    """L-shaped body [0,2]^2 minus (1,2]^2: exactly the segments through the missing square are
    dropped, including those from boundary points and from the re-entrant corner particle."""
    full = spg.ParticleCloud.grid((0, 0), (2, 2), (4, 4), cell="tri")
    keep = ~np.all(full.X[full.cells].mean(axis=1) > 1.0, axis=1)
    used = np.unique(full.cells[keep])
    remap = np.full(full.n, -1)
    remap[used] = np.arange(used.size)
    cloud = spg.ParticleCloud.from_arrays(full.X[used], remap[full.cells[keep]], "tri")
    assert cloud.total_volume == pytest.approx(3.0, rel=1e-14)
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 2, (500, 2))
    pts = pts[~np.all(pts > 1.0, axis=1)]
    pts = np.concatenate([pts, cloud.facets.points.reshape(-1, 2), cloud.X])
    nb = find_neighbors(pts, cloud.X, support_sizes(cloud.spacing, 2.5))
    blocked = blocked_pairs(nb, pts, cloud.X, cloud)
    e = 1e-9
    hole = Path([(1 + e, 1 + e), (2 + e, 1 + e), (2 + e, 2 + e), (1 + e, 2 + e)])  # the open missing square
    p, j = pairs(nb)
    a, b = pts[p], cloud.X[j]
    through = np.array([Path([u, v]).intersects_path(hole, filled=True) for u, v in zip(a, b)])
    corner = int(np.flatnonzero(np.all(cloud.X == 1.0, axis=1))[0])
    assert through.sum() > 50 and np.sum(through & (j == corner)) == 0  # nothing to the corner passes the hole
    assert np.sum(~through & (j == corner)) > 10  # the corner sees its (270 degree) neighbourhood
    assert np.array_equal(blocked, through)
