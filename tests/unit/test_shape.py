"""Tests of the RK and GMF shape functions (spg.approximation.shape, docs/method.md section 3).

Consistency (partition of unity, linear reproduction, gradient reproduction), central finite
differences, agreement with the pure-numpy reference of ``tests/unit/shape_reference.py``, the
GMF-specific properties (non-negativity, weak Kronecker property on flat and curved convex
boundaries, hull points), RK failure modes and determinism.
"""
from __future__ import annotations

import functools

import numba
import numpy as np
import pytest

from tests.unit import shape_reference as ref
from spg.approximation.neighbors import find_neighbors
from spg.approximation.shape import ShapeFunctionError, ShapeFunctions, evaluate

APPROX = ["rk", "gmf"]
SHAPES = ["box", "sphere"]
CLOUDS = ["uniform-1.2", "uniform-1.5", "uniform-2.0", "jittered-1.2", "jittered-1.5", "jittered-2.0", "aniso"]

# tolerances (the domain size is O(1), so absolute = relative to the domain)
TOL_PU = 1e-12
TOL_LIN = 1e-12
TOL_GRAD = 1e-10
TOL_FD = 1e-6
TOL_REF = 1e-10


# tiny point sets: numba's parallel launch overhead would dominate (see tests/conftest.py)
pytestmark = pytest.mark.usefixtures("single_thread")


# ============================================================================ set-up
@functools.lru_cache(maxsize=None)
def make_cloud(d, kind, seed=0):
    """Particles X, supports a (N, d), grid counts n, typical spacing h (d,)."""
    if kind == "aniso":
        n = [15, 10] if d == 2 else [7, 5, 8]
        L = np.array([1.0, 0.45, 1.6][:d])
        X, h = ref.grid(n, L)
        X = ref.jitter(X, h, 0.3, seed=seed + 11)
        rng = np.random.default_rng(seed + 12)
        a = ref.nodal_spacing(X, n) * np.array([1.4, 1.8, 1.6][:d]) * rng.uniform(1.0, 1.25, size=X.shape)
        return X, a, tuple(n), h
    base, dil = kind.split("-")
    n = [15] * d if d == 2 else [7] * d
    X, h = ref.grid(n)
    if base == "jittered":
        X = ref.jitter(X, h, 0.3, seed=seed + d)
    a = ref.nodal_spacing(X, n) * float(dil)
    return X, a, tuple(n), h


def on_hull(X):
    lo, hi = X.min(axis=0), X.max(axis=0)
    return np.any((X == lo) | (X == hi), axis=1)


@functools.lru_cache(maxsize=None)
def make_points(d, kind, approximation, seed=0):
    """Random interior points followed by particle positions (interior ones only for GMF)."""
    X, a, n, h = make_cloud(d, kind)
    rng = np.random.default_rng(seed + 3 * d + len(kind))
    lo, hi = X.min(axis=0), X.max(axis=0)
    L = hi - lo
    rand = rng.uniform(lo + 0.01 * L, hi - 0.01 * L, size=(40, d))
    parts = X if approximation == "rk" else X[~on_hull(X)]
    return np.vstack([rand, parts])


@functools.lru_cache(maxsize=None)
def spg_case(approximation, d, shape, kind):
    X, a, n, h = make_cloud(d, kind)
    pts = make_points(d, kind, approximation)
    sf = evaluate(pts, X, a, approximation=approximation, shape=shape)
    return X, a, pts, sf


def dense(sf: ShapeFunctions):
    P, N = sf.n_points, sf.n_particles
    d = sf.gradients.shape[1]
    V = sf.matrix().toarray()
    G = np.stack([sf.gradient_matrix(k).toarray() for k in range(d)], axis=2)
    assert V.shape == (P, N) and G.shape == (P, N, d)
    return V, G


