"""Pure-numpy reference implementations used only by the tests of spg's kernel, neighbour
search and shape functions (docs/method.md sections 2-3), plus small particle-cloud builders.

Everything here is written for clarity, not speed: plain loops over the evaluation points,
dense arrays over all particles and ``np.linalg.solve`` for the small systems. Nothing in
this file imports spg, so it is an independent oracle.
"""
from __future__ import annotations

import itertools

import numpy as np

# spg's neighbour search drops particles whose support edge lies within a relative 1e-12 of
# the point (documented in spg/_nb_neighbors.py); the oracles apply the same rule.
EDGE = 1.0 - 1e-12


# ----------------------------------------------------------------------------- clouds
def grid(n, lengths=None):
    """Tensor grid with ``n[k]`` points on [0, lengths[k]] per axis; returns (X (N, d), h (d,))."""
    n = tuple(int(m) for m in n)
    lengths = np.ones(len(n)) if lengths is None else np.asarray(lengths, dtype=float)
    axes = [np.linspace(0.0, L, m) for L, m in zip(lengths, n)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(n))
    return X, lengths / (np.asarray(n) - 1)


def periodic_grid(n, lengths):
    """Tensor grid of ``n[k]`` points with spacing lengths[k]/n[k] on [0, lengths[k]) (a torus)."""
    n = tuple(int(m) for m in n)
    lengths = np.asarray(lengths, dtype=float)
    axes = [np.arange(m) * (L / m) for L, m in zip(lengths, n)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(n))
    return X, lengths / np.asarray(n)


def jitter(X, h, amount=0.3, seed=0, lower=None, upper=None):
    """Move every node strictly inside the bounding box by up to ``amount * h`` per axis.

    Nodes on the bounding box stay put, so the box faces stay planar (needed for the weak
    Kronecker tests). With ``lower``/``upper`` None the bounding box of X is used.
    """
    rng = np.random.default_rng(seed)
    lower = X.min(axis=0) if lower is None else np.asarray(lower, dtype=float)
    upper = X.max(axis=0) if upper is None else np.asarray(upper, dtype=float)
    interior = np.all((X > lower) & (X < upper), axis=1)
    Y = X.copy()
    Y[interior] += rng.uniform(-amount, amount, size=(int(interior.sum()), X.shape[1])) * h
    return Y


def nodal_spacing(X, n):
    """Per-node, per-axis spacing of a structured grid: largest |Delta X_k| over the grid
    edges at the node (docs/method.md section 1)."""
    n = tuple(int(m) for m in n)
    d = len(n)
    G = X.reshape(*n, d)
    h = np.zeros_like(G)
    for m in range(d):
        lo = [slice(None)] * d
        hi = [slice(None)] * d
        lo[m] = slice(0, -1)
        hi[m] = slice(1, None)
        edge = np.abs(G[tuple(hi)] - G[tuple(lo)])  # edges along grid axis m, all components
        h[tuple(lo)] = np.maximum(h[tuple(lo)], edge)
        h[tuple(hi)] = np.maximum(h[tuple(hi)], edge)
    return h.reshape(-1, d)


# ----------------------------------------------------------------------------- kernel
def cubic(z):
    """Cubic B-spline of z >= 0 (docs/method.md section 2), vectorised; zero for z >= 1."""
    z = np.asarray(z, dtype=float)
    inner = 2.0 / 3.0 - 4.0 * z**2 + 4.0 * z**3
    outer = 4.0 / 3.0 - 4.0 * z + 4.0 * z**2 - 4.0 / 3.0 * z**3
    return np.where(z <= 0.5, inner, np.where(z < 1.0, outer, 0.0))


def cubic_dz(z):
    z = np.asarray(z, dtype=float)
    inner = -8.0 * z + 12.0 * z**2
    outer = -4.0 + 8.0 * z - 4.0 * z**2
    return np.where(z <= 0.5, inner, np.where(z < 1.0, outer, 0.0))


