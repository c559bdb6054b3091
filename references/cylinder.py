"""Lame's thick-walled cylinder under internal pressure (plane strain), quarter model.

The body is the quarter annulus a <= r <= b, 0 <= theta <= pi/2 with symmetry conditions
u_y = 0 on y = 0 and u_x = 0 on x = 0, pressure ``p`` on r = a and a free outer surface.
Exact plane-strain solution (Timoshenko & Goodier, Theory of Elasticity, s. 28):

    u_r = (1 + nu) p a^2 / (E (b^2 - a^2)) [ (1 - 2 nu) r + b^2 / r ]
    sigma_rr = p a^2 / (b^2 - a^2) (1 - b^2 / r^2),   sigma_tt = p a^2 / (b^2 - a^2) (1 + b^2 / r^2)

It is the curved-boundary, graded-particle and near-incompressibility test problem of the
verification suite (docs/method.md sections 4, 6, 10): as nu -> 0.5 the solution stays finite
(u_r -> 3 p a^2 b^2 / (2 E (b^2 - a^2) r)), so a locking discretization shows up as a
displacement error that grows with the bulk modulus.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ThickCylinder:
    """Exact solution; lengths and stresses in consistent units. Points are (P, 2)."""

    a: float = 1.0
    b: float = 2.0
    p: float = 1.0
    E: float = 1.0
    nu: float = 0.3

    def _polar(self, x):
        x = np.asarray(x, dtype=float)
        r = np.hypot(x[:, 0], x[:, 1])
        return x, r, x[:, 0] / r, x[:, 1] / r

    def radial_displacement(self, r):
        a, b, p, E, nu = self.a, self.b, self.p, self.E, self.nu
        return (1 + nu) * p * a * a / (E * (b * b - a * a)) * ((1 - 2 * nu) * r + b * b / r)

    def displacement(self, x) -> np.ndarray:
        """(P, 2) Cartesian displacement."""
        x, r, c, s = self._polar(x)
        ur = self.radial_displacement(r)
        return np.stack([ur * c, ur * s], axis=1)

    def stress(self, x) -> np.ndarray:
        """(P, 2, 2) in-plane Cauchy stress."""
        x, r, c, s = self._polar(x)
        k = self.p * self.a ** 2 / (self.b ** 2 - self.a ** 2)
        srr = k * (1 - self.b ** 2 / r ** 2)
        stt = k * (1 + self.b ** 2 / r ** 2)
        S = np.empty((len(r), 2, 2))
        S[:, 0, 0] = srr * c * c + stt * s * s
        S[:, 1, 1] = srr * s * s + stt * c * c
        S[:, 0, 1] = S[:, 1, 0] = (srr - stt) * c * s
        return S

    def strain(self, x) -> np.ndarray:
        """(P, 2, 2) small strain (plane strain Hooke's law inverted)."""
        S = self.stress(x)
        mu = self.E / (2 * (1 + self.nu))
        tr = S[:, 0, 0] + S[:, 1, 1]
        e = S / (2 * mu)
        e[:, 0, 0] -= self.nu * tr / (2 * mu)
        e[:, 1, 1] -= self.nu * tr / (2 * mu)
        return e

    def traction(self, x, n) -> np.ndarray:
        """sigma n (P, 2) for outward normals n (P, 2)."""
        return np.einsum("pij,pj->pi", self.stress(x), np.asarray(n, dtype=float))

    def quadrature(self, nr: int = 64, nt: int = 96, order: int = 4):
        """Polar tensor Gauss quadrature of the quarter annulus: points (Q, 2), weights (Q,)."""
        g, w = np.polynomial.legendre.leggauss(order)
        re = np.linspace(self.a, self.b, nr + 1)
        te = np.linspace(0.0, np.pi / 2, nt + 1)
        r = (0.5 * (re[:-1, None] + re[1:, None]) + 0.5 * np.diff(re)[:, None] * g[None, :]).reshape(-1)
        wr = (0.5 * np.diff(re)[:, None] * w[None, :]).reshape(-1)
        t = (0.5 * (te[:-1, None] + te[1:, None]) + 0.5 * np.diff(te)[:, None] * g[None, :]).reshape(-1)
        wt = (0.5 * np.diff(te)[:, None] * w[None, :]).reshape(-1)
        R, T = np.meshgrid(r, t, indexing="ij")
        W = np.outer(wr, wt) * R
        pts = np.stack([(R * np.cos(T)).reshape(-1), (R * np.sin(T)).reshape(-1)], axis=1)
        return pts, W.reshape(-1)


def annulus_mesh(nr: int, nt: int, a: float = 1.0, b: float = 2.0, grading: float = 1.0, cell: str = "quad"):
    """scikit-fem mesh of the quarter annulus with ``nr`` x ``nt`` cells.

    ``grading`` > 1 makes the radial spacing grow geometrically by that ratio from r = a to
    r = b (cell size ratio outermost/innermost); ``cell`` is "quad" or "tri".
    """
    import skfem

    if grading == 1.0:
        s = np.linspace(0.0, 1.0, nr + 1)
    else:
        q = grading ** (1.0 / max(nr - 1, 1))
        steps = q ** np.arange(nr)
        s = np.concatenate([[0.0], np.cumsum(steps)]) / steps.sum()
    r = a + (b - a) * s
    t = np.linspace(0.0, np.pi / 2, nt + 1)
    base = skfem.MeshQuad.init_tensor(r, t) if cell == "quad" else skfem.MeshTri.init_tensor(r, t)
    R, T = base.p
    p = np.stack([R * np.cos(T), R * np.sin(T)])
    # exact zeros on the symmetry axes, so that selectors like X[:, 1] == 0 are exact
    p[1, np.isclose(T, 0.0)] = 0.0
    p[0, np.isclose(T, np.pi / 2)] = 0.0
    return type(base)(p, base.t)


def mesh_quadrature(mesh, refine: int = 4, order: int = 4):
    """Gauss quadrature over the cells of a 2D quad or triangle mesh, each cell split into
    ``refine`` x ``refine`` sub-cells with ``order`` x ``order`` Gauss points (quads: bilinear
    map; triangles: collapsed square). Returns points (Q, 2) and weights (Q,).

    Used for error norms on curved bodies, where a particle discretization covers the
    polygonal domain of its source mesh and not the exact one (points between a chord and the
    arc lie outside the particles' convex hull).
    """
    g, w = np.polynomial.legendre.leggauss(order)
    e = np.linspace(0.0, 1.0, refine + 1)
    s = (0.5 * (e[:-1, None] + e[1:, None]) + 0.5 * np.diff(e)[:, None] * g[None, :]).reshape(-1)
    ws = (0.5 * np.diff(e)[:, None] * w[None, :]).reshape(-1)
    S, T = np.meshgrid(s, s, indexing="ij")
    W = np.outer(ws, ws)
    S, T, W = S.reshape(-1), T.reshape(-1), W.reshape(-1)
    P = mesh.p.T[mesh.t.T]  # (E, nv, 2)
    if P.shape[1] == 4:
        N = np.stack([(1 - S) * (1 - T), S * (1 - T), S * T, (1 - S) * T], axis=1)
        dS = np.stack([-(1 - T), 1 - T, T, -T], axis=1)
        dT = np.stack([-(1 - S), -S, S, 1 - S], axis=1)
    elif P.shape[1] == 3:
        # Duffy map of the unit square onto the triangle: (s, t) -> (s (1 - t), t)
        a, b = S * (1 - T), T
        N = np.stack([1 - a - b, a, b], axis=1)
        J = 1 - T
        x = np.einsum("qv,evd->eqd", N, P)
        e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
        A = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])  # 2 * area
        return x.reshape(-1, 2), (A[:, None] * (W * J)[None, :]).reshape(-1)
    else:
        raise ValueError(f"mesh_quadrature supports triangles and quadrilaterals, got {P.shape[1]} nodes")
    x = np.einsum("qv,evd->eqd", N, P)
    xs = np.einsum("qv,evd->eqd", dS, P)
    xt = np.einsum("qv,evd->eqd", dT, P)
    det = np.abs(xs[..., 0] * xt[..., 1] - xs[..., 1] * xt[..., 0])
    return x.reshape(-1, 2), (det * W[None, :]).reshape(-1)
