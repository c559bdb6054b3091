"""Moving rigid walls (``rigid_wall`` with ``velocity``): a platen.

Oracles: the energy book's identity (the balance error of an elastic run without resets is
round-off, whatever the walls do, if the wall's work is booked as the work of its velocity
corrections); momentum (internal forces sum to zero, so the body's momentum changes by the
walls' impulses only); Galilean invariance (a wall moving at w onto a body at rest is the fixed
wall with the body moving at -w, to round-off, friction included, since friction acts on the
velocity relative to the wall); 1D bar theory for the force of a platen on an elastic bar.
Quick sizes (a few dozen particles, a few hundred steps).
"""
import numpy as np
import pytest

import spg
from spg.explicit.body import Body
from spg.explicit.conditions import RigidWall, read_boundary
from spg.explicit.job import Job

E, NU, RHO = 200e9, 0.3, 8000.0
L, H = 0.5, 0.05


def _body(shape=(20, 2), jitter=0.0):
    cloud = spg.ParticleCloud.grid([0.0, 0.0], [L, H], shape, jitter=jitter, seed=1)
    return Body(cloud, spg.LinearElastic(E, NU, plane="strain"), RHO, spg.Options())


def _run(body, v0, walls, steps, callback=None):
    job = Job(body, v0, end_time=1.0, conditions=walls, output_every=1e30, callback=callback)
    job.start()
    job.end_time = steps * job.dt * (1 - 1e-9)
    return job, job.run(progress=False)


def test_moving_frictionless_wall_presses_an_elastic_body_energy_balance_round_off():
    # A plane-strain bar (0.5 x 0.05 m, jittered) between a fixed frictionless wall x = 0 and a
    # frictionless platen at x = L moving at -2 m/s, for 600 steps (about 2.5 transits of the
    # bar wave: loading, reflections, the platen pressing throughout). No resets, elastic:
    # the book's balance is an identity of the scheme when the walls' work is the work of their
    # velocity corrections, so the balance error (relative to the largest of the initial
    # energy, the external work, the peak kinetic energy and the positive contact work) is
    # round-off at every step: measured 3e-14, bound 1e-12. Physical content of the booked work: once a particle stays on the
    # platen its normal velocity is the platen's, so the platen's work per step is its normal
    # impulse times its speed; the booked work differs from sum_k I_k |w| only at the steps a
    # particle enters or leaves contact (measured 4e-5 of the work here; bound 2 %), and it is
    # positive (the platen feeds energy in), the fixed wall's nearly zero.
    w = 2.0
    body = _body(jitter=0.2)
    fixed = RigidWall([0.0, 0.0], [1.0, 0.0])
    platen = RigidWall([L, 0.0], [-1.0, 0.0], velocity=[-w, 0.0])
    err, imp = [], []
    job, res = _run(body, np.zeros((body.n_particles, 2)), [fixed, platen], 600,
                    callback=lambda j: (err.append(j.monitor.error()), imp.append(platen.impulse)))
    Wc = res.history.contact_work.iloc[-1]
    assert max(err) < 1e-12
    assert Wc > 0
    assert abs(Wc - w * np.sum(imp)) < 0.02 * Wc, (Wc, w * np.sum(imp))
    # the platen has moved: the particles behind its current plane are none (to round-off)
    x = body.cloud.X + job.integ.d  # the wall acts on the coefficients
    assert x[:, 0].max() <= L - w * job.integ.time + 1e-12
    assert platen.total_impulse[0] < 0 and fixed.total_impulse[0] > 0


