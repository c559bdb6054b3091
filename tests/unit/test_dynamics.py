"""Explicit dynamics: conservation, objectivity, wave speed, wall rebound, stable step,
resets, checkpoint/resume, stop conditions.

Quick sizes (a few hundred particles). Where each tolerance comes from is stated at the test.
"""
import numpy as np
import pytest
import scipy.linalg as sl

import spg
from spg.statics import assembly
from spg.explicit.body import Body
from spg.explicit.conditions import RigidWall
from spg.explicit.integrator import SAFETY, ResetTrigger, stable_step
from spg.explicit.job import Job, RunError

E, NU, RHO = 200e9, 0.3, 8000.0


def _cloud(dim, shape, upper=None, jitter=0.2, seed=3):
    upper = [1.0] * dim if upper is None else upper
    return spg.ParticleCloud.grid([0.0] * dim, upper, shape, jitter=jitter, seed=seed,
                                  cell="quad" if dim == 2 else "hex")


def _elastic(dim):
    return spg.LinearElastic(E, NU, plane="strain" if dim == 2 else None)


def _body(cloud, integration="scni", reading="material", **kw):
    return Body(cloud, _elastic(cloud.dim), RHO, spg.Options(integration=integration, **kw),
                stabilization_stress=reading)


def _smooth_velocity(X, amp=2.0):
    """A smooth field with translation, rotation and stretching (momentum and angular momentum)."""
    c = X.mean(0)
    r = X - c
    v = amp * np.sin(np.pi * X) + 0.5 * amp * np.cos(2.0 * X[:, ::-1])
    v[:, 0] += -amp * r[:, 1]
    v[:, 1] += amp * r[:, 0]
    return v


def _run_steps(body, v0, steps, **kw):
    job = Job(body, v0, end_time=1.0, output_every=1e30, **kw)
    job.start()
    job.end_time = steps * job.dt * (1 - 1e-9)
    return job, job.run(progress=False)


VARIANTS = [(2, "scni", "material"), (2, "scni", "elastic"), (2, "spg", "material"), (2, "dni", "material"),
            (3, "scni", "material"), (3, "spg", "elastic")]


@pytest.mark.parametrize("dim,integration,reading", VARIANTS)
def test_momentum_conserved_to_round_off(dim, integration, reading):
    # No external force: sum_J f_J = sum_p T_p sum_J grad Psi_J(x_p) = 0 because the gradients of a
    # partition of unity sum to zero at every point (to round-off, ~1e-14 relative). Tolerance:
    # 1e-11 of sum m |v| after hundreds of steps (round-off growth ~ sqrt(steps) eps).
    cloud = _cloud(dim, (8, 6) if dim == 2 else (4, 3, 3))
    body = _body(cloud, integration, reading)
    v0 = _smooth_velocity(cloud.X, 5.0)
    p0 = body.mass @ v0
    job, res = _run_steps(body, v0, 300 if dim == 2 else 100)
    p1 = body.mass @ res.final.v
    scale = float(np.sum(body.mass[:, None] * np.abs(v0)))
    assert np.abs(p1 - p0).max() / scale < 1e-11
    assert np.allclose(res.final.mass, body.mass)


def _hencky_energy(F, lam, mu):
    C = np.einsum("pki,pkj->pij", F, F)
    w, _ = np.linalg.eigh(C)
    e = 0.5 * np.log(w)
    return 0.5 * lam * e.sum(1) ** 2 + mu * (e * e).sum(1)


def _stabilization_energy(body, F):
    """beta sum_s w_s [lam_s tr(E)^2 / 2 + mu_s E:E], E = sym(R_a^T (F_s - F_a)) (2D; R_a the
    polar rotation of the anchor's F by its closed form): the stored energy of the elastic
    reading, and the small-strain energy of the material reading (they differ by O(strain))."""
    p, nc = body.points, body.n_cons
    a = p.anchor[nc:]
    Fa = F[a, :2, :2]
    th = np.arctan2(Fa[:, 1, 0] - Fa[:, 0, 1], Fa[:, 0, 0] + Fa[:, 1, 1])
    c, s = np.cos(th), np.sin(th)
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    D = np.einsum("smi,smj->sij", R, F[nc:, :2, :2] - Fa)
    Es = 0.5 * (D + D.transpose(0, 2, 1))
    tr = np.trace(Es, axis1=1, axis2=2)
    W = 0.5 * body.stabilization.lam_s * tr ** 2 + body.stabilization.mu_s * np.einsum("sij,sij->s", Es, Es)
    return float(body.options.beta * p.weight[nc:] @ W)


@pytest.mark.long
@pytest.mark.verification
@pytest.mark.parametrize("reading", ["material", "elastic"])
def test_free_elastic_body_energy_1e4_steps(reading):
    # Free body, 1e4 steps at the default safety (with the default stable-step refresh): the
    # physical total energy stays within 0.1 % (issue 7). Measured independently of the work book:
    # kinetic energy 1/2 u^{n-1/2} M u^{n+1/2} from the mid-step velocities of two consecutive
    # steps (the measure the central difference conserves exactly for a quadratic energy; the
    # velocity-Verlet output v^n adds dt^2/8 |a|_M^2, a bounded oscillation of 2 % here, not a
    # drift) plus the stored energy of the state: Hencky sum_c w_c W(F_c) at the consistency
    # points and the stabilization energy. Measured: |error| <= 2e-4 at safety 0.8 (1e5 steps
    # too); at safety 0.9 this body drifts secularly to 2.2e-3 (the three-wave numerical
    # resonance of spg.explicit.integrator.SAFETY), so the test fails if the default goes back there.
    cloud = _cloud(2, (8, 8))
    body = _body(cloud, "scni", reading)
    v0 = _smooth_velocity(cloud.X, 2.0)
    nc = body.n_cons
    m = body.mass[:, None]
    store = {}
    totals = []

    def stored(j):
        F = j.integ.rec["F"]
        return body.points.weight[:nc] @ _hencky_energy(F[:nc], body.lam, body.mu) + _stabilization_energy(body, F)

    def cb(j):
        n = j.integ.step
        u = j.integ.u.copy()
        if n - 1 in store:
            totals.append(0.5 * float(np.sum(m * store.pop(n - 1) * u)) + store.pop(("U", n - 1)))
        if n % 10 == 0:
            store[n] = u
            store[("U", n)] = stored(j)

    job = Job(body, v0, end_time=1.0, output_every=1e30, callback=cb)
    job.start()
    assert job.safety == SAFETY
    # step 0: v^{-1/2} = v0 - dt/2 a^0 (the integrator's start), the same measure
    u_m = v0 - 0.5 * job.dt * job.integ.a
    E0 = 0.5 * float(np.sum(m * u_m * (u_m + job.dt * job.integ.a))) + stored(job)
    job.end_time = 10_000 * job.dt * (1 - 1e-9)
    res = job.run(progress=False)
    assert res.steps >= 10_000 and len(totals) >= 999
    err = np.abs(np.array(totals) - E0) / E0
    assert err.max() < 1e-3, err.max()
    # the stored part is a real share of the total (the check is not of kinetic energy alone)
    assert stored(job) > 0.05 * E0


