"""Tests of the cubic B-spline window (spg.approximation.kernels.window) and the cell-list neighbour search
(spg.approximation.neighbors) against numpy formulas, finite differences and brute-force / cKDTree oracles."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree

from tests.unit import shape_reference as ref
from spg.approximation.kernels.window import BOX, SPHERE, cubic, cubic_dz, window
from spg.approximation.neighbors import Neighbors, dilation_vector, find_neighbors, support_sizes

SHAPES = {"box": BOX, "sphere": SPHERE}


# tiny point sets: numba's parallel launch overhead would dominate (see tests/conftest.py)
pytestmark = pytest.mark.usefixtures("single_thread")


# ============================================================================ kernel
def spg_window(dx, a, shape):
    dx = np.atleast_2d(dx)
    a = np.broadcast_to(a, dx.shape)
    w = np.empty(len(dx))
    g = np.empty(dx.shape)
    for i in range(len(dx)):
        gi = np.empty(dx.shape[1])
        w[i] = window(np.ascontiguousarray(dx[i]), np.ascontiguousarray(a[i]), SHAPES[shape], gi)
        g[i] = gi
    return w, g


@pytest.mark.parametrize("shape", ["box", "sphere"])
@pytest.mark.parametrize("d", [1, 2, 3])
def test_window_matches_numpy_formula(shape, d):
    rng = np.random.default_rng(10 + d)
    a = rng.uniform(0.5, 2.0, size=(400, d))
    dx = rng.uniform(-1.2, 1.2, size=(400, d)) * a
    w, g = spg_window(dx, a, shape)
    w_ref, g_ref = ref.window(dx, a, shape)
    assert np.any(w > 0) and np.any(w == 0)
    np.testing.assert_allclose(w, w_ref, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(g, g_ref, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("shape", ["box", "sphere"])
@pytest.mark.parametrize("d", [2, 3])
def test_window_gradient_central_differences(shape, d):
    rng = np.random.default_rng(20 + d)
    a = rng.uniform(0.5, 2.0, size=(200, d))
    dx = rng.uniform(-0.98, 0.98, size=(200, d)) * a
    if shape == "sphere":
        dx *= 0.99 / np.maximum(1.0, np.sqrt(np.sum((dx / a) ** 2, axis=1)))[:, None]
    _, g = spg_window(dx, a, shape)
    step = 1e-5 * a.min()
    fd = np.empty_like(g)
    for k in range(d):
        e = np.zeros(d)
        e[k] = step
        wp, _ = spg_window(dx + e, a, shape)
        wm, _ = spg_window(dx - e, a, shape)
        fd[:, k] = (wp - wm) / (2 * step)
    scale = np.abs(g).max()
    assert np.max(np.abs(fd - g)) < 1e-7 * scale


@pytest.mark.parametrize("shape", ["box", "sphere"])
def test_window_zero_outside_and_normalisation(shape):
    a = np.array([0.3, 0.7, 1.1])
    # on or beyond the edge along one axis
    for k in range(3):
        for fac in (1.0, 1.0 + 1e-9, 1.5, 10.0):
            dx = np.zeros(3)
            dx[k] = fac * a[k] * (-1) ** k
            w, g = spg_window(dx, a, shape)
            assert w[0] == 0.0 and np.all(g == 0.0)
    # inside every axis, but outside the ellipsoid: zero for the sphere only
    dx = 0.8 * a
    w, g = spg_window(dx, a, shape)
    if shape == "sphere":
        assert w[0] == 0.0 and np.all(g == 0.0)
    else:
        assert w[0] > 0.0
    # normalisation phi(0) = 2/3 per factor
    w, g = spg_window(np.zeros(3), a, shape)
    assert w[0] == pytest.approx((2 / 3) ** 3 if shape == "box" else 2 / 3, rel=1e-15)
    assert np.all(g == 0.0)


def test_cubic_continuity_and_values():
    assert cubic(0.0) == pytest.approx(2 / 3, rel=1e-15)
    assert cubic(0.5) == pytest.approx(1 / 6, rel=1e-15)
    assert cubic(1.0) == 0.0 and cubic_dz(1.0) == 0.0
    assert cubic(1.5) == 0.0 and cubic_dz(1.5) == 0.0
    eps = 1e-9
    for z0 in (0.5, 1.0):
        assert abs(cubic(z0 - eps) - cubic(z0 + eps)) < 1e-8
        assert abs(cubic_dz(z0 - eps) - cubic_dz(z0 + eps)) < 1e-8
    assert cubic_dz(0.5) == pytest.approx(-1.0, rel=1e-15)
    assert abs(cubic_dz(1.0 - eps)) < 1e-8 and abs(cubic(1.0 - eps)) < 1e-8
    # second derivative continuous at 1/2 (C2 spline): one-sided difference quotients agree
    h = 1e-6
    d2m = (cubic_dz(0.5) - cubic_dz(0.5 - h)) / h
    d2p = (cubic_dz(0.5 + h) - cubic_dz(0.5)) / h
    assert abs(d2m - 4.0) < 1e-4 and abs(d2p - 4.0) < 1e-4
    z = np.linspace(0, 1.3, 1001)
    np.testing.assert_allclose([cubic(t) for t in z], ref.cubic(z), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose([cubic_dz(t) for t in z], ref.cubic_dz(z), rtol=1e-14, atol=1e-15)
    assert all(cubic(t) >= 0.0 for t in z)


def test_cubic_nonnegative_and_accurate_near_support_edge():
    z = 1.0 - np.logspace(-12, -6, 25)
    vals = np.array([cubic(t) for t in z])
    assert np.all(vals >= 0.0), vals.min()
    np.testing.assert_allclose(vals, 4.0 / 3.0 * (1.0 - z) ** 3, rtol=1e-6, atol=1e-300)


# ============================================================================ neighbour oracle
def kdtree_oracle(points, centers, support, shape):
    """cKDTree (Chebyshev ball of the largest support) candidates, then the exact test.

    Returns per point (sure set, ambiguous set): ambiguous are particles within round-off of
    spg's 1e-12 edge exclusion, which either answer may contain.
    """
    tree = cKDTree(centers)
    cand = tree.query_ball_point(points, r=float(support.max()) * 1.0000001, p=np.inf)
    out = []
    for x, c in zip(points, cand):
        c = np.asarray(sorted(c), dtype=np.int64)
        dx = x[None, :] - centers[c]
        z = ref.normalized_distance(dx, support[c], shape)
        sure = set(c[z < ref.EDGE - 1e-14].tolist())
        amb = set(c[np.abs(z - ref.EDGE) <= 1e-14].tolist())
        out.append((sure, amb))
    return out


def tiled_oracle(points, centers, support, shape, period):
    """Periodic oracle: tile the particles over all 3^d image boxes and test every image."""
    period = np.asarray(period, dtype=float)
    d = centers.shape[1]
    out = []
    for x in points:
        hits = {}
        for s in ref.image_shifts(d):
            dx = x[None, :] - (centers + s * period)
            z = ref.normalized_distance(dx, support, shape)
            for j in np.flatnonzero(z < ref.EDGE):
                assert j not in hits, "oracle: particle seen through two images"
                hits[int(j)] = dx[j]
        out.append(hits)
    return out


def check_rows(nb: Neighbors, points, centers):
    assert nb.indptr.shape == (len(points) + 1,)
    assert nb.indptr[0] == 0 and np.all(np.diff(nb.indptr) >= 0)
    assert nb.indices.shape == (nb.indptr[-1],)
    assert nb.dx.shape == (nb.indptr[-1], centers.shape[1])
    assert nb.indices.dtype == np.int64 and nb.indptr.dtype == np.int64
    np.testing.assert_array_equal(nb.counts, np.diff(nb.indptr))
    for p in range(len(points)):
        row = nb.indices[nb.indptr[p]:nb.indptr[p + 1]]
        assert np.all(np.diff(row) > 0), f"row {p} not strictly sorted: {row}"


def cloud(d, kind, seed=0):
    n = 15 if d == 2 else 7
    X, h = ref.grid([n] * d)
    if kind == "jittered":
        X = ref.jitter(X, h, 0.3, seed=seed)
    return X, h


def supports(X, h, kind, seed=0):
    rng = np.random.default_rng(seed + 100)
    if kind == "random":  # per particle and per axis
        return h * rng.uniform(0.9, 2.4, size=X.shape)
    return np.full(X.shape, float(kind)) * h


def queries(X, kind, seed=0):
    if kind == "particles":
        return X.copy()
    rng = np.random.default_rng(seed + 200)
    lo, hi = X.min(axis=0), X.max(axis=0)
    return rng.uniform(lo - 0.05, hi + 0.05, size=(150, X.shape[1]))


@pytest.mark.parametrize("query", ["particles", "random"])
@pytest.mark.parametrize("sup", ["1.2", "1.5", "2.0", "random"])
@pytest.mark.parametrize("kind", ["uniform", "jittered"])
@pytest.mark.parametrize("shape", ["box", "sphere"])
@pytest.mark.parametrize("d", [2, 3])
def test_neighbors_match_kdtree_oracle(d, shape, kind, sup, query):
    X, h = cloud(d, kind, seed=d)
    a = supports(X, h, sup, seed=d)
    pts = queries(X, query, seed=d)
    nb = find_neighbors(pts, X, a, shape=shape)
    check_rows(nb, pts, X)
    oracle = kdtree_oracle(pts, X, a, shape)
    for p, (sure, amb) in enumerate(oracle):
        lo, hi = nb.indptr[p], nb.indptr[p + 1]
        got = set(nb.indices[lo:hi].tolist())
        assert sure <= got <= sure | amb, (p, sorted(sure ^ got))
        # dx = x_p - X_J exactly
        np.testing.assert_array_equal(nb.dx[lo:hi], pts[p] - X[nb.indices[lo:hi]])
    assert nb.indptr[-1] > 0


@pytest.mark.parametrize("shape", ["box", "sphere"])
def test_edge_exclusion_on_lattice(shape):
    """Dilation 2.0 on a uniform lattice puts particles exactly on the support edge: excluded."""
    X, h = ref.grid([9, 9])
    a = np.full(X.shape, 2.0 * h)
    c = 40  # centre particle (4, 4)
    nb = find_neighbors(X[c:c + 1], X, a, shape=shape)
    got = nb.indices[nb.indptr[0]:nb.indptr[1]]
    dxi = np.rint((X[got] - X[c]) / h).astype(int)
    # box: |dx_k| = 2h is on the edge; sphere: r = 2h on the edge, r = sqrt(5)h outside
    assert len(got) == 9 and np.all(np.abs(dxi) <= 1)
    # slightly larger supports take the edge particles in
    nb = find_neighbors(X[c:c + 1], X, a * (1 + 1e-9), shape=shape)
    assert nb.counts[0] == (25 if shape == "box" else 13)


@pytest.mark.parametrize("shape", ["box", "sphere"])
@pytest.mark.parametrize("d", [2, 3])
def test_neighbors_anisotropic_axes(d, shape):
    """Different supports per axis (and a stretched grid): the box test is per axis."""
    n = [15, 9] if d == 2 else [7, 5, 6]
    L = [1.0, 0.4] if d == 2 else [1.0, 0.5, 2.0]
    X, h = ref.grid(n, L)
    X = ref.jitter(X, h, 0.3, seed=5)
    hs = ref.nodal_spacing(X, n)
    a = hs * np.array([1.3, 1.9, 1.6][:d])
    np.testing.assert_allclose(support_sizes(hs, [1.3, 1.9, 1.6][:d]), a, rtol=0, atol=0)
    pts = np.vstack([X, queries(X, "random", seed=7)])
    nb = find_neighbors(pts, X, a, shape=shape)
    check_rows(nb, pts, X)
    brute = ref.brute_neighbors(pts, X, a, shape)
    for p, (idx, dx) in enumerate(brute):
        lo, hi = nb.indptr[p], nb.indptr[p + 1]
        np.testing.assert_array_equal(nb.indices[lo:hi], idx)
        np.testing.assert_array_equal(nb.dx[lo:hi], dx)


# ============================================================================ periodic
@pytest.mark.parametrize("shape", ["box", "sphere"])
@pytest.mark.parametrize("d,n,dil", [(2, 15, 1.5), (2, 15, 2.0), (3, 7, 1.5), (2, 3, 1.4), (2, 4, 1.9),
                                     (3, 3, 1.4), (3, 4, 1.9)])
def test_periodic_neighbors_match_tiled_oracle(d, n, dil, shape):
    L = np.array([1.0, 0.7, 1.3][:d])
    X, h = ref.periodic_grid([n] * d, L)
    rng = np.random.default_rng(n + d)
    if n > 4:
        X = X + rng.uniform(-0.3, 0.3, size=X.shape) * h
        X = np.mod(X, L)
    a = dil * h * rng.uniform(0.9, 1.0, size=X.shape) if n > 4 else np.full(X.shape, dil) * h
    pts = np.vstack([X, rng.uniform(0, 1, size=(60, d)) * L])
    nb = find_neighbors(pts, X, a, shape=shape, period=L)
    check_rows(nb, pts, X)
    oracle = tiled_oracle(pts, X, a, shape, L)
    for p, hits in enumerate(oracle):
        lo, hi = nb.indptr[p], nb.indptr[p + 1]
        idx = nb.indices[lo:hi]
        assert len(set(idx.tolist())) == len(idx), "duplicate neighbours"
        assert set(idx.tolist()) == set(hits), (p, sorted(set(idx.tolist()) ^ set(hits)))
        expect = np.array([hits[j] for j in idx]).reshape(-1, d)
        np.testing.assert_allclose(nb.dx[lo:hi], expect, rtol=0, atol=1e-13)
        assert np.all(np.abs(nb.dx[lo:hi]) <= 0.5 * L + 1e-14)  # minimum image
    if n <= 4:  # a small box: every particle sees (2k+1)^d images' worth of neighbours, but once
        assert nb.counts.max() <= len(X)


@pytest.mark.parametrize("d", [2, 3])
def test_periodic_points_outside_primary_box(d):
    L = np.array([1.0, 0.8, 1.2][:d])
    X, h = ref.periodic_grid([8, 6, 7][:d], L)
    a = 1.5 * np.broadcast_to(h, X.shape).copy()
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 1, size=(40, d)) * L
    shift = rng.integers(-3, 4, size=pts.shape) * L
    nb0 = find_neighbors(pts, X, a, period=L)
    nb1 = find_neighbors(pts + shift, X, a, period=L)
    np.testing.assert_array_equal(nb0.indptr, nb1.indptr)
    np.testing.assert_array_equal(nb0.indices, nb1.indices)
    np.testing.assert_allclose(nb0.dx, nb1.dx, rtol=0, atol=1e-12)


def test_periodic_equals_nonperiodic_in_the_interior():
    X, h = ref.periodic_grid([12, 12], [1.0, 1.0])
    a = np.full(X.shape, 1.5) * h
    rng = np.random.default_rng(4)
    pts = rng.uniform(0.3, 0.6, size=(30, 2))
    a0 = find_neighbors(pts, X, a)
    a1 = find_neighbors(pts, X, a, period=[1.0, 1.0])
    np.testing.assert_array_equal(a0.indptr, a1.indptr)
    np.testing.assert_array_equal(a0.indices, a1.indices)
    np.testing.assert_array_equal(a0.dx, a1.dx)


_ONE_D_SCRIPT = r"""
import numpy as np
from spg.approximation.neighbors import find_neighbors
X = (np.arange(10) * 0.1)[:, None]
nb = find_neighbors(np.array([[0.02], [0.97]]), X, np.full_like(X, 0.25), period=[1.0])
for p, x in enumerate([0.02, 0.97]):
    lo, hi = nb.indptr[p], nb.indptr[p + 1]
    idx = nb.indices[lo:hi]
    t = x - X[idx, 0]
    t -= np.round(t)
    assert np.all(np.diff(idx) > 0), idx
    assert np.allclose(nb.dx[lo:hi, 0], t), (idx, nb.dx[lo:hi, 0], t)