def consistency_errors(V, G, X, pts):
    """max |sum Psi - 1|, max |sum Psi X - x|, max |sum grad Psi|, max |sum grad Psi (X - x)^T - I|.

    The last one is sum_J grad Psi_J X_J^T = I written about the evaluation point, so that it
    does not depend on the origin (the literal form differs by x (sum grad Psi)^T, which the
    third number bounds).
    """
    d = X.shape[1]
    pu = np.abs(V.sum(axis=1) - 1.0).max()
    lin = np.abs(V @ X - pts).max()
    g0 = np.abs(G.sum(axis=1)).max()
    g1 = np.abs(np.einsum("pjk,pjm->pkm", G, X[None, :, :] - pts[:, None, :]) - np.eye(d)[None]).max()
    return pu, lin, g0, g1


ALL_CASES = [(ap, d, sh, kind) for ap in APPROX for d in (2, 3) for sh in SHAPES for kind in CLOUDS]


def case_id(c):
    return f"{c[0]}-{c[1]}d-{c[2]}-{c[3]}"


# ============================================================================ consistency
@pytest.mark.parametrize("case", ALL_CASES, ids=case_id)
def test_reproduction(case):
    approximation, d, shape, kind = case
    X, a, pts, sf = spg_case(*case)
    assert sf.n_points == len(pts) and sf.n_particles == len(X)
    V, G = dense(sf)
    assert np.all(np.isfinite(V)) and np.all(np.isfinite(G))
    pu, lin, g0, g1 = consistency_errors(V, G, X, pts)
    assert pu < TOL_PU, pu
    assert lin < TOL_LIN, lin
    # sum grad Psi has units 1/length: measured relative to the gradient scale 1/h
    hmin = np.min(make_cloud(d, kind)[3])
    assert g0 * hmin < TOL_GRAD, g0
    assert g1 < TOL_GRAD, g1
    if approximation == "gmf":
        assert np.all(sf.values >= 0.0)
    # every entry belongs to a particle whose support covers the point
    rows = np.repeat(np.arange(sf.n_points), np.diff(sf.indptr))
    dx = pts[rows] - X[sf.indices]
    assert np.all(ref.inside(dx, a[sf.indices], shape, edge=1.0))


def fd_gradients(approximation, pts, X, a, shape, step, period=None):
    """Central differences of the values with one Richardson step (steps ``step`` and
    ``step/2``, error O(step^4)); all 4d shifted point sets go into one evaluate call."""
    P, d = pts.shape
    shifts = [(k, sgn * t) for t in (step, 0.5 * step) for k in range(d) for sgn in (1.0, -1.0)]
    shifted = np.vstack([pts + dk * np.eye(d)[k] for k, dk in shifts])
    V = evaluate(shifted, X, a, approximation, shape, period=period, gradients=False).matrix().toarray()
    V = V.reshape(2, d, 2, P, len(X))
    D1 = (V[0, :, 0] - V[0, :, 1]) / (2 * step)
    D2 = (V[1, :, 0] - V[1, :, 1]) / step
    return np.moveaxis((4.0 * D2 - D1) / 3.0, 0, -1)


@pytest.mark.parametrize("case", ALL_CASES, ids=case_id)
def test_gradients_central_differences(case):
    approximation, d, shape, kind = case
    X, a, pts, sf = spg_case(*case)
    sel = np.r_[0:12, len(pts) - 6:len(pts)]  # random points and some particles
    p = pts[sel]
    _, G = dense(sf)
    G = G[sel]
    step = 1e-5 * a.min()
    fd = fd_gradients(approximation, p, X, a, shape, step)
    err = np.abs(fd - G).max() / np.abs(G).max()
    assert err < TOL_FD, err


REF_CASES = [c for c in ALL_CASES if c[3] in ("uniform-1.2", "uniform-1.5", "jittered-1.5", "jittered-2.0", "aniso")]