def window(dx, a, shape="box"):
    """Window values (n,) and gradients (n, d) w.r.t. x for ``dx = x - X_J`` (n, d), supports a (n, d)."""
    dx = np.atleast_2d(np.asarray(dx, dtype=float))
    a = np.broadcast_to(np.asarray(a, dtype=float), dx.shape)
    n, d = dx.shape
    if shape == "box":
        z = np.abs(dx) / a
        f = cubic(z)
        df = cubic_dz(z) * np.sign(dx) / a
        w = np.prod(f, axis=1)
        g = np.empty((n, d))
        for m in range(d):
            others = np.prod(np.delete(f, m, axis=1), axis=1) if d > 1 else np.ones(n)
            g[:, m] = df[:, m] * others
        return w, g
    if shape == "sphere":
        z = np.sqrt(np.sum((dx / a) ** 2, axis=1))
        w = cubic(z)
        with np.errstate(invalid="ignore", divide="ignore"):
            fac = np.where(z > 0.0, cubic_dz(z) / np.where(z > 0.0, z, 1.0), 0.0)
        g = fac[:, None] * dx / a**2
        return w, g
    raise ValueError(shape)


# ----------------------------------------------------------------------------- neighbours
def minimum_image(dx, period):
    if period is None:
        return dx
    period = np.asarray(period, dtype=float)
    return dx - period * np.round(dx / period)


def inside(dx, a, shape, edge=EDGE):
    """Boolean (n,): is the point inside the (slightly shrunk) support of each particle."""
    if shape == "box":
        return np.all(np.abs(dx) < a * edge, axis=1)
    return np.sum((dx / a) ** 2, axis=1) < edge * edge


def normalized_distance(dx, a, shape):
    """max_k |dx_k|/a_k (box) or the ellipsoidal radius (sphere): inside means < EDGE."""
    if shape == "box":
        return np.max(np.abs(dx) / a, axis=1)
    return np.sqrt(np.sum((dx / a) ** 2, axis=1))


def brute_neighbors(points, centers, support, shape="box", period=None):
    """Per point: (sorted particle indices, dx = x - X_J minimum image)."""
    out = []
    for x in np.atleast_2d(points):
        dx = minimum_image(x[None, :] - centers, period)
        idx = np.flatnonzero(inside(dx, support, shape))
        out.append((idx, dx[idx]))
    return out


