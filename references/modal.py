"""scikit-fem modal reference for a completely free elastic body.

This module provides the finite-element reference spectrum against which the SPG
stiffness/mass pair is judged for spurious (zero-energy or low-energy) modes, see
docs/method.md section 10.

The body is an axis-aligned box ``[lower, upper]`` (a rectangle in 2D, a brick in
3D) without any boundary condition.  The generalized eigenproblem

.. math::  K \\phi = \\omega^2 M \\phi

then has ``d (d + 1) / 2`` rigid-body eigenvalues ``omega^2 = 0`` (3 in 2D, 6 in
3D) followed by the elastic spectrum.  :func:`fe_free_spectrum` returns the first
``count`` non-rigid eigenvalues ``omega^2`` (units ``1/s^2`` when ``E`` is in Pa,
``rho`` in kg/m^3 and lengths in m; in general ``E / (rho L^2)``).

Normalization of the reference spectrum
---------------------------------------
The "FE P2 (fine)" row of the table in docs/method.md section 10 (free unit square, plane stress,
``nu = 0.3``: 5.92 6.71 6.71 7.59 9.81 13.10 15.23) is reproduced with
``E = 1``, ``rho = 1``, ``L = 1``: the numbers are the plain generalized
eigenvalues ``omega^2`` of ``(K, M)`` for unit modulus, density and side length
(no further scaling).  For other data scale by ``E / (rho L^2)``.

Mass matrix
-----------
``mass="consistent"`` (default) is the exactly integrated Galerkin mass matrix.
Row-sum lumping of the P2 triangle/tetrahedron mass is not positive (the vertex
rows sum to zero or to negative values), so ``mass="lumped"`` is only accepted for
the linear elements ``"P1"`` and ``"Q1"`` (row-sum lumping, positive weights);
any other combination raises ``ValueError``.  The reference for SPG is the
consistent P2 spectrum, which converges from above.

Meshes
------
2D triangles use by default a "crossed" structured mesh: every grid cell is cut
into four triangles by its two diagonals through an added centre vertex.  On the
square this mesh has the full symmetry group of the square, so degenerate
eigenvalue pairs (e.g. the 2nd/3rd non-rigid eigenvalues of the unit square) are
reproduced exactly, to solver precision.  ``mesh="right"`` uses scikit-fem's
``MeshTri.init_tensor`` (one diagonal per cell), which splits those pairs at the
discretization-error level.  Quadrilaterals/hexahedra are tensor grids; tetrahedra
come from ``MeshTet.init_tensor``.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.sparse.linalg as spla
import skfem

from .fem import elasticity_stiffness, mass_matrix

__all__ = [
    "FreeSpectrum",
    "free_body_matrices",
    "fe_free_spectrum",
    "fe_spectrum_convergence",
    "cut_between",
    "intruder_count",
]

# element name -> (2D element class, 3D element class); "P*" simplices, "Q*" tensor cells
_ELEMENTS = {
    "P1": (skfem.ElementTriP1, skfem.ElementTetP1),
    "P2": (skfem.ElementTriP2, skfem.ElementTetP2),
    "Q1": (skfem.ElementQuad1, skfem.ElementHex1),
    "Q2": (skfem.ElementQuad2, skfem.ElementHex2),
}
_LUMPABLE = ("P1", "Q1")


@dataclass
class FreeSpectrum:
    """Result of :func:`fe_free_spectrum`.

    Attributes
    ----------
    eigenvalues : (count,) float64
        First ``count`` non-rigid generalized eigenvalues ``omega^2`` of (K, M),
        ascending, units ``E / (rho L^2)`` (1/s^2 in SI).
    rigid : (n_rigid,) float64
        The ``n_rigid = d (d + 1) / 2`` smallest eigenvalues, taken as the rigid
        modes (3 in 2D, 6 in 3D); they should be ~0 (round-off relative to
        ``eigenvalues[0]``).
    n_near_zero : int
        Number of computed eigenvalues with ``|omega^2| < zero_tol * omega^2_1``
        (``omega^2_1`` = first non-rigid eigenvalue); equals ``n_rigid`` for a
        sound free-body discretization.
    zero_tol : float
        Relative threshold used for ``n_near_zero``.
    dim : int
        Spatial dimension, 2 or 3.
    element : str
        ``"P1"``, ``"P2"``, ``"Q1"`` or ``"Q2"``.
    n : tuple of int
        Number of grid cells per axis.
    ndofs : int
        Number of displacement degrees of freedom (``d`` per FE node).
    mass : str
        ``"consistent"`` or ``"lumped"`` (row-sum).
    mesh : str
        Mesh layout (``"crossed"``, ``"right"`` for triangles, ``"tensor"``
        otherwise).
    lower, upper : tuple of float
        Box corners (length units).
    E, nu, rho : float
        Young's modulus, Poisson ratio, density.
    plane : str or None
        ``"stress"`` or ``"strain"`` in 2D, ``None`` in 3D.
    shift : float
        Shift ``sigma`` (< 0) used by the shift-invert Lanczos solver, units of
        ``omega^2``.
    seconds : float
        Wall time for assembly and eigensolution.
    modes : (ndofs, count) float64 or None
        M-orthonormal non-rigid eigenvectors in scikit-fem dof ordering (only if
        requested).
    basis : skfem.Basis or None
        The vector basis, for post-processing the modes (only if modes requested).
    """

    eigenvalues: np.ndarray
    rigid: np.ndarray
    n_near_zero: int
    zero_tol: float
    dim: int
    element: str
    n: tuple
    ndofs: int
    mass: str
    mesh: str
    lower: tuple
    upper: tuple
    E: float
    nu: float
    rho: float
    plane: str | None
    shift: float
    seconds: float
    modes: np.ndarray | None = field(default=None, repr=False)
    basis: Any = field(default=None, repr=False)

    @property
    def n_rigid(self) -> int:
        """Expected number of rigid-body modes, ``d (d + 1) / 2``."""
        return self.dim * (self.dim + 1) // 2

    def as_dict(self) -> dict:
        """Return the scalar/array fields as a plain dict (without modes/basis)."""
        out = {k: v for k, v in asdict(self).items() if k not in ("modes", "basis")}
        return out


def _cells(n, dim: int) -> tuple:
    if np.isscalar(n):
        n = (int(n),) * dim
    n = tuple(int(k) for k in n)
    if len(n) != dim or min(n) < 1:
        raise ValueError(f"n must be a positive int or {dim} positive ints, got {n}")
    return n


def _crossed_tri_mesh(lower, upper, n) -> skfem.MeshTri:
    """Structured triangle mesh with each cell split into 4 by its diagonals.

    Parameters
    ----------
    lower, upper : (2,) float
        Rectangle corners.
    n : (2,) int
        Cells along x and y.

    Returns
    -------
    skfem.MeshTri
        ``(nx+1)(ny+1) + nx ny`` vertices, ``4 nx ny`` triangles.
    """
    nx, ny = n
    x = np.linspace(lower[0], upper[0], nx + 1)
    y = np.linspace(lower[1], upper[1], ny + 1)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    grid = np.vstack([gx.ravel(), gy.ravel()])
    cx, cy = np.meshgrid(0.5 * (x[1:] + x[:-1]), 0.5 * (y[1:] + y[:-1]), indexing="ij")
    centres = np.vstack([cx.ravel(), cy.ravel()])
    p = np.hstack([grid, centres])

    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    v00 = i * (ny + 1) + j
    v10 = (i + 1) * (ny + 1) + j
    v11 = (i + 1) * (ny + 1) + j + 1
    v01 = i * (ny + 1) + j + 1
    c = (nx + 1) * (ny + 1) + i * ny + j
    t = np.hstack([
        np.vstack([v00, v10, c]),
        np.vstack([v10, v11, c]),
        np.vstack([v11, v01, c]),
        np.vstack([v01, v00, c]),
    ])
    return skfem.MeshTri(p, t)


def _mesh(lower, upper, n, element: str, mesh: str):
    dim = len(lower)
    axes = [np.linspace(lower[a], upper[a], n[a] + 1) for a in range(dim)]
    simplex = element.startswith("P")
    if dim == 2 and simplex:
        if mesh == "crossed":
            return _crossed_tri_mesh(lower, upper, n), "crossed"
        if mesh == "right":
            return skfem.MeshTri.init_tensor(*axes), "right"
        raise ValueError(f"mesh must be 'crossed' or 'right' for triangles, got {mesh!r}")
    if dim == 2:
        return skfem.MeshQuad.init_tensor(*axes), "tensor"
    if simplex:
        return skfem.MeshTet.init_tensor(*axes), "tensor"
    return skfem.MeshHex.init_tensor(*axes), "tensor"


def free_body_matrices(
    lower: Sequence[float] = (0.0, 0.0),
    upper: Sequence[float] = (1.0, 1.0),
    E: float = 1.0,
    nu: float = 0.3,
    rho: float = 1.0,
    plane: str = "stress",
    element: str = "P2",
    n=16,
    mass: str = "consistent",
    mesh: str = "crossed",
):
    """Assemble the free-body stiffness and mass matrices on a box.

    Parameters
    ----------
    lower, upper : sequence of float, length 2 or 3
        Box corners (length units); the length sets the dimension.
    E, nu, rho : float
        Young's modulus (stress), Poisson ratio, density (mass / volume).
    plane : {"stress", "strain"}
        2D kinematic assumption; ignored in 3D.
    element : {"P1", "P2", "Q1", "Q2"}
        Lagrange element (triangles/tetrahedra for P, quads/hexes for Q).
    n : int or sequence of int
        Grid cells per axis.
    mass : {"consistent", "lumped"}
        ``"lumped"`` (row-sum) only for P1 and Q1.
    mesh : {"crossed", "right"}
        Triangle layout in 2D (see module docstring); ignored otherwise.

    Returns
    -------
    K : (ndofs, ndofs) scipy.sparse.csr_matrix
        Stiffness (force / length).
    M : (ndofs, ndofs) scipy.sparse.csr_matrix
        Mass (mass units), diagonal if lumped.
    basis : skfem.Basis
        Vector basis (interleaved dofs; ``basis.nodal_dofs`` maps nodes to dofs).
    meta : dict
        ``dim``, ``n``, ``mesh`` (layout name), ``plane`` (None in 3D).
    """
    lower = tuple(float(v) for v in lower)
    upper = tuple(float(v) for v in upper)
    dim = len(lower)
    if dim not in (2, 3) or len(upper) != dim:
        raise ValueError("lower and upper must both have length 2 or 3")
    if any(u <= l for l, u in zip(lower, upper)):
        raise ValueError("upper must exceed lower on every axis")
    if element not in _ELEMENTS:
        raise ValueError(f"element must be one of {sorted(_ELEMENTS)}, got {element!r}")
    if mass not in ("consistent", "lumped"):
        raise ValueError(f"mass must be 'consistent' or 'lumped', got {mass!r}")
    if mass == "lumped" and element not in _LUMPABLE:
        raise ValueError(
            f"row-sum lumping is only allowed for {_LUMPABLE}; the {element} "
            "row sums are not all positive -- use mass='consistent'"
        )
    n = _cells(n, dim)
    plane_used = plane if dim == 2 else None

    m, layout = _mesh(lower, upper, n, element, mesh)
    elem = _ELEMENTS[element][dim - 2]()
    basis = skfem.Basis(m, skfem.ElementVector(elem))
    K = elasticity_stiffness(basis, E, nu, plane_used)
    M = mass_matrix(basis, rho, lumped=mass == "lumped")
    return K, M, basis, {"dim": dim, "n": n, "mesh": layout, "plane": plane_used}


def fe_free_spectrum(
    lower: Sequence[float] = (0.0, 0.0),
    upper: Sequence[float] = (1.0, 1.0),
    E: float = 1.0,
    nu: float = 0.3,
    rho: float = 1.0,
    plane: str = "stress",
    element: str = "P2",
    n=32,
    count: int = 20,
    mass: str = "consistent",
    mesh: str = "crossed",
    zero_tol: float = 1e-8,
    return_modes: bool = False,
) -> FreeSpectrum:
    """First non-rigid eigenvalues of a completely free FE body.

    Solves ``K phi = omega^2 M phi`` with no boundary condition by Lanczos
    (``scipy.sparse.linalg.eigsh``) in shift-invert mode.  Because ``K`` is
    singular (rigid modes), the shift is negative, ``sigma = -1e-3 E/(rho L^2)``
    with ``L`` the largest box side, so ``K - sigma M`` is positive definite.
    ``count + n_rigid`` eigenpairs are computed; the ``n_rigid`` smallest are
    reported as ``rigid``.

    Parameters
    ----------
    lower, upper : sequence of float, length 2 or 3
        Box corners (length units); length 3 gives a 3D brick.
    E : float
        Young's modulus (stress units).
    nu : float
        Poisson ratio.
    rho : float
        Density (mass / volume).
    plane : {"stress", "strain"}
        2D assumption (plane stress uses ``lambda* = 2 lambda mu/(lambda+2 mu)``);
        ignored in 3D.
    element : {"P2", "P1", "Q2", "Q1"}
        Lagrange element; P2 = quadratic triangles (2D) / tetrahedra (3D),
        Q2 = biquadratic quads / triquadratic 27-node hexes.
    n : int or sequence of int
        Grid cells per axis.
    count : int
        Number of non-rigid eigenvalues returned.
    mass : {"consistent", "lumped"}
        Mass matrix; ``"lumped"`` (row-sum) is only allowed for P1/Q1.
    mesh : {"crossed", "right"}
        Triangle layout in 2D (``"crossed"`` is symmetric); ignored otherwise.
    zero_tol : float
        Eigenvalues below ``zero_tol * omega^2_1`` count as near-zero.
    return_modes : bool
        Also return the non-rigid eigenvectors and the basis.

    Returns
    -------
    FreeSpectrum
        Eigenvalues ``omega^2`` (units ``E/(rho L^2)``), rigid eigenvalues and
        metadata.

    Raises
    ------
    ValueError
        On invalid element/mass/mesh combinations or geometry.
    """
    t0 = time.perf_counter()
    K, M, basis, meta = free_body_matrices(lower, upper, E, nu, rho, plane, element, n, mass, mesh)
    dim = meta["dim"]
    n_rigid = dim * (dim + 1) // 2
    ndofs = K.shape[0]
    k = count + n_rigid
    if k >= ndofs:
        raise ValueError(f"count={count} too large for {ndofs} dofs")
    L = max(u - l for l, u in zip(lower, upper))
    sigma = -1e-3 * E / (rho * L**2)
    # v0 fixed for reproducibility
    v0 = np.random.default_rng(0).standard_normal(ndofs)
    w, V = spla.eigsh(K, k=k, M=M, sigma=sigma, which="LM", v0=v0, tol=0.0)
    order = np.argsort(w)
    w, V = w[order], V[:, order]
    first = w[n_rigid]
    n_zero = int(np.sum(np.abs(w) < zero_tol * abs(first)))
    return FreeSpectrum(
        eigenvalues=w[n_rigid:].copy(),
        rigid=w[:n_rigid].copy(),
        n_near_zero=n_zero,
        zero_tol=zero_tol,
        dim=dim,
        element=element,
        n=meta["n"],
        ndofs=ndofs,
        mass=mass,
        mesh=meta["mesh"],
        lower=tuple(float(v) for v in lower),
        upper=tuple(float(v) for v in upper),
        E=float(E),
        nu=float(nu),
        rho=float(rho),
        plane=meta["plane"],
        shift=sigma,
        seconds=time.perf_counter() - t0,
        modes=V[:, n_rigid:].copy() if return_modes else None,
        basis=basis if return_modes else None,
    )


def fe_spectrum_convergence(
    levels: Sequence[int] = (8, 16, 32, 64),
    count: int = 20,
    lower: Sequence[float] = (0.0, 0.0),
    upper: Sequence[float] = (1.0, 1.0),
    E: float = 1.0,
    nu: float = 0.3,
    rho: float = 1.0,
    plane: str = "stress",
    element: str = "P2",
    mass: str = "consistent",
    mesh: str = "crossed",
):
    """Mesh-convergence table of the free-body FE spectrum.

    Runs :func:`fe_free_spectrum` at each refinement in ``levels`` and tabulates
    the first ``count`` non-rigid eigenvalues with the relative change between
    consecutive levels.

    Parameters
    ----------
    levels : sequence of int, ascending
        Grid cells per axis at each refinement.
    count : int
        Number of non-rigid eigenvalues per level.
    lower, upper, E, nu, rho, plane, element, mass, mesh
        As in :func:`fe_free_spectrum`.

    Returns
    -------
    pandas.DataFrame
        Index ``mode`` = 1..count (non-rigid, ascending).  Columns:

        * ``n=<N>``: eigenvalue ``omega^2`` at ``N`` cells per axis
          (units ``E/(rho L^2)``);
        * ``rel_change <N0>-><N1>``: ``|w(N1) - w(N0)| / |w(N1)|``;
        * ``order`` (if >= 3 levels): observed convergence order
          ``log(r_prev / r_last) / log(N1/N0)`` from the last two relative changes;
        * ``converged_digits``: ``floor(-log10(last relative change))``, the
          number of significant digits that no longer change at the finest level
          (a conservative estimate when the convergence is monotone).

        ``df.attrs`` holds the metadata (element, mass, mesh, ndofs and seconds
        per level, E, nu, rho, plane).
    """
    import pandas as pd

    levels = [int(v) for v in levels]
    if sorted(levels) != levels or len(set(levels)) != len(levels):
        raise ValueError("levels must be strictly ascending")
    spectra = [
        fe_free_spectrum(lower, upper, E, nu, rho, plane, element, nlev, count, mass, mesh)
        for nlev in levels
    ]
    data: dict[str, np.ndarray] = {}
    for nlev, s in zip(levels, spectra):
        data[f"n={nlev}"] = s.eigenvalues
    rel = []
    for (n0, s0), (n1, s1) in zip(zip(levels, spectra), zip(levels[1:], spectra[1:])):
        r = np.abs(s1.eigenvalues - s0.eigenvalues) / np.abs(s1.eigenvalues)
        rel.append((n0, n1, r))
        data[f"rel_change {n0}->{n1}"] = r
    if len(rel) >= 2:
        (_, _, r_prev), (n0, n1, r_last) = rel[-2], rel[-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            data["order"] = np.log(r_prev / r_last) / np.log(n1 / n0)
    if rel:
        with np.errstate(divide="ignore"):
            digits = np.floor(-np.log10(np.maximum(rel[-1][2], 1e-16)))
        data["converged_digits"] = digits.astype(int)
    df = pd.DataFrame(data, index=pd.RangeIndex(1, count + 1, name="mode"))
    df.attrs.update(
        element=element,
        mass=mass,
        mesh=spectra[0].mesh,
        plane=spectra[0].plane,
        E=E,
        nu=nu,
        rho=rho,
        lower=tuple(lower),
        upper=tuple(upper),
        levels=levels,
        ndofs=[s.ndofs for s in spectra],
        seconds=[s.seconds for s in spectra],
        max_rigid=[float(np.max(np.abs(s.rigid))) for s in spectra],
    )
    return df


def _values(spectrum) -> np.ndarray:
    vals = getattr(spectrum, "eigenvalues", spectrum)
    return np.sort(np.asarray(vals, dtype=float).ravel())


def cut_between(reference, k: int, rtol: float = 1e-6) -> float:
    """Cut value between the k-th and (k+1)-th reference eigenvalue.

    The cut is the geometric mean ``sqrt(w_k w_{k+1})`` (1-based ``k``), i.e.
    the midpoint on a logarithmic scale, which is the natural scale for
    frequency ratios; exactly ``k`` reference eigenvalues lie below it.

    Parameters
    ----------
    reference : array_like (m,) or FreeSpectrum
        Reference eigenvalues ``omega^2`` (sorted internally); must be positive,
        i.e. non-rigid ones only.
    k : int
        ``1 <= k < m``.
    rtol : float
        The pair ``(w_k, w_{k+1})`` must be separated by more than
        ``rtol * w_{k+1}``; a cut inside a degenerate pair is ill-defined.

    Returns
    -------
    float
        Cut value in the units of ``reference``.

    Raises
    ------
    ValueError
        If ``k`` is out of range, the values are not positive or the pair is
        degenerate.
    """
    w = _values(reference)
    if not 1 <= k < w.size:
        raise ValueError(f"k must satisfy 1 <= k < {w.size}, got {k}")
    a, b = w[k - 1], w[k]
    if a <= 0.0:
        raise ValueError("reference eigenvalues must be positive (drop the rigid modes)")
    if b - a <= rtol * b:
        raise ValueError(
            f"reference eigenvalues {k} and {k + 1} are degenerate ({a:.8g}, {b:.8g}); choose another k"
        )
    return float(np.sqrt(a * b))


def intruder_count(candidate, reference, cut: float) -> int:
    """Number of spurious ("intruding") eigenvalues below a cut.

    Parameters
    ----------
    candidate : array_like (p,) or FreeSpectrum
        Eigenvalues ``omega^2`` of the discretization under test (e.g. SPG with
        lumped mass), non-rigid only -- the same convention as ``reference``.
    reference : array_like (m,) or FreeSpectrum
        Converged reference eigenvalues (same units), non-rigid only.
    cut : float
        Threshold, typically :func:`cut_between` ``(reference, k)``.

    Returns
    -------
    int
        ``#{candidate < cut} - #{reference < cut}``.  ``0`` means no intruders;
        a positive value counts spurious modes below the cut; a negative value
        means the candidate is too stiff (modes pushed above the cut).
    """
    c = _values(candidate)
    r = _values(reference)
    if r.size and cut > r[-1]:
        raise ValueError("cut lies above the largest reference eigenvalue; the count would be incomplete")
    return int(np.sum(c < cut) - np.sum(r < cut))