@pytest.mark.parametrize("case", REF_CASES, ids=case_id)
def test_matches_numpy_reference(case):
    approximation, d, shape, kind = case
    X, a, pts, sf = spg_case(*case)
    sel = np.r_[0:25, len(pts) - 10:len(pts)]
    V, G = dense(sf)
    Vr, Gr = ref.shape_reference(approximation, pts[sel], X, a, shape)
    assert np.abs(V[sel] - Vr).max() < TOL_REF
    assert np.abs(G[sel] - Gr).max() < TOL_REF * np.abs(Gr).max()
    # same sparsity: nothing outside the reference's neighbour set
    assert np.all((V[sel] != 0) <= (Vr != 0) | (np.abs(Vr) < 1e-30))


def test_reference_self_check():
    """The numpy reference itself satisfies the consistency conditions and FD (guards the oracle)."""
    X, a, n, h = make_cloud(2, "jittered-1.5")
    rng = np.random.default_rng(1)
    pts = rng.uniform(0.05, 0.95, size=(6, 2))
    step = 1e-5 * h.min()
    for fn in (ref.rk, ref.gmf):
        V, G = fn(pts, X, a, "box")
        pu, lin, g0, g1 = consistency_errors(V, G, X, pts)
        assert max(pu, lin) < 1e-12 and max(g0, g1) < 1e-10
        for k in range(2):
            e = np.zeros(2)
            e[k] = step
            fd = (fn(pts + e, X, a, "box")[0] - fn(pts - e, X, a, "box")[0]) / (2 * step)
            assert np.abs(fd - G[:, :, k]).max() < 1e-6 * np.abs(G).max()


# ============================================================================ periodic clouds
@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("approximation", APPROX)
@pytest.mark.parametrize("d", [2, 3])
def test_periodic_cloud(approximation, d, shape):
    L = np.array([1.0, 0.8, 1.2][:d])
    n = [12, 10, 9][:d] if d == 2 else [7, 6, 7]
    X, h = ref.periodic_grid(n, L)
    rng = np.random.default_rng(7 + d)
    X = np.mod(X + rng.uniform(-0.3, 0.3, size=X.shape) * h, L)
    a = 1.6 * h * rng.uniform(1.0, 1.1, size=X.shape)
    pts = np.vstack([rng.uniform(-0.2, 1.2, size=(30, d)) * L, X[:10]])  # also outside the box
    sf = evaluate(pts, X, a, approximation, shape, period=L)
    nb = find_neighbors(pts, X, a, shape, period=L)
    np.testing.assert_array_equal(sf.indices, nb.indices)
    rows = np.repeat(np.arange(len(pts)), np.diff(sf.indptr))
    Y = pts[rows] - nb.dx  # the images of the particles nearest each point
    pu = np.abs(np.bincount(rows, sf.values, len(pts)) - 1).max()
    lin = max(np.abs(np.bincount(rows, sf.values * Y[:, k], len(pts)) - pts[:, k]).max() for k in range(d))
    g0 = max(np.abs(np.bincount(rows, sf.gradients[:, k], len(pts))).max() for k in range(d))
    g1 = max(np.abs(np.bincount(rows, sf.gradients[:, k] * Y[:, m], len(pts)) - (k == m)).max()
             for k in range(d) for m in range(d))
    assert pu < TOL_PU and lin < TOL_LIN and g0 < TOL_GRAD and g1 < TOL_GRAD, (pu, lin, g0, g1)
    Vr, Gr = ref.shape_reference(approximation, pts, X, a, shape, period=L)
    V, G = dense(sf)
    assert np.abs(V - Vr).max() < TOL_REF
    assert np.abs(G - Gr).max() < TOL_REF * np.abs(Gr).max()
    fd = fd_gradients(approximation, pts[:8], X, a, shape, 1e-5 * h.min(), period=L)
    assert np.abs(fd - G[:8]).max() < TOL_FD * np.abs(G[:8]).max()


# ============================================================================ GMF boundary
FACES2 = [(0, 0), (0, 1), (1, 0), (1, 1)]
FACES3 = [(k, s) for k in range(3) for s in (0, 1)]