@pytest.mark.parametrize("dim,integration,reading", VARIANTS)
def test_rigid_rotation_leaves_no_stress(dim, integration, reading):
    # d_J = (R - I) X_J gives F = R exactly (the gradients reproduce linear fields); Hencky stress
    # of a rotation and the co-rotational / objective stabilization vanish. Tolerance: 1e-9 E,
    # far above round-off (~1e-15 E per entry times the support size), far below any strain.
    cloud = _cloud(dim, (6, 5) if dim == 2 else (3, 3, 3))
    body = _body(cloud, integration, reading)
    X = cloud.X
    for angle in (0.3, 1.2, 2.5, np.pi):
        if dim == 2:
            c, s = np.cos(angle), np.sin(angle)
            R = np.array([[c, -s], [s, c]])
        else:
            axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            R = sl.expm(angle * K)
        d = X @ (R - np.eye(dim)).T + np.array([0.3, -0.2, 0.1][:dim])
        f, rec = body.internal_force(d)
        assert np.abs(rec["sigma"]).max() < 1e-9 * E
        assert rec["Pst"].size == 0 or np.abs(rec["Pst"]).max() < 1e-9 * E
        assert np.abs(f).max() < 1e-9 * E * float(np.min(cloud.spacing)) ** (dim - 1)
        assert np.allclose(rec["J"], 1.0, atol=1e-12)


def _first_crossing(t, e):
    """Time of the first + to - zero crossing of e(t) (linear interpolation)."""
    k = np.flatnonzero((e[:-1] > 0) & (e[1:] <= 0))[0]
    return t[k] + (t[k + 1] - t[k]) * e[k] / (e[k] - e[k + 1])


@pytest.mark.parametrize("dim", [2, 3])
def test_axial_wave_speed(dim):
    # First axial mode of a free slender bar, v = v0 cos(pi x / L): the elongation u(L) - u(0)
    # changes sign after half a period, L / c. 3D: c = sqrt(E / rho) (slender, lateral inertia
    # correction (nu pi r_g / L)^2 ~ 1e-4); plane strain: c = sqrt(E / ((1 - nu^2) rho)).
    # The 2 % of the issue bounds the dispersion error of ~20-40 particles per wavelength / 2.
    L = 1.0
    if dim == 3:
        cloud = spg.ParticleCloud.grid([0, 0, 0], [L, 0.1, 0.1], (20, 2, 2), cell="hex")
        c = np.sqrt(E / RHO)
    else:
        cloud = spg.ParticleCloud.grid([0, 0], [L, 0.1], (40, 4))
        c = np.sqrt(E / ((1 - NU ** 2) * RHO))
    body = _body(cloud)
    v0 = np.zeros((cloud.n, dim))
    v0[:, 0] = 1.0 * np.cos(np.pi * cloud.X[:, 0] / L)
    left = np.flatnonzero(np.isclose(cloud.X[:, 0], 0.0))
    right = np.flatnonzero(np.isclose(cloud.X[:, 0], L))
    t, e = [0.0], [0.0]

    def cb(job):
        u = job.body.displacement(job.integ.d)[:, 0]
        t.append(job.integ.time)
        e.append(u[right].mean() - u[left].mean())

    job = Job(body, v0, end_time=1.3 * L / c, callback=cb, output_every=1e30)
    job.run(progress=False)
    t_half = _first_crossing(np.array(t), -np.array(e))  # e starts negative (ends move inwards)
    c_num = L / t_half
    assert abs(c_num - c) / c < 0.02, (c_num, c)


def test_elastic_bar_rebounds_after_2L_over_c():
    # Plane-strain bar (L = 0.5 m, height H = 0.05 m) at v0 = 10 m/s onto a rigid frictionless
    # wall, touching it at t = 0: 1D bar theory gives a constant wall force rho c H v0 for
    # 2 L / c, c = sqrt(E / ((1 - nu^2) rho)), then the bar leaves. The unloading front is
    # smeared by dispersion over a few steps, so the end of contact is where the wall force
    # falls through half the 1D force (the middle of the smeared front). 3 % (issue) bounds
    # the duration; the plateau force is checked against 1D theory within 5 % (the kinematic
    # wall makes it oscillate by about 10 % from step to step; the mean is what 1D theory gives).
    L, H, v0 = 0.5, 0.05, 10.0
    scene = spg.Scene.from_toml("verification/scenes/elastic_bar_wall.toml")
    job = scene.build()
    wall = [c for c in job.conditions if isinstance(c, RigidWall)][0]
    rows = []
    job.callback = lambda j: rows.append((j.integ.time - 0.5 * j.dt, wall.force))
    res = job.run(progress=False)
    t, f = np.array(rows).T  # impulse of a step over its length, at the middle of the step
    c = np.sqrt(E / ((1 - NU ** 2) * RHO))
    T = 2 * L / c
    F1 = RHO * c * H * v0
    k = np.flatnonzero(f > 0.5 * F1)[-1]
    t_end = t[k] + (t[k + 1] - t[k]) * (f[k] - 0.5 * F1) / (f[k] - f[k + 1])
    assert abs(t_end - T) / T < 0.03, (t_end, T)
    plateau = f[(t > 0.2 * T) & (t < 0.8 * T)].mean()
    assert abs(plateau - F1) / F1 < 0.05, (plateau, F1)
    assert np.all(f[t > 1.1 * T] == 0.0)  # it has left the wall
    # the bar leaves with most of its speed (the kinematic contact stops the particles that
    # touch the wall: about one layer's kinetic energy, 1/40 here, is the contact work)
    vx = (res.final.mass @ res.final.v)[0] / res.final.mass.sum()
    assert 8.0 < vx < 10.0
    assert res.history.contact_work.iloc[-1] < 0
    assert res.history.energy_error.max() < 1e-6


