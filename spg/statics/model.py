"""``LinearModel``: the statics facade (discretization + material + stiffness + solve).

Example
-------
>>> cloud = spg.ParticleCloud.grid((0, -6), (48, 6), (32, 8))
>>> model = spg.LinearModel(cloud, spg.LinearElastic(3e7, 0.3, plane="stress"))
>>> sol = model.solve(dirichlet=[spg.Dirichlet(lambda X: X[:, 0] == 0, 0.0)],
...                   traction=[spg.Traction(lambda x: x[:, 0] == 48, (0.0, -100.0))])
>>> sol.displacement(np.array([[24.0, 0.0]]))

The work is done by plain functions: :class:`spg.Discretization` (points and shape
functions), :mod:`spg.statics.assembly` (stiffness, loads, mass) and :mod:`spg.statics.solution` (condense,
solve, evaluate).
"""
from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp

from . import assembly
from . import solution as statics
from ..integration.discretization import Discretization, vci_correction
from ..core.errors import InputTypeError
from ..materials import LinearElastic
from ..core.options import DEFAULTS, Options
from ..geometry.particles import ParticleCloud
from ..approximation.shape import ShapeFunctions
from .solution import Solution
from ..core.validate import instance_of
from ..core.voigt import strain_tensor, tensor_to_voigt_strain, voigt_to_tensor  # noqa: F401 (public helpers)

_D = DEFAULTS