def face_points(X, axis, side, count, seed):
    """Random points on the face X[axis] = lo/hi (away from the face's edges) plus the face's
    particles that are not on an edge of the face."""
    d = X.shape[1]
    lo, hi = X.min(axis=0), X.max(axis=0)
    val = (lo if side == 0 else hi)[axis]
    rng = np.random.default_rng(seed)
    pts = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), size=(count, d))
    pts[:, axis] = val
    face = X[:, axis] == val
    others = np.delete(np.arange(d), axis)
    inner = face & np.all((X[:, others] > lo[others]) & (X[:, others] < hi[others]), axis=1)
    pts = np.vstack([pts, X[inner]])
    normal = np.zeros(d)
    normal[axis] = -1.0 if side == 0 else 1.0
    return pts, np.tile(normal, (len(pts), 1)), face, val


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("kind", ["uniform-1.5", "jittered-1.2", "jittered-1.5", "jittered-2.0", "aniso"])
@pytest.mark.parametrize("d", [2, 3])
def test_gmf_weak_kronecker_on_box_faces(d, kind, shape):
    X, a, n, h = make_cloud(d, kind)
    faces = [face_points(X, axis, side, 15, seed=axis + 10 * side) for axis, side in (FACES2 if d == 2 else FACES3)]
    sf = evaluate(np.vstack([f[0] for f in faces]), X, a, "gmf", shape, normals=np.vstack([f[1] for f in faces]),
                  gradients=False)
    Vall = sf.matrix().toarray()
    start = 0
    for (axis, side), (pts, normals, face, val) in zip(FACES2 if d == 2 else FACES3, faces):
        V = Vall[start:start + len(pts)]
        start += len(pts)
        assert np.all(V >= 0.0)
        assert np.all(V[:, ~face] == 0.0), "a particle off the face is non-zero on the face"
        assert np.abs(V.sum(axis=1) - 1).max() < TOL_PU
        assert np.abs(V @ X - pts).max() < TOL_LIN
        # equal to the (d-1)-dimensional GMF of the face particles
        others = np.delete(np.arange(d), axis)
        fidx = np.flatnonzero(face)
        Vf, _ = ref.gmf(pts[:, others], X[fidx][:, others], a[fidx][:, others], shape)
        assert np.abs(V[:, fidx] - Vf).max() < TOL_REF


def test_gmf_face_points_values_only():
    """On the hull (with a normal) only values are defined: asking for gradients raises, naming the point."""
    X, a, n, h = make_cloud(2, "uniform-1.5")
    pts = np.array([[0.4, 0.3], [0.37, 0.0]])
    normals = np.array([[0.0, 0.0], [0.0, -1.0]])
    with pytest.raises(ShapeFunctionError, match=r"point 1 at \["):
        evaluate(pts, X, a, "gmf", normals=normals, gradients=True)


def test_gmf_face_points_mixed_with_interior_points():
    """Rows with a zero normal are the ordinary GMF, bit-identical to a call without normals."""
    X, a, n, h = make_cloud(2, "jittered-1.5")
    fp, fn, face, _ = face_points(X, 1, 0, 5, seed=1)
    rng = np.random.default_rng(2)
    ip = rng.uniform(0.05, 0.95, size=(7, 2))
    pts = np.vstack([ip[:3], fp, ip[3:]])
    normals = np.vstack([np.zeros((3, 2)), fn, np.zeros((4, 2))])
    # a non-zero normal at an interior point is ignored (some neighbour lies beyond its plane)
    normals[-1] = [0.0, -1.0]
    sf = evaluate(pts, X, a, "gmf", normals=normals, gradients=False)
    si = evaluate(ip, X, a, "gmf", gradients=False)
    V, Vi = sf.matrix().toarray(), si.matrix().toarray()
    np.testing.assert_array_equal(V[:3], Vi[:3])
    np.testing.assert_array_equal(V[-4:], Vi[3:])
    assert np.all(V[3:-4][:, ~face] == 0)


