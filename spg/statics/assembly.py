"""Assembly over the integration seam: stiffness, internal force, loads, mass.

Plain functions of an :class:`spg.integration.discretization.IntegrationPoints` table (and its group
stencils); nothing here knows which scheme produced the points.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .kernels import assembly as _nb_assembly
from .boundary import body_force_values, traction_points
from ..core.errors import InputError
from ..integration.mass import lumped_mass  # noqa: F401 (part of the assembly API)
from ..integration.points import IntegrationPoints

# Upper bound on COO triplets held at once (about 16 bytes each); larger models assemble in chunks.
TRIPLET_CHUNK = 40_000_000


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


#: Upper bound on block entries held at once by the in-place CSR fill (8 bytes each).
BLOCK_CHUNK = 40_000_000


def stiffness(points: IntegrationPoints, stencils, C: np.ndarray, C_stab: np.ndarray, beta: float,
              timings: dict | None = None, method: str = "csr") -> sp.csr_matrix:
    """Global stiffness (d N, d N) CSR, DOF index ``d*J + k``.

    ``sum_c w_c Btest_c^T C Btrial_c`` over consistency points plus
    ``beta sum_s w_s (B_s - B_a)^T C_stab (B_s - B_a)`` over stabilization points ``s`` with
    anchors ``a``. ``C``, ``C_stab``: Voigt elasticity (3x3 in 2D, 6x6 in 3D).

    ``method="csr"`` (default) builds the sparsity pattern from the group stencils first and adds
    the blocks into it in place (chunks of at most :data:`BLOCK_CHUNK` block entries);
    ``method="coo"`` writes COO triplets and lets scipy sum them (the previous path, kept for
    comparison). Both give the same matrix up to round-off in the summation order.
    """
    p = points
    st_ptr, st_idx = stencils
    N, d = p.n_particles, p.dim
    C = np.ascontiguousarray(C, dtype=float)
    Cs = np.ascontiguousarray(C_stab, dtype=float)
    t0 = time.perf_counter()
    per = (d * np.diff(st_ptr)) ** 2
    args = ((p.indptr, p.indices, p.trial, p.test), (p.n_consistency, p.cons_ptr, p.stab_ptr, p.anchor, p.weight),
            (p.petrov, float(beta), C, Cs), (st_ptr, st_idx))
    if method == "coo":
        K = None
        for a, b in _chunks(per, TRIPLET_CHUNK):
            r, c, v = _nb_assembly.stiffness_triplets(*args, a, b)
            part = sp.coo_matrix((v, (r, c)), shape=(d * N, d * N)).tocsr()
            K = part if K is None else K + part
        K.sum_duplicates()
    elif method == "csr":
        from numba import get_num_threads

        gp_ptr, gp_idx = _nb_assembly.group_incidence(st_ptr, st_idx, N)
        pp_ptr, pp_idx = _nb_assembly.particle_pattern(st_ptr, st_idx, gp_ptr, gp_idx, max(1, 4 * get_num_threads()))
        K_indptr, K_indices = _nb_assembly.dof_pattern(pp_ptr, pp_idx, d)
        K_data = np.zeros(K_indices.shape[0])
        for a, b in _chunks(per, BLOCK_CHUNK):
            _nb_assembly.fill_csr(*args, a, b, (gp_ptr, gp_idx), (pp_ptr, pp_idx), (K_indptr, K_data))
        K = sp.csr_matrix((K_data, K_indices, K_indptr), shape=(d * N, d * N))
        K.has_sorted_indices = True
    else:
        raise InputError(f"stiffness method must be 'csr' or 'coo', got {method!r}")
    if timings is not None:
        timings["assembly"] = time.perf_counter() - t0
    return K


def body_force_vector(points: IntegrationPoints, body_force) -> np.ndarray:
    """Load (d N,) of a body force ``b(x) -> (P_c, d)`` or a constant vector (force per unit
    volume) integrated at the consistency points: ``f_J = sum_c w_c Psi_J(x_c) b(x_c)``."""
    nc, d = points.n_consistency, points.dim
    x = points.x[:nc]
    b = body_force_values(body_force, x)
    return (points.value_matrix().T @ (b * points.weight[:nc, None])).reshape(-1)


def traction_vector(disc, traction) -> np.ndarray:
    """Load (d N,) of a list of :class:`spg.Traction` by facet Gauss quadrature."""
    cloud = disc.cloud
    N, d = cloud.n, cloud.dim
    x, n, tw = traction_points(cloud, traction, disc.boundary_rule if cloud.facets.count else None)
    if x.shape[0] == 0:
        return np.zeros(d * N)
    Phi = disc.evaluate(x, gradients=False, normals=n).matrix()
    return (Phi.T @ tw).reshape(-1)
