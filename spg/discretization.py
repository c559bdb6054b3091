"""The discretization: particles + options -> integration points with their shape functions.

This is the seam between the integration schemes and everything that integrates (statics
assembly, loads, mass, the explicit force kernel). A scheme hands out one
:class:`IntegrationPoints` table; consumers read only that, so a new scheme reaches all of
them without edits elsewhere.

Schemes (``Options.integration``):

* ``"dni"`` / ``"spg"``: point rules of :mod:`spg.integration` (direct nodal integration;
  multiple nodal stress points), optionally with the VCI test-gradient correction;
* ``"scni"``: stabilized conforming nodal integration over the median-dual sub-cells
  (:mod:`spg.smoothing`);
* ``"gauss"``: Gauss quadrature on the source-mesh cells (:mod:`spg.gauss`), the
  integration-error-free Galerkin reference of the same approximation.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from . import _nb_assembly
from .boundary import facet_rule
from .diagnostics import boundary_integral
from .errors import InputTypeError
from .integration import build_rule
from .neighbors import dilation_vector, find_neighbors, support_sizes
from .options import Options
from .particles import ParticleCloud
from .shape import ShapeFunctions, evaluate

#: points per chunk of a large shape-function evaluation (bounds the neighbour-search memory)
EVAL_CHUNK = 200_000
CONSISTENCY = 0  # role of a point that integrates the energy (nodal point, smoothing domain, Gauss point)
STABILIZATION = 1  # role of a point that enters only the stabilization term


@dataclass(frozen=True, eq=False)
class IntegrationPoints:
    """Integration points of one scheme with their shape functions (the integration seam).

    Points ``0 <= p < n_consistency`` are consistency points, the rest stabilization points.
    Group ``g`` (a particle for nodal schemes, a mesh cell for Gauss quadrature) owns the
    consistency points ``cons_ptr[g]:cons_ptr[g+1]`` and the stabilization points
    ``n_consistency + stab_ptr[g] : n_consistency + stab_ptr[g+1]``.

    Attributes
    ----------
    x : (P, d) point positions (reference configuration; for a smoothing cell a point inside it).
    weight : (P,) volume weights (length**d).
    role : (P,) int8, CONSISTENCY (0) or STABILIZATION (1).
    parent : (P,) int64 particle the point belongs to (-1 for Gauss points).
    anchor : (P,) int64 consistency point a stabilization point is compared with (itself for
        consistency points).
    cons_ptr, stab_ptr : (G+1,) int64 group offsets.
    indptr, indices : CSR rows per point: the particles J with non-zero functions.
    values : (nnz,) Psi_J at the point (consistency points; zeros at smoothing cells, see
        ``stab_values``).
    trial : (nnz, d) trial gradients d Psi_J / dX (smoothed for smoothing schemes).
    test : (nnz, d) test gradients (the same array as ``trial`` unless ``petrov``).
    petrov : True when test and trial gradients differ (VCI): non-symmetric stiffness.
    stab_values : whether ``values`` is defined at stabilization points.
    n_particles : N.
    """

    x: np.ndarray
    weight: np.ndarray
    role: np.ndarray
    parent: np.ndarray
    anchor: np.ndarray
    cons_ptr: np.ndarray
    stab_ptr: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    values: np.ndarray
    trial: np.ndarray
    test: np.ndarray
    petrov: bool
    stab_values: bool
    n_particles: int

    @property
    def n_points(self) -> int:
        return int(self.weight.shape[0])

    @property
    def n_consistency(self) -> int:
        return int(self.cons_ptr[-1])

    @property
    def n_groups(self) -> int:
        return int(self.cons_ptr.shape[0] - 1)

    @property
    def dim(self) -> int:
        return int(self.x.shape[1])

    def rows(self) -> np.ndarray:
        """Point index of every CSR entry (nnz,)."""
        return np.repeat(np.arange(self.n_points), np.diff(self.indptr))

    def value_matrix(self, consistency_only: bool = True) -> sp.csr_matrix:
        """(P_c, N) matrix of Psi_J at the consistency points (all points if not ``consistency_only``)."""
        P = self.n_consistency if consistency_only else self.n_points
        end = self.indptr[P]
        return sp.csr_matrix((self.values[:end], self.indices[:end], self.indptr[: P + 1]),
                             shape=(P, self.n_particles))

    def gradient_matrix(self, k: int, which: str = "trial") -> sp.csr_matrix:
        """(P, N) matrix of the trial or test gradient component k at every point."""
        g = self.trial if which == "trial" else self.test
        return sp.csr_matrix((g[:, k].copy(), self.indices, self.indptr), shape=(self.n_points, self.n_particles))

    def check(self) -> None:
        """Raise AssertionError when the arrays break the layout contract (used by the tests)."""
        P, d = self.x.shape
        assert self.weight.shape == (P,) and self.role.shape == (P,) and self.parent.shape == (P,)
        assert self.indptr.shape == (P + 1,) and self.indices.shape == self.values.shape
        assert self.trial.shape == (self.indices.shape[0], d) and self.test.shape == self.trial.shape
        nc = self.n_consistency
        assert np.all(self.role[:nc] == CONSISTENCY) and np.all(self.role[nc:] == STABILIZATION)
        assert self.stab_ptr[-1] == P - nc and self.stab_ptr.shape == self.cons_ptr.shape
        assert np.all(self.anchor[:nc] == np.arange(nc))
        for g in range(self.n_groups):
            a = self.anchor[nc + self.stab_ptr[g]: nc + self.stab_ptr[g + 1]]
            assert np.all((a >= self.cons_ptr[g]) & (a < self.cons_ptr[g + 1]))


def from_shape_functions(x, weight, cons_ptr, stab_ptr, anchor, parent, sf: ShapeFunctions,
                         test: np.ndarray | None = None, stab_values: bool = True) -> IntegrationPoints:
    """Assemble the seam table from points already ordered by the layout contract."""
    P = x.shape[0]
    nc = int(cons_ptr[-1])
    role = np.zeros(P, dtype=np.int8)
    role[nc:] = STABILIZATION
    return IntegrationPoints(
        x=x, weight=np.asarray(weight, float), role=role, parent=np.asarray(parent, np.int64),
        anchor=np.asarray(anchor, np.int64), cons_ptr=np.asarray(cons_ptr, np.int64),
        stab_ptr=np.asarray(stab_ptr, np.int64), indptr=sf.indptr, indices=sf.indices, values=sf.values,
        trial=sf.gradients, test=sf.gradients if test is None else test, petrov=test is not None,
        stab_values=stab_values, n_particles=sf.n_particles)


class Discretization:
    """Particles, options, supports and integration points of one reference configuration.

    Parameters
    ----------
    cloud : ParticleCloud
    options : Options (default ``spg.Options()``).

    Attributes
    ----------
    support : (N, d) support half-widths ``a = D h`` (length).
    timings : dict of wall times (s) of the set-up stages.
    """

    def __init__(self, cloud: ParticleCloud, options: Options | None = None):
        if not isinstance(cloud, ParticleCloud):
            raise InputTypeError(f"cloud must be a spg.ParticleCloud, got {type(cloud).__name__}")
        options = Options() if options is None else options
        if not isinstance(options, Options):
            raise InputTypeError(f"options must be a spg.Options, got {type(options).__name__}")
        self.cloud = cloud
        self.options = options
        self.dilation = dilation_vector(options.dilation, cloud.dim)
        self.support = support_sizes(cloud.spacing, self.dilation)
        self.timings: dict[str, float] = {}

    def rebuild(self, cloud: ParticleCloud) -> "Discretization":
        """The same options on a new reference configuration (a kernel reset)."""
        return Discretization(cloud, self.options)

    # -- shape functions at arbitrary points ---------------------------------------------------
    def evaluate(self, points, gradients: bool = True, normals=None, neighbors=None, tolerate=None) -> ShapeFunctions:
        """Shape functions of this discretization at points (P, d) (``tolerate``: see
        :func:`spg.shape.evaluate`)."""
        o = self.options
        if neighbors is None and o.visibility:
            neighbors = self.neighbors(points)
        return evaluate(points, self.cloud.X, self.support, o.approximation, o.support, self.cloud.period,
                        normals=normals, gradients=gradients, neighbors=neighbors, tolerate=tolerate)

    def neighbors(self, points):
        """Neighbour lists of points (P, d): the particles whose support covers each point (and,
        with ``Options.visibility``, that see it without crossing the outside of the body)."""
        o = self.options
        points = np.ascontiguousarray(points, dtype=float)
        nb = find_neighbors(points, self.cloud.X, self.support, o.support, self.cloud.period)
        if o.visibility and self.cloud.facets.count:
            from .visibility import visible

            nb = visible(nb, points, self.cloud.X, self.cloud)
        return nb

    def _timed_evaluate(self, points, gradients=True, normals=None, stage="shape_functions",
                        tolerate=None) -> ShapeFunctions:
        """Shape functions at many points, evaluated in chunks of :data:`EVAL_CHUNK` points so that
        the neighbour offsets (``dx``, d floats per entry) of only one chunk are held at a time;
        the result is one CSR table, the same as a single evaluation."""
        points = np.ascontiguousarray(points, dtype=float)
        P = points.shape[0]
        parts = []
        for a in range(0, max(P, 1), EVAL_CHUNK):
            b = min(P, a + EVAL_CHUNK)
            t0 = time.perf_counter()
            nb = self.neighbors(points[a:b])
            t1 = time.perf_counter()
            parts.append(self.evaluate(points[a:b], gradients=gradients,
                                       normals=None if normals is None else normals[a:b], neighbors=nb,
                                       tolerate=None if tolerate is None else tolerate[a:b]))
            del nb
            t2 = time.perf_counter()
            self.timings["neighbors"] = self.timings.get("neighbors", 0.0) + t1 - t0
            self.timings[stage] = self.timings.get(stage, 0.0) + t2 - t1
        if len(parts) == 1:
            return parts[0]
        offs = np.cumsum([0] + [p.indices.shape[0] for p in parts])
        indptr = np.concatenate([parts[0].indptr[:1]] + [p.indptr[1:] + o for p, o in zip(parts, offs[:-1])])
        return ShapeFunctions(indptr, np.concatenate([p.indices for p in parts]),
                              np.concatenate([p.values for p in parts]),
                              np.concatenate([p.gradients for p in parts]), parts[0].n_particles,
                              status=None if tolerate is None else np.concatenate([p.status for p in parts]))

    @cached_property
    def facet_shape_functions(self) -> ShapeFunctions:
        """Shape-function values at all boundary-facet Gauss points (F*q rows)."""
        F = self.cloud.facets
        d = self.cloud.dim
        pts = F.points.reshape(-1, d)
        nrm = np.repeat(F.normal, F.points.shape[1], axis=0)
        return self.evaluate(pts, gradients=False, normals=nrm)

    @cached_property
    def smoothing_geometry(self) -> dict:
        """Sub-cells and face records of the median-dual decomposition (see :mod:`spg.smoothing`)."""
        from .smoothing import smoothing_geometry

        return smoothing_geometry(self.cloud)

    @cached_property
    def boundary_rule(self):
        """Quadrature of the physical boundary used by traction loads: ``(facet (Q,), x (Q, d),
        n (Q, d), w (Q,))``. The cloud's facet Gauss rule, except for "scni", whose loads use
        the points of its own boundary faces (consistent with the smoothed gradients)."""
        if self.options.integration == "scni" and self.cloud.facets.count:
            from .smoothing import boundary_rule

            return boundary_rule(self)
        return facet_rule(self.cloud)

    # -- the integration seam --------------------------------------------------------------------
    @cached_property
    def rule(self):
        """The point rule of "dni" / "spg" (None for the cell-based schemes)."""
        o = self.options
        if o.integration not in ("dni", "spg"):
            return None
        return build_rule(self.cloud, o.integration, o.stress_points, o.nodal_points)

    @cached_property
    def points(self) -> IntegrationPoints:
        """The integration points of the chosen scheme (see :class:`IntegrationPoints`)."""
        scheme = self.options.integration
        if scheme in ("dni", "spg"):
            return self._point_rule()
        if scheme == "scni":
            from .smoothing import smoothed_points

            return smoothed_points(self)
        from .gauss import gauss_points

        return gauss_points(self)

    def _point_rule(self) -> IntegrationPoints:
        rule = self.rule
        N, d = self.cloud.n, self.cloud.dim
        s = rule.stress_per_particle
        x = rule.all_points()
        sf = self._timed_evaluate(x)
        weight = np.concatenate([rule.nodal_weights, rule.stress_weights.reshape(-1)])
        cons_ptr = np.arange(N + 1, dtype=np.int64)
        stab_ptr = s * np.arange(N + 1, dtype=np.int64)
        parent = np.concatenate([np.arange(N), np.repeat(np.arange(N), s)])
        anchor = parent.copy()
        test = None
        if self.options.vci:
            test = sf.gradients.copy()
            end = sf.indptr[N]
            test[:end] += vci_correction(self, sf)[sf.indices[:end]] * sf.values[:end, None]
        return from_shape_functions(x, weight, cons_ptr, stab_ptr, anchor, parent, sf, test=test)

    @cached_property
    def stencils(self):
        """Per-group union of its points' neighbour lists ``(indptr (G+1,), indices)``."""
        p = self.points
        return _nb_assembly.stencils(p.indptr, p.indices, p.n_consistency, p.cons_ptr, p.stab_ptr)


def vci_correction(disc: Discretization, sf: ShapeFunctions) -> np.ndarray:
    """First-order VCI vectors xi_J (N, d) (Chen, Hillman & Rueter 2013) such that the corrected
    nodal test gradients ``grad Psi_J + xi_J Psi_J`` satisfy the linear integration constraint
    ``sum_I V_I grad^Psi_J(x_I) = int_Gamma Psi_J n dGamma``. ``sf`` holds the nodal points first."""
    cloud = disc.cloud
    N, d = cloud.n, cloud.dim
    end = sf.indptr[N]
    cols = sf.indices[:end]
    wv = disc.rule.nodal_weights[np.repeat(np.arange(N), np.diff(sf.indptr[: N + 1]))]
    psi_sum = np.bincount(cols, weights=wv * sf.values[:end], minlength=N)
    grad_sum = np.stack([np.bincount(cols, weights=wv * sf.gradients[:end, k], minlength=N)
                         for k in range(d)], axis=1)
    boundary = boundary_integral(disc)
    return (boundary - grad_sum) / psi_sum[:, None]