def test_stable_step_matches_the_largest_eigenvalue():
    # Power iteration on M^-1 K from the elastic-twin force: the Rayleigh quotient approaches
    # omega_max^2 from below; with tol 1e-4 it is within 2 % of the dense generalized
    # eigenvalue of the assembled linear stiffness (same scheme, deviatoric stabilization).
    cloud = _cloud(2, (8, 8))
    mat = _elastic(2)
    body = Body(cloud, mat, RHO, spg.Options(), stabilization_stress="elastic")
    K = assembly.stiffness(body.points, body.disc.stencils, mat.elasticity(2), mat.deviatoric_elasticity(2), 1.0)
    lam = sl.eigh(K.toarray(), np.diag(np.repeat(body.mass, 2)), eigvals_only=True)[-1]
    s = stable_step(body, np.zeros((cloud.n, 2)))
    assert 0.98 * np.sqrt(lam) < s.omega <= np.sqrt(lam) * (1 + 1e-9)
    assert np.isclose(s.dt, SAFETY * 2 / s.omega)


def test_reset_keeps_mass_momentum_and_stress():
    # Resets every 40 steps of a spinning, stretching body: the lumped mass is kept and the
    # velocity coefficients are unchanged, so mass and momentum stay at round-off (1e-11 of
    # sum m |v|); the stress just after a reset equals the one before it at the same instant
    # up to the change of quadrature of the rebuilt sub-cells (bound 5 % of the peak stress).
    cloud = _cloud(2, (6, 6))
    body = _body(cloud)
    X = cloud.X - 0.5
    v0 = np.column_stack([-300.0 * X[:, 1] + 50 * X[:, 0], 300.0 * X[:, 0]])
    p0 = body.mass @ v0
    m0 = body.mass.copy()
    job = Job(body, v0, end_time=1.0, output_every=1e30, reset=ResetTrigger(interval=40))
    job.start()
    job.end_time = 130 * job.dt
    res = job.run(progress=False)
    assert res.resets == 3
    assert np.array_equal(res.final.mass, m0)
    scale = float(np.sum(m0[:, None] * np.abs(v0)))
    assert np.abs(m0 @ res.final.v - p0).max() / scale < 1e-11
    # the reference moved with the body
    assert not np.allclose(job.body.cloud.X, cloud.X)
    x_before = job.body.positions(job.integ.d)
    before = job.body.particle_average(job.integ.rec["sigma"][: job.body.n_cons])
    job.body.reset(job.integ.d)
    job.integ.after_reset()
    after = job.body.particle_average(job.integ.rec["sigma"][: job.body.n_cons])
    assert np.allclose(job.body.positions(job.integ.d), x_before, rtol=0, atol=1e-12)
    assert np.abs(after - before).max() < 0.05 * np.abs(before).max()


def test_reset_trigger_on_stretch():
    # A bar pulled at one end at 50 m/s (strain rate 100 /s) passes an incremental stretch
    # of 1.05 (trigger set low so the test stays short): at least one reset, by stretch.
    cloud = spg.ParticleCloud.grid([0, 0], [0.5, 0.05], (20, 2))
    body = _body(cloud)
    from spg.explicit.conditions import Prescribed, select

    conds = [Prescribed(select(cloud.X, 0, 0.0, 1e-9), [0], [0.0, 0.0]),
             Prescribed(select(cloud.X, 0, 0.5, 1e-9), [0], [50.0, 0.0])]
    v0 = np.column_stack([100.0 * cloud.X[:, 0], np.zeros(cloud.n)])
    job = Job(body, v0, end_time=8e-4, conditions=conds, output_every=1e30,
              reset=ResetTrigger(stretch=1.05, J_min=0.5, J_max=2.0, check_every=1))
    res = job.run(progress=False)
    assert res.resets >= 1
    x = res.final.x
    assert x[:, 0].max() > 0.5 + 0.9 * 50.0 * 8e-4


def test_resume_is_bit_identical(tmp_path):
    # A run interrupted after a checkpoint and resumed gives the same arrays and history bit
    # for bit as the uninterrupted run (all kernels are deterministic, serial reductions).
    d = spg.Scene.from_toml("verification/scenes/elastic_bar_wall.toml").raw
    d["scene"]["end_time"] = 1.2e-4
    d["output"] = {"every": 2e-5, "checkpoint_every": 20}
    full = spg.Scene.from_dict(d).run(progress=False, out=str(tmp_path / "a"))
    scene = spg.Scene.from_dict(d)
    part = scene.run(progress=False, out=str(tmp_path / "b"), max_steps=30)
    assert part.steps == 30
    resumed = scene.run(progress=False, out=str(tmp_path / "b"), resume=True)
    assert resumed.steps == full.steps
    for k in ("x", "u", "v", "stress", "J"):
        assert np.array_equal(getattr(full.final, k), getattr(resumed.final, k)), k
    assert full.history.equals(resumed.history)
    assert (tmp_path / "b" / "history.csv").exists()
    assert (tmp_path / "b" / "elastic_bar_wall.pvd").exists()


def test_checkpoint_of_an_earlier_layout_is_refused(tmp_path):
    # A checkpoint pickled by the flat layout (classes spg.body.Body, spg.dynamics..., modules that
    # no longer exist) cannot be unpickled: the resume is refused with a message that says so and
    # how to run again; so is a checkpoint of another format version (or of none).
    import pickle
    import sys
    import types

    from spg.explicit.job import CHECKPOINT_NAME, CHECKPOINT_VERSION

    mod = types.ModuleType("spg.body")

    class OldBody:
        pass

    OldBody.__module__, OldBody.__qualname__, OldBody.__name__ = "spg.body", "Body", "Body"
    mod.Body = OldBody
    sys.modules["spg.body"] = mod
    try:
        blob = pickle.dumps(dict(body=OldBody(), integ=None, rows=[]), protocol=pickle.HIGHEST_PROTOCOL)
    finally:
        del sys.modules["spg.body"]
    assert b"spg.body" in blob
    path = tmp_path / CHECKPOINT_NAME
    cloud = _cloud(2, (3, 3))

    def resume():
        job = Job(_body(cloud), np.zeros((cloud.n, 2)), end_time=1.0, checkpoint_dir=str(tmp_path))
        with pytest.raises(spg.InputError) as info:
            job.run(progress=False, resume=True)
        return str(info.value)

    path.write_bytes(blob)
    msg = resume()
    for w in ("earlier spg layout", "spg.body", "without --resume", f"delete {path}"):
        assert w in msg, (w, msg)
    for data, words in ((dict(version=CHECKPOINT_VERSION - 1), ["format 1"]), (dict(rows=[]), ["without a version"])):
        path.write_bytes(pickle.dumps(data))
        msg = resume()
        for w in ["earlier spg layout", "without --resume", str(path)] + words:
            assert w in msg, (w, msg)


