"""The optimized F-bar J2 hex8 force (references.hex8_fast.Hex8J2FbarForce), the yardstick of
the explicit FE reference, against the force of references.explicit_fe.Forces.

Both compute the same discrete force (Hencky return map of Simo 1992 with linear hardening,
F-bar with the mean-dilatation pressure) in different arithmetic: the yardstick stores
``Cp^-1`` and forms ``be_tr = F_bar Cp^-1 F_bar^T`` with a symmetric Jacobi sweep; explicit_fe
stores ``F_n``, ``be_n`` and forms ``f be_n f^T`` with the full-matrix sweep. They agree to the
round-off of ``be`` relative to the elastic strain (~1e-16 / 3e-3 ~ 3e-14 of the stress; at
most 2e-15 of the largest nodal force and 1e-15 in the plastic strain measured here, over
four plastic steps to ep ~ 1.2). Asserted: 1e-12 of the largest nodal force, 1e-12 absolute
in the plastic strain. No force at the reference configuration or under a rigid rotation
(1e-9 of the force scale of a plastic state); thread-count independent results (race-free).
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

from references.explicit_fe import CASE_A, Forces, quarter_model
from references.hex8_fast import Hex8J2FbarForce

pytestmark = [pytest.mark.verification, pytest.mark.long]


@pytest.fixture(scope="module")
def model():
    return quarter_model(2, 2, 4, material=CASE_A["material"])


def deformed(model, k):
    X = model.X
    return X * (1 + 0.01 * (k + 1) * np.array([1.0, -1.3, 0.5])) + 1e-4 * np.sin(X * (k + 3) / 1e-3)


def test_same_forces_and_history_as_explicit_fe(model):
    fo = Forces(model)
    y = Hex8J2FbarForce.from_model(model)
    for k in range(4):
        x = deformed(model, k)
        f, _ = fo.step(x)
        g = y(x)
        y.commit()
        assert np.abs(g - f).max() <= 1e-12 * np.abs(f).max()
        assert np.abs(y.epo - fo.epo).max() <= 1e-12
    assert fo.epo.min() > 0.1          # every Gauss point far into the plastic range


def test_no_force_in_rigid_motion(model):
    y = Hex8J2FbarForce.from_model(model)
    scale = np.abs(y(deformed(model, 0))).max()
    k = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R = np.eye(3) + np.sin(0.8) * Kx + (1.0 - np.cos(0.8)) * Kx @ Kx
    for x in (model.X, model.X @ R.T + 1e-3):
        assert np.abs(y(x)).max() <= 1e-9 * scale


def test_thread_count_independent(model):
    old = numba.get_num_threads()
    out = []
    try:
        for nt in (1, numba.config.NUMBA_NUM_THREADS):
            numba.set_num_threads(nt)
            y = Hex8J2FbarForce.from_model(model)
            for k in range(3):
                g = y(deformed(model, k))
                y.commit()
            out.append((g.copy(), y.epo.copy(), y.Cpo.copy()))
    finally:
        numba.set_num_threads(old)
    for a, b in zip(*out):
        assert np.array_equal(a, b)
