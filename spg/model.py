"""Linear elastostatics with SPG (layer 5-6): assembly, loads, constraints, solution.

Example
-------
>>> cloud = spg.ParticleCloud.grid((0, -6), (48, 6), (32, 8))
>>> model = spg.LinearModel(cloud, spg.LinearElastic(3e7, 0.3, plane="stress"))
>>> sol = model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0, 0.0)],
...                   traction=[spg.Traction(lambda x: x[:, 0] == 48, (0.0, -100.0))])
>>> sol.displacement(np.array([[24.0, 0.0]]))
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from . import _nb_assembly
from .boundary import check_rigid_modes, dirichlet_dofs, rigid_modes, traction_points
from .integration import build_rule
from .materials import LinearElastic
from .neighbors import SUPPORT_SHAPES, dilation_vector, find_neighbors, support_sizes
from .particles import ParticleCloud
from .shape import APPROXIMATIONS, ShapeFunctions, evaluate
from .solvers import solve_linear

STABILIZATIONS = ("full", "deviatoric")
# Upper bound on COO triplets held at once (about 16 bytes each); larger models assemble in chunks.
TRIPLET_CHUNK = 40_000_000


def strain_tensor(G: np.ndarray) -> np.ndarray:
    """Small strain (P, d, d) from displacement gradients (P, d, d)."""
    return 0.5 * (G + np.swapaxes(G, 1, 2))


def voigt_to_tensor(v: np.ndarray, dim: int) -> np.ndarray:
    """Stress in Voigt order (P, nv) to full tensors (P, d, d)."""
    T = np.empty((v.shape[0], dim, dim))
    if dim == 2:
        T[:, 0, 0], T[:, 1, 1] = v[:, 0], v[:, 1]
        T[:, 0, 1] = T[:, 1, 0] = v[:, 2]
    else:
        for a, (i, j) in enumerate([(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]):
            T[:, i, j] = T[:, j, i] = v[:, a]
    return T


def tensor_to_voigt_strain(e: np.ndarray) -> np.ndarray:
    """Strain tensors (P, d, d) to Voigt with engineering shear (P, nv)."""
    d = e.shape[1]
    if d == 2:
        return np.stack([e[:, 0, 0], e[:, 1, 1], 2 * e[:, 0, 1]], axis=1)
    return np.stack([e[:, 0, 0], e[:, 1, 1], e[:, 2, 2], 2 * e[:, 1, 2], 2 * e[:, 0, 2], 2 * e[:, 0, 1]], axis=1)


class LinearModel:
    """A linear elastic SPG model of one particle cloud.

    Parameters
    ----------
    cloud : ParticleCloud
    material : LinearElastic (``plane`` set in 2D, None in 3D).
    approximation : "gmf" (convex, interpolating on the boundary; default) or "rk".
    dilation : normalised support size, a float or one value per axis (>= 1.0).
    integration : "spg" (multiple nodal stress points) or "dni" (direct nodal integration).
    vci : first-order variationally consistent correction of the nodal test gradients
        (Chen, Hillman & Rueter 2013; METHOD.md s. 5): the linear patch test passes on any
        particle set; the stiffness becomes non-symmetric.
    beta : weight of the stress-point stabilisation (default 1.0; the seed paper's energy has
        0.5). Defaults beta = 1, corner points, deviatoric stabilisation, dilation 1.5 were
        chosen in reports/ablation/ablation.md: no spurious modes, no locking at nu = 0.4999,
        the most accurate such set on the cantilever and the graded curved cylinder.
    stress_points : "corner" (2^d points, default) or "axis" (2d points).
    stabilization : "deviatoric" (default: deviatoric part of C only, so the stabilisation
        does not lock as nu -> 0.5) or "full" (C, the seed paper's form).
    support : kernel support shape, "box" (default) or "sphere".
    nodal_points : "particle" (X_I for interior particles, the nodal-domain centroid for
        boundary particles; default) or "centroid" (c_I everywhere).

    Attributes
    ----------
    timings : dict of wall times in seconds ("neighbors", "shape_functions", "assembly", "solve").
    """

    def __init__(self, cloud: ParticleCloud, material: LinearElastic, approximation: str = "gmf",
                 dilation=1.5, integration: str = "spg", vci: bool = False, beta: float = 1.0,
                 stress_points: str = "corner", stabilization: str = "deviatoric", support: str = "box",
                 nodal_points: str = "particle"):
        if not isinstance(cloud, ParticleCloud):
            raise TypeError(f"cloud must be a spg.ParticleCloud, got {type(cloud).__name__}")
        if approximation not in APPROXIMATIONS:
            raise ValueError(f"approximation must be one of {sorted(APPROXIMATIONS)}, got {approximation!r}")
        if stabilization not in STABILIZATIONS:
            raise ValueError(f"stabilization must be one of {STABILIZATIONS}, got {stabilization!r}")
        if support not in SUPPORT_SHAPES:
            raise ValueError(f"support must be one of {sorted(SUPPORT_SHAPES)}, got {support!r}")
        if not np.isfinite(beta) or beta < 0.0:
            raise ValueError(f"beta must be a non-negative number, got {beta}")
        material._check_dim(cloud.dim)
        self.cloud = cloud
        self.material = material
        self.approximation = approximation
        self.dilation = dilation_vector(dilation, cloud.dim)
        self.integration = integration
        if not isinstance(vci, (bool, np.bool_)):
            raise ValueError(f"vci must be True or False, got {vci!r}")
        self.vci = bool(vci)
        self.beta = float(beta)
        self.stress_points = stress_points
        self.stabilization = stabilization
        self.support_shape = support
        self.support = support_sizes(cloud.spacing, self.dilation)
        self.nodal_points = nodal_points
        self.rule = build_rule(cloud, integration, stress_points, nodal_points)
        self.timings: dict[str, float] = {}

    # -- shape functions ---------------------------------------------------------------------
    def evaluate(self, points, gradients: bool = True, normals=None) -> ShapeFunctions:
        """Shape functions of this model at arbitrary points (P, d)."""
        return evaluate(points, self.cloud.X, self.support, self.approximation, self.support_shape,
                        self.cloud.period, normals=normals, gradients=gradients)

    @cached_property
    def shape_functions(self) -> ShapeFunctions:
        """Shape functions and gradients at all integration points (nodal points first)."""
        pts = self.rule.all_points()
        t0 = time.perf_counter()
        nb = find_neighbors(pts, self.cloud.X, self.support, self.support_shape, self.cloud.period)
        t1 = time.perf_counter()
        sf = evaluate(pts, self.cloud.X, self.support, self.approximation, self.support_shape,
                      self.cloud.period, gradients=True, neighbors=nb)
        t2 = time.perf_counter()
        self.timings["neighbors"] = t1 - t0
        self.timings["shape_functions"] = t2 - t1
        return sf

    @cached_property
    def stencils(self):
        """Per-particle union of its points' neighbour lists (indptr (N+1,), indices)."""
        sf = self.shape_functions
        return _nb_assembly.stencils(sf.indptr, sf.indices, self.cloud.n, self.rule.stress_per_particle)

    @cached_property
    def facet_shape_functions(self) -> ShapeFunctions:
        """Shape-function values at all boundary-facet Gauss points (F*q rows)."""
        F = self.cloud.facets
        d = self.cloud.dim
        pts = F.points.reshape(-1, d)
        nrm = np.repeat(F.normal, F.points.shape[1], axis=0)
        return self.evaluate(pts, gradients=False, normals=nrm)

    @cached_property
    def vci_correction(self) -> np.ndarray:
        """First-order VCI vectors xi_J (N, d) such that the corrected nodal test gradients
        grad Psi_J + xi_J Psi_J satisfy the linear integration constraint
        sum_I V_I grad^Psi_J(x_I) = int_Gamma Psi_J n dGamma (METHOD.md section 5)."""
        N, d = self.cloud.n, self.cloud.dim
        sf = self.shape_functions
        end = sf.indptr[N]
        cols = sf.indices[:end]
        wv = self.rule.nodal_weights[np.repeat(np.arange(N), np.diff(sf.indptr[: N + 1]))]
        psi_sum = np.bincount(cols, weights=wv * sf.values[:end], minlength=N)
        grad_sum = np.stack([np.bincount(cols, weights=wv * sf.gradients[:end, k], minlength=N)
                             for k in range(d)], axis=1)
        boundary = np.zeros((N, d))
        F = self.cloud.facets
        if F.count:
            fs = self.facet_shape_functions
            q = F.points.shape[1]
            wn = F.weights.reshape(-1)[:, None] * np.repeat(F.normal, q, axis=0)  # (F*q, d)
            rows = np.repeat(np.arange(fs.n_points), np.diff(fs.indptr))
            for k in range(d):
                boundary[:, k] = np.bincount(fs.indices, weights=fs.values * wn[rows, k], minlength=N)
        return (boundary - grad_sum) / psi_sum[:, None]

    @cached_property
    def test_gradient_correction(self) -> np.ndarray:
        """Per nodal CSR entry (nnz0, d): xi_J Psi_J(x_I), added to the nodal test gradients."""
        N = self.cloud.n
        sf = self.shape_functions
        end = sf.indptr[N]
        return self.vci_correction[sf.indices[:end]] * sf.values[:end, None]

    # -- operators ---------------------------------------------------------------------------
    def _stab_elasticity(self) -> np.ndarray:
        d = self.cloud.dim
        if self.stabilization == "deviatoric":
            return self.material.deviatoric_elasticity(d)
        return self.material.elasticity(d)

    def stiffness(self) -> sp.csr_matrix:
        """Global stiffness (d N, d N) CSR, DOF index d*I + k (cached)."""
        if getattr(self, "_K", None) is not None:
            return self._K
        sf = self.shape_functions
        st_ptr, st_idx = self.stencils
        N, d = self.cloud.n, self.cloud.dim
        s = self.rule.stress_per_particle
        C = np.ascontiguousarray(self.material.elasticity(d))
        Cs = np.ascontiguousarray(self._stab_elasticity())
        corr = self.test_gradient_correction if self.vci else np.zeros((sf.indptr[N], d))
        t0 = time.perf_counter()
        per = (d * np.diff(st_ptr)) ** 2
        bounds = _chunks(per, TRIPLET_CHUNK)
        K = None
        for a, b in bounds:
            r, c, v = _nb_assembly.stiffness_triplets(
                sf.indptr, sf.indices, sf.values, sf.gradients, N, s, st_ptr, st_idx, a, b,
                self.rule.nodal_weights, np.ascontiguousarray(self.rule.stress_weights), self.beta,
                C, Cs, corr, self.vci)
            part = sp.coo_matrix((v, (r, c)), shape=(d * N, d * N)).tocsr()
            K = part if K is None else K + part
        K.sum_duplicates()
        self.timings["assembly"] = time.perf_counter() - t0
        self._K = K
        return K

    def lumped_mass(self, density: float) -> np.ndarray:
        """Row-sum lumped mass (d N,): m_I = density * V_I for every component."""
        if not np.isfinite(density) or density <= 0:
            raise ValueError(f"density must be positive, got {density}")
        return np.repeat(density * self.cloud.volume, self.cloud.dim)

    def internal_force(self, coefficients: np.ndarray) -> np.ndarray:
        """Internal force (N, d) = K d for coefficients (N, d)."""
        c = np.asarray(coefficients, float).reshape(-1)
        return (self.stiffness() @ c).reshape(self.cloud.n, self.cloud.dim)

    def body_force_vector(self, body_force) -> np.ndarray:
        """Load (d N,) of a body force ``b(x) -> (q, d)`` integrated at the nodal points."""
        N, d = self.cloud.n, self.cloud.dim
        x = self.rule.nodal_points
        b = np.asarray(body_force(x), float)
        if b.shape != (N, d):
            raise ValueError(f"body_force(x) must return shape {(N, d)}, got {b.shape}")
        sf = self.shape_functions
        Phi = sp.csr_matrix((sf.values[: sf.indptr[N]], sf.indices[: sf.indptr[N]], sf.indptr[: N + 1]),
                            shape=(N, N))
        return (Phi.T @ (b * self.rule.nodal_weights[:, None])).reshape(-1)

    def traction_vector(self, traction) -> np.ndarray:
        """Load (d N,) of a list of :class:`spg.Traction` by facet Gauss quadrature."""
        N, d = self.cloud.n, self.cloud.dim
        x, n, tw = traction_points(self.cloud, traction)
        if x.shape[0] == 0:
            return np.zeros(d * N)
        Phi = self.evaluate(x, gradients=False, normals=n).matrix()
        return (Phi.T @ tw).reshape(-1)

    # -- solve -------------------------------------------------------------------------------
    def solve(self, dirichlet=(), traction=(), body_force=None, solver: str = "auto",
              tol: float = 1e-10) -> "Solution":
        """Solve K d = f with the given essential and natural conditions.

        Parameters
        ----------
        dirichlet : sequence of :class:`spg.Dirichlet` (GMF only).
        traction : sequence of :class:`spg.Traction`.
        body_force : callable ``b(x) -> (q, d)`` (force per unit volume) or None.
        solver : "auto", "direct" (sparse LU) or "amg" (CG / GMRES with a smoothed-aggregation
            preconditioner whose near-null space is the rigid-body modes).
        tol : relative residual of the iterative solver.
        """
        N, d = self.cloud.n, self.cloud.dim
        dofs, vals = dirichlet_dofs(self.cloud, list(dirichlet), self.approximation)
        check_rigid_modes(self.cloud.X, dofs)
        K = self.stiffness()
        f = self.traction_vector(list(traction))
        if body_force is not None:
            f = f + self.body_force_vector(body_force)
        u = np.zeros(d * N)
        u[dofs] = vals
        free = np.setdiff1d(np.arange(d * N), dofs)
        rhs = f[free] - K[free][:, dofs] @ vals
        Kff = K[free][:, free]
        t0 = time.perf_counter()
        B = rigid_modes(self.cloud.X)[0][free]
        u[free], info = solve_linear(Kff, rhs, solver, tol, symmetric=not self.vci, near_null=B, dim=d)
        self.timings["solve"] = time.perf_counter() - t0
        return Solution(self, u.reshape(N, d), info)


def _chunks(sizes: np.ndarray, limit: int):
    """Split 0..len(sizes) into consecutive ranges whose summed sizes stay below ``limit``."""
    csum = np.concatenate([[0], np.cumsum(sizes)])
    bounds, a = [], 0
    n = len(sizes)
    while a < n:
        b = int(np.searchsorted(csum, csum[a] + limit, side="right")) - 1
        b = min(max(b, a + 1), n)
        bounds.append((a, b))
        a = b
    return bounds


@dataclass(eq=False)
class Solution:
    """Result of :meth:`LinearModel.solve`.

    Attributes
    ----------
    model : the LinearModel.
    coefficients : (N, d) generalised nodal displacements d_J (not the displacement at X_J for RK).
    info : solver information (method, iterations, residual).
    """

    model: LinearModel
    coefficients: np.ndarray
    info: dict = field(default_factory=dict)

    def _shape(self, points, gradients):
        points = np.atleast_2d(np.asarray(points, dtype=float))
        m = self.model
        normals = _boundary_normals(m.cloud, points) if m.approximation == "gmf" else None
        return m.evaluate(points, gradients=gradients, normals=normals)

    def displacement(self, points) -> np.ndarray:
        """Displacement u^h (P, d) at points (P, d), boundary points included."""
        return self._shape(points, False).interpolate(self.coefficients)

    def displacement_gradient(self, points) -> np.ndarray:
        """grad u^h (P, d, d), ``G[p, i, k] = d u_i / d X_k``, at interior points."""
        return self._shape(points, True).gradient(self.coefficients)

    def strain(self, points) -> np.ndarray:
        """Small strain tensor (P, d, d) at interior points."""
        return strain_tensor(self.displacement_gradient(points))

    def stress(self, points) -> np.ndarray:
        """Cauchy stress tensor (P, d, d) (in-plane components in 2D)."""
        e = self.strain(points)
        d = e.shape[1]
        C = self.model.material.elasticity(d)
        return voigt_to_tensor(tensor_to_voigt_strain(e) @ C.T, d)

    @property
    def nodal_displacement(self) -> np.ndarray:
        """u^h at the particles (N, d)."""
        return self.displacement(self.model.cloud.X)


def _boundary_normals(cloud: ParticleCloud, points: np.ndarray) -> np.ndarray | None:
    """Outward normals (P, d) of a boundary facet containing each point (zeros elsewhere)."""
    F = cloud.facets
    if F.count == 0:
        return None
    d = cloud.dim
    verts = cloud.X[F.nodes]  # (F, k, d)
    radius = np.linalg.norm(verts - F.centroid[:, None, :], axis=2).max()
    tol = 1e-9 * radius
    tree = cKDTree(F.centroid)
    cand = tree.query_ball_point(points, radius * (1 + 1e-9))
    counts = np.array([len(c) for c in cand])
    normals = np.zeros_like(points)
    if counts.sum() == 0:
        return normals
    p = np.repeat(np.arange(len(points)), counts)
    f = np.concatenate([np.asarray(c, dtype=np.int64) for c in cand if len(c)])
    dist = np.abs(np.einsum("md,md->m", points[p] - F.centroid[f], F.normal[f]))
    lo = verts.min(axis=1)[f] - tol
    hi = verts.max(axis=1)[f] + tol
    inside = (dist < tol) & np.all((points[p] >= lo) & (points[p] <= hi), axis=1)
    normals[p[inside]] = F.normal[f[inside]]
    return normals
