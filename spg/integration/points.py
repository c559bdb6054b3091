"""The integration seam: :class:`IntegrationPoints`, one table of points per scheme.

Everything that integrates (statics assembly, loads, mass, the explicit force) reads only this
table, so a new scheme (:mod:`spg.integration.discretization`) reaches all of them without edits
elsewhere.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..approximation.shape import ShapeFunctions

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


__all__ = ["CONSISTENCY", "STABILIZATION", "IntegrationPoints", "from_shape_functions"]
