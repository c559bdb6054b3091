"""Rayleigh quotients of spurious grid patterns on fully integrated Q1/H8 elements.

docs/method.md section 10 (zero-energy modes): the energy an SPG discretization assigns to the
checkerboard and saw-tooth displacement patterns is compared with the energy of a
fully integrated bilinear (Q1, 2x2 Gauss) / trilinear (H8, 2x2x2 Gauss) finite
element model on the same grid.  Full integration has no zero-energy mode besides
the rigid motions, so these Rayleigh quotients are positive numbers of order
``E / (rho h^2)``; an under-integrated (nodally integrated) meshfree model that
assigns them (nearly) zero energy has hourglass / zero-energy modes.

Grid and patterns
-----------------
The grid is the box ``[lower, upper]`` with ``shape = (nx, ny[, nz])`` cells,
i.e. ``(nx+1)(ny+1)[(nz+1)]`` nodes with spacing ``h = (upper - lower) / shape``.
Patterns are defined as functions of the coordinates, with the integer grid
indices ``i, j, k = round((X - lower) / h)``, so they can be evaluated on any
point set lying on the grid (scikit-fem's ``mesh.p`` ordering, an SPG particle
cloud, ...):

* :func:`checkerboard` -- ``(-1)^(i + j [+ k])`` in one displacement component;
* :func:`sawtooth` -- ``(-1)^i`` (index along one axis) in one component;
* :func:`translation` -- a rigid translation (Rayleigh quotient ~0).

All functions work in 2D and 3D (the dimension is ``X.shape[1]``).

Units: ``E`` stress, ``rho`` mass/volume, lengths consistent; Rayleigh quotients
are ``omega^2`` values (1/s^2 in SI).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import scipy.sparse.linalg as spla
import skfem

from .fem import elasticity_stiffness, mass_matrix

__all__ = [
    "grid_spacing",
    "grid_indices",
    "checkerboard",
    "sawtooth",
    "translation",
    "checkerboard3d",
    "sawtooth3d",
    "q1_matrices",
    "pattern_vector",
    "rayleigh_quotient",
    "q1_rayleigh_quotient",
    "Q1Extremes",
    "q1_extreme_eigenvalues",
]


# ----------------------------------------------------------------------------- grid
def grid_spacing(lower: Sequence[float], upper: Sequence[float], shape: Sequence[int]) -> np.ndarray:
    """Grid spacing per axis.

    Parameters
    ----------
    lower, upper : (d,) float
        Box corners (length).
    shape : (d,) int
        Cells per axis.

    Returns
    -------
    (d,) float64
        ``h = (upper - lower) / shape`` (length).
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    shape = np.asarray(shape, dtype=int)
    if lower.shape != upper.shape or lower.shape != shape.shape or lower.size not in (2, 3):
        raise ValueError("lower, upper and shape must all have length 2 or 3")
    if np.any(shape < 1) or np.any(upper <= lower):
        raise ValueError("need shape >= 1 and upper > lower on every axis")
    return (upper - lower) / shape


def grid_indices(X: np.ndarray, h, lower=None, atol: float = 1e-6) -> np.ndarray:
    """Integer grid indices of points lying on a uniform grid.

    Parameters
    ----------
    X : (N, d) float
        Point coordinates (length).
    h : float or (d,) float
        Grid spacing (length), scalar or per axis.
    lower : (d,) float, optional
        Grid origin; defaults to ``X.min(axis=0)``.
    atol : float
        Maximum allowed distance from a grid node, in units of ``h``.

    Returns
    -------
    (N, d) int64
        ``round((X - lower) / h)``.

    Raises
    ------
    ValueError
        If a point is farther than ``atol * h`` from a grid node.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    d = X.shape[1]
    h = np.broadcast_to(np.asarray(h, dtype=float), (d,))
    lower = X.min(axis=0) if lower is None else np.asarray(lower, dtype=float)
    s = (X - lower) / h
    idx = np.rint(s)
    if np.max(np.abs(s - idx), initial=0.0) > atol:
        raise ValueError("points do not lie on the grid defined by lower and h")
    return idx.astype(np.int64)


def _one_component(sign: np.ndarray, d: int, component: int) -> np.ndarray:
    if not 0 <= component < d:
        raise ValueError(f"component must be in [0, {d}), got {component}")
    u = np.zeros((sign.size, d))
    u[:, component] = sign
    return u


def checkerboard(X: np.ndarray, h, component: int = 0, lower=None) -> np.ndarray:
    """Checkerboard pattern ``(-1)^(i + j [+ k])`` in one displacement component.

    Parameters
    ----------
    X : (N, d) float
        Grid point coordinates (length), d = 2 or 3.
    h : float or (d,) float
        Grid spacing (length).
    component : int
        Displacement component carrying the pattern (0 = x, 1 = y, 2 = z).
    lower : (d,) float, optional
        Grid origin; defaults to ``X.min(axis=0)``.

    Returns
    -------
    (N, d) float64
        Unit-amplitude displacement pattern (length units of amplitude 1).
    """
    idx = grid_indices(X, h, lower)
    sign = 1.0 - 2.0 * (idx.sum(axis=1) % 2)
    return _one_component(sign, idx.shape[1], component)


def sawtooth(X: np.ndarray, h, axis: int = 0, component: int = 0, lower=None) -> np.ndarray:
    """Saw-tooth pattern ``(-1)^i`` along one grid axis in one component.

    Parameters
    ----------
    X : (N, d) float
        Grid point coordinates (length), d = 2 or 3.
    h : float or (d,) float
        Grid spacing (length).
    axis : int
        Grid axis whose index ``i`` alternates the sign.
    component : int
        Displacement component carrying the pattern.  ``component == axis`` is a
        longitudinal (compression) saw-tooth, otherwise a shear saw-tooth.
    lower : (d,) float, optional
        Grid origin; defaults to ``X.min(axis=0)``.

    Returns
    -------
    (N, d) float64
        Unit-amplitude displacement pattern.
    """
    idx = grid_indices(X, h, lower)
    d = idx.shape[1]
    if not 0 <= axis < d:
        raise ValueError(f"axis must be in [0, {d}), got {axis}")
    sign = 1.0 - 2.0 * (idx[:, axis] % 2)
    return _one_component(sign, d, component)


def translation(X: np.ndarray, component: int = 0) -> np.ndarray:
    """Rigid unit translation in one component.

    Parameters
    ----------
    X : (N, d) float
        Point coordinates.
    component : int
        Translated component.

    Returns
    -------
    (N, d) float64
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    return _one_component(np.ones(X.shape[0]), X.shape[1], component)