def test_instability_stops_with_a_message():
    # A step above the stability limit (safety 1.6 on 2 / omega) must stop the run with a
    # message naming the particle, the time and the quantity (J or energy or non-finite).
    cloud = _cloud(2, (6, 6))
    body = _body(cloud)
    job = Job(body, _smooth_velocity(cloud.X, 1.0), end_time=1.0, output_every=1e30, safety=1.6)
    with pytest.raises(RunError) as exc:
        job.run(progress=False)
    msg = str(exc.value)
    assert "particle" in msg and "t =" in msg
    assert any(k in msg for k in ("energy balance error", "J =", "non-finite"))


def test_only_named_effects_are_built():
    # An elastic scene has no plastic state, no temperature, no wall search.
    d = spg.Scene.from_toml("verification/scenes/spinning_body.toml").raw
    d["scene"]["end_time"] = 1e-4
    job = spg.Scene.from_dict(d).build()
    res = job.run(progress=False)
    assert job.body.state == {}
    assert not hasattr(res.final, "plastic_strain") and not hasattr(res.final, "temperature")
    assert not any(isinstance(c, RigidWall) for c in job.conditions)
    # a J2 scene has plastic state but no temperature
    d["material"] = {"model": "j2", "density": 1000.0, "E": 1e8, "nu": 0.3, "yield_stress": 1e6, "hardening": 1e6}
    d["scene"]["effects"] = ["plasticity"]
    job = spg.Scene.from_dict(d).build()
    res = job.run(progress=False)
    assert set(job.body.state) == {"Cp_inv", "plastic_strain"}
    assert hasattr(res.final, "plastic_strain") and not hasattr(res.final, "temperature")
    # Johnson-Cook with thermal softening carries a temperature
    d["material"] = {"model": "johnson_cook", "density": 1000.0, "E": 1e8, "nu": 0.3, "A": 1e6, "B": 1e6,
                     "n": 0.3, "C": 0.0, "T_room": 293.0, "T_melt": 1300.0, "heat_capacity": 400.0}
    d["scene"]["effects"] = ["plasticity", "thermal_softening"]
    job = spg.Scene.from_dict(d).build()
    res = job.run(progress=False)
    assert "temperature" in job.body.state
    assert np.allclose(res.final.temperature, 293.0, atol=50)


def test_progress_lines_and_energy_warning(capsys):
    # progress=True prints step, time, dt, energy error, steps/s and ETA to stderr (lines are
    # throttled to one per 2 s, so force one by a long enough run); progress=None under pytest
    # stays quiet. A warning level below the measured error must warn (RuntimeWarning).
    d = spg.Scene.from_toml("verification/scenes/elastic_bar_wall.toml").raw
    d["scene"]["end_time"] = 2e-5
    res = spg.Scene.from_dict(d).run(progress=None)
    assert capsys.readouterr().err == ""
    job = spg.Scene.from_dict(d).build()
    job.energy_warning = 1e-300
    job.energy_limit = 1.0
    job.end_time = 1.0
    import time as _time

    t0 = _time.perf_counter()
    job.callback = lambda j: _time.sleep(0.3) if _time.perf_counter() - t0 < 2.5 else None
    with pytest.warns(RuntimeWarning, match="energy balance error"):
        job.progress_every = 0.5  # lines every 0.5 s although stderr is not a terminal here
        job.run(progress=True, max_steps=12)
    err = capsys.readouterr().err
    for word in ("step", "t =", "dt =", "energy error", "steps/s", "ETA"):
        assert word in err, (word, err)
    assert res.steps > 0


def test_elastic_wave_scene_front_speed():
    # The shipped wave scene: pushing the end x = 0 at 1 m/s for 1.6e-4 s sends a front to
    # x = c t = 0.8 m (c = sqrt(E / rho), slender bar). Where the particle velocity has dropped
    # to half the imposed one is the front (1D theory); the 5 % bound is the smearing of a
    # step front over a few particle spacings (h = 0.025 m, 3 % of the travel).
    res = spg.Scene.from_toml("verification/scenes/elastic_wave.toml").run(progress=False)
    f = res.final
    c = np.sqrt(E / RHO)
    xs = np.linspace(0.05, 0.95, 181)
    vx = np.array([f.v[np.abs(f.X[:, 0] - x) < 0.0126, 0].mean() for x in xs])
    front = xs[np.flatnonzero(vx < 0.5)[0]]
    assert abs(front - c * res.final.time) < 0.05 * c * res.final.time, (front, c * res.final.time)


def test_failed_reset_keeps_the_old_reference():
    # A reference that cannot be rebuilt (here: forced) must leave the body unchanged, warn
    # once, and let the run go on in the old reference; the retry waits RESET_RETRY steps.
    from spg.core.errors import ShapeFunctionError
    from spg.explicit.job import RESET_RETRY

    cloud = _cloud(2, (5, 5))
    body = _body(cloud)
    calls = []
    real = Body.set_reference

    def failing(self, c):
        if calls is not None and self.last is not None:
            calls.append(1)
            self.cloud = None  # a half-done rebuild that the body must undo
            raise ShapeFunctionError("forced failure")
        return real(self, c)

    job = Job(body, _smooth_velocity(cloud.X, 1.0), end_time=1.0, output_every=1e30,
              reset=ResetTrigger(interval=5))
    job.start()
    job.end_time = (RESET_RETRY + 50) * job.dt
    Body.set_reference = failing
    try:
        with pytest.warns(RuntimeWarning, match="reference reset"):
            res = job.run(progress=False)
    finally:
        Body.set_reference = real
    assert res.resets == 0 and len(calls) == 2 and res.info["reset_failures"] == 2
    assert job.body.cloud is cloud and np.isfinite(res.final.x).all()