def polar_cloud(nr=5, offset=0.3):
    """Centre particle plus rings r = i/nr with 6 i particles each; the outer ring is on the unit circle."""
    pts = [np.zeros(2)]
    for i in range(1, nr + 1):
        m = 6 * i
        th = 2 * np.pi * (np.arange(m) + offset * (i % 2)) / m
        pts.append(np.c_[i / nr * np.cos(th), i / nr * np.sin(th)])
    X = np.vstack(pts)
    ring = np.flatnonzero(np.isclose(np.hypot(X[:, 0], X[:, 1]), 1.0, rtol=0, atol=1e-14))
    return X, ring, 1.0 / nr


@pytest.mark.parametrize("shape", SHAPES)
def test_gmf_curved_convex_boundary(shape):
    X, ring, h = polar_cloud()
    a = np.full(X.shape, (1.8 if shape == "box" else 2.0) * h)
    m = len(ring)
    i1, i2 = ring, np.roll(ring, -1)
    pts, normals, expect = [], [], []
    for t in (0.5, 0.25, 0.9):
        P = (1 - t) * X[i1] + t * X[i2]  # on the chord i1 -> i2 (on the hull)
        th = np.arctan2(X[i1, 1] + X[i2, 1], X[i1, 0] + X[i2, 0])
        pts.append(P)
        normals.append(np.c_[np.cos(th), np.sin(th)])
        expect.append(np.full(m, t))
    pts, normals, expect = np.vstack(pts), np.vstack(normals), np.concatenate(expect)
    # outward unit normal of each chord
    np.testing.assert_allclose(np.einsum("pk,pk->p", normals, X[np.tile(i2, 3)] - X[np.tile(i1, 3)]), 0,
                               atol=1e-15)
    sf = evaluate(pts, X, a, "gmf", shape, normals=normals, gradients=False)
    V = sf.matrix().toarray()
    for p in range(len(pts)):
        j1, j2 = np.tile(i1, 3)[p], np.tile(i2, 3)[p]
        nz = set(np.flatnonzero(V[p]).tolist())
        assert nz == {j1, j2}, (p, nz)
        assert abs(V[p, j1] - (1 - expect[p])) < 1e-13 and abs(V[p, j2] - expect[p]) < 1e-13
    # interior GMF of the same cloud: consistency on a non-grid particle set
    rng = np.random.default_rng(3)
    r = 0.97 * np.cos(np.pi / m) * np.sqrt(rng.uniform(0, 1, 60))
    th = rng.uniform(0, 2 * np.pi, 60)
    q = np.c_[r * np.cos(th), r * np.sin(th)]
    si = evaluate(q, X, a, "gmf", shape)
    Vi, Gi = dense(si)
    errs = consistency_errors(Vi, Gi, X, q)
    assert max(errs[:2]) < TOL_LIN and max(errs[2:]) < TOL_GRAD, errs
    Vr, Gr = ref.gmf(q[:15], X, a, shape)
    assert np.abs(Vi[:15] - Vr).max() < TOL_REF
    assert np.abs(Gi[:15] - Gr).max() < TOL_REF * np.abs(Gr).max()


HULL_POINTS = [
    (2, "uniform-1.5", [0.37, 0.0]),  # generic point on the face y = 0
    (2, "uniform-1.5", [0.5, 0.0]),  # a face particle
    (2, "jittered-1.5", [0.0, 0.0]),  # a corner particle
    (2, "jittered-1.5", [1.0, 0.61]),  # face x = 1
    (3, "uniform-1.5", [0.3, 0.55, 0.0]),  # face z = 0
    (3, "jittered-1.5", [0.4, 1.0, 0.3]),  # face y = 1
]