def test_platen_onto_a_resting_bar_momentum_equals_booked_impulse_and_1d_force():
    # The bar at rest, touching the platen x = 0 that moves at w = +10 m/s into it. (1) The
    # body's momentum is the sum of the platen's impulses (total_impulse; the internal forces of
    # a partition of unity sum to zero): round-off, 1e-12 of M w. (2) 1D bar theory (the
    # platen is the mirror of the bar at -w striking a fixed wall): a constant force rho c H w,
    # c = sqrt(E / ((1 - nu^2) rho)), while the platen pushes (for 2 L / c); the mean of the
    # recorded per-step force over 0.2 .. 0.8 of that time within 5 % (the bound of the fixed-wall
    # rebound test: the kinematic contact makes the force oscillate from step to step). (3) The
    # force history recorded by the wall integrates to its total impulse.
    w = 10.0
    body = _body()
    platen = RigidWall([0.0, 0.0], [1.0, 0.0], velocity=[w, 0.0])
    rows = []
    c = np.sqrt(E / ((1 - NU ** 2) * RHO))
    T = 2 * L / c
    job = Job(body, np.zeros((body.n_particles, 2)), end_time=0.9 * T, conditions=[platen], output_every=1e30,
              callback=lambda j: rows.append((j.integ.time - 0.5 * j.integ.dt_prev, platen.force, j.integ.dt_prev)))
    res = job.run(progress=False)
    M = res.final.mass.sum()
    p = res.final.mass @ job.integ.u
    assert np.abs(p - platen.total_impulse).max() < 1e-12 * M * w
    t, f, dt = np.array(rows).T
    assert abs(np.sum(f * dt) - platen.total_impulse[0]) < 1e-12 * M * w
    plateau = f[(t > 0.2 * T) & (t < 0.8 * T)].mean()
    F1 = RHO * c * H * w
    assert abs(plateau - F1) / F1 < 0.05, (plateau, F1)


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_moving_wall_is_the_fixed_wall_in_the_moving_frame(friction):
    # Galilean invariance: the body at rest struck obliquely by a wall moving at w = (3, -1.5)
    # m/s (its plane x = 3 t) is the body moving at -w onto the fixed wall x = 0, shifted by w t:
    # same coefficient displacements relative to the wall, velocities u - w, and the same
    # impulses, to round-off (1e-9 of |w|, 1e-12 of the displacement scale), with friction
    # acting on the tangential velocity relative to the wall (in the frictionless case the
    # tangential motion is free). 150 steps: the contact (measured: 49 steps) and the rebound
    # (the body leaves at 5.8 m/s, about 2 w_x less the kinetic energy of the layer that the
    # kinematic contact stops).
    wv = np.array([3.0, -1.5])
    b1, b2 = _body(jitter=0.2), _body(jitter=0.2)
    N = b1.n_particles
    fixed = RigidWall([0.0, 0.0], [1.0, 0.0], friction=friction)
    moving = RigidWall([0.0, 0.0], [1.0, 0.0], friction=friction, velocity=wv)
    imp1, imp2 = [], []
    j1, _ = _run(b1, np.tile(-wv, (N, 1)), [fixed], 150, callback=lambda j: imp1.append(fixed.impulse_vector))
    j2, _ = _run(b2, np.zeros((N, 2)), [moving], 150, callback=lambda j: imp2.append(moving.impulse_vector))
    assert j1.integ.step == j2.integ.step
    t = j2.integ.time
    assert np.abs((j2.integ.u - wv) - j1.integ.u).max() < 1e-9 * np.linalg.norm(wv)
    assert np.abs((j2.integ.d - wv * t) - j1.integ.d).max() < 1e-12 * L
    assert np.abs(np.array(imp1) - np.array(imp2)).max() < 1e-9 * b1.mass.sum() * np.linalg.norm(wv)
    assert np.abs(np.array(imp1)[:, 0]).sum() > 0.5 * b1.mass.sum() * wv[0]  # it was struck
    # the tangential momentum: the frictionless body keeps its tangential velocity relative to
    # the wall (zero change), the frictional one is dragged along by the wall
    pt = (b2.mass @ j2.integ.u)[1]
    if friction == 0.0:
        assert abs(pt) < 1e-9 * b2.mass.sum() * np.linalg.norm(wv)
    else:
        assert pt < -1e-3 * b2.mass.sum() * np.linalg.norm(wv)


def test_absent_velocity_is_the_fixed_wall_bit_for_bit():
    # velocity absent and velocity = 0: the same arithmetic (p + 0 t = p, u - 0 = u), equal bits
    b1, b2 = _body(jitter=0.2), _body(jitter=0.2)
    v0 = np.tile([-5.0, 1.0], (b1.n_particles, 1))
    j1, r1 = _run(b1, v0, [RigidWall([0.0, 0.0], [1.0, 0.0], friction=0.2)], 80)
    j2, r2 = _run(b2, v0, [RigidWall([0.0, 0.0], [1.0, 0.0], friction=0.2, velocity=[0.0, 0.0])], 80)
    assert np.array_equal(j1.integ.u, j2.integ.u) and np.array_equal(j1.integ.d, j2.integ.d)
    assert r1.history.contact_work.iloc[-1] == r2.history.contact_work.iloc[-1]


# -- scene key -----------------------------------------------------------------------------------
BASE = {
    "scene": {"name": "platen", "dim": 2, "end_time": 2e-5, "effects": ["contact"]},
    "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.1, 0.02], "spacing": 0.01},
    "material": {"model": "elastic", "density": 1000.0, "E": 1e8, "nu": 0.3},
}


def _scene(wall):
    return dict(BASE, boundary=[dict({"type": "rigid_wall", "point": [0.1, 0.0], "normal": [-1.0, 0.0]}, **wall)])


def test_scene_velocity_key_builds_a_moving_wall_touching_the_body():
    sc = spg.Scene.from_dict(_scene({"velocity": [-1.0, 0.0]}))
    sc.check()  # the wall touches the body at t = 0: accepted
    job = sc.build()
    wall = [c for c in job.conditions if isinstance(c, RigidWall)][0]
    assert np.array_equal(wall.velocity, [-1.0, 0.0])
    assert RigidWall.from_scene(read_boundary(_scene({})["boundary"], 2, {"contact"})[0], None, 2, 0.0).velocity is None


@pytest.mark.parametrize("velocity,words", [
    ([float("nan"), 0.0], ["boundary[0].velocity[0]", "finite"]),
    ([float("inf"), 0.0], ["boundary[0].velocity[0]", "finite"]),
    ([1.0], ["boundary[0].velocity", "2 numbers"]),
    ("fast", ["boundary[0].velocity", "2 numbers"]),
])
def test_scene_velocity_refused(velocity, words):
    with pytest.raises(spg.SPGError) as info:
        spg.Scene.from_dict(_scene({"velocity": velocity})).check()
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_moving_wall_cutting_the_body_at_t0_is_refused():
    with pytest.raises(spg.InputError, match="cuts the body"):
        spg.Scene.from_dict(_scene({"point": [0.05, 0.0], "velocity": [1.0, 0.0]})).check()


def test_direct_api_refuses_non_finite_velocity():
    with pytest.raises(spg.InputError, match="velocity"):
        RigidWall([0.0, 0.0], [1.0, 0.0], velocity=[np.nan, 0.0])
    with pytest.raises(spg.InputError, match="velocity"):
        RigidWall([0.0, 0.0], [1.0, 0.0], velocity=[1.0, 0.0, 0.0])
