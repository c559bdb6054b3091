"""Memory bandwidth of this machine, measured in the run that uses it, and the bandwidth floor
of a kernel: the bytes it must read and write once, divided by that bandwidth.

:func:`stream_bandwidth` times a streaming copy ``b[:] = a`` of two float64 arrays far larger
than the last-level cache (STREAM "copy": McCalpin 1995, IEEE TCCA Newsletter), best of
``reps``, on the given number of numba threads; the bandwidth counts the bytes read and written
(``2 * a.nbytes`` per copy; write-allocate traffic not counted, as in STREAM). A kernel cannot
run faster than ``bytes / bandwidth``: that is its floor, and ``time / floor`` says how far a
kernel is from being bound by memory (1: at the floor).
"""
from __future__ import annotations

import time

import numpy as np
from numba import njit, prange

#: size of each array of the copy (bytes): 8 times a 32 MB last-level cache
COPY_BYTES = 256 * 2**20


@njit(cache=True, parallel=True)
def _copy(a, b):
    for i in prange(a.shape[0]):
        b[i] = a[i]


def stream_bandwidth(threads: int = 1, nbytes: int = COPY_BYTES, reps: int = 5) -> float:
    """Streaming-copy bandwidth (bytes read + written per second) on ``threads`` numba threads."""
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    try:
        a = np.ones(nbytes // 8)
        b = np.empty_like(a)
        _copy(a, b)  # compile, first touch
        best = np.inf
        for _ in range(reps):
            t0 = time.perf_counter()
            _copy(a, b)
            best = min(best, time.perf_counter() - t0)
    finally:
        numba.set_num_threads(old)
    return 2.0 * a.nbytes / best


def spg_force_bytes(body) -> int:
    """Bytes one internal-force evaluation of an :class:`spg.explicit.body.Body` must read and write
    at least once: the gradient entries the kinematics and the gather stream (as stored: index and
    gradient), the coefficients read and the forces written, per point the deformation gradient
    (written, read), the stress and the per-point load (written, read), and the material and
    stabilization history (read and written)."""
    p = body.points
    dim = body.dim
    rows = body.streamed_bytes
    pts = p.n_points
    per_point = pts * (2 * 72 + 2 * 72 + 2 * dim * dim * 8)
    state = sum(2 * np.asarray(v).nbytes for v in body.state.values()) if body.state else 0
    st = body.stab_state
    stab_state = sum(2 * np.asarray(v).nbytes for v in st.values()) if st else 0
    return int(rows + 2 * p.n_particles * dim * 8 + per_point + state + stab_state)


def hex8_force_bytes(force) -> int:
    """Bytes one call of a :mod:`references.hex8_fast` force must read and write at least once: its
    element arrays (connectivity, reference gradients, weights), the nodal coordinates and forces,
    the element-force buffer (written, read), the node incidence, and the J2 history (read,
    written) where it has one."""
    total = 0
    for name in ("conn", "dNdX", "w0", "node_ptr", "node_inc"):
        a = getattr(force, name, None)
        if a is not None:
            total += np.asarray(a).nbytes
    fe = getattr(force, "fe", None)
    if fe is not None:
        total += 2 * np.asarray(fe).nbytes
    n = int(force.f.shape[0])
    total += 2 * n * 3 * 8
    for name in ("Cpo", "epo"):
        a = getattr(force, name, None)
        if a is not None:
            total += 2 * np.asarray(a).nbytes
    return int(total)


__all__ = ["COPY_BYTES", "hex8_force_bytes", "spg_force_bytes", "stream_bandwidth"]