@pytest.mark.parametrize("d,kind,hull_point", HULL_POINTS)
def test_gmf_hull_point_without_normal_raises(d, kind, hull_point):
    X, a, n, h = make_cloud(d, kind)
    rng = np.random.default_rng(0)
    pts = np.vstack([rng.uniform(0.2, 0.8, size=(3, d)), hull_point])
    with pytest.raises(ShapeFunctionError, match=r"point 3 at \[") as info:
        evaluate(pts, X, a, "gmf")
    assert "GMF" in str(info.value)


def test_gmf_curved_hull_without_normal_raises():
    X, ring, h = polar_cloud()
    a = np.full(X.shape, 1.8 * h)
    P = 0.5 * (X[ring[0]] + X[ring[1]])
    pts = np.array([[0.1, 0.2], [-0.3, 0.1], P])
    with pytest.raises(ShapeFunctionError, match=r"point 2 at \["):
        evaluate(pts, X, a, "gmf")


def test_gmf_collinear_neighbours_raise():
    t = np.linspace(0, 1, 11)
    X = np.c_[t, 0.5 * t]
    a = np.full(X.shape, 0.25)
    with pytest.raises(ShapeFunctionError, match="point 0"):
        evaluate(np.array([[0.45, 0.225]]), X, a, "gmf")


# ============================================================================ RK specifics
def test_rk_too_few_neighbours_raise():
    X, h = ref.grid([6, 6])
    h = h[0]
    # support 0.6 h: a cell centre sees the 4 cell corners (fine), (2.5h, 1.1h) only the two
    # collinear particles (2h, h), (3h, h), (2.1h, 3.1h) a single particle, (9, 9) none
    a = np.full(X.shape, 0.6 * h)
    good = np.array([[2.5, 2.5], [1.5, 3.5]]) * h
    for bad, why in ((np.array([2.5, 1.1]) * h, "singular moment"),
                     (np.array([2.1, 3.1]) * h, "singular moment"),
                     (np.array([9.0, 9.0]), "no particle")):
        assert find_neighbors(bad[None], X, a).counts[0] < 3
        pts = np.vstack([good, bad])
        with pytest.raises(ShapeFunctionError) as info:
            evaluate(pts, X, a, "rk")
        msg = str(info.value)
        assert "RK" in msg and "point 2 at" in msg and why in msg, msg
        assert str(np.asarray(pts[2])) in msg, msg  # the coordinates are printed
    sf = evaluate(good, X, a, "rk")
    assert np.abs(sf.matrix().toarray().sum(axis=1) - 1).max() < TOL_PU
    # collinear particles in 2D
    t = np.linspace(0, 1, 11)
    Xl = np.c_[t, 0.5 * t]
    with pytest.raises(ShapeFunctionError, match="point 0"):
        evaluate(np.array([[0.43, 0.2]]), Xl, np.full(Xl.shape, 0.3), "rk")
    # coplanar particles in 3D
    Xp, hp = ref.grid([6, 6])
    Xp = np.c_[Xp, np.zeros(len(Xp))]
    with pytest.raises(ShapeFunctionError, match="point 0"):
        evaluate(np.array([[0.43, 0.5, 0.0]]), Xp, np.full(Xp.shape, 0.3), "rk")


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("d", [2, 3])
def test_rk_on_the_boundary(d, shape):
    X, a, n, h = make_cloud(d, "jittered-1.5")
    rng = np.random.default_rng(5)
    pts = [X[on_hull(X)]]
    for axis in range(d):
        for side in (0, 1):
            p = rng.uniform(0, 1, size=(8, d))
            p[:, axis] = side
            pts.append(p)
    pts = np.vstack(pts)
    sf = evaluate(pts, X, a, "rk", shape)
    V, G = dense(sf)
    pu, lin, g0, g1 = consistency_errors(V, G, X, pts)
    assert pu < TOL_PU and lin < TOL_LIN and g0 < TOL_GRAD and g1 < TOL_GRAD, (pu, lin, g0, g1)
    Vr, Gr = ref.rk(pts[:20], X, a, shape)
    assert np.abs(V[:20] - Vr).max() < TOL_REF
    assert np.abs(G[:20] - Gr).max() < TOL_REF * np.abs(Gr).max()


