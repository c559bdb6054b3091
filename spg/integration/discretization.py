"""The discretization: particles + options -> integration points with their shape functions.

This is the seam between the integration schemes and everything that integrates (statics
assembly, loads, mass, the explicit force kernel). A scheme hands out one
:class:`IntegrationPoints` table; consumers read only that, so a new scheme reaches all of
them without edits elsewhere.

Schemes (``Options.integration``):

* ``"dni"`` / ``"spg"``: point rules of :mod:`spg.integration` (direct nodal integration;
  multiple nodal stress points), optionally with the VCI test-gradient correction;
* ``"scni"``: stabilized conforming nodal integration over the median-dual sub-cells
  (:mod:`spg.integration.smoothing`);
* ``"gauss"``: Gauss quadrature on the source-mesh cells (:mod:`spg.integration.gauss`), the
  integration-error-free Galerkin reference of the same approximation.
"""
from __future__ import annotations

import time
from functools import cached_property

import numpy as np

from .kernels.stencils import stencils as group_stencils
from .points import IntegrationPoints, from_shape_functions
from .rules import build_rule, facet_rule
from .diagnostics import boundary_integral
from ..core.errors import InputTypeError
from ..approximation.neighbors import dilation_vector, find_neighbors, support_sizes
from ..core.options import Options
from ..geometry.particles import ParticleCloud
from ..approximation.shape import ShapeFunctions, evaluate