print("ok")
"""


def test_periodic_neighbors_1d():
    # run in a subprocess: the bug writes out of bounds. `python -c` run from the repository
    # root imports the checkout's spg.
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    root = str(Path(__file__).resolve().parents[2])
    res = subprocess.run([sys.executable, "-c", _ONE_D_SCRIPT], capture_output=True, text=True, env=env,
                         cwd=root, timeout=120)
    assert res.returncode == 0 and "ok" in res.stdout, res.stderr[-2000:]


# ============================================================================ misc behaviour
def test_points_far_away_and_empty_queries():
    X, h = ref.grid([6, 6])
    a = np.full(X.shape, 1.5) * h
    nb = find_neighbors(np.array([[5.0, 5.0], [-3.0, 0.5], [0.5, 0.5]]), X, a)
    assert nb.counts.tolist()[:2] == [0, 0] and nb.counts[2] > 0
    nb = find_neighbors(np.zeros((0, 2)), X, a)
    assert nb.indptr.tolist() == [0] and nb.indices.size == 0 and nb.dx.shape == (0, 2)


def test_neighbors_deterministic():
    """Same inputs, bit-identical CSR: twice, and on one thread versus all threads."""
    X, h = cloud(3, "jittered", seed=9)
    a = supports(X, h, "random", seed=9)
    pts = queries(X, "random", seed=9)
    Xp, hp = ref.periodic_grid([5, 5, 5], [1, 1, 1])
    ap = np.full(Xp.shape, 1.7) * hp
    for args in ((pts, X, a, "sphere", None), (pts, Xp, ap, "box", [1, 1, 1])):
        runs = []
        for threads in (1, 1, numba.config.NUMBA_NUM_THREADS):
            numba.set_num_threads(threads)
            try:
                runs.append(find_neighbors(*args))
            finally:
                numba.set_num_threads(1)
        for other in runs[1:]:
            for f in ("indptr", "indices", "dx"):
                assert getattr(runs[0], f).tobytes() == getattr(other, f).tobytes(), f


# ============================================================================ validation
def test_input_validation():
    X, h = ref.grid([5, 5])
    a = np.full(X.shape, 1.5) * h
    with pytest.raises(ValueError, match="must be"):
        find_neighbors(X[:, 0], X, a)  # 1-D points
    with pytest.raises(ValueError):
        find_neighbors(X, X[:, 0], a)  # 1-D centers
    with pytest.raises(ValueError):
        find_neighbors(np.zeros((3, 3)), X, a)  # dimension mismatch
    with pytest.raises(ValueError, match="support"):
        find_neighbors(X, X, a[:, :1])
    with pytest.raises(ValueError, match="support"):
        find_neighbors(X, X, a[:-1])
    with pytest.raises(ValueError, match="shape"):
        find_neighbors(X, X, a, shape="circle")
    # support >= half the period (minimum image would be ambiguous)
    with pytest.raises(ValueError, match="half the period"):
        find_neighbors(X, X, np.full(X.shape, 0.5), period=[1.0, 1.0])
    with pytest.raises(ValueError, match="half the period"):
        find_neighbors(X, X, np.full(X.shape, 0.3), period=[1.0, 0.6])
    b = a.copy()
    b[7, 1] = 0.6  # a single oversized support along one axis is enough
    with pytest.raises(ValueError, match="half the period"):
        find_neighbors(X, X, b, period=[1.0, 1.2])
    find_neighbors(X, X, np.full(X.shape, 0.49), period=[1.0, 1.0])  # just below: fine


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("bad", [0.0, -0.1, np.nan])
def test_invalid_support_values_rejected(bad):
    X, h = ref.grid([5, 5])
    a = np.full(X.shape, 1.5) * h
    a[3, 0] = bad
    with pytest.raises(ValueError):
        find_neighbors(X, X, a)


def test_dilation_vector_and_support_sizes():
    np.testing.assert_array_equal(dilation_vector(1.5, 3), [1.5, 1.5, 1.5])
    np.testing.assert_array_equal(dilation_vector([1.2, 2.0], 2), [1.2, 2.0])
    with pytest.raises(ValueError):
        dilation_vector(0.9, 2)
    with pytest.raises(ValueError):
        dilation_vector([1.5, 0.99], 2)
    with pytest.raises(ValueError):
        dilation_vector([1.5, 1.5, 1.5], 2)
    with pytest.raises(ValueError):
        dilation_vector(np.nan, 2)
    spacing = np.array([[0.1, 0.2], [0.3, 0.05]])
    np.testing.assert_allclose(support_sizes(spacing, 1.5), 1.5 * spacing, rtol=1e-15)
    np.testing.assert_allclose(support_sizes(spacing, [1.2, 2.0]), spacing * [1.2, 2.0], rtol=1e-15)
    with pytest.raises(ValueError):
        support_sizes(spacing, [1.5, 1.5, 1.5])