# ============================================================================ API behaviour
@pytest.mark.parametrize("approximation", APPROX)
def test_interpolate_and_gradient_of_affine_field(approximation):
    X, a, pts, sf = spg_case(approximation, 3, "box", "jittered-1.5")
    A = np.array([[1.0, -2.0, 0.5], [0.3, 0.7, -1.1]])
    b = np.array([0.25, -3.0])
    c = X @ A.T + b
    np.testing.assert_allclose(sf.interpolate(c), pts @ A.T + b, rtol=0, atol=1e-11)
    Gf = sf.gradient(c)
    assert Gf.shape == (len(pts), 2, 3)
    np.testing.assert_allclose(Gf, np.broadcast_to(A, Gf.shape), rtol=0, atol=1e-9)
    np.testing.assert_allclose(sf.interpolate(c[:, 0]), pts @ A[0] + b[0], rtol=0, atol=1e-11)
    rows = np.repeat(np.arange(sf.n_points), np.diff(sf.indptr))
    for k in range(3):
        Gk = sf.gradient_matrix(k)
        assert Gk.shape == (sf.n_points, sf.n_particles)
        np.testing.assert_array_equal(Gk.toarray()[rows, sf.indices], sf.gradients[:, k])
    np.testing.assert_array_equal(sf.matrix().toarray()[rows, sf.indices], sf.values)


@pytest.mark.parametrize("approximation", APPROX)
def test_precomputed_neighbours_and_gradients_flag(approximation):
    X, a, n, h = make_cloud(2, "jittered-1.5")
    pts = make_points(2, "jittered-1.5", approximation)
    s1 = evaluate(pts, X, a, approximation)
    s2 = evaluate(pts, X, a, approximation, neighbors=find_neighbors(pts, X, a))
    s3 = evaluate(pts, X, a, approximation, gradients=False)
    np.testing.assert_array_equal(s1.values, s2.values)
    np.testing.assert_array_equal(s1.gradients, s2.gradients)
    np.testing.assert_array_equal(s1.values, s3.values)
    assert s3.gradients.shape == (0, 2)  # no gradient storage for a values-only evaluation


@pytest.mark.parametrize("approximation", APPROX)
@pytest.mark.parametrize("d", [2, 3])
def test_deterministic(approximation, d):
    """Same inputs, bit-identical outputs: twice, and on one thread versus all threads."""
    X, a, n, h = make_cloud(d, "aniso")
    pts = make_points(d, "aniso", approximation)
    runs = []
    for threads in (1, 1, numba.config.NUMBA_NUM_THREADS):
        numba.set_num_threads(threads)
        try:
            runs.append(evaluate(pts, X, a, approximation, "sphere"))
        finally:
            numba.set_num_threads(1)
    for other in runs[1:]:
        for f in ("indptr", "indices", "values", "gradients"):
            assert getattr(runs[0], f).tobytes() == getattr(other, f).tobytes(), f


def test_argument_errors():
    X, a, n, h = make_cloud(2, "uniform-1.5")
    with pytest.raises(ValueError, match="approximation"):
        evaluate(X[:3], X, a, "mls")
    with pytest.raises(ValueError, match="non-finite"):
        evaluate(np.array([[0.5, 0.5], [np.nan, 0.1]]), X, a, "rk")
    with pytest.raises(ValueError):
        evaluate(X[:3], X, a, "rk", shape="circle")
    assert issubclass(ShapeFunctionError, ValueError)


def test_unknown_shape_with_precomputed_neighbours():
    X, a, n, h = make_cloud(2, "uniform-1.5")
    nb = find_neighbors(X[20:23], X, a)
    with pytest.raises(ValueError):
        evaluate(X[20:23], X, a, "rk", shape="circle", neighbors=nb)