#: points per chunk of a large shape-function evaluation (bounds the neighbour-search memory)
EVAL_CHUNK = 200_000
class Discretization:
    """Particles, options, supports and integration points of one reference configuration.

    Parameters
    ----------
    cloud : ParticleCloud
    options : Options (default ``spg.Options()``).
    pair_filters : sequence of callables ``f(disc, points, neighbors) -> neighbors`` (default
        none), applied in order by :meth:`neighbors` after the visibility filter: each may drop
        (point, particle) pairs of the :class:`spg.approximation.neighbors.Neighbors` list of the
        evaluation points ``points`` (P, d), which sets that pair's kernel weight to zero. Every
        shape-function evaluation of this discretization (integration points, particle values,
        facet points, and the rebuild of a reference reset, :meth:`rebuild`) sees them. An
        effect's ``approximation`` hook (:mod:`spg.explicit.effects`) is such a filter.

    Attributes
    ----------
    support : (N, d) support half-widths ``a = D h`` (length).
    pair_filters : tuple of the pair filters.
    timings : dict of wall times (s) of the set-up stages.
    """

    pair_filters: tuple = ()  # (class default: discretizations pickled before the filters)

    def __init__(self, cloud: ParticleCloud, options: Options | None = None, pair_filters=(), frames=None):
        if not isinstance(cloud, ParticleCloud):
            raise InputTypeError(f"cloud must be a spg.ParticleCloud, got {type(cloud).__name__}")
        options = Options() if options is None else options
        if not isinstance(options, Options):
            raise InputTypeError(f"options must be a spg.Options, got {type(options).__name__}")
        self.cloud = cloud
        self.options = options
        self.dilation = dilation_vector(options.dilation, cloud.dim)
        self.support = support_sizes(cloud.spacing, self.dilation)
        #: (N, d, d) support frames ``A_J`` (:mod:`spg.approximation.frames`, the adaptive kernel) or
        #: None (axis-aligned supports ``support``); with frames, ``support`` is their bounding box
        self.frames = None
        if frames is not None:
            from ..approximation.frames import bounding, kernel_support

            A = np.ascontiguousarray(frames, dtype=float)
            if A.shape != (cloud.n, cloud.dim, cloud.dim) or not np.all(np.isfinite(A)):
                raise InputTypeError(f"frames must be finite ({cloud.n}, {cloud.dim}, {cloud.dim}), got {A.shape}")
            self.frames = A
            self.support = bounding(A)
            self._frame_support = kernel_support(A)
            self._frame_inv = self._frame_support[:, cloud.dim:].reshape(A.shape)
        self.pair_filters = tuple(pair_filters)
        #: wall times (s) of the stages; counts (points, fallbacks) are in :attr:`counts`
        self.timings: dict[str, float] = {}
        #: counts of the build: "face_points", "facet_fallback_points", "nitsche_points"
        self.counts: dict[str, int] = {}

    @property
    def degenerate(self) -> str:
        """"nearest" when the owner of a pair filter asks for it (its ``degenerate_points`` is
        "nearest"): points that its dropped pairs leave with too few neighbours take the constant
        approximation of their nearest particle (:func:`spg.approximation.shape.evaluate`);
        "error" otherwise."""
        return "nearest" if any(getattr(getattr(f, "__self__", None), "degenerate_points", "error") == "nearest"
                                for f in self.pair_filters) else "error"

    def rebuild(self, cloud: ParticleCloud) -> "Discretization":
        """The same options and pair filters on a new reference configuration (a kernel reset)."""
        return Discretization(cloud, self.options, self.pair_filters, self.frames)

    # -- shape functions at arbitrary points ---------------------------------------------------
    def evaluate(self, points, gradients: bool = True, normals=None, neighbors=None, tolerate=None,
                 owners=None) -> ShapeFunctions:
        """Shape functions of this discretization at points (P, d) (``tolerate``: see
        :func:`spg.approximation.shape.evaluate`; ``owners``: see :meth:`neighbors`)."""
        o = self.options
        if neighbors is None and (o.visibility or self.pair_filters or self.frames is not None):
            neighbors = self.neighbors(points, owners)
        if self.frames is not None:
            from ..approximation.frames import FRAME_SHAPES

            return evaluate(points, self.cloud.X, self._frame_support, o.approximation, FRAME_SHAPES[o.support],
                            self.cloud.period, normals=normals, gradients=gradients, neighbors=neighbors,
                            tolerate=tolerate, degenerate=self.degenerate)
        return evaluate(points, self.cloud.X, self.support, o.approximation, o.support, self.cloud.period,
                        normals=normals, gradients=gradients, neighbors=neighbors, tolerate=tolerate,
                        degenerate=self.degenerate)

    def neighbors(self, points, owners=None):
        """Neighbour lists of points (P, d): the particles whose support covers each point (and,
        with ``Options.visibility``, that see it without crossing the outside of the body),
        less the pairs the :attr:`pair_filters` drop. ``owners`` (P,) int, optional: the particle
        each point belongs to, where the caller knows it (the parent of an integration point of
        a point rule, the particle itself for the particle values); passed on to the filters
        that take an ``owners`` keyword."""
        o = self.options
        points = np.ascontiguousarray(points, dtype=float)
        if self.frames is None:
            nb = find_neighbors(points, self.cloud.X, self.support, o.support, self.cloud.period)
        else:
            from ..approximation.frames import inside

            nb = inside(find_neighbors(points, self.cloud.X, self.support, "box", self.cloud.period),
                        self._frame_inv, o.support)
        if o.visibility and self.cloud.facets.count:
            from ..approximation.visibility import visible

            nb = visible(nb, points, self.cloud.X, self.cloud)
        for f in self.pair_filters:
            nb = f(self, points, nb, owners=owners) if _takes_owners(f) else f(self, points, nb)
        return nb

    def timed_evaluate(self, points, gradients=True, normals=None, stage="shape_functions",
                        tolerate=None, owners=None) -> ShapeFunctions:
        """Shape functions at many points, evaluated in chunks of :data:`EVAL_CHUNK` points so that
        the neighbour offsets (``dx``, d floats per entry) of only one chunk are held at a time;
        the result is one CSR table, the same as a single evaluation."""
        points = np.ascontiguousarray(points, dtype=float)
        P = points.shape[0]
        parts = []
        for a in range(0, max(P, 1), EVAL_CHUNK):
            b = min(P, a + EVAL_CHUNK)
            t0 = time.perf_counter()
            nb = self.neighbors(points[a:b], None if owners is None else owners[a:b])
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
        """Sub-cells and face records of the median-dual decomposition (see :mod:`spg.integration.smoothing`)."""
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
        N = self.cloud.n
        s = rule.stress_per_particle
        x = rule.all_points()
        parent = np.concatenate([np.arange(N), np.repeat(np.arange(N), s)])
        sf = self.timed_evaluate(x, owners=parent)
        weight = np.concatenate([rule.nodal_weights, rule.stress_weights.reshape(-1)])
        cons_ptr = np.arange(N + 1, dtype=np.int64)
        stab_ptr = s * np.arange(N + 1, dtype=np.int64)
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
        return group_stencils(p.indptr, p.indices, p.n_consistency, p.cons_ptr, p.stab_ptr)


def _takes_owners(f) -> bool:
    """Whether the pair filter ``f`` accepts the ``owners`` keyword."""
    import inspect

    try:
        return "owners" in inspect.signature(f).parameters
    except (TypeError, ValueError):
        return False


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
