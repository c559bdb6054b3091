"""The rigid polygonal tool (``rigid_tool``, :mod:`spg.explicit.tool`).

Oracles: (1) a polygon with one edge on a wall's plane, reaching far beyond the body, is the rigid
wall: the same operations on the same numbers, so the runs agree to round-off (fixed and moving,
with and without friction); (2) momentum: the internal forces of a free body sum to zero, so its
momentum changes by the tool's impulses only (booked in ``total_impulse``); (3) a frictionless
tool pushes along its edge normals only, so the impulse of one flat face has no tangential
component (and with friction it has one: the test can fail); (4) bad input refused naming the key.
Quick sizes (a few dozen particles, a few hundred steps).
"""
import numpy as np
import pytest

import spg
from spg.explicit.body import Body
from spg.explicit.conditions import RigidWall
from spg.explicit.job import Job
from spg.explicit.tool import RigidTool

E, NU, RHO = 200e9, 0.3, 8000.0
L, H = 0.5, 0.05


def _body(shape=(20, 2), jitter=0.2):
    cloud = spg.ParticleCloud.grid([0.0, 0.0], [L, H], shape, jitter=jitter, seed=1)
    return Body(cloud, spg.LinearElastic(E, NU, plane="strain"), RHO, spg.Options())


def _run(body, v0, conds, steps, callback=None):
    job = Job(body, v0, end_time=1.0, conditions=conds, output_every=1e30, callback=callback)
    job.start()
    job.end_time = steps * job.dt * (1 - 1e-9)
    return job, job.run(progress=False)


