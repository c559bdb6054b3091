"""Linear elastostatics on a discretization: condense, solve, evaluate.

:func:`solve` takes a :class:`spg.integration.discretization.Discretization`, a material with a
small-strain tangent ``elasticity(dim)`` (Voigt, engineering shear; any material of the
protocol of :mod:`spg.materials.base`) and the boundary conditions, and returns a
:class:`Solution`. :class:`spg.LinearModel` is a
thin facade over these functions.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import assembly
from . import nitsche
from .boundary import (Dirichlet, Traction, as_conditions, check_rigid_modes, condition_values, dirichlet_dofs,
                       dirichlet_table, rigid_modes)
from ..integration.discretization import Discretization
from ..core.errors import InputError
from ..materials.base import deviatoric_projector
from ..geometry.facets import boundary_normals
from .solvers import solve_linear
from .topology import check_components_constrained
from ..core.validate import points_array
from ..core.voigt import strain_tensor, tensor_to_voigt_strain, voigt_to_tensor


def stabilization_elasticity(material, dim: int, stabilization: str) -> np.ndarray:
    """Voigt elasticity used in the stabilization term ("deviatoric" or "full"); a material
    without ``deviatoric_elasticity`` gets ``P_dev C P_dev`` of its ``elasticity``."""
    if stabilization == "deviatoric":
        dev = getattr(material, "deviatoric_elasticity", None)
        if dev is None:
            P = deviatoric_projector(dim)
            return P @ material.elasticity(dim) @ P
        return dev(dim)
    return material.elasticity(dim)


def stiffness(disc: Discretization, material) -> sp.csr_matrix:
    """Stiffness (d N, d N) CSR on ``disc`` of the small-strain tangent ``material.elasticity(dim)``."""
    d = disc.cloud.dim
    C = material.elasticity(d)
    Cs = stabilization_elasticity(material, d, disc.options.stabilization)
    return assembly.stiffness(disc.points, disc.stencils, C, Cs, disc.options.beta, disc.timings)


def condense(K: sp.csr_matrix, f: np.ndarray, dofs: np.ndarray, values: np.ndarray):
    """Eliminate prescribed DOFs: returns ``(K_ff, rhs, free)`` with ``rhs = f_f - K_fd u_d``."""
    n = K.shape[0]
    free = np.setdiff1d(np.arange(n), dofs)
    rhs = f[free] - K[free][:, dofs] @ values
    return K[free][:, free], rhs, free


def solve(disc: Discretization, material, K, dirichlet=(), traction=(), body_force=None,
          solver: str = "auto", tol: float = 1e-10) -> "Solution":
    """Solve ``K d = f`` with essential (on coefficients) and natural conditions; see
    :meth:`spg.LinearModel.solve` for the arguments. ``K`` is the stiffness or a callable that
    returns it (called after the conditions and loads have been checked)."""
    cloud = disc.cloud
    N, d = cloud.n, cloud.dim
    dirichlet = as_conditions(dirichlet, Dirichlet, "dirichlet")
    traction = as_conditions(traction, Traction, "traction")
    if cloud.periodic:
        raise InputError("a periodic (torus) cloud has no boundary to hold it: every static problem on it is "
                         "singular (free rigid translations), and spg has no mean-displacement constraint; "
                         "build the cloud with periodic=False and prescribe displacements on its boundary")
    essential = disc.options.essential
    if disc.options.approximation == "rk" and not dirichlet:
        raise InputError("approximation='rk' with tractions alone leaves the rigid-body modes free, and spg has no "
                         "mean-displacement constraint: give Dirichlet data (imposed by Nitsche's method with "
                         "essential='auto'), or use approximation='gmf'")
    dofs, vals = dirichlet_dofs(cloud, dirichlet, disc.options.approximation, essential)
    check_rigid_modes(cloud.X, dofs)
    check_components_constrained(cloud, dofs)
    f = assembly.traction_vector(disc, traction)
    if body_force is not None:
        f = f + assembly.body_force_vector(disc.points, body_force)
    K = K() if callable(K) else K
    pl = None
    if essential == "auto" and dofs.size:
        table, source = dirichlet_table(cloud, dirichlet)
        pl = nitsche.plan(disc, ~np.isnan(table), source)
    if pl is not None:
        g = condition_values(dirichlet, pl.x, pl.source)
        KN, fN = nitsche.terms(disc, material.elasticity(d), pl, g)
        K = (K + KN).tocsr()
        f = f + fN
        keep = pl.strong[dofs]
        dofs, vals = dofs[keep], vals[keep]
        disc.counts["nitsche_points"] = int(pl.count)
    u = np.zeros(d * N)
    u[dofs] = vals
    Kff, rhs, free = condense(K, f, dofs, vals)
    t0 = time.perf_counter()
    B = rigid_modes(cloud.X)[0][free]
    # Kff is this function's own copy: let the solver scale it in place
    u[free], info = solve_linear(Kff, rhs, solver, tol, symmetric=not disc.points.petrov, near_null=B, dim=d,
                                 overwrite_a=True)
    disc.timings["solve"] = time.perf_counter() - t0
    return Solution(Problem(disc, material), u.reshape(N, d), info)


@dataclass(frozen=True, eq=False)
class Problem:
    """A discretization with its material: what a :class:`Solution` needs to evaluate fields."""

    discretization: Discretization
    material: object


@dataclass(frozen=True)
class PointValues:
    """Displacement, gradient, strain and stress at a set of points, from one shape-function
    evaluation. Shapes: u (P, d); grad (P, d, d) with ``grad[p, i, k] = d u_i / d X_k``;
    strain and stress (P, d, d) (in-plane components in 2D)."""

    u: np.ndarray
    grad: np.ndarray
    strain: np.ndarray
    stress: np.ndarray


@dataclass(eq=False)
class Solution:
    """Result of a static solve.

    Attributes
    ----------
    model : what was solved: a :class:`spg.LinearModel` or a :class:`Problem` (anything with
        ``discretization`` and ``material``).
    coefficients : (N, d) generalized nodal displacements d_J (not the displacement at X_J for RK).
    info : solver information (method, iterations, residual).
    """

    model: object
    coefficients: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def discretization(self) -> Discretization:
        return self.model.discretization

    @property
    def material(self):
        return self.model.material

    def _shape(self, points, gradients):
        disc = self.discretization
        points = points_array("points", points, disc.cloud.dim)
        normals = boundary_normals(disc.cloud, points) if disc.options.approximation == "gmf" else None
        return disc.evaluate(points, gradients=gradients, normals=normals)

    def evaluate(self, points) -> PointValues:
        """All fields at points (P, d) inside the body from one shape-function evaluation."""
        sf = self._shape(points, True)
        u = sf.interpolate(self.coefficients)
        G = sf.gradient(self.coefficients)
        e = strain_tensor(G)
        return PointValues(u, G, e, self._stress(e))

    def displacement(self, points) -> np.ndarray:
        """Displacement u^h (P, d) at points (P, d), boundary points included."""
        return self._shape(points, False).interpolate(self.coefficients)

    def displacement_gradient(self, points) -> np.ndarray:
        """grad u^h (P, d, d), ``G[p, i, k] = d u_i / d X_k``, at interior points."""
        return self._shape(points, True).gradient(self.coefficients)

    def strain(self, points) -> np.ndarray:
        """Small strain tensor (P, d, d) at interior points."""
        return strain_tensor(self.displacement_gradient(points))

    def _stress(self, e: np.ndarray) -> np.ndarray:
        d = e.shape[1]
        C = self.material.elasticity(d)
        return voigt_to_tensor(tensor_to_voigt_strain(e) @ C.T, d)

    def stress(self, points) -> np.ndarray:
        """Cauchy stress tensor (P, d, d) (in-plane components in 2D)."""
        return self._stress(self.strain(points))

    @property
    def nodal_displacement(self) -> np.ndarray:
        """u^h at the particles (N, d)."""
        return self.displacement(self.discretization.cloud.X)
