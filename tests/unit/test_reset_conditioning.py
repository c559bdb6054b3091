"""The conditioning trigger of reference resets (ResetTrigger.conditioning)."""
import numpy as np
import pytest

import spg
from spg.core.errors import InputError
from spg.explicit.body import Body
from spg.explicit.conditions import Prescribed
from spg.explicit.integrator import ResetTrigger, conditioning_loss, moment_ratios
from spg.explicit.job import Job


def _body(n=6, jitter=0.2):
    cloud = spg.ParticleCloud.grid([0.0, 0.0], [1.0, 1.0], (n, n), jitter=jitter, seed=1)
    return Body(cloud, spg.J2Plasticity(200e9, 0.3, 400e6, 1e9), 7800.0, effects=frozenset({"plasticity"}))


def _coefficients_of(body, motion):
    """Coefficients d whose particle positions are ``motion(X)`` (solve Psi d = u at the particles)."""
    import scipy.sparse.linalg as sla

    X = body.cloud.X
    u = motion(X) - X
    A = body.particle_values.tocsc()
    return np.column_stack([sla.spsolve(A, u[:, k]) for k in range(X.shape[1])])


def test_a_rigid_rotation_keeps_every_ratio():
    b = _body()
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s], [s, c]])
    d = _coefficients_of(b, lambda X: X @ R.T + [0.3, -0.1])
    q, _ = conditioning_loss(b, d)
    assert q == pytest.approx(1.0, abs=1e-9)


def test_a_stretch_lowers_the_ratio_by_about_its_square():
    """Under x = diag(s, 1) X the spatial block of the moment matrix scales by s^2 along x:
    the eigenvalue ratio falls by a factor between 1 / s^2 and 1 (the constant row mixes in)."""
    b = _body(jitter=0.0)
    s = 0.5
    d = _coefficients_of(b, lambda X: X * [s, 1.0])
    q, _ = conditioning_loss(b, d)
    assert s ** 2 * (1 - 1e-9) <= q < 1.0
    assert q < 0.6


def test_moment_ratio_of_collinear_neighbours_is_zero():
    P = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    indptr = np.array([0, 4, 4, 4, 4])
    indices = np.array([0, 1, 2, 3])
    r = moment_ratios(P, P, indptr, indices)
    assert r[0] == pytest.approx(0.0, abs=1e-12) and np.all(r[1:] == 0.0)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.5, True, "0.1", 2])
def test_bad_conditioning_is_refused_naming_the_key(bad):
    with pytest.raises(InputError, match="reset.conditioning"):
        ResetTrigger.from_dict({"conditioning": bad})


def _shear_job(trigger):
    b = _body(n=8, jitter=0.0)
    X = b.cloud.X
    bottom = np.flatnonzero(X[:, 1] < 1e-9)
    top = np.flatnonzero(X[:, 1] > 1 - 1e-9)
    v0 = np.zeros_like(X)
    v0[:, 0] = 50.0 * X[:, 1]
    conds = [Prescribed(bottom, [0, 1], [0.0, 0.0]), Prescribed(top, [0, 1], [50.0, 0.0])]
    return Job(b, v0, end_time=0.6 / 50.0, conditions=conds, reset=trigger, threads=1)


def test_shear_resets_on_conditioning_where_the_stretch_trigger_is_off():
    """With the stretch and J triggers out of reach, a clamped block sheared to gamma = 0.6 is
    reset by the conditioning trigger alone, and the reset is what it names."""
    off = dict(stretch=1e6, J_min=1e-6, J_max=1e6)
    job = _shear_job(ResetTrigger(**off, conditioning=0.5))
    job.run(progress=False, max_steps=4000)
    assert job.resets >= 1
    none = _shear_job(ResetTrigger(**off))
    none.run(progress=False, max_steps=4000)
    assert none.resets == 0


def test_without_conditioning_the_trigger_is_the_stretch_one_bit_for_bit():
    a = _shear_job(ResetTrigger())
    a.run(progress=False, max_steps=300)
    b = _shear_job(ResetTrigger(conditioning=None))
    b.run(progress=False, max_steps=300)
    assert np.array_equal(a.integ.d, b.integ.d) and a.resets == b.resets
