"""Method-independent error norms on a fine background quadrature.

The same integrator is used for SPG and for the finite element references, so
their errors are directly comparable.  The approximate solution enters only
through two callables (displacement and strain at arbitrary points); the
integration never uses the method's own (nodal or element) quadrature.

Resolution rule
---------------
The background grid must be much finer than any discretization that is
measured with it.  The default used throughout the suite
(:func:`cantilever_quadrature`) is a uniform grid **4 times finer than the
finest particle / element spacing used (h = 0.375 for the cantilever, i.e.
512 x 128 cells)** with a 4 x 4 Gauss-Legendre rule per cell (exact for
polynomials of degree 7 per direction on each cell), about 1.05 million points.
For quadrilateral meshes aligned with the grid (the FE references use
``h = 1.5 / 2^k``) every background cell lies in one element, and the error of
Q1/Q2 is integrated exactly.  Triangles split the squares along a diagonal
that runs *through* background cells, so the strain jump there limits the
accuracy of the energy norm (measured: +0.03 % for P1 at h = 1.5, +0.12 % for
P1 at h = 0.375, +0.09 % / +1.4 % for P2 at h = 1.5 / 0.375, relative to the
exact element-wise integration of
:meth:`references.fem.FESolution.errors_element_quadrature`).  Smooth
(meshfree) fields do not have this limitation.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .cantilever import tensor_to_voigt

__all__ = [
    "background_quadrature",
    "cantilever_quadrature",
    "strain_to_voigt",
    "integrate",
    "relative_errors",
    "DEFAULT_CHUNK",
]

#: number of points evaluated per call of the user callables
DEFAULT_CHUNK = 65536


def strain_to_voigt(eps: np.ndarray) -> np.ndarray:
    """Convert strain tensors to Voigt vectors with engineering shear.

    Parameters
    ----------
    eps : ndarray, shape (Q, d, d)
        Symmetric strain tensors [-], ``d`` in {2, 3}.

    Returns
    -------
    ndarray, shape (Q, 3) or (Q, 6)
        ``[exx, eyy, 2 exy]`` resp. ``[exx, eyy, ezz, 2 eyz, 2 exz, 2 exy]``.
    """
    return tensor_to_voigt(eps, engineering=True)


def background_quadrature(lower: Sequence[float], upper: Sequence[float],
                          cells_per_axis: int | Sequence[int],
                          order: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss-Legendre rule on a uniform background grid of a box.

    Parameters
    ----------
    lower, upper : array_like, shape (d,)
        Box corners [length], ``d`` in {1, 2, 3}.
    cells_per_axis : int or sequence of int, length d
        Number of uniform background cells along each axis.
    order : int
        Number of Gauss-Legendre points per axis and cell (the rule is exact
        for polynomials of degree ``2 order - 1`` in each variable).

    Returns
    -------
    points : ndarray, shape (Q, d)
        Quadrature points [length], ``Q = prod(cells) * order^d``.
    weights : ndarray, shape (Q,)
        Weights [length^d]; they sum to the box volume.
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    d = lower.size
    if upper.shape != lower.shape or np.any(upper <= lower):
        raise ValueError("need lower < upper with equal shapes")
    cells = np.broadcast_to(np.asarray(cells_per_axis, dtype=int), (d,))
    if np.any(cells < 1) or order < 1:
        raise ValueError("cells_per_axis and order must be >= 1")
    xi, wi = np.polynomial.legendre.leggauss(order)  # on [-1, 1]
    axes_x, axes_w = [], []
    for k in range(d):
        edges = np.linspace(lower[k], upper[k], cells[k] + 1)
        hk = np.diff(edges)
        # points of cell c: edges[c] + (xi + 1)/2 * h
        xk = (edges[:-1, None] + 0.5 * (xi[None, :] + 1.0) * hk[:, None]).ravel()
        wk = (0.5 * hk[:, None] * wi[None, :]).ravel()
        axes_x.append(xk)
        axes_w.append(wk)
    grids = np.meshgrid(*axes_x, indexing="ij")
    wgrids = np.meshgrid(*axes_w, indexing="ij")
    points = np.stack([g.ravel() for g in grids], axis=1)
    weights = np.prod(np.stack([g.ravel() for g in wgrids], axis=1), axis=1)
    return points, weights


def cantilever_quadrature(exact, h_min: float = 0.375, refine: int = 4,
                          order: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Default background rule for a beam / slab reference problem.

    The cell size is ``h_min / refine`` in every direction (rounded so the cells
    tile the box exactly), i.e. by default 4 times finer than the finest
    spacing h = 0.375 used in the suite, with ``order`` Gauss points per axis.

    Parameters
    ----------
    exact : object with ``lower`` and ``upper`` attributes, shape (d,)
        E.g. :class:`~references.cantilever.TimoshenkoBeam` or
        :class:`~references.cantilever.TimoshenkoSlab`.
    h_min : float
        Finest discretization spacing that will be measured [length].
    refine : int
        Background cells per ``h_min``.
    order : int
        Gauss points per axis and cell.

    Returns
    -------
    points : ndarray, shape (Q, d)
    weights : ndarray, shape (Q,)
    """
    lower = np.asarray(exact.lower, dtype=float)
    upper = np.asarray(exact.upper, dtype=float)
    cells = np.maximum(1, np.ceil((upper - lower) * refine / h_min - 1e-9)).astype(int)
    return background_quadrature(lower, upper, cells, order)