def checkerboard3d(X: np.ndarray, h, component: int = 0, lower=None) -> np.ndarray:
    """3D checkerboard ``(-1)^(i+j+k)``; :func:`checkerboard` with a check on d.

    Parameters and returns as in :func:`checkerboard`, with ``X`` of shape (N, 3).
    """
    if np.shape(X)[1] != 3:
        raise ValueError("checkerboard3d needs X of shape (N, 3)")
    return checkerboard(X, h, component, lower)


def sawtooth3d(X: np.ndarray, h, axis: int = 0, component: int = 0, lower=None) -> np.ndarray:
    """3D saw-tooth ``(-1)^i``; :func:`sawtooth` with a check on d.

    Parameters and returns as in :func:`sawtooth`, with ``X`` of shape (N, 3).
    """
    if np.shape(X)[1] != 3:
        raise ValueError("sawtooth3d needs X of shape (N, 3)")
    return sawtooth(X, h, axis, component, lower)


# ------------------------------------------------------------------------ Q1 / H8 FE
def q1_matrices(
    lower: Sequence[float],
    upper: Sequence[float],
    shape: Sequence[int],
    E: float = 1.0,
    nu: float = 0.3,
    plane: str = "stress",
    rho: float = 1.0,
    mass: str = "lumped",
):
    """Fully integrated Q1 (2D) / H8 (3D) stiffness and mass on a uniform grid.

    Gauss order 2 per axis (2x2 resp. 2x2x2 points), which integrates the
    bilinear/trilinear stiffness and the consistent mass exactly.

    Parameters
    ----------
    lower, upper : (d,) float
        Box corners (length), d = 2 or 3.
    shape : (d,) int
        Cells per axis.
    E, nu : float
        Young's modulus (stress), Poisson ratio.
    plane : {"stress", "strain"}
        2D assumption; ignored in 3D.
    rho : float
        Density (mass / volume).
    mass : {"lumped", "consistent"}
        Row-sum lumped (diagonal, ``rho`` times nodal volume) or consistent mass.

    Returns
    -------
    K : (nd, nd) scipy.sparse.csr_matrix
        Stiffness, ``nd = d * (number of nodes)``.
    M : (nd, nd) scipy.sparse.csr_matrix
        Mass.
    basis : skfem.Basis
        Vector basis; node coordinates are ``basis.mesh.p.T`` (N, d) and the dof
        of component ``c`` at node ``I`` is ``basis.nodal_dofs[c, I]``.
    """
    h = grid_spacing(lower, upper, shape)
    d = h.size
    axes = [np.linspace(lower[a], upper[a], int(shape[a]) + 1) for a in range(d)]
    if d == 2:
        mesh, elem = skfem.MeshQuad.init_tensor(*axes), skfem.ElementQuad1()
    else:
        mesh, elem = skfem.MeshHex.init_tensor(*axes), skfem.ElementHex1()
    if mass not in ("lumped", "consistent"):
        raise ValueError(f"mass must be 'lumped' or 'consistent', got {mass!r}")
    basis = skfem.Basis(mesh, skfem.ElementVector(elem), intorder=2)
    K = elasticity_stiffness(basis, E, nu, plane if d == 2 else None)
    M = mass_matrix(basis, rho, lumped=mass == "lumped")
    return K, M, basis


