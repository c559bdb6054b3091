"""An effect defined outside spg: mass-proportional damping, registered with
spg.explicit.effects.EFFECTS under a test name, exercising every hook through the public API
(Body, Job with effects=[...]): build, force, step, fields, reset, approximation, state /
load_state."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

import spg
from spg.approximation.neighbors import Neighbors
from spg.core.schema import Key
from spg.explicit.body import Body
from spg.explicit.effects import EFFECTS, Effect
from spg.explicit.integrator import ResetTrigger
from spg.explicit.job import Job
from spg.explicit.output import SeriesWriter

NAME = "test_mass_damping"
E, NU, RHO = 1e6, 0.3, 1000.0


class MassDamping(Effect):
    """Mass-proportional damping ``f_J = -alpha m_J u_J`` at the mid-step velocity (the velocity
    that moved the coefficients into the step; at t = 0 the initial velocity), so a free body in
    rigid translation slows down as ``v(t) = v0 exp(-alpha t)``.

    For the test it also counts steps and resets, checks the reset's point map, and can drop
    one pair of the approximation: particle J from the neighbours of the evaluation points whose
    nearest particle is I (``drop_at = (step, (I, J))``: from that step on)."""

    kind = "hook"
    TABLE = "damping"
    SCENE_KEYS = (Key("alpha", "real", required=True, lo=0.0, doc="damping rate (1/s)"),)
    FIELDS = ("damping_power",)

    def __init__(self, params, dim):
        super().__init__(params, dim)
        self.alpha = float(self.params["alpha"])
        self.mass = None
        self.builds = 0
        self.steps = 0
        self.resets = 0
        self.maps_ok = True
        self.drop = None
        self.drop_at = None

    def build(self, job):
        self.mass = job.body.mass.copy()
        self.builds += 1

    def _u(self, integ):
        return integ.v if integ.u is None else integ.u

    def force(self, integ, t):
        return -self.alpha * self.mass[:, None] * self._u(integ)

    def step(self, job):
        self.steps += 1
        if self.drop_at is not None and job.integ.step == self.drop_at[0]:
            self.drop = tuple(self.drop_at[1])
            job.body.rebuild_approximation()

    def fields(self, job):
        u = self._u(job.integ)
        return {"damping_power": -self.alpha * self.mass * np.sum(u * u, axis=1)}

    def reset(self, body, remap):
        self.resets += 1
        P = remap.new_points.n_points
        self.maps_ok &= (remap.perm.shape == (P,) and remap.old_points.n_points == P
                         and np.array_equal(np.sort(remap.perm), np.arange(P))
                         and remap.new_cloud is body.cloud and remap.old_cloud is not body.cloud
                         and np.array_equal(body.last_point_map, remap.perm))

    def approximation(self, disc, points, neighbors):
        if self.drop is None:
            return neighbors
        I, J = self.drop
        P = neighbors.indptr.shape[0] - 1
        near = cKDTree(disc.cloud.X).query(points)[1]
        rows = np.repeat(np.arange(P), np.diff(neighbors.indptr))
        kill = (neighbors.indices == J) & (near[rows] == I)
        if not kill.any():
            return neighbors
        keep = ~kill
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[keep], minlength=P))]).astype(np.int64)
        return Neighbors(indptr, neighbors.indices[keep], neighbors.dx[keep])

    def state(self):
        return dict(builds=self.builds, steps=self.steps, resets=self.resets, maps_ok=self.maps_ok, drop=self.drop,
                    drop_at=self.drop_at)

    def load_state(self, state):
        for k, v in state.items():
            setattr(self, k, v)


@pytest.fixture
def damping():
    EFFECTS.register(NAME)(MassDamping)
    try:
        yield MassDamping
    finally:
        EFFECTS.unregister(NAME)


def test_the_effect_is_defined_outside_spg(damping):
    assert not MassDamping.__module__.startswith("spg")
    assert NAME in EFFECTS and EFFECTS.get(NAME) is MassDamping and MassDamping.name == NAME
    # its table is read against the keys it declares
    assert MassDamping.read_scene({"alpha": 2.0}, "damping", 2) == {"alpha": 2.0}
    with pytest.raises(spg.InputError, match="damping.alpha"):
        MassDamping.read_scene({"alpha": -1.0}, "damping", 2)
    with pytest.raises(spg.InputError, match="missing"):
        MassDamping.read_scene({}, "damping", 2)


GRID = (8, 4)  # 9 x 5 particles on 0.2 x 0.1 m
I_PAIR = (2 * 9 + 4, 3 * 9 + 5)  # interior particle (4, 2) and its diagonal neighbour (5, 3)


def _job(alpha, v0, tmp=None, checkpoint_every=0, writer=False, drop_at=None, end_time=None):
    cloud = spg.ParticleCloud.grid([0.0, 0.0], [0.2, 0.1], GRID, cell="quad")
    eff = MassDamping({"alpha": alpha}, 2)
    eff.drop_at = drop_at
    body = Body(cloud, spg.LinearElastic(E, NU, plane="strain"), RHO, spg.Options(integration="spg"), hooks=[eff])
    v = np.tile(v0, (cloud.n, 1))
    w = SeriesWriter(str(tmp / "vtu"), "damped", cloud.X) if writer else None
    job = Job(body, v, end_time=1.0 / alpha if end_time is None else end_time, output_every=0.1 / alpha,
              reset=ResetTrigger(interval=40), effects=[eff], writer=w, checkpoint_every=checkpoint_every,
              checkpoint_dir=None if tmp is None else str(tmp))
    return job, eff


def test_damping_effect_hooks_in_a_run(damping, tmp_path):
    # A free body in rigid translation (no internal force: uniform coefficients give F = I) with
    # f = -alpha m u: v(t) = v0 exp(-alpha t), kinetic energy K0 exp(-2 alpha t). The scheme lags the
    # force by half a step (u^{n+1/2} = (1 - alpha dt) u^{n-1/2}), so after n steps the velocity is
    # (1 - alpha dt)^n instead of exp(-alpha n dt): relative error about n (alpha dt)^2 / 2 =
    # alpha t * alpha dt / 2 on v, twice that on K. Bound: 2 alpha t alpha dt on K (twice the estimate).
    alpha = 5.0
    v0 = np.array([2.0, -1.0])
    job, eff = _job(alpha, v0, tmp_path, writer=True, drop_at=(50, I_PAIR))
    assert job.body.hooks == (eff,) and job.effects == [eff]
    track = []
    job.callback = lambda j: track.append((j.integ.time, j.integ.kinetic()))
    res = job.run(progress=False)
    t, K = np.array(track).T
    K0 = 0.5 * job.body.mass.sum() * float(v0 @ v0)
    rel = np.abs(K / (K0 * np.exp(-2.0 * alpha * t)) - 1.0)
    assert rel.max() < 2.0 * alpha * t[-1] * alpha * job.dt, (rel.max(), alpha * t[-1] * alpha * job.dt)
    assert K[-1] < 0.2 * K0  # it really slowed down (exp(-2) = 0.135)
    # the damping work is booked as external work (trapezoidal rule on the coefficient
    # increments): the balance closes (measured 3e-9; bound 1e-6), while unbooked the error would
    # be the lost 86 % of K0
    assert res.history.external_work.iloc[-1] < -0.8 * K0
    assert res.history.energy_error.max() < 1e-6, res.history.energy_error.max()
    # build once, step = job steps, resets counted with permutation maps
    assert eff.builds == 1 and eff.steps == res.steps and res.resets >= 2 and eff.resets == res.resets
    assert eff.maps_ok
    # fields: in the output dict, the final arrays and the VTU frames
    f = job.fields()
    u = job.integ.u
    assert np.array_equal(f["damping_power"], -alpha * job.body.mass * np.sum(u * u, axis=1))
    assert np.array_equal(res.final.damping_power, f["damping_power"])
    import meshio

    frames = sorted((tmp_path / "vtu").glob("damped_*.vtu"))
    assert len(frames) >= 2 and "damping_power" in meshio.read(frames[-1]).point_data
    # approximation: the pair (points nearest to I, particle J) is gone from every row of the
    # current reference (rebuilt at step 50 and at every reset since), and the remaining
    # functions still form a partition of unity there
    _check_pair_dropped(job.body, *I_PAIR)


def _check_pair_dropped(body, I, J):
    p = body.points
    near = cKDTree(body.cloud.X).query(p.x)[1]
    hit = np.flatnonzero(near == I)
    assert hit.size > 0
    for q in hit:
        cols = p.indices[p.indptr[q]:p.indptr[q + 1]]
        assert J not in cols and cols.size > 3
        g = p.trial[p.indptr[q]:p.indptr[q + 1]]
        assert np.abs(g.sum(axis=0)).max() < 1e-9 / float(np.min(body.cloud.spacing))
        if q < p.n_consistency:
            assert abs(p.values[p.indptr[q]:p.indptr[q + 1]].sum() - 1.0) < 1e-12
    row = body.particle_values[I]
    assert J not in row.indices and abs(row.sum() - 1.0) < 1e-12
    # elsewhere J is still a neighbour (only that pair was dropped)
    others = np.flatnonzero((near != I) & (np.abs(p.x - body.cloud.X[I]).max(axis=1) < 0.03))
    assert any(J in p.indices[p.indptr[q]:p.indptr[q + 1]] for q in others)


def test_rebuild_approximation_drops_the_pair_and_keeps_the_state(damping):
    cloud = spg.ParticleCloud.grid([0.0, 0.0], [0.2, 0.1], GRID, cell="quad")
    eff = MassDamping({"alpha": 1.0}, 2)
    body = Body(cloud, spg.LinearElastic(E, NU, plane="strain"), RHO, spg.Options(integration="spg"), hooks=[eff])
    I, J = I_PAIR
    assert J in body.particle_values[I].indices
    m0, x0, w0 = body.mass.copy(), body.points.x.copy(), body.points.weight.copy()
    eff.drop = I_PAIR
    body.rebuild_approximation()
    _check_pair_dropped(body, I, J)
    assert np.array_equal(body.mass, m0) and np.array_equal(body.points.x, x0)
    assert np.array_equal(body.points.weight, w0)
    # a Job given the effect alone attaches it to the body (and does not attach it twice)
    body2 = Body(cloud, spg.LinearElastic(E, NU, plane="strain"), RHO, spg.Options(integration="spg"))
    eff2 = MassDamping({"alpha": 1.0}, 2)
    eff2.drop = I_PAIR
    Job(body2, np.zeros((cloud.n, 2)), end_time=1.0, effects=[eff2, eff2])
    assert body2.hooks == (eff2,)
    _check_pair_dropped(body2, I, J)  # attached with its approximation: rebuilt


def test_checkpoint_resume_restores_the_effect_bit_for_bit(damping, tmp_path):
    # Interrupted after the checkpoint of step 60 (the pair dropped at step 50, a reset at 40),
    # stopped at 70 and resumed by a new job with a new effect object: same arrays and history
    # bit for bit as the uninterrupted run, the effect's counters and pair restored.
    alpha, v0 = 5.0, np.array([2.0, -1.0])
    kw = dict(checkpoint_every=60, drop_at=(50, I_PAIR), end_time=0.2)
    full, eff_full = _job(alpha, v0, tmp_path / "a", **kw)
    res_full = full.run(progress=False)
    part, eff_part = _job(alpha, v0, tmp_path / "b", **kw)
    assert part.run(progress=False, max_steps=70).steps == 70
    again, eff = _job(alpha, v0, tmp_path / "b", **kw)
    res = again.run(progress=False, resume=True)
    assert res.steps == res_full.steps
    for k in ("x", "u", "v", "stress", "J", "damping_power"):
        assert np.array_equal(getattr(res.final, k), getattr(res_full.final, k)), k
    assert res.history.equals(res_full.history)
    assert np.array_equal(again.integ.d, full.integ.d) and np.array_equal(again.integ.f_int, full.integ.f_int)
    # built on resume (its mass from the restored body), then its counters restored by load_state
    assert np.array_equal(eff.mass, again.body.mass) and eff.state() == eff_full.state()
    assert eff.steps == res.steps and eff.resets == res.resets and eff.drop == I_PAIR
    _check_pair_dropped(again.body, *I_PAIR)
    assert again.body.hooks == (eff,)


def test_damping_named_in_a_scene(damping):
    alpha = 5.0
    d = {
        "scene": {"name": "damped", "dim": 2, "end_time": 1.0 / alpha, "effects": [NAME]},
        "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.2, 0.1], "spacing": 0.025},
        "material": {"model": "elastic", "density": RHO, "E": E, "nu": NU},
        "initial": {"velocity": [2.0, -1.0]},
        "damping": {"alpha": alpha},
    }
    job = spg.Scene.from_dict(d).build()
    assert any(isinstance(e, MassDamping) and e.alpha == alpha for e in job.effects)
    res = job.run(progress=False)
    K0 = res.history.kinetic.iloc[0]
    assert abs(res.history.kinetic.iloc[-1] / (K0 * np.exp(-2.0)) - 1.0) < 0.05
    assert "damping_power" in vars(res.final)
    with pytest.raises(spg.InputError, match="damping.alpha"):
        spg.Scene.from_dict(dict(d, damping={"alpha": -1.0}))
    with pytest.raises(spg.InputError, match=NAME):
        spg.Scene.from_dict(dict(d, scene=dict(d["scene"], effects=[])))


def _scene_bad_cases():
    from .test_scene import BAD

    return [c for c in BAD if "boundary" in c[0] or "body_force" in c[0]]


@pytest.mark.parametrize("changes,exc,words", _scene_bad_cases(), ids=lambda c: str(c)[:40])
def test_registries_refuse_bad_boundaries_and_tables_with_the_scene_messages(changes, exc, words):
    # the effects and conditions registries read a scene's [[boundary]] entries and effect tables
    # with the messages the scene parser gives today (the scene rewrite calls them)
    from spg.explicit.conditions import read_boundary
    from spg.explicit.effects import read_effects

    from .test_scene import scene

    d = scene(**changes)
    with pytest.raises(exc) as info:
        effects = read_effects(d, d["scene"]["effects"], 2)
        read_boundary(d.get("boundary", []), 2, {e.name for e in effects})
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_conditions_registry_builds_the_scene_conditions():
    from spg.explicit.conditions import (CONDITIONS, Fixed, Prescribed, PrescribedVelocity, RigidWall, SymmetryPlane,
                                         build_conditions, read_boundary)

    # the built-ins first, then those registered by their own modules (spg.explicit.tool: "rigid_tool")
    assert CONDITIONS.names()[:4] == ("rigid_wall", "symmetry", "velocity", "fixed")
    assert "rigid_tool" in CONDITIONS.names()
    X = spg.ParticleCloud.grid([0.0, 0.0], [1.0, 0.5], (4, 2)).X
    specs = read_boundary([{"type": "rigid_wall", "point": [0.0, 0.0], "normal": [0.0, 2.0], "friction": 0.2},
                           {"type": "symmetry", "plane": "x"},
                           {"type": "velocity", "where": {"axis": "x", "value": 1.0}, "velocity": [1.0, 0.0],
                            "components": ["x"]},
                           {"type": "fixed", "where": {"axis": "y", "value": 0.5}}], 2,
                          {"contact", "friction", "symmetry"})
    wall, sym, vel, fix = build_conditions(specs, X, 2, 1e-9)
    assert isinstance(wall, RigidWall) and np.array_equal(wall.normal, [0.0, 1.0]) and wall.friction == 0.2
    assert type(sym) is SymmetryPlane and isinstance(sym, Prescribed) and sym.label == "symmetry"
    assert np.array_equal(sym.particles, np.flatnonzero(X[:, 0] == 0.0)) and np.array_equal(sym.position, [0.0])
    assert type(vel) is PrescribedVelocity and list(vel.components) == [0] and vel.label == "velocity"
    assert type(fix) is Fixed and list(fix.components) == [0, 1] and fix.label == "fixed"
    with pytest.raises(spg.InputError, match=r"boundary 'fixed' selects no particle \(axis x = 5.0\)"):
        build_conditions(read_boundary([{"type": "fixed", "where": {"axis": "x", "value": 5.0}}], 2, set()), X, 2, 1e-9)
    with pytest.raises(spg.InputError, match=r"\[boundary\[0\]\]: missing key 'type'"):
        read_boundary([{}], 2, set())