def _chunks(n: int, chunk: int):
    for start in range(0, n, chunk):
        yield slice(start, min(n, start + chunk))


def integrate(fun: Callable[[np.ndarray], np.ndarray], points: np.ndarray,
              weights: np.ndarray, chunk: int = DEFAULT_CHUNK) -> np.ndarray:
    """Integrate a point function with a given rule, in chunks.

    Parameters
    ----------
    fun : callable
        ``fun(points (q, d)) -> (q, ...)``.
    points : ndarray, shape (Q, d)
    weights : ndarray, shape (Q,)
    chunk : int
        Maximal number of points per call of ``fun``.

    Returns
    -------
    ndarray, shape (...)
        ``sum_q w_q fun(x_q)``.
    """
    total = None
    for s in _chunks(points.shape[0], chunk):
        v = np.tensordot(weights[s], np.asarray(fun(points[s]), dtype=float), axes=(0, 0))
        total = v if total is None else total + v
    return total


def relative_errors(displacement: Callable[[np.ndarray], np.ndarray],
                    strain: Callable[[np.ndarray], np.ndarray],
                    exact, C: np.ndarray, points: np.ndarray,
                    weights: np.ndarray, chunk: int = DEFAULT_CHUNK) -> dict:
    """Relative L2 displacement error and relative energy-norm error.

    Parameters
    ----------
    displacement : callable
        ``displacement(points (q, d)) -> (q, d)`` of the approximate solution
        [length].
    strain : callable
        ``strain(points (q, d)) -> (q, d, d)`` of the approximate solution,
        symmetric tensors with tensorial shear [-].
    exact : object
        Provides ``exact.displacement(points) -> (q, d)`` and
        ``exact.strain(points) -> (q, d, d)``.
    C : ndarray, shape (3, 3) or (6, 6)
        Voigt elasticity matrix with engineering shear [force/length^2].
    points : ndarray, shape (Q, d)
        Background quadrature points [length] (see :func:`background_quadrature`;
        it must be much finer than the discretization).
    weights : ndarray, shape (Q,)
        Quadrature weights [length^d].
    chunk : int
        Maximal number of points per call of the callables (bounds memory).

    Returns
    -------
    dict
        ``l2``: ``||u_h - u|| / ||u||``;
        ``energy``: ``sqrt(int (e_h - e):C:(e_h - e)) / sqrt(int e:C:e)``;
        ``l2_abs``, ``energy_abs``: the absolute error norms;
        ``u_norm``, ``energy_norm``: ``||u||`` and ``sqrt(int e:C:e)`` of the
        exact solution.
    """
    points = np.asarray(points, dtype=float)
    weights = np.asarray(weights, dtype=float)
    C = np.asarray(C, dtype=float)
    if points.shape[0] != weights.shape[0]:
        raise ValueError("points and weights differ in length")
    sums = np.zeros(4)  # |u_h-u|^2, |u|^2, (e_h-e):C:(e_h-e), e:C:e
    for s in _chunks(points.shape[0], chunk):
        x, w = points[s], weights[s]
        u = np.asarray(exact.displacement(x), dtype=float)
        uh = np.asarray(displacement(x), dtype=float)
        e = strain_to_voigt(exact.strain(x))
        eh = strain_to_voigt(strain(x))
        if uh.shape != u.shape or eh.shape != e.shape:
            raise ValueError(f"shape mismatch: u_h {uh.shape} vs {u.shape}, "
                             f"e_h {eh.shape} vs {e.shape}")
        de = eh - e
        sums[0] += w @ np.sum((uh - u) ** 2, axis=1)
        sums[1] += w @ np.sum(u ** 2, axis=1)
        sums[2] += w @ np.einsum("qi,ij,qj->q", de, C, de)
        sums[3] += w @ np.einsum("qi,ij,qj->q", e, C, e)
    l2_abs, u_norm, en_abs, en_norm = np.sqrt(np.maximum(sums, 0.0))
    return {
        "l2": l2_abs / u_norm,
        "energy": en_abs / en_norm,
        "l2_abs": l2_abs,
        "energy_abs": en_abs,
        "u_norm": u_norm,
        "energy_norm": en_norm,
    }