def test_taylor_scene_first_microseconds():
    # The shipped Taylor scene for 6 us: plastic flow starts at the impact face (J2 state is
    # built), the symmetry planes hold the particles on x = 0 and y = 0, no coefficient ends
    # behind the wall, and the energy book balances (bound 1e-3: plastic dissipation and the
    # kinematic wall are booked, measured ~1e-5). Between resets the conditions hold the
    # coefficients exactly; a reset moves the reference to x = X + u^h(X), evaluated 1e-7 of
    # the way towards the nodal-domain centroid on the hull, so a plane drifts by ~1e-9 h per
    # reset: bound 1e-7 h.
    d = spg.Scene.from_toml("verification/scenes/taylor_a.toml").raw
    d["scene"]["end_time"] = 6e-6
    job = spg.Scene.from_dict(d).build()
    res = job.run(progress=False)
    f = res.final
    X0 = job.body.X0
    on_x = np.abs(X0[:, 0]) < 1e-12
    on_y = np.abs(X0[:, 1]) < 1e-12
    d_total = job.body.cloud.X + job.integ.d - X0  # coefficient displacement from the start
    h = 0.8e-3
    assert np.abs(d_total[on_x, 0]).max() < 1e-7 * h and np.abs(d_total[on_y, 1]).max() < 1e-7 * h
    assert (job.body.cloud.X + job.integ.d)[:, 2].min() >= -1e-7 * h
    assert f.plastic_strain.max() > 0.1 and f.plastic_strain[X0[:, 2] > 0.02].max() == 0.0
    assert res.history.plastic_work.iloc[-1] > 0
    assert res.history.energy_error.max() < 1e-3


class _Affine:
    """Every coefficient moves with the constant velocity v = L X, so F = I + t L at every point
    (the shape functions reproduce linear fields): a homogeneous, kinematically driven path."""

    kind = "external"

    def __init__(self, v):
        self.v = v

    def apply(self, integ, dt, stage):
        if stage == "half":
            integ.d += dt * (self.v - integ.u)
            integ.u[:] = self.v
        else:
            integ.v[:] = self.v


def _jc_shear_run(rate, gamma=0.5):
    # steel-like Johnson-Cook parameters (4340-type magnitudes; any positive set would do)
    A, B, n, C, m, T0, Tm, c, tq, rho = 350e6, 275e6, 0.36, 0.022, 1.0, 293.0, 1800.0, 477.0, 0.9, 7850.0
    mat = spg.JohnsonCook(200e9, 0.3, A=A, B=B, n=n, C=C, eps_dot0=1.0, m=m, T_room=T0, T_melt=Tm,
                          heat_capacity=c, taylor_quinney=tq, density=rho)
    cloud = spg.ParticleCloud.grid([0, 0], [0.1, 0.1], (4, 4), jitter=0.2, seed=1)
    body = Body(cloud, mat, rho, spg.Options(), effects={"plasticity", "rate_dependence", "thermal_softening"})
    v = cloud.X @ np.array([[0.0, rate], [0.0, 0.0]]).T  # simple shear, J = 1
    cum = np.zeros(body.n_material_points)
    states = [body.state]

    def cb(j):
        cum[:] += j.integ.rec["dw"]
        states.append(j.body.state)
        del states[:-2]

    job = Job(body, v, end_time=gamma / rate, conditions=[_Affine(v)], output_every=1e30, callback=cb)
    res = job.run(progress=False)
    return job, res, cum, states, dict(A=A, B=B, n=n, C=C, m=m, T0=T0, Tm=Tm, heat=tq / (rho * c))


def test_johnson_cook_run_heating_and_rate():
    # Johnson-Cook with rate dependence and thermal softening in a run (simple shear gamma = 0.5 at
    # 1e2 and 1e4 /s, every point on the same homogeneous path). Checked against closed forms:
    # (1) adiabatic heating: T - T_room = taylor_quinney / (rho c) * (plastic work per volume) at
    #     every material point, summed from the engine's per-step dw (round-off: 1e-9 K of ~20 K),
    #     and rho c sum_c w_c (T_c - T_room) = taylor_quinney * the history's plastic_work;
    # (2) the yield condition at the end: the Kirchhoff von Mises stress equals the Johnson-Cook
    #     flow stress (A + B ep^n)(1 + C ln(dep / (dt eps_dot0)))(1 - T*^m) of the point's plastic
    #     strain, its last-step rate and the temperature at the start of the step (explicit in T),
    #     to 1e-10 (the return map's Newton tolerance is 1e-13 of q);
    # (3) the faster run flows at a higher stress: C ln(100) = 10 % at the same strain, less the
    #     few % of extra softening and hardening differences: bound > 5 %.
    q_end = {}
    for rate in (1e2, 1e4):
        job, res, cum, states, k = _jc_shear_run(rate)
        b = job.body
        T, ep = b.state["temperature"], b.state["plastic_strain"]
        assert ep.min() > 0.2 and res.history.plastic_work.iloc[-1] > 0
        assert np.abs(T - k["T0"] - k["heat"] * cum).max() < 1e-9
        assert (T - k["T0"]).min() > 10.0
        w = b.points.weight[: b.n_cons]
        # rho c sum w dT = taylor_quinney W_p, i.e. sum w dT = heat * W_p
        assert np.isclose(w @ (T[: b.n_cons] - k["T0"]), k["heat"] * res.history.plastic_work.iloc[-1], rtol=1e-12)
        rec = job.integ.rec
        tau = rec["sigma"] * rec["J"][:, None, None]
        dev = tau - np.trace(tau, axis1=1, axis2=2)[:, None, None] / 3.0 * np.eye(3)
        q = np.sqrt(1.5 * np.einsum("pij,pij->p", dev, dev))
        dep = states[-1]["plastic_strain"] - states[-2]["plastic_strain"]
        Ts = (states[-2]["temperature"] - k["T0"]) / (k["Tm"] - k["T0"])
        flow = (k["A"] + k["B"] * ep ** k["n"]) * (1 + k["C"] * np.log(dep / job.integ.dt_prev)) * (1 - Ts ** k["m"])
        assert np.abs(q / flow - 1).max() < 1e-10
        q_end[rate] = q.mean()
    assert q_end[1e4] > 1.05 * q_end[1e2]


