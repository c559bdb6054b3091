"""The optimized hex8 internal force (references.hex8_fast) against the FE reference it speeds up.

``hex8_fast`` is the elastic, F-bar-free force of :class:`references.explicit_fe.Forces` in one
fused kernel. From the reference state (a first step of ``Forces``) the nodal forces must be the
same to 1e-12 relative at strains of 1e-3 (the two Jacobi sweeps differ in round-off of ``b``
only, so the agreement is about 1e-16 / strain: 1e-13 measured here); after a committed history
(``Forces`` then forms ``b`` incrementally) the same to 1e-9; no force in the reference
configuration or under a rigid rotation; a result independent of the numba thread count
(race-free gather).
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

from references.explicit_fe import Forces, quarter_model
from references.hex8_fast import Hex8Force


# compiles the reference hex8 kernels, which nothing else in the default run needs
pytestmark = [pytest.mark.verification, pytest.mark.long]

@pytest.fixture(scope="module")
def model():
    return quarter_model(2, 2, 6)


def _deformed(model, scale=1e-3, angle=0.0):
    """Smooth deformation (strains ~ scale, elastic: Mises stress far below the yield stress of
    case A) followed by a rigid rotation ``angle`` about (1, 2, 3)."""
    X, R0 = model.X, model.R0
    u = scale * R0 * np.stack([np.sin(X[:, 0] / R0 + X[:, 2] / R0), np.cos(2.0 * X[:, 1] / R0) * X[:, 0] / R0,
                               np.sin(X[:, 2] / R0) * (1.0 + X[:, 1] / R0)], axis=1)
    x = X + u
    k = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R = np.eye(3) + np.sin(angle) * Kx + (1.0 - np.cos(angle)) * Kx @ Kx
    return x @ R.T


@pytest.mark.parametrize("angle", [0.0, 0.7])
def test_same_forces_as_explicit_fe_first_step(model, angle):
    x = _deformed(model, angle=angle)
    ref = Forces(model, fbar=False).step(x)[0].copy()
    f = Hex8Force.from_model(model)(x)
    assert np.max(np.abs(ref)) > 0.0
    assert np.max(np.abs(f - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_same_forces_as_explicit_fe_after_history(model):
    forces = Forces(model, fbar=False)
    forces.step(_deformed(model, scale=5e-4))
    forces.step(_deformed(model, scale=8e-4, angle=0.3))
    x = _deformed(model, scale=1e-3, angle=0.5)
    ref = forces.step(x)[0].copy()
    f = Hex8Force.from_model(model)(x)
    assert np.max(np.abs(f - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_no_force_at_rest_and_under_rotation(model):
    fast = Hex8Force.from_model(model)
    scale = np.max(np.abs(fast(_deformed(model))))
    assert np.max(np.abs(fast(model.X))) <= 1e-12 * scale
    rotated = _deformed(model, scale=0.0, angle=1.1)
    assert np.max(np.abs(fast(rotated))) <= 1e-10 * scale


def test_thread_count_does_not_change_forces(model):
    x = _deformed(model)
    fast = Hex8Force.from_model(model)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = fast(x).copy()
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = fast(x).copy()
    finally:
        numba.set_num_threads(old)
    assert np.array_equal(one, many)