class LinearModel:
    """A linear elastic SPG model of one particle cloud.

    Parameters
    ----------
    cloud : ParticleCloud
    material : LinearElastic (``plane`` set in 2D, None in 3D), or any material of the protocol
        (:class:`spg.materials.Material`) with ``elasticity(dim)``, the small-strain Voigt
        tangent ((3, 3) in 2D, (6, 6) in 3D, engineering shear, stress unit); its
        ``check_dim(dim)`` and ``deviatoric_elasticity(dim)`` are used when present.
    approximation, dilation, integration, vci, beta, stress_points, stabilization, support,
    nodal_points, visibility, essential : method options; see :class:`spg.Options` for their meaning and
        :data:`spg.core.options.REASONS` for why the defaults are what they are.
    options : an :class:`spg.Options` instead of the keywords (keywords given as well override it).

    Attributes
    ----------
    discretization : the :class:`spg.Discretization`.
    options : the :class:`spg.Options` in force.
    support : (N, d) support half-widths.
    timings : dict of wall times in seconds ("neighbors", "shape_functions", "assembly", "solve").
    """

    def __init__(self, cloud: ParticleCloud, material, approximation: str = _D.approximation,
                 dilation=_D.dilation, integration: str = _D.integration, vci: bool = _D.vci,
                 beta: float = _D.beta, stress_points: str = _D.stress_points,
                 stabilization: str = _D.stabilization, support: str = _D.support,
                 nodal_points: str = _D.nodal_points, visibility: bool = _D.visibility,
                 essential: str = _D.essential, options: Options | None = None):
        if not isinstance(cloud, ParticleCloud):
            raise InputTypeError(f"cloud must be a spg.ParticleCloud, got {type(cloud).__name__}")
        statics_material(material)
        given = dict(approximation=approximation, dilation=dilation, integration=integration, vci=vci, beta=beta,
                     stress_points=stress_points, stabilization=stabilization, support=support,
                     nodal_points=nodal_points, visibility=visibility, essential=essential)
        if options is None:
            options = Options(**given)
        else:
            if not isinstance(options, Options):
                raise InputTypeError(f"options must be a spg.Options, got {type(options).__name__}")
            base = Options()
            changed = {k: v for k, v in given.items() if not _same(v, getattr(base, k))}
            options = options.replace(**changed) if changed else options
        check_dim = getattr(material, "check_dim", None)
        if check_dim is not None:
            check_dim(cloud.dim)
        self.cloud = cloud
        self.material = material
        self.options = options
        self.discretization = Discretization(cloud, options)

    # -- read-only views of the options (for callers of the statics API) ----------------------
    def __getattr__(self, name):
        # options read back as attributes: model.beta, model.integration, ...
        if name in ("approximation", "integration", "vci", "beta", "stress_points", "stabilization",
                    "nodal_points"):
            return getattr(self.options, name)
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")

    @property
    def dilation(self) -> np.ndarray:
        return self.discretization.dilation

    @property
    def support(self) -> np.ndarray:
        """(N, d) support half-widths (length)."""
        return self.discretization.support

    @property
    def support_shape(self) -> str:
        return self.options.support

    @property
    def timings(self) -> dict:
        """Wall times in seconds of the stages ("neighbors", "shape_functions", "smoothing", "assembly", "solve")."""
        return self.discretization.timings

    @property
    def counts(self) -> dict:
        """Counts of the build ("face_points", "facet_fallback_points", "nitsche_points")."""
        return self.discretization.counts

    @property
    def rule(self):
        return self.discretization.rule

    @property
    def points(self):
        """The integration seam (:class:`spg.integration.discretization.IntegrationPoints`)."""
        return self.discretization.points

    @property
    def stencils(self):
        return self.discretization.stencils

    # -- shape functions ---------------------------------------------------------------------
    def evaluate(self, points, gradients: bool = True, normals=None) -> ShapeFunctions:
        """Shape functions of this model at arbitrary points (P, d)."""
        return self.discretization.evaluate(points, gradients=gradients, normals=normals)

    @property
    def shape_functions(self) -> ShapeFunctions:
        """Values and trial gradients at all integration points (consistency points first)."""
        p = self.points
        return ShapeFunctions(p.indptr, p.indices, p.values, p.trial, p.n_particles)

    @property
    def facet_shape_functions(self) -> ShapeFunctions:
        return self.discretization.facet_shape_functions

    @cached_property
    def vci_correction(self) -> np.ndarray:
        """First-order VCI vectors xi_J (N, d) of the point rules (see
        :func:`spg.integration.discretization.vci_correction`)."""
        return vci_correction(self.discretization, self.shape_functions)

    # -- operators ---------------------------------------------------------------------------
    @cached_property
    def _stiffness(self) -> sp.csr_matrix:
        return statics.stiffness(self.discretization, self.material)

    def stiffness(self) -> sp.csr_matrix:
        """Global stiffness (d N, d N) CSR, DOF index d*I + k (computed once)."""
        return self._stiffness

    def lumped_mass(self, density: float) -> np.ndarray:
        """Lumped mass (d N,), ``m_I`` repeated per component (``m_I = density * V_I`` for nodal
        schemes; see :func:`spg.statics.assembly.lumped_mass`)."""
        return np.repeat(assembly.lumped_mass(self.points, density), self.cloud.dim)

    def internal_force(self, coefficients: np.ndarray) -> np.ndarray:
        """Internal force (N, d) = K d for coefficients (N, d)."""
        c = np.asarray(coefficients, float).reshape(-1)
        return (self.stiffness() @ c).reshape(self.cloud.n, self.cloud.dim)

    def body_force_vector(self, body_force) -> np.ndarray:
        """Load (d N,) of a body force ``b(x) -> (P, d)`` integrated at the consistency points."""
        return assembly.body_force_vector(self.points, body_force)

    def traction_vector(self, traction) -> np.ndarray:
        """Load (d N,) of a list of :class:`spg.Traction` by facet Gauss quadrature."""
        return assembly.traction_vector(self.discretization, traction)

    # -- solve -------------------------------------------------------------------------------
    def solve(self, dirichlet=(), traction=(), body_force=None, solver: str = "auto",
              tol: float = 1e-10) -> Solution:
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
        sol = statics.solve(self.discretization, self.material, self.stiffness, dirichlet, traction,
                            body_force, solver, tol)
        return Solution(self, sol.coefficients, sol.info)


def statics_material(material):
    """``material`` if it serves linear statics (a LinearElastic, or anything with a callable
    ``elasticity(dim)``), else InputTypeError naming what is missing."""
    if isinstance(material, LinearElastic) or callable(getattr(material, "elasticity", None)):
        return material
    try:
        instance_of("material", material, LinearElastic)
    except InputTypeError as exc:
        raise InputTypeError(f"{exc}, or a material with elasticity(dim) (spg.materials.Material): "
                             f"{type(material).__name__} has no elasticity(dim) method; "
                             f"e.g. spg.LinearElastic(E, nu, plane='strain')") from None


def _same(a, b) -> bool:
    try:
        return bool(np.all(np.asarray(a) == np.asarray(b))) and np.shape(a) == np.shape(b)
    except Exception:
        return False