# ----------------------------------------------------------------------------- RK
def rk(points, centers, support, shape="box", period=None):
    """Linear RK shape functions, dense: Psi (P, N) and grad Psi (P, N, d).

    M(x) = sum_J H(x - X_J) H(x - X_J)^T w_J(x), H(y) = [1, y], Psi_J = H(0)^T M^-1 H_J w_J;
    gradient from b = M^-1 H(0), b_,k = -M^-1 M_,k b.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    P, d = points.shape
    N = centers.shape[0]
    Psi = np.zeros((P, N))
    dPsi = np.zeros((P, N, d))
    e0 = np.zeros(d + 1)
    e0[0] = 1.0
    for p, x in enumerate(points):
        dx = minimum_image(x[None, :] - centers, period)
        nb = np.flatnonzero(inside(dx, support, shape))
        y = dx[nb]
        w, gw = window(y, support[nb], shape)
        H = np.hstack([np.ones((len(nb), 1)), y])  # H(x - X_J)
        M = (H * w[:, None]).T @ H
        b = np.linalg.solve(M, e0)
        Psi[p, nb] = (H @ b) * w
        for k in range(d):
            dH = np.zeros_like(H)
            dH[:, k + 1] = 1.0
            Mk = (H * gw[:, k][:, None]).T @ H + (dH * w[:, None]).T @ H + (H * w[:, None]).T @ dH
            bk = -np.linalg.solve(M, Mk @ b)
            dPsi[p, nb, k] = (H @ bk) * w + (dH @ b) * w + (H @ b) * gw[:, k]
    return Psi, dPsi


# ----------------------------------------------------------------------------- GMF
def gmf_point(dx, a, shape="box", tol=1e-14, maxit=100):
    """GMF (exponential basis) at one point from its neighbours: dx = x - X_J (n, d), a (n, d).

    Returns (psi (n,), grad psi (n, d), lambda (d,) in the scaled variables). Newton on
    lambda for R = sum Psi_J (X_J - x) = 0 from lambda = 0, with a backtracking line search on
    log Z; the Jacobian is J = sum Psi r r^T - R R^T. Gradients by the implicit formula of
    docs/method.md section 3.
    """
    dx = np.asarray(dx, dtype=float)
    w, gw = window(dx, a, shape)
    # within ~1e-8 of the support edge the cubic evaluates to round-off (possibly <= 0): such
    # particles carry no weight (as in spg)
    keep = w > 0.0
    dx, a, w, gw = dx[keep], a[keep], w[keep], gw[keep]
    n, d = dx.shape
    scale = a.mean(axis=0)
    r = -dx / scale  # scaled X_J - x
    logw = np.log(w)

    def weights(lam):
        e = logw + r @ lam
        mx = e.max()
        q = np.exp(e - mx)
        z = q.sum()
        return q / z, mx + np.log(z)

    lam = np.zeros(d)
    psi, F = weights(lam)
    for _ in range(maxit):
        R = psi @ r
        if np.max(np.abs(R)) < tol:
            break
        J = (r * psi[:, None]).T @ r - np.outer(R, R)
        step = -np.linalg.solve(J, R)
        alpha = 1.0
        while True:
            trial = lam + alpha * step
            ptrial, Ft = weights(trial)
            if Ft <= F + 1e-4 * alpha * (R @ step) or np.max(np.abs(R)) < 1e-6 or alpha < 1e-12:
                break
            alpha *= 0.5
        lam, psi, F = trial, ptrial, Ft
    else:
        raise RuntimeError(f"reference GMF Newton did not converge: |R| = {np.max(np.abs(psi @ r))}")
    # implicit gradient (unscaled): rr = X_J - x, g = grad w / w
    rr = -dx
    g = gw / w[:, None]
    gbar = psi @ g
    Hm = (rr * psi[:, None]).T @ rr
    D = np.linalg.solve(Hm, np.eye(d) - (rr * psi[:, None]).T @ (g - gbar))  # D[p, q] = dlam_p/dx_q
    grad = psi[:, None] * ((g - gbar) + rr @ D)
    psi_all = np.zeros(len(keep))
    grad_all = np.zeros((len(keep), d))
    psi_all[keep] = psi
    grad_all[keep] = grad
    return psi_all, grad_all, lam


def gmf(points, centers, support, shape="box", period=None):
    """GMF shape functions, dense: Psi (P, N) and grad Psi (P, N, d)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    P, d = points.shape
    N = centers.shape[0]
    Psi = np.zeros((P, N))
    dPsi = np.zeros((P, N, d))
    for p, x in enumerate(points):
        dx = minimum_image(x[None, :] - centers, period)
        nb = np.flatnonzero(inside(dx, support, shape))
        psi, grad, _ = gmf_point(dx[nb], support[nb], shape)
        Psi[p, nb] = psi
        dPsi[p, nb] = grad
    return Psi, dPsi


def shape_reference(approximation, points, centers, support, shape="box", period=None):
    if approximation == "rk":
        return rk(points, centers, support, shape, period)
    if approximation == "gmf":
        return gmf(points, centers, support, shape, period)
    raise ValueError(approximation)


def image_shifts(d):
    """All lattice shifts in {-1, 0, 1}^d (for periodic oracles that tile images)."""
    return np.array(list(itertools.product((-1, 0, 1), repeat=d)), dtype=float)
