"""Essential conditions where the approximation does not interpolate: Nitsche's method.

The convex (GMF) approximation has the weak Kronecker property on faces of the convex hull
of the particles: there only the particles of the face have non-zero functions, so
prescribing their coefficients prescribes the displacement along the face. On a concave
face (a re-entrant part of the boundary, a hole, a notch) interior particles' functions do
not vanish, and imposing values on coefficients leaves the displacement between (and even
at) the boundary particles wrong. The reproducing kernel interpolates nowhere.

This module finds, for given Dirichlet data, the boundary points where coefficient
imposition is not exact and imposes the data there weakly by the symmetric Nitsche method
(Nitsche 1971; for meshfree methods Fernandez-Mendez & Huerta 2004, *CMAME* 193:1257;
Griebel & Schweitzer 2003 for the penalty from a local eigenvalue bound)::

    a(u, w) - int_GD w . P(sigma(u) n) - int_GD P(sigma(w) n) . u + int_GD alpha w . P u
        = l(w) - int_GD P(sigma(w) n) . g + int_GD alpha w . P g

with ``P`` the projection on the prescribed components. Where coefficient imposition is
exact (convex faces) it is kept, so convex bodies are solved exactly as before.

Plan (:func:`plan`):

1. ``GD`` for component c is the set of boundary facets all of whose vertices have c
   prescribed; its points are the discretization's own boundary rule (the rule traction
   loads use, so that the linear patch test holds to round-off with every consistent
   integration).
2. A facet is *leaky* for c when, at one of its points, a particle whose c coefficient is
   not prescribed has a non-zero function.
3. A prescribed coefficient (J, c) is imposed weakly (left free) when J is a vertex of a
   leaky facet and the approximation is not Kronecker at X_J (another particle's function is
   non-zero there, or Psi_J(X_J) != 1). The leaky test is repeated with those coefficients
   free; the Nitsche terms act on every leaky facet.

The flux ``sigma(u) n`` at a boundary point is taken from the consistency integration point
nearest to it (its owner ``p``, weight ``V_p``), with the scheme's trial gradients
(``sigma(w)`` with its test gradients). A linear field then has the exact flux, so the terms
are consistent, and the penalty that makes the form coercive follows without a tuning
parameter: with ``A_p`` the Nitsche boundary measure owned by ``p``,
``sum_q A_q |sigma_p n_q|^2 <= A_p lambda_max(C) (eps_p : C : eps_p)``, so
``alpha_q = 4 lambda_max(C) A_p / V_p`` bounds the flux term by half of the consistency
energy (Young's inequality), and the stabilization energy only adds to it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..geometry.facets import boundary_normals

#: a shape-function value below this counts as zero (GMF values on hull faces are exact zeros)
ZERO = 1e-10


@dataclass(frozen=True, eq=False)
class NitschePlan:
    """Where Dirichlet data is imposed weakly.

    Attributes
    ----------
    strong : (dN,) bool, the prescribed coefficients that stay imposed on coefficients.
    x, n, w : (Q, d), (Q, d), (Q,) Nitsche boundary points, unit outward normals, weights.
    active : (Q, d) bool, the components imposed weakly at each point.
    source : (Q, d) int, the index of the Dirichlet condition that gives each component's data.
    facets : (F_n,) indices of the boundary facets that carry Nitsche terms.
    """

    strong: np.ndarray
    x: np.ndarray
    n: np.ndarray
    w: np.ndarray
    active: np.ndarray
    source: np.ndarray
    facets: np.ndarray

    @property
    def count(self) -> int:
        return int(self.w.shape[0])


def _leaky(sf, imposed: np.ndarray, onD: np.ndarray) -> np.ndarray:
    """(Q, d) bool: at point q, for component c on GD, some particle with a non-zero function has
    its c coefficient not in ``imposed`` ((N, d) bool)."""
    rows = np.repeat(np.arange(sf.n_points), np.diff(sf.indptr))
    nz = np.abs(sf.values) > ZERO
    out = np.zeros(onD.shape, dtype=bool)
    for c in range(onD.shape[1]):
        bad = nz & ~imposed[sf.indices, c]
        out[:, c] = np.bincount(rows[bad], minlength=sf.n_points) > 0
    return out & onD


def _facet_any(facet: np.ndarray, flags: np.ndarray, n_facets: int) -> np.ndarray:
    """(F, d) bool: any point of the facet flagged, per component."""
    out = np.zeros((n_facets, flags.shape[1]), dtype=bool)
    for c in range(flags.shape[1]):
        out[:, c] = np.bincount(facet[flags[:, c]], minlength=n_facets) > 0
    return out


def plan(disc, prescribed: np.ndarray, source: np.ndarray) -> NitschePlan | None:
    """The Nitsche plan of prescribed coefficients on ``disc``, or None when coefficient
    imposition is exact everywhere (then nothing changes).

    Parameters
    ----------
    prescribed : (N, d) bool, the coefficients with Dirichlet data.
    source : (N, d) int, the index of the condition that set each one (-1 where none).
    """
    cloud = disc.cloud
    F = cloud.facets
    N, d = cloud.n, cloud.dim
    if F.count == 0 or not prescribed.any():
        return None
    facet, x, n, w = disc.boundary_rule
    vert = F.nodes[facet]  # (Q, k)
    onD = np.stack([prescribed[vert, c].all(axis=1) for c in range(d)], axis=1)
    cand = np.flatnonzero(onD.any(axis=1))
    if cand.size == 0:
        return None
    facet, x, n, w, vert, onD = facet[cand], x[cand], n[cand], w[cand], vert[cand], onD[cand]
    sf = disc.evaluate(x, gradients=False, normals=n)
    leaky = _leaky(sf, prescribed, onD)
    if not leaky.any():
        return None
    # prescribed coefficients on leaky facets where the approximation is not Kronecker
    lf = _facet_any(facet, leaky, F.count)
    weak = np.zeros((N, d), dtype=bool)
    for c in range(d):
        weak[np.unique(F.nodes[lf[:, c]]), c] = True
    weak &= prescribed
    who = np.flatnonzero(weak.any(axis=1))
    if who.size:
        Xw = cloud.X[who]
        sx = disc.evaluate(Xw, gradients=False, normals=boundary_normals(cloud, Xw))
        rows = np.repeat(np.arange(who.size), np.diff(sx.indptr))
        own = sx.indices == who[rows]
        dev = np.where(own, np.abs(sx.values - 1.0), np.abs(sx.values))
        missing = np.bincount(rows[own], minlength=who.size) == 0  # Psi_J(X_J) = 0
        off = (np.bincount(rows, weights=(dev > ZERO).astype(float), minlength=who.size) > 0) | missing
        weak[who[~off]] = False
    strong = prescribed & ~weak
    leaky = _leaky(sf, strong, onD)
    lf = _facet_any(facet, leaky, F.count)
    active = lf[facet] & onD
    keep = active.any(axis=1)
    src = np.full((cand.size, d), -1, dtype=np.int64)
    for c in range(d):
        src[:, c] = source[vert, c].max(axis=1)
    return NitschePlan(strong=strong.reshape(-1), x=x[keep], n=n[keep], w=w[keep], active=active[keep],
                       source=src[keep], facets=np.flatnonzero(lf.any(axis=1)))


def _expand(M: sp.csr_matrix, comp: int, d: int) -> sp.csr_matrix:
    """(Q, N) matrix over particles -> (Q, d N) over the coefficients of one component."""
    M = M.tocsr()
    return sp.csr_matrix((M.data, M.indices * d + comp, M.indptr), shape=(M.shape[0], d * M.shape[1]))


def _voigt_pairs(d: int):
    return [(0, 0), (1, 1), (0, 1)] if d == 2 else [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]


def _traction_operators(G: list, C: np.ndarray, n: np.ndarray) -> list:
    """Per component i, the (Q, d N) operator d -> (sigma n)_i with ``G[k]`` the (Q, N) gradient
    matrices and C the Voigt elasticity (engineering shear)."""
    d = n.shape[1]
    pairs = _voigt_pairs(d)
    eps = []
    for (i, j) in pairs:
        eps.append(_expand(G[i], i, d) if i == j else _expand(G[j], i, d) + _expand(G[i], j, d))
    sig = [sum(C[a, b] * eps[b] for b in range(len(pairs)) if C[a, b] != 0.0) for a in range(len(pairs))]
    index = {}
    for a, (i, j) in enumerate(pairs):
        index[(i, j)] = index[(j, i)] = a
    return [sum(sp.diags(n[:, k]) @ sig[index[(i, k)]] for k in range(d)) for i in range(d)]


def max_modulus(C: np.ndarray) -> float:
    """Largest eigenvalue of the elasticity tensor given in Voigt form with engineering shear
    (computed in the Mandel form, where tensor norms are Euclidean)."""
    d = 2 if C.shape[0] == 3 else 3
    s = np.ones(C.shape[0])
    s[d:] = np.sqrt(2.0)
    M = s[:, None] * C * s[None, :]
    return float(np.linalg.eigvalsh(0.5 * (M + M.T))[-1])


def terms(disc, C: np.ndarray, pl: NitschePlan, values: np.ndarray):
    """Nitsche matrix (d N, d N) CSR and load (d N,) of a plan.

    ``C`` is the Voigt elasticity of the consistency term; ``values`` (Q, d) the prescribed
    displacement at the plan's points (only the active components are read).
    """
    pts = disc.points
    N, d = pts.n_particles, pts.dim
    nc = pts.n_consistency
    owner = cKDTree(pts.x[:nc]).query(pl.x)[1]
    A = np.bincount(owner, weights=pl.w, minlength=nc)
    alpha = 4.0 * max_modulus(C) * A[owner] / pts.weight[owner]
    Phi = disc.evaluate(pl.x, gradients=False, normals=pl.n).matrix()
    trial = [pts.gradient_matrix(k, "trial")[owner] for k in range(d)]
    Tt = _traction_operators(trial, C, pl.n)
    Tw = Tt if not pts.petrov else _traction_operators([pts.gradient_matrix(k, "test")[owner] for k in range(d)],
                                                       C, pl.n)
    K = sp.csr_matrix((d * N, d * N))
    f = np.zeros(d * N)
    for i in range(d):
        wi = pl.w * pl.active[:, i]
        if not wi.any():
            continue
        Vi = _expand(Phi, i, d)
        W = sp.diags(wi)
        Wa = sp.diags(wi * alpha)
        K = K - Vi.T @ W @ Tt[i] - Tw[i].T @ W @ Vi + Vi.T @ Wa @ Vi
        gi = np.where(pl.active[:, i], values[:, i], 0.0)
        f += -(Tw[i].T @ (wi * gi)) + Vi.T @ (wi * alpha * gi)
    return K.tocsr(), f