def test_coulomb_friction_on_a_rigid_wall():
    # A plane-strain block (0.1 x 0.03 m, soft: E = 1 MPa, rho = 1000) slides at 1 m/s on a rigid
    # wall y = 0 under gravity with Coulomb friction mu = 0.3, for 0.1 s (it keeps sliding).
    # (1) Coulomb's law on the coefficients: while sliding, the tangential impulse of the wall is
    #     mu times the normal impulse, so the tangential momentum lost is mu * sum of the normal
    #     impulses to round-off (1e-12);
    # (2) the block decelerates at mu g: the normal impulse equals M g t up to M times the
    #     centre-of-mass normal velocity of the elastic settling, bounded by g H / c ~ 8e-3 m/s
    #     against g t ~ 1 m/s: bound 1 % on the velocity lost.
    mu_f, g, v0, H = 0.3, 9.81, 1.0, 0.03
    cloud = spg.ParticleCloud.grid([0, 0], [0.1, H], (10, 3))
    body = Body(cloud, spg.LinearElastic(1e6, 0.3, plane="strain"), 1000.0, spg.Options())
    wall = RigidWall([0.0, 0.0], [0.0, 1.0], friction=mu_f)
    M = body.mass.sum()
    grav = body.mass[:, None] * np.array([0.0, -g])
    v = np.zeros((cloud.n, 2))
    v[:, 0] = v0
    normal = []
    job = Job(body, v, end_time=0.1, conditions=[wall], external=lambda t: grav, output_every=1e30,
              callback=lambda j: normal.append(wall.impulse))
    res = job.run(progress=False)
    p = res.final.mass @ res.final.v
    t = res.final.time
    assert abs((M * v0 - p[0]) / (mu_f * np.sum(normal)) - 1) < 1e-12
    assert abs((v0 - p[0] / M) / (mu_f * g * t) - 1) < 0.01
    assert res.history.contact_work.iloc[-1] < 0  # friction dissipates
    # without friction the tangential momentum is untouched
    body2 = Body(cloud, spg.LinearElastic(1e6, 0.3, plane="strain"), 1000.0, spg.Options())
    res2 = Job(body2, v, end_time=0.02, conditions=[RigidWall([0.0, 0.0], [0.0, 1.0])], external=lambda t: grav,
               output_every=1e30).run(progress=False)
    assert abs((res2.final.mass @ res2.final.v)[0] - M * v0) < 1e-12 * M * v0


def test_reset_3d_mass_momentum_energy():
    # 3D: a jittered cube spinning about a skew axis and expanding (v = w x r + 20 r) with a
    # reference reset every 40 steps (3 resets), multiple nodal stress points with material
    # stress (the stress points carry history, and a point rule lays them out afresh at a reset).
    # Mass: the lumped mass is kept (bit-identical). Momentum: the velocity coefficients are
    # unchanged by a reset, so sum m v stays at round-off (1e-11 of sum m |v|). Positions: the
    # new reference is x = X + u^h(X), so the particles do not move (1e-12). Energy: before the
    # first reset the book's balance is an identity of the scheme (1e-15); a reset changes the
    # force by the change of quadrature only (measured 0.5 %; bound 5 %: with the stress points'
    # history assigned by index instead of by position it was 18 %), which enters the kinetic
    # measure as dt/2 u . df: measured balance error 2.5e-4 after 3 resets (3.9 % with the index
    # assignment); bound 1e-3.
    cloud = _cloud(3, (4, 4, 4))
    body = _body(cloud, "spg", "material")
    X = cloud.X - 0.5
    v0 = np.cross(np.array([5.0, 10.0, 15.0]), X) + 20.0 * X
    p0 = body.mass @ v0
    m0 = body.mass.copy()
    errors = []
    job = Job(body, v0, end_time=1.0, output_every=1e30, reset=ResetTrigger(interval=40),
              callback=lambda j: errors.append((j.resets, j.monitor.error())))
    job.start()
    job.end_time = 130 * job.dt
    res = job.run(progress=False)
    assert res.resets == 3
    assert np.array_equal(res.final.mass, m0)
    scale = float(np.sum(m0[:, None] * np.abs(v0)))
    assert np.abs(m0 @ res.final.v - p0).max() / scale < 1e-11
    err = np.array(errors)
    assert err[err[:, 0] == 0, 1].max() < 1e-12
    assert err[:, 1].max() < 1e-3
    # one more reset by hand: positions and the force across it
    x_before = job.body.positions(job.integ.d)
    f_before = job.integ.f_int.copy()
    job.body.reset(job.integ.d)
    job.integ.after_reset()
    assert np.allclose(job.body.positions(job.integ.d), x_before, rtol=0, atol=1e-12)
    assert np.linalg.norm(job.integ.f_int - f_before) < 0.05 * np.linalg.norm(f_before)
    assert np.array_equal(job.body.mass, m0)


