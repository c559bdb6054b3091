"""The anchored float32 gradient rows of the explicit force (spg.explicit.rows).

Facts asserted (module docstring of spg.explicit.rows): an affine coefficient field gives
F = I + G and a rigid rotation gives F = R to round-off (the per-point correction A_p^-1 restores
the linear reproduction that float32 entries break by ~1e-7), the internal forces of any field
sum to zero to round-off (the anchor entry is minus the sum of the stored ones), and the force
of a smooth field differs from the float64 rows' force by the float32 rounding of the entries
(bound 1e-6 relative, the stated level; measured 1e-8 .. 3e-8).
"""
from __future__ import annotations

import numpy as np
import pytest

import spg
from spg.explicit.body import Body

RHO = 8000.0


def _pair(dim, cell, integration):
    k = (5,) * dim if dim == 3 else (9, 8)
    cloud = spg.ParticleCloud.grid([0.0] * dim, [1.0] * dim, k, jitter=0.2, seed=1, cell=cell)
    mat = spg.LinearElastic(200e9, 0.3, plane="strain" if dim == 2 else None)
    opts = spg.Options(integration=integration)
    return (cloud, Body(cloud, mat, RHO, opts, row_precision="float32"),
            Body(cloud, mat, RHO, opts, row_precision="float64"))


CASES = [(3, "hex", "scni"), (3, "tet", "scni"), (3, "hex", "spg"), (2, "quad", "scni"), (2, "tri", "spg")]


@pytest.mark.parametrize("dim,cell,integration", CASES)
def test_affine_field_and_rigid_rotation_to_round_off(dim, cell, integration):
    cloud, b32, _ = _pair(dim, cell, integration)
    assert b32.anchored
    rng = np.random.default_rng(0)
    G = 0.01 * rng.standard_normal((dim, dim))
    F = b32.internal_force(cloud.X @ G.T + rng.standard_normal(dim))[1]["F"]
    Fex = np.eye(3)
    Fex[:dim, :dim] += G
    assert np.abs(F - Fex).max() < 1e-13
    R = np.linalg.qr(rng.standard_normal((dim, dim)))[0]
    if np.linalg.det(R) < 0:
        R[:, 0] *= -1.0
    d = cloud.X @ (R - np.eye(dim)).T
    F = b32.internal_force(d)[1]["F"]
    Fex = np.eye(3)
    Fex[:dim, :dim] = R
    assert np.abs(F - Fex).max() < 1e-13
    # zero strain, so the force is round-off of the stress scale (E = 200 GPa, unit box)
    f, rec = b32.internal_force(d)
    assert np.abs(rec["sigma"]).max() < 1e-13 * 200e9 * 10


@pytest.mark.parametrize("dim,cell,integration", CASES)
def test_momentum_and_agreement_with_float64_rows(dim, cell, integration):
    cloud, b32, b64 = _pair(dim, cell, integration)
    d = 1e-3 * np.sin(3.0 * cloud.X) * np.cos(2.0 * cloud.X[:, ::-1])
    f32, r32 = b32.internal_force(d)
    f64, r64 = b64.internal_force(d)
    scale = np.abs(f64).max()
    assert np.abs(f32.sum(axis=0)).max() < 1e-12 * scale
    assert np.abs(f32 - f64).max() < 1e-6 * scale
    strain = np.abs(r64["F"] - np.eye(3)).max()
    assert np.abs(r32["F"] - r64["F"]).max() < 1e-6 * strain
    # the stored rows are half the bytes per entry of the float64 column copies (3D: 16 vs 28)
    assert b32.streamed_entries == b64.streamed_entries


def test_float64_rows_where_anchoring_does_not_apply():
    from spg.explicit.rows import anchored_rows

    cloud = spg.ParticleCloud.grid([0.0, 0.0], [1.0, 1.0], (6, 6), jitter=0.1, seed=2, cell="quad")
    mat = spg.LinearElastic(200e9, 0.3, plane="strain")
    assert not Body(cloud, mat, RHO, spg.Options(integration="scni")).anchored  # the default: float64
    b = Body(cloud, mat, RHO, spg.Options(integration="scni"), row_precision="float32")
    assert b.anchored
    # a periodic cloud keeps the seam's float64 rows (X_q - X_a would cross the period)
    assert anchored_rows(b.points, cloud.X, b.n_cons, periodic=True) is None
    # an approximation without linear reproduction (A_p far from I) keeps them too
    assert anchored_rows(b.points, 2.0 * cloud.X, b.n_cons) is None
    with pytest.raises(spg.InputError, match="row_precision"):
        Body(cloud, mat, RHO, spg.Options(integration="scni"), row_precision="float16")