def _wall_polygon(point, normal, size=100.0):
    """A square of side 2 size behind the plane (point, normal): one edge on the plane, its first
    corner (in counter-clockwise order) at ``point`` shifted along the plane by -size."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    t = np.array([-n[1], n[0]])  # along the plane
    p = np.asarray(point, float)
    # counter-clockwise: the edge from p - size t to p + size t has the outward normal n
    return [p - size * t, p + size * t, p + size * t - 2 * size * n, p - size * t - 2 * size * n]


@pytest.mark.parametrize("friction,velocity,v0", [
    (0.0, None, [-10.0, 0.0]),        # the elastic bar onto a fixed frictionless wall
    (0.3, None, [-10.0, 4.0]),        # oblique, sliding with Coulomb friction
    (0.2, [3.0, 1.0], [-2.0, 0.0]),   # a moving platen, friction relative to it
])
def test_one_edge_polygon_is_the_rigid_wall(friction, velocity, v0):
    # The wall x = 0 (normal +x into the body) against the tool whose edge lies on it; the body
    # strikes it and bounces. The tool checks every particle, the wall the boundary ones: only
    # boundary particles reach the plane here, so the two must agree to round-off at every step
    # (measured bitwise equal; bound 1e-12 of the scale).
    point, normal = [0.0, 0.0], [1.0, 0.0]
    b1, b2 = _body(), _body()
    v = np.tile(np.asarray(v0, float), (b1.n_particles, 1))
    wall = RigidWall(point, normal, friction=friction, velocity=velocity)
    poly = _wall_polygon(point, normal)
    tool = RigidTool(poly, velocity=velocity, friction=friction)
    assert np.array_equal(tool.normals[0], normal)  # the edge on the plane, its normal into the body
    act1, act2, f1, f2 = [], [], [], []
    j1, r1 = _run(b1, v, [wall], 400, callback=lambda j: (act1.append(wall.active), f1.append(wall.impulse_vector)))
    j2, r2 = _run(b2, v, [tool], 400, callback=lambda j: (act2.append(tool.active), f2.append(tool.impulse_vector)))
    assert max(act1) > 0 and act1 == act2  # contact happened, with the same coefficients
    scale_u = np.abs(j1.integ.u).max()
    assert np.max(np.abs(j1.integ.u - j2.integ.u)) <= 1e-12 * scale_u
    assert np.max(np.abs(j1.integ.d - j2.integ.d)) <= 1e-12 * np.abs(j1.integ.d).max()
    assert np.max(np.abs(np.array(f1) - np.array(f2))) <= 1e-12 * np.abs(np.array(f1)).max()
    assert np.allclose(wall.total_impulse, tool.total_impulse, rtol=1e-12, atol=1e-12 * np.abs(wall.total_impulse).max())
    c1, c2 = r1.history.contact_work.iloc[-1], r2.history.contact_work.iloc[-1]
    assert abs(c1 - c2) <= 1e-12 * max(abs(c1), 1e-30)


def test_block_pushed_by_a_tool_momentum_is_the_booked_impulse():
    # A free jittered block at rest, a wedge tool (a convex pentagon, two faces in contact in
    # turn) moving into its end at 5 m/s, obliquely, with friction 0.3, for 500 steps. No other
    # condition: the internal forces sum to zero (to round-off), so the body's momentum sum m u is
    # the tool's total impulse to round-off (bound 1e-10 of it), and the tool's force of each
    # step is minus the impulse of the step over dt (Newton's third law as booked).
    body = _body()
    tool = RigidTool([[L + 1e-3, 0.01], [L + 0.05, -0.02], [L + 0.2, 0.0], [L + 0.2, 0.1], [L + 0.02, 0.06]],
                     velocity=[-5.0, 1.0], friction=0.3)
    dts, forces, imps = [], [], []

    def rec(j):
        dts.append(j.integ.dt_prev)
        forces.append(tool.tool_force.copy())
        imps.append(tool.impulse_vector.copy())

    job, res = _run(body, np.zeros((body.n_particles, 2)), [tool], 500, callback=rec)
    assert max(np.abs(np.array(imps)).max(axis=1)) > 0  # it pushed
    p = body.mass @ job.integ.u
    P = tool.total_impulse
    assert np.linalg.norm(p - P) <= 1e-10 * np.linalg.norm(P), (p, P)
    assert np.allclose(np.array(forces) * np.array(dts)[:, None], -np.array(imps), rtol=1e-12, atol=0)
    assert np.allclose(np.sum(imps, axis=0), P, rtol=1e-12, atol=1e-14 * np.linalg.norm(P))
    # nothing is left inside the tool at the end (the coefficients, to round-off)
    x = body.cloud.X + job.integ.d
    g, _ = tool.gaps(x, job.integ.time)
    assert g.min() >= -1e-12 * L


@pytest.mark.parametrize("friction", [0.0, 0.4])
def test_frictionless_tool_exerts_no_tangential_force(friction):
    # One flat face of a tool (inclined 30 degrees) sweeps obliquely along the end of the
    # block: frictionless, every correction is along that face's normal, so the impulse has no
    # component along the face (to round-off of the normal impulse, 1e-12); with friction the
    # tangential part is there, bounded by Coulomb's law (the same test fails without friction's
    # treatment).
    body = _body(shape=(10, 4))
    a = np.deg2rad(30.0)
    n = np.array([-np.cos(a), np.sin(a)])  # the face's outward normal, into the block (towards -x)
    t = np.array([n[1], -n[0]])
    c = np.array([L + 0.001, 0.5 * H])
    big = 1.0
    tool = RigidTool([c - big * t, c + big * t, c + big * t - big * n, c - big * t - big * n],
                     velocity=-0.8 * n * 5.0 + 3.0 * t, friction=friction)
    tang, norm = [], []

    def rec(j):
        tang.append(float(tool.impulse_vector @ t))
        norm.append(float(tool.impulse_vector @ n))

    _run(body, np.zeros((body.n_particles, 2)), [tool], 300, callback=rec)
    assert sum(norm) > 0
    if friction == 0.0:
        assert np.max(np.abs(tang)) <= 1e-12 * np.max(np.abs(norm))
    else:  # Coulomb: each step's tangential impulse at most mu times its normal one, and some of it used
        assert np.all(np.abs(tang) <= friction * np.array(norm) * (1 + 1e-12) + 1e-12 * np.max(norm))
        assert np.sum(np.abs(tang)) > 0.05 * friction * np.sum(norm)


# -- scene keys ----------------------------------------------------------------------------------
BASE = {
    "scene": {"name": "tool", "dim": 2, "end_time": 2e-5, "effects": ["contact"]},
    "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.1, 0.02], "spacing": 0.01},
    "material": {"model": "elastic", "density": 1000.0, "E": 1e8, "nu": 0.3},
}
TOOL = {"type": "rigid_tool", "vertices": [[0.1, 0.01], [0.12, 0.01], [0.12, 0.05], [0.1, 0.05]],
        "velocity": [-1.0, 0.0]}


def _scene(**tool):
    return dict(BASE, boundary=[dict(TOOL, **tool)])


def test_scene_builds_a_tool_touching_the_body():
    sc = spg.Scene.from_dict(_scene())
    sc.check()
    job = sc.build()
    tool = [c for c in job.conditions if isinstance(c, RigidTool)][0]
    assert np.array_equal(tool.velocity, [-1.0, 0.0]) and tool.friction == 0.0
    # counter-clockwise whatever the given order: the clockwise list gives the same polygon
    cw = spg.Scene.from_dict(_scene(vertices=TOOL["vertices"][::-1])).build()
    t2 = [c for c in cw.conditions if isinstance(c, RigidTool)][0]
    assert np.allclose(np.sort(t2.normals, axis=0), np.sort(tool.normals, axis=0))
    job.run(progress=False)  # runs; the tool pushes the end x = 0.1 in


@pytest.mark.parametrize("tool,words", [
    (dict(vertices=[[0.1, 0.0], [0.2, 0.0]]), ["boundary[0].vertices", "at least 3"]),
    (dict(vertices=[[0.1, 0.0], [0.2, 0.0], [0.2, 0.0], [0.1, 0.1]]), ["boundary[0].vertices[2]", "equals"]),
    (dict(vertices=[[0.1, 0.0], [0.2, 0.0], [0.3, 0.0], [0.2, 0.1]]), ["boundary[0].vertices", "one line"]),
    (dict(vertices=[[0.1, 0.0], [0.2, 0.0], [0.12, 0.02], [0.2, 0.1], [0.1, 0.1]]),
     ["boundary[0].vertices", "not convex"]),
    (dict(vertices=[[0.1, 0.0], [0.2, 0.1], [0.2, 0.0], [0.1, 0.1]]), ["boundary[0].vertices", "not convex"]),
    (dict(vertices=[[0.1, 0.0], [0.2, "a"], [0.2, 0.1]]), ["boundary[0].vertices[1][1]", "real"]),
    (dict(vertices=[[0.1, 0.0], [0.2, float("nan")], [0.2, 0.1]]), ["boundary[0].vertices[1][1]", "finite"]),
    (dict(vertices=[[0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 0.1, 0.0]]), ["boundary[0].vertices[0]", "[x, y]"]),
    (dict(vertices="triangle"), ["boundary[0].vertices", "list"]),
    (dict(velocity=[float("inf"), 0.0]), ["boundary[0].velocity[0]", "finite"]),
    (dict(velocity=[1.0]), ["boundary[0].velocity", "2 numbers"]),
    (dict(friction=-0.1), ["boundary[0].friction", ">= 0"]),
    (dict(friction=0.2), ["boundary[0].friction", "friction", "scene.effects"]),
    (dict(vertices=[[0.09, 0.01], [0.12, 0.01], [0.12, 0.05], [0.09, 0.05]]),
     ["boundary[0].vertices", "overlaps the body by 0.01 m"]),
    (dict(colour="red"), ["boundary[0]", "colour"]),
])
def test_bad_tool_input_is_refused_naming_the_key(tool, words):
    with pytest.raises(spg.SPGError) as info:
        spg.Scene.from_dict(_scene(**tool)).check()
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_tool_needs_contact_and_is_2d_only():
    with pytest.raises(spg.InputError, match=r"rigid_tool' needs 'contact'"):
        spg.Scene.from_dict(dict(_scene(), scene=dict(BASE["scene"], effects=[]))).check()
    d3 = {"scene": {"name": "tool", "dim": 3, "end_time": 2e-5, "effects": ["contact"]},
          "geometry": {"shape": "box", "lower": [0.0, 0.0, 0.0], "upper": [0.1, 0.02, 0.02], "spacing": 0.01},
          "material": {"model": "elastic", "density": 1000.0, "E": 1e8, "nu": 0.3},
          "boundary": [TOOL]}
    with pytest.raises(spg.InputError, match=r"boundary\[0\]\.vertices: type = 'rigid_tool' is 2D only"):
        spg.Scene.from_dict(d3).check()


def test_direct_api_refuses_bad_input():
    with pytest.raises(spg.InputError, match="velocity"):
        RigidTool(TOOL["vertices"], velocity=[np.nan, 0.0])
    with pytest.raises(spg.InputError, match="friction"):
        RigidTool(TOOL["vertices"], friction=-1.0)
    with pytest.raises(spg.InputError, match="convex"):
        RigidTool([[0, 0], [1, 1], [1, 0], [0, 1]])