def test_reset_3d_scni_hex_deformed_boundary():
    # Issue 7: a jittered hexahedral cube spinning about z and expanding (v = w x r + 20 r), default
    # scni, a reference reset every 40 steps (3 resets). The deformed boundary quads warp; at some
    # boundary face points no neighbour is coplanar and the GMF facet evaluation has no solution
    # (before the facet fallback of spg.integration.smoothing.facet_fallback the reset was refused there: at
    # steps 50, 70, 90 of the Total-Lagrangian run). Now every reset must build, and the fallback
    # must have been used (measured: 6 face points at the third reset), else this test no longer
    # exercises it. Mass: kept (bit-identical). Momentum: the velocity coefficients are unchanged by
    # a reset: round-off (1e-11 of sum m |v|, as for the other reset tests). Energy: before the
    # first reset the book balances to round-off (1e-12); a reset changes the internal force by the
    # change of quadrature and approximation (measured 1.7 %, 0.5 %, 2.3 % at the 3 resets) and the
    # stable step, and the book's kinetic measure (mid-step product with the new acceleration) and
    # the first trapezoidal step after it see that change: measured jumps of the balance error
    # +7.7e-4, +2e-5, -7e-4 (of which the estimate dt/2 u . df accounts for 1.3e-4, -5e-5, -6.8e-4),
    # 8e-4 at most, 1e-4 at the end; bound 2e-3 (3 resets of < 5 % force change each; a broken
    # fallback breaks the patch test and the force across a reset first).
    cloud = _cloud(3, (4, 4, 4))
    body = _body(cloud)
    X = cloud.X - 0.5
    v0 = np.cross(np.array([0.0, 0.0, 30.0]), X) + 20.0 * X
    p0 = body.mass @ v0
    m0 = body.mass.copy()
    errors, fallback = [], []

    def watch(j):
        errors.append((j.resets, j.monitor.error()))
        if len(fallback) < j.resets:
            fallback.append(j.body.disc.counts.get("facet_fallback_points", 0))

    job = Job(body, v0, end_time=1.0, output_every=1e30, reset=ResetTrigger(interval=40), callback=watch)
    job.start()
    job.end_time = 130 * job.dt
    res = job.run(progress=False)
    assert res.resets == 3 and res.info["reset_failures"] == 0
    assert sum(fallback) > 0
    assert np.array_equal(res.final.mass, m0)
    scale = float(np.sum(m0[:, None] * np.abs(v0)))
    assert np.abs(m0 @ res.final.v - p0).max() / scale < 1e-11
    err = np.array(errors)
    assert err[err[:, 0] == 0, 1].max() < 1e-12
    assert err[:, 1].max() < 2e-3
    # one more reset by hand: the particles do not move (1e-12), the force changes by < 5 %
    x_before = job.body.positions(job.integ.d)
    f_before = job.integ.f_int.copy()
    job.body.reset(job.integ.d)
    job.integ.after_reset()
    assert np.allclose(job.body.positions(job.integ.d), x_before, rtol=0, atol=1e-12)
    assert np.linalg.norm(job.integ.f_int - f_before) < 0.05 * np.linalg.norm(f_before)
    assert np.array_equal(job.body.mass, m0)


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("cell", ["tet", "hex", "tri"])
def test_reset_after_affine_motion_keeps_the_force(cell, precision):
    # An affine motion x = A X (a quarter turn about z with a stretch) of a jittered scni body:
    # the stress is uniform, so f_J = sigma . int_Gamma Psi_J n da (divergence identity), and a
    # quarter turn maps the per-axis supports onto each other, so the rebuilt shape functions are
    # the old ones moved and the force must not change at a reset (round-off; bound 1e-10). This
    # needs the new reference positions x_I = X_I + u^h(X_I) on the facet planes: with the
    # positions evaluated 1e-7 inside the hull (the nudge) the boundary particles left their
    # facet planes by ~|A - I| 1e-8 h and the force changed by 8.4 % (tet), 1.7 % (hex), 2.5 % (tri).
    # (A general rotation angle is not invariant: axis-aligned supports; measured 5 % for tet at
    # 0.3 rad.) With the anchored float32 rows of the explicit force (spg.explicit.rows) the
    # rebuilt rows are the old ones moved but rounded to float32 afresh, so the divergence
    # identity holds to the float32 rounding of the entries (relative 6e-8 each): there the bound
    # is 1e-6 (the module's stated level; measured 6.7e-9 for tet), with float64 rows round-off.
    from scipy.spatial.transform import Rotation

    dim = 2 if cell == "tri" else 3
    cloud = spg.ParticleCloud.grid([0.0] * dim, [1.0] * dim, (4,) * dim, jitter=0.2, seed=3, cell=cell)
    A = Rotation.from_rotvec([0.0, 0.0, np.pi / 2]).as_matrix()[:dim, :dim] @ np.diag([1.02, 0.99, 1.01][:dim])
    body = Body(cloud, _elastic(dim), RHO, spg.Options(integration="scni"), stabilization_stress="material",
                row_precision=precision)
    assert body.anchored == (precision == "float32")
    d = cloud.X @ (A - np.eye(dim)).T
    f0, _ = body.internal_force(d)
    body.commit()
    x = body.positions(d)
    assert np.abs(x - cloud.X @ A.T).max() < 1e-12
    body.reset(d)
    f1, _ = body.internal_force(np.zeros_like(d))
    bound = 1e-10 if precision == "float64" else 1e-6
    assert np.linalg.norm(f1 - f0) < bound * np.linalg.norm(f0)


def _tangent_pair(material, dim=3):
    cloud = _cloud(dim, (3, 3, 3) if dim == 3 else (5, 4))
    opts = spg.Options(integration="spg")
    eff = frozenset({"plasticity"}) if isinstance(material, spg.J2Plasticity) else frozenset()
    a = Body(cloud, material, RHO, opts, effects=eff, stabilization_stress="elastic", stabilization_modulus="elastic")
    b = Body(cloud, material, RHO, opts, effects=eff, stabilization_stress="elastic", stabilization_modulus="tangent")
    return cloud, a, b


@pytest.mark.parametrize("dim", [2, 3])
def test_tangent_stabilization_equals_elastic_while_elastic(dim):
    # Elastic material (no plastic flow): the incremental form integrates the same linear map of
    # the stabilization strain as the total form, so after any sequence of committed states the
    # stress and force agree to round-off (1e-9 relative; a few hundred operations of 1e-16).
    cloud, a, b = _tangent_pair(_elastic(dim), dim)
    rng = np.random.default_rng(4)
    d = np.zeros((cloud.n, dim))
    for _ in range(5):
        d = d + 1e-3 * rng.standard_normal(d.shape)
        fa, ra = a.internal_force(d)
        fb, rb = b.internal_force(d)
        a.commit()
        b.commit()
        assert np.abs(rb["Pst"] - ra["Pst"]).max() <= 1e-9 * np.abs(ra["Pst"]).max()
        assert np.abs(fb - fa).max() <= 1e-9 * np.abs(fa).max()


