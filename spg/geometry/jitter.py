"""Jitter repair: redraw the random offsets of particles whose cells come out inverted or flat.

One loop serves every generator that jitters mesh nodes (:meth:`spg.ParticleCloud.grid` /
``from_axes`` and the O-grid cylinders of scenes, :mod:`spg.geometry.shapes`): a cell whose
quality (signed like the undistorted cell's) falls
below :data:`QUALITY_MIN` of the undistorted cell's has its movable nodes redrawn from the same
generator; after :data:`REDRAW_ROUNDS` rounds their amplitude shrinks by :data:`SHRINK` per round,
and after :data:`RESAMPLE_ROUNDS` rounds the jitter is refused. Deterministic for a seed.
"""
from __future__ import annotations

import numpy as np

from ..core.errors import InputError

#: smallest accepted cell quality, relative to the undistorted cell's
QUALITY_MIN = 1e-3
#: rounds of redraws before the jitter is refused
RESAMPLE_ROUNDS = 200
#: rounds of plain redraws before the amplitude of the redrawn nodes shrinks
REDRAW_ROUNDS = 20
#: amplitude factor per round after REDRAW_ROUNDS
SHRINK = 0.8


def repair(X, cells, cell_type: str, offsets, amplitude, hloc, movable, rng, q0, quality, owners=None, fold=None,
           what: str = "jitter", jitter: float | None = None):
    """Redraw offsets until every cell passes the quality check; returns ``(offsets, X + offsets)``.

    Parameters
    ----------
    X : (n, d) undistorted node coordinates of the cells (length).
    cells : (E, nv) connectivity into ``X``.
    cell_type : "tri", "quad", "tet" or "hex".
    offsets : (m, d) initial offsets of the m particles (modified in place and returned).
    amplitude : (m,) relative amplitude per particle (shrunk in place).
    hloc : (m, d) local spacing per particle and axis (length): offsets are
        ``uniform(-1, 1) * amplitude * hloc``.
    movable : (m,) bool, particles that may move.
    rng : the ``numpy.random.Generator`` that drew the initial offsets.
    q0 : (E,) quality of the undistorted cells (its sign is the cells' orientation).
    owners : (E, nv) particle of every cell node (default ``cells``); ``fold`` (n,) maps nodes to
        particles when they differ (periodic grids), default the identity.
    quality : ``quality(x, cells, cell_type) -> (E,)``, the cell quality
        (:func:`spg.geometry.particles.cell_quality`).
    what, jitter : the key and its value named in the refusal.
    """
    owners = cells if owners is None else owners
    n, d = offsets.shape
    sign = np.sign(q0)
    limit = QUALITY_MIN * np.abs(q0)
    Xj = X + (offsets if fold is None else offsets[fold])
    q = sign * quality(Xj, cells, cell_type)
    bad = np.flatnonzero(q < limit)
    rounds = 0
    while bad.size:
        nodes = np.unique(owners[bad])
        nodes = nodes[movable[nodes]]
        if rounds == RESAMPLE_ROUNDS or nodes.size == 0:
            e = int(bad[0])
            shown = "" if jitter is None else f" = {jitter}"
            raise InputError(f"{what}{shown} keeps producing inverted or flat {cell_type} cells (e.g. cell {e}, "
                             f"quality {q[e] / abs(q0[e]):.3g}); use a smaller jitter")
        if rounds >= REDRAW_ROUNDS:  # redrawing alone does not converge: shrink locally
            amplitude[nodes] *= SHRINK
        offsets[nodes] = rng.uniform(-1.0, 1.0, size=(nodes.size, d)) * (amplitude[nodes, None] * hloc[nodes])
        changed = np.zeros(n, dtype=bool)
        changed[nodes] = True
        affected = np.flatnonzero(changed[owners].any(axis=1))
        Xj = X + (offsets if fold is None else offsets[fold])
        q[affected] = sign[affected] * quality(Xj, cells[affected], cell_type)
        bad = np.flatnonzero(q < limit)
        rounds += 1
    return offsets, Xj


__all__ = ["QUALITY_MIN", "REDRAW_ROUNDS", "RESAMPLE_ROUNDS", "SHRINK", "repair"]
