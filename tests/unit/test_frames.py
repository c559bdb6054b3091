"""The adaptive anisotropic Lagrangian kernel (``Options.kernel = "adaptive"``,
spg.approximation.frames): supports in per-particle frames that follow the deformation
through reference resets.

Facts tested:
* at the first reference the frames are ``diag(a)``, the axis-aligned supports: the same shape
  functions to round-off;
* rotation invariance: a body deformed by a stretch G and a superposed rigid rotation Q, then
  reset, gives the rotated forces of the unrotated body for any later displacement (to
  round-off), while the axis-aligned supports do not (their box turns against the material);
* a reset after an affine deformation leaves the stress unchanged and keeps mass and momentum.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import spg
from spg.approximation.frames import corotated_spacing, initial_frames, rotations
from spg.explicit.body import HULL_NUDGE, Body
from spg.integration.discretization import Discretization


def rotation(t: float, dim: int) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    if dim == 2:
        return np.array([[c, -s], [s, c]])
    c2, s2 = np.cos(0.7 * t), np.sin(0.7 * t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.array([[1, 0, 0], [0, c2, -s2], [0, s2, c2]])


def cloud_of(dim: int):
    if dim == 2:
        return spg.ParticleCloud.grid([0.0, 0.0], [1.0, 1.0], (6, 6), cell="tri")
    return spg.ParticleCloud.grid([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], (4, 4, 4), cell="tet")


def gradient_matrices(p, n):
    return [sp.csr_matrix((p.trial[:, k].copy(), p.indices, p.indptr), shape=(p.n_points, n))
            for k in range(p.trial.shape[1])]


@pytest.mark.parametrize("integration", ["scni", "spg"])
def test_initial_frames_are_the_axis_aligned_supports(integration):
    cloud = cloud_of(3)
    axes = Discretization(cloud, spg.Options(integration=integration))
    framed = Discretization(cloud, spg.Options(integration=integration, kernel="adaptive"),
                            frames=initial_frames(axes.support))
    a, b = axes.points, framed.points
    assert np.array_equal(a.x, b.x)
    for Ga, Gb in zip(gradient_matrices(a, cloud.n), gradient_matrices(b, cloud.n)):
        assert abs(Ga - Gb).max() <= 1e-12 * abs(Ga).max()


def _force_after_reset(kernel, integration, dim, theta, approximation="gmf"):
    """Force (in the unrotated frame) of a body stretched by G, rotated by Q(theta), reset, then
    displaced by a smooth non-affine field that rotates with the body."""
    cloud = cloud_of(dim)
    Q = rotation(theta, dim)
    G = np.eye(dim) + (np.array([[0.1, 0.05, 0.0], [0.0, -0.05, 0.02], [0.0, 0.0, 0.0]])[:dim, :dim])
    mat = spg.LinearElastic(1e3, 0.3, **({"plane": "strain"} if dim == 2 else {}))
    body = Body(cloud, mat, 1.0, spg.Options(kernel=kernel, integration=integration, approximation=approximation))
    d = cloud.X @ (Q @ G - np.eye(dim)).T  # affine: the coefficients are the displacement
    body.internal_force(d)
    body.commit()
    body.reset(d)
    Y = body.cloud.X
    u2 = 1e-3 * np.sin(3.0 * (Y @ Q[:, 0]))[:, None] * Q[:, 1][None, :]
    f, _ = body.internal_force(u2)
    return f @ Q  # rows Q f0 -> f0


@pytest.mark.parametrize("dim, integration, approximation",
                         [(3, "scni", "gmf"), (3, "spg", "gmf"), (3, "scni", "rk"), (2, "scni", "gmf"),
                          (2, "spg", "rk")])
def test_a_reset_under_a_rigid_rotation_gives_the_rotated_forces(dim, integration, approximation):
    # GMF: round-off. RK: the reset moves the boundary particles to u^h evaluated HULL_NUDGE (1e-7)
    # of the way to their nodal-domain centroid (spg.explicit.body), in the unrotated reference,
    # a position error of 1e-7 h |Q G - I| that does not rotate with the body (measured: 3e-9 on
    # this unit cube, forces 6e-9 of the largest): bounded by 10 HULL_NUDGE
    f0 = _force_after_reset("adaptive", integration, dim, 0.0, approximation)
    f1 = _force_after_reset("adaptive", integration, dim, 0.3, approximation)
    tol = 1e-10 if approximation == "gmf" else 10 * HULL_NUDGE
    assert np.abs(f1 - f0).max() <= tol * np.abs(f0).max()


def test_axis_aligned_supports_are_not_rotation_invariant():
    # the same measurement with kernel = "axes": the supports are resized from the nodal
    # spacing along the coordinate axes of the rotated cloud (measured 8 % (scni) and 13 %
    # (spg) of the largest force at 0.3 rad on this tetrahedral set): the test above can fail
    f0 = _force_after_reset("axes", "scni", 3, 0.0)
    f1 = _force_after_reset("axes", "scni", 3, 0.3)
    assert np.abs(f1 - f0).max() > 1e-2 * np.abs(f0).max()


@pytest.mark.parametrize("integration", ["scni", "spg"])
def test_a_reset_after_an_affine_deformation_keeps_stress_mass_and_momentum(integration):
    cloud = cloud_of(3)
    mat = spg.J2Plasticity(200e9, 0.3, 400e6, 1e9)
    body = Body(cloud, mat, 7800.0, spg.Options(kernel="adaptive", integration=integration),
                effects=frozenset({"plasticity"}))
    Fh = rotation(0.2, 3) @ np.array([[1.3, 0.1, 0.0], [0.0, 0.8, 0.05], [0.0, 0.0, 0.95]])
    d = cloud.X @ (Fh - np.eye(3)).T
    mass0 = body.mass.copy()
    _, rec = body.internal_force(d, 1e-6)
    body.commit()
    s0 = body.particle_average(rec["sigma"][: body.n_cons])
    body.reset(d)
    _, rec1 = body.internal_force(np.zeros_like(d), 0.0)
    s1 = body.particle_average(rec1["sigma"][: body.n_cons])
    assert np.abs(s1 - s0).max() <= 1e-9 * np.abs(s0).max()
    assert np.array_equal(body.mass, mass0)  # so sum m v is unchanged for the same velocities
    # the frames turned with the material: A = R diag(D h) with R the rotation of Fh
    R = rotations(Fh[None])[0]
    assert np.allclose(np.einsum("ji,njk->nik", R, body.frames) * (1 - np.eye(3)), 0.0, atol=1e-12)


def test_corotated_spacing_is_the_nodal_spacing_in_the_rotated_frame():
    cloud = cloud_of(2)
    Q = rotation(0.4, 2)
    turned = spg.ParticleCloud.from_arrays(cloud.X @ Q.T, cloud.cells, cloud.cell_type)
    h0 = corotated_spacing(cloud.X, cloud.cells, cloud.cell_type, np.tile(np.eye(2), (cloud.n, 1, 1)))
    np.testing.assert_array_equal(h0, cloud.spacing)  # R = I: the axis-aligned spacing
    h1 = corotated_spacing(turned.X, turned.cells, turned.cell_type, np.tile(Q, (cloud.n, 1, 1)))
    np.testing.assert_allclose(h1, cloud.spacing, rtol=1e-12)  # turned with the body: the same
    with pytest.raises(spg.InputError, match="kernel"):
        spg.Options(kernel="lagrangian")