def test_tangent_stabilization_softens_along_the_flow_direction_only():
    # A J2 body in uniaxial plastic flow (F = diag(1 + e, 1 - e/2, 1 - e/2), e past yield), then a
    # small increment of the stabilization strain. The increment's component along the anchor's
    # flow direction n gets the stiffness 2 mu (1 - 3 mu / (3 mu + H)) = 2 mu H / (3 mu + H); a
    # component orthogonal to n (a shear) keeps 2 mu: checked on the change of Pst of one point.
    mat = spg.J2Plasticity(117e9, 0.35, 400e6, 100e6)
    cloud, a, b = _tangent_pair(mat)
    X = cloud.X
    mu = mat.E / (2 * (1 + mat.nu))
    H = mat.hardening
    for k in range(1, 11):  # load in ten increments to 5 % strain, well past yield (0.34 %)
        e = 0.005 * k
        d = X * np.array([e, -e / 2, -e / 2])
        b.internal_force(d, 1e-8)
        b.commit()
    assert b.state["plastic_strain"][: b.n_cons].min() > 0.01
    # uniform loading leaves no stabilization strain (F_s = F_a: linear fields are reproduced)
    Sig0 = b.stab_state["Sigma"].copy()
    assert np.abs(Sig0).max() < 1e-6 * mat.yield_stress
    # keep loading (every anchor flows) plus a pattern whose stabilization strains differ
    # between stress points and anchors
    rng = np.random.default_rng(1)
    pert = 1e-6 * rng.standard_normal(X.shape)
    e = 0.0505
    f1, r1 = b.internal_force(X * np.array([e, -e / 2, -e / 2]) + pert, 1e-8)
    assert (b.pending_state["plastic_strain"][: b.n_cons] > b.state["plastic_strain"][: b.n_cons]).all()
    # expected increment point by point from the strain increments the kernel saw
    nc = b.n_cons
    a_idx = b.points.anchor[nc:]
    F = r1["F"]
    Eo = b.stab_state["E"]
    dE = 0.5 * ((F[nc:] - F[a_idx]) + np.swapaxes(F[nc:] - F[a_idx], 1, 2)) - Eo  # R ~ I (coaxial stretch)
    dev = dE - np.trace(dE, axis1=1, axis2=2)[:, None, None] / 3 * np.eye(3)
    s = r1["sigma"][:nc][a_idx]
    n = s - np.trace(s, axis1=1, axis2=2)[:, None, None] / 3 * np.eye(3)
    n /= np.linalg.norm(n, axis=(1, 2))[:, None, None]
    g = 3 * mu / (3 * mu + H)
    expect = Sig0 + 2 * mu * (dev - g * np.einsum("sij,sij->s", n, dE)[:, None, None] * n)
    got = r1["Pst"]
    # R_a = I up to O(1e-6) (coaxial stretch plus the perturbation): bound 1e-4 of the increment
    assert np.abs(got - expect).max() < 1e-4 * np.abs(expect - Sig0).max()
    # and the flow direction is really softened: the same increment with the elastic modulus
    elastic = Sig0 + 2 * mu * dev
    assert np.abs(elastic - expect).max() > 0.1 * np.abs(expect - Sig0).max()


@pytest.mark.parametrize("dim,integration,cell", [(2, "scni", "quad"), (2, "scni", "tri"), (3, "scni", "hex"),
                                                  (3, "scni", "tet"), (2, "spg", "quad"), (3, "dni", "hex")])
def test_gather_over_stabilization_rows_equals_the_full_gather(dim, integration, cell):
    # Smoothing schemes: every consistency row is the weighted mean of its sub-cells' rows (the
    # divergence theorem; the inner faces cancel), so the engine takes F at the consistency
    # points from the sub-cells and folds their loads onto them. Point rules do not have it and
    # keep the full gather. The two routes are the same sum regrouped: F to 1e-14 and f to 1e-12
    # of its largest entry (round-off of some hundred terms; an O(h) mismatch would be 1e-2).
    from spg.explicit.body import consistency_rows_are_means

    shape = (7, 6) if dim == 2 else (4, 4, 3)
    cloud = spg.ParticleCloud.grid([0.0] * dim, [1.0] * dim, shape, jitter=0.2, seed=3, cell=cell)
    # float64 rows: the regrouping is exact only for the seam's rows as they are (the anchored
    # float32 rows round the consistency rows and the sub-cell rows separately)
    body = Body(cloud, _elastic(dim), RHO, spg.Options(integration=integration), stabilization_stress="elastic",
                row_precision="float64")
    assert consistency_rows_are_means(body.points) == (integration == "scni")
    assert body.gather_from_subcells == (integration == "scni")
    d = 1e-3 * np.sin(np.pi * cloud.X) * np.cos(2.0 * cloud.X[:, ::-1])
    f_fold, r_fold = body.internal_force(d)
    body.build_gather(False)
    f_full, r_full = body.internal_force(d)
    assert np.abs(r_fold["F"] - r_full["F"]).max() <= 1e-14
    assert np.abs(f_fold - f_full).max() <= 1e-12 * np.abs(f_full).max()


def test_energy_balance_is_exact_with_variable_steps():
    """The central difference with steps that change every step (0.3..1 of the stable step): the
    balance error stays at round-off, because the step-change term of the kinetic energy
    (``CentralDifference.step_change``, 1/4 (h_prev - h) M a . (u^{n+1/2} - u^{n-1/2})) is booked. Without it
    the same run has an error of order (h_prev - h) / h times the energy exchanged per step."""
    d = {"scene": {"name": "v", "dim": 2, "end_time": 1.0, "effects": []},
         "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.1, 0.02], "spacing": 0.01,
                      "jitter": 0.2, "seed": 3},
         "material": {"model": "elastic", "density": 1000.0, "E": 1e8, "nu": 0.3},
         "initial": {"angular_velocity": 50.0, "velocity": [3.0, -1.0]}}
    job = spg.Scene.from_dict(d).build()
    job.start()
    integ, body = job.integ, job.body
    rng = np.random.default_rng(0)
    for _ in range(200):
        rec_old, rec_new, _, work = integ.advance(job.dt * rng.uniform(0.3, 1.0))
        job.monitor.update(body, rec_old, rec_new, integ.kinetic(), work)
    assert job.monitor.error() < 1e-12
    # without the term the error would be |step_change| / peak kinetic: a thousand times the bound
    assert abs(integ.step_change) > 1e3 * 1e-12 * job.monitor.peak_kinetic


def test_a_material_that_cannot_return_stops_the_run_with_the_step_and_time(monkeypatch):
    # a material update that raises SolverError (as a Johnson-Cook return map that does not
    # converge) stops the run with a RunError naming the step and the time, as J <= 0 does,
    # instead of escaping as a bare SolverError (a study then records the case as failed)
    from spg.core.errors import SolverError
    from spg.explicit.job import RunError

    cloud = spg.ParticleCloud.grid([0.0, 0.0], [0.1, 0.02], (10, 2), cell="quad")
    mat = spg.LinearElastic(2e11, 0.3, plane="strain")
    body = spg.Body(cloud, mat, 7800.0)
    calls = {"n": 0}
    update = type(mat).update

    def failing(self, F, state, dt, effects):
        calls["n"] += dt > 0  # the steps' updates (the stable-step estimate calls it with dt = 0)
        if calls["n"] > 4:
            raise SolverError("return map did not converge at point 3")
        return update(self, F, state, dt, effects)

    monkeypatch.setattr(type(mat), "update", failing)
    job = spg.Job(body, np.ones((cloud.n, 2)), end_time=1e-4)
    with pytest.raises(RunError, match=r"step \d+ from t = .* failed: return map did not converge"):
        job.run(progress=False)