def pattern_vector(basis, pattern) -> np.ndarray:
    """Convert a nodal displacement pattern to a scikit-fem dof vector.

    Parameters
    ----------
    basis : skfem.Basis
        Vector basis of a nodal (Q1/H8) element.
    pattern : (N, d) array_like or callable
        Nodal displacements in ``basis.mesh.p`` node order, or a callable
        ``pattern(X) -> (N, d)`` evaluated at ``X = basis.mesh.p.T``.

    Returns
    -------
    (d N,) float64
        Dof vector.
    """
    X = basis.mesh.p.T
    U = pattern(X) if callable(pattern) else pattern
    U = np.asarray(U, dtype=float)
    if U.shape != X.shape:
        raise ValueError(f"pattern must have shape {X.shape}, got {U.shape}")
    u = np.zeros(basis.N)
    u[basis.nodal_dofs] = U.T
    return u


def rayleigh_quotient(K, M, u: np.ndarray) -> float:
    """Rayleigh quotient ``u^T K u / u^T M u``.

    Parameters
    ----------
    K, M : (nd, nd) sparse or dense
        Stiffness and (positive definite) mass.
    u : (nd,) float
        Displacement vector.

    Returns
    -------
    float
        Units of ``omega^2``.
    """
    u = np.asarray(u, dtype=float)
    return float(u @ (K @ u)) / float(u @ (M @ u))


def q1_rayleigh_quotient(
    lower: Sequence[float],
    upper: Sequence[float],
    shape: Sequence[int],
    pattern: np.ndarray | Callable[[np.ndarray], np.ndarray],
    E: float = 1.0,
    nu: float = 0.3,
    plane: str = "stress",
    rho: float = 1.0,
    mass: str = "lumped",
) -> float:
    """Rayleigh quotient of a nodal pattern on the fully integrated Q1/H8 grid.

    Parameters
    ----------
    lower, upper : (d,) float
        Box corners (length), d = 2 or 3.
    shape : (d,) int
        Cells per axis; the grid has ``prod(shape + 1)`` nodes.
    pattern : (N, d) array_like or callable
        Nodal displacement in scikit-fem node order (``mesh.p`` of
        ``MeshQuad/MeshHex.init_tensor``), or a callable ``pattern(X) -> (N, d)``
        of the node coordinates ``X`` (N, d), e.g.
        ``lambda X: checkerboard(X, h, 0)``.
    E, nu, plane, rho, mass
        As in :func:`q1_matrices`.

    Returns
    -------
    float
        ``u^T K u / u^T M u`` (units ``E / (rho L^2)``).  For checkerboard and
        saw-tooth patterns this is ``O(E / (rho h^2))`` and positive.
    """
    K, M, basis = q1_matrices(lower, upper, shape, E, nu, plane, rho, mass)
    return rayleigh_quotient(K, M, pattern_vector(basis, pattern))


@dataclass
class Q1Extremes:
    """Spectral scale of the free Q1/H8 grid (:func:`q1_extreme_eigenvalues`).

    Attributes
    ----------
    lowest : float
        Smallest generalized eigenvalue (a rigid mode, ~0).
    lowest_nonrigid : float
        Smallest eigenvalue after the ``d (d + 1) / 2`` rigid ones.
    highest : float
        Largest generalized eigenvalue ``omega^2_max``.
    h : (d,) float64
        Grid spacing.
    """

    lowest: float
    lowest_nonrigid: float
    highest: float
    h: np.ndarray


def q1_extreme_eigenvalues(
    lower: Sequence[float],
    upper: Sequence[float],
    shape: Sequence[int],
    E: float = 1.0,
    nu: float = 0.3,
    plane: str = "stress",
    rho: float = 1.0,
    mass: str = "lumped",
) -> Q1Extremes:
    """Lowest and highest generalized eigenvalues of the free Q1/H8 grid.

    Any Rayleigh quotient on the same grid lies in ``[lowest, highest]``.
    Intended for small grids (Lanczos on ``(K, M)``; the lowest ones by
    shift-invert with a small negative shift since ``K`` is singular).

    Parameters
    ----------
    lower, upper, shape, E, nu, plane, rho, mass
        As in :func:`q1_matrices`.

    Returns
    -------
    Q1Extremes
        Eigenvalues in units of ``omega^2``.
    """
    K, M, basis = q1_matrices(lower, upper, shape, E, nu, plane, rho, mass)
    h = grid_spacing(lower, upper, shape)
    d = h.size
    n_rigid = d * (d + 1) // 2
    L = float(np.max(np.asarray(upper, float) - np.asarray(lower, float)))
    v0 = np.random.default_rng(0).standard_normal(K.shape[0])
    low = np.sort(
        spla.eigsh(K, k=n_rigid + 1, M=M, sigma=-1e-3 * E / (rho * L**2), which="LM",
                   v0=v0, tol=0.0, return_eigenvectors=False)
    )
    high = spla.eigsh(K, k=1, M=M, which="LA", v0=v0, tol=1e-10, return_eigenvectors=False)
    return Q1Extremes(float(low[0]), float(low[n_rigid]), float(high.max()), h)
