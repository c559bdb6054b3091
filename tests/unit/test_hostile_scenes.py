"""Hostile scenes (issue 18): every mistake is refused before any step, by the one validation pass
that ``spg check`` and ``spg run`` share, with an :class:`spg.SPGError` naming the key or the file;
or the scene runs sanely (finite, J > 0, energy balance inside the warning level, the final time
equal to ``end_time``). Classes: accepted silently, hangs, raw Python errors, refusals that did not
name their cause, and ``spg check`` misses. No case allocates a body unless it is meant to run.
"""
from __future__ import annotations

import copy
import pickle

import meshio
import numpy as np
import pytest

import spg
from tests.unit.scene_changes import with_changes
from spg.scene.cli import main

BASE = {
    "scene": {"name": "h", "dim": 2, "end_time": 2e-5, "effects": ["contact"]},
    "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.1, 0.02], "spacing": 0.01},
    "material": {"model": "elastic", "density": 1000.0, "E": 1e8, "nu": 0.3},
    "initial": {"velocity": [-1.0, 0.0]},
    "boundary": [{"type": "rigid_wall", "point": [0.0, 0.0], "normal": [1.0, 0.0]}],
}


def scene(**changes):
    """BASE with changes (:func:`tests.unit.scene_changes.with_changes`)."""
    return with_changes(BASE, **changes)


def free(**changes) -> dict:
    """A free body (no wall, no effects) with changes."""
    return scene(**{"scene__effects": [], "boundary": [], **changes})


def tri_mesh(path, height=0.5):
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, height]])
    meshio.write_points_cells(str(path), pts, [("triangle", np.array([[0, 1, 2]]))])
    return str(path)


def refused(d, words, out=None, exc=spg.SPGError):
    """The scene is refused by Scene.from_dict or Scene.check (before anything is built), the
    message holding every one of ``words``."""
    with pytest.raises(exc) as info:
        spg.Scene.from_dict(d).check(out)
    msg = str(info.value)
    for w in words:
        assert w in msg, (w, msg)
    return msg


@pytest.fixture(autouse=True)
def no_body(monkeypatch, request):
    """Refusals happen before any body is built: building one fails the test (cases that run are
    marked ``runs``)."""
    if request.node.get_closest_marker("runs") is None:
        def boom(*a, **k):
            raise AssertionError("a body was built")
        monkeypatch.setattr(spg.explicit.body.Body, "__init__", boom)


# -- accepted silently before ------------------------------------------------------------------
SILENT = [
    ("effect without its table", free(scene__effects=["body_force"]), ["body_force", "missing or empty"]),
    ("friction without a wall", free(scene__effects=["friction", "contact"]), ["'contact'", "no [[boundary]]"]),
    ("friction named, walls frictionless", scene(scene__effects=["contact", "friction"]), ["'friction'"]),
    ("fixed and velocity on one face",
     free(boundary=[{"type": "fixed", "where": {"axis": "x", "value": 0.0}},
                    {"type": "velocity", "where": {"axis": "x", "value": 0.0}, "velocity": [1.0, 0.0]}]),
     ["boundary[0] and boundary[1]", "x = 0.0"]),
    ("two opposite velocities on one face",
     free(boundary=[{"type": "velocity", "where": {"axis": "x", "value": 0.1}, "velocity": [1.0, 0.0]},
                    {"type": "velocity", "where": {"axis": "x", "value": 0.1}, "velocity": [-1.0, 0.0]}]),
     ["boundary[0] and boundary[1]"]),
    ("symmetry plane through the middle",
     free(scene__effects=["symmetry"], boundary=[{"type": "symmetry", "plane": "x", "position": 0.05}]),
     ["boundary[0].position", "cuts through the body"]),
    ("strong essential with RK", scene(discretization={"approximation": "rk", "essential": "strong"}),
     ["essential", "rk"]),
    ("rotation centre without rotation", free(initial={"center": [0.0, 0.0]}), ["initial.center", "angular_velocity"]),
    ("warning above limit", scene(control={"energy_warning": 0.1, "energy_limit": 0.05}),
     ["control.energy_warning", "control.energy_limit"]),
    ("checkpoints without a directory", scene(output={"checkpoint_every": 10}), ["output.checkpoint_every"]),
    ("empty output.dir", scene(output={"dir": ""}), ["output.dir"]),
    ("name that climbs out of output.dir", scene(scene__name="../x"), ["scene.name"]),
    ("gauss integration in a run", scene(discretization={"integration": "gauss"}), ["integration", "gauss"]),
    ("RK with a fixed end",
     free(discretization={"approximation": "rk"}, boundary=[{"type": "fixed", "where": {"axis": "x", "value": 0.0}}]),
     ["boundary[0]", "rk"]),
]

# -- hung before -------------------------------------------------------------------------------
HANGS = [
    ("box thinner than its spacing", scene(geometry__upper=[0.1, 2e-8], geometry__spacing=2.5e-3),
     ["geometry.spacing", "smallest extent"]),
    ("end_time of 1e8 steps", free(scene__end_time=10.0, geometry__upper=[0.1, 0.02], geometry__spacing=5e-4),
     ["control.max_steps", "scene.end_time"]),
    ("safety 1e-9", scene(control={"safety": 1e-9}), ["control.max_steps", "control.safety"]),
]

# -- raw Python errors or unnamed refusals before -----------------------------------------------
RAW = [
    ("E beyond a double", scene(material__E=10 ** 400), ["material.E", "double"]),
    ("spacing of 2e10 particles", free(geometry__upper=[100.0, 100.0], geometry__spacing=7e-4),
     ["geometry.spacing", "GiB"]),
    ("scene name with a slash", scene(scene__name="a/b"), ["scene.name"]),
    ("scene name with a NUL byte", scene(scene__name="a\x00b"), ["scene.name"]),
    ("E of 1e300", scene(material__E=1e300), ["material.E", "1e+16"]),
    ("density of 1e-300", scene(material__density=1e-300), ["material.density", "1e-06"]),
    ("Johnson-Cook eps_dot0 1e-30",
     free(scene__effects=["plasticity", "rate_dependence"],
          material={"model": "johnson_cook", "density": 7800.0, "E": 2e11, "nu": 0.3, "A": 4e8, "B": 1e8,
                    "n": 0.3, "C": 0.01, "eps_dot0": 1e-30}),
     ["material.eps_dot0", "1e-06"]),
    ("wall through the body", scene(boundary=[{"type": "rigid_wall", "point": [0.05, 0.0], "normal": [1.0, 0.0]}]),
     ["boundary[0]", "cuts the body"]),
    ("wall normal away from the body",
     scene(boundary=[{"type": "rigid_wall", "point": [0.0, 0.0], "normal": [-1.0, 0.0]}]),
     ["boundary[0].normal", "behind the wall"]),
    ("two walls closer than the body is long",
     scene(boundary=[{"type": "rigid_wall", "point": [0.0, 0.0], "normal": [1.0, 0.0]},
                     {"type": "rigid_wall", "point": [0.05, 0.0], "normal": [-1.0, 0.0]}]),
     ["boundary[1]", "cuts the body"]),
]

# -- passed by spg check before -----------------------------------------------------------------
CHECK_MISSES = [
    ("body behind a wall", scene(boundary=[{"type": "rigid_wall", "point": [0.2, 0.0], "normal": [1.0, 0.0]}]),
     ["boundary[0].normal", "behind"]),
    ("spacing larger than the body", scene(geometry__spacing=0.05), ["geometry.spacing"]),
    ("empty where selection",
     free(boundary=[{"type": "fixed", "where": {"axis": "x", "value": 0.5}}]), ["boundary[0].where.value", "misses"]),
    ("symmetry plane beside the body",
     free(scene__effects=["symmetry"], boundary=[{"type": "symmetry", "plane": "y", "position": -0.01}]),
     ["boundary[0].position", "misses the body"]),
]

CASES = SILENT + HANGS + RAW + CHECK_MISSES


@pytest.mark.parametrize("name, d, words", CASES, ids=[c[0] for c in CASES])
def test_refused_before_any_step_naming_the_key(name, d, words):
    refused(d, words)


@pytest.mark.parametrize("name, d, words", CASES, ids=[c[0] for c in CASES])
def test_spg_check_and_spg_run_give_the_same_verdict(name, d, words, tmp_path, capsys):
    """Written as a TOML file, each case is refused by ``spg check`` and by ``spg run`` (exit 2,
    the same message)."""
    tomli_w = pytest.importorskip("tomli_w")
    if "\x00" in repr(d):
        pytest.skip("TOML cannot hold a NUL byte in a string")
    path = tmp_path / "s.toml"
    try:
        path.write_bytes(tomli_w.dumps(d).encode())
    except (TypeError, ValueError, OverflowError):
        pytest.skip("not representable in TOML")
    msgs = []
    for cmd in ("check", "run"):
        assert main([cmd, str(path)]) == 2
        err = capsys.readouterr().err
        msgs.append(err.split("error: ", 1)[1])
    assert msgs[0] == msgs[1]


# -- files ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["garbage", "empty", "binary", "unknown_extension", "directory", "degenerate",
                                  "one_point_cell"])
def test_bad_mesh_files_are_refused_naming_geometry_file(kind, tmp_path):
    p = tmp_path / "m.msh"
    if kind == "garbage":
        p.write_text("this is not a mesh\n$Nodes\n1 2 3\n")
    elif kind == "empty":
        p.write_bytes(b"")
    elif kind == "binary":
        p = tmp_path / "m.vtu"
        p.write_bytes(bytes(range(256)) * 8)
    elif kind == "unknown_extension":
        p = tmp_path / "m.xyz123"
        p.write_text("1 2 3\n")
    elif kind == "directory":
        p = tmp_path / "d.msh"
        p.mkdir()
    elif kind == "degenerate":  # a triangle 1e-9 high: hung before (a stable step of 1e-9 of the others)
        p = tmp_path / "m.vtu"
        tri_mesh(p, height=1e-9)
    elif kind == "one_point_cell":
        p = tmp_path / "m.vtu"
        meshio.write_points_cells(str(p), np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
                                  [("triangle", np.array([[0, 1, 5]]))])
    d = free(geometry={"shape": "mesh", "file": str(p)})
    refused(d, ["geometry.file"])


def test_scene_files_that_are_not_scenes(tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes("[scene]\nname = 'caf\xe9'\n".encode("latin-1"))
    with pytest.raises(spg.InputError, match="UTF-8"):
        spg.Scene.from_toml(bad)
    with pytest.raises(spg.InputError, match="directory"):
        spg.Scene.from_toml(tmp_path)
    with pytest.raises(spg.InputTypeError, match="path"):
        spg.Scene.from_toml(None)
    with pytest.raises(spg.InputError, match="does not exist"):
        spg.Scene.from_toml(tmp_path / "nope.toml")


def test_output_paths_that_cannot_be_used(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    sc = spg.Scene.from_dict(scene(output={"dir": str(f)}))
    with pytest.raises(spg.InputError, match="output.dir.*not a directory"):
        sc.build()
    sc = spg.Scene.from_dict(scene(output={"dir": str(f / "sub")}))
    with pytest.raises(spg.InputError, match="output.dir.*cannot be created"):
        sc.build()
    sc = spg.Scene.from_dict(scene())
    with pytest.raises(spg.InputError, match="--out"):
        sc.build(str(f))


# -- runs that must be sane ----------------------------------------------------------------------
@pytest.mark.runs
def test_very_soft_body_runs_and_ends_on_end_time():
    """E = 1 Pa (inside the bounds): the stable step is far longer than end_time; the one step is
    shortened to end on end_time (before, it overshot it 38 000-fold)."""
    d = free(material__E=1.0, material__density=1000.0, scene__end_time=5e-6)
    res = spg.Scene.from_dict(d).run(progress=False)
    f = res.final
    assert f.time == pytest.approx(5e-6, rel=1e-12)
    assert np.all(np.isfinite(f.x)) and np.all(f.J > 0)
    assert res.history.energy_error.abs().max() < 0.02


@pytest.mark.runs
def test_last_step_lands_on_end_time():
    d = scene(scene__end_time=1.234567e-5)
    res = spg.Scene.from_dict(d).run(progress=False)
    assert res.final.time == pytest.approx(1.234567e-5, rel=1e-12)
    assert res.history.time.iloc[-1] == pytest.approx(1.234567e-5, rel=1e-12)


# -- checkpoints ---------------------------------------------------------------------------------
#: an end time of a few dozen steps (the stable step of BASE is about 5e-6 s)
LONG = 2e-4
def _checkpointed(tmp_path, **changes):
    d = scene(output={"dir": str(tmp_path), "checkpoint_every": 5}, scene__end_time=LONG, **changes)
    spg.Scene.from_dict(d).run(progress=False, max_steps=12)
    return d


@pytest.mark.runs
@pytest.mark.parametrize("change, words", [
    (dict(material__E=2e8), ["another scene"]),
    (dict(geometry__spacing=0.005), ["another scene"]),
    (dict(scene__end_time=1e-9), ["scene.end_time", "past"]),
])
def test_resume_into_another_scene_is_refused(tmp_path, change, words):
    d = _checkpointed(tmp_path)
    d2 = copy.deepcopy(d)
    for k, v in change.items():
        t, key = k.split("__")
        d2[t][key] = v
    with pytest.raises(spg.InputError) as info:
        spg.Scene.from_dict(d2).run(progress=False, resume=True)
    for w in words + ["without --resume"]:
        assert w in str(info.value), (w, str(info.value))


@pytest.mark.runs
@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty", "foreign", "list"])
def test_damaged_checkpoints_are_refused_naming_the_file(tmp_path, damage):
    d = _checkpointed(tmp_path)
    ck = tmp_path / "checkpoint.pkl"
    raw = ck.read_bytes()
    ck.write_bytes({"garbage": b"\x00garbage" * 50, "truncated": raw[: len(raw) // 2], "empty": b"",
                    "foreign": pickle.dumps({"a": 1}), "list": pickle.dumps([1, 2, 3])}[damage])
    with pytest.raises(spg.InputError) as info:
        spg.Scene.from_dict(d).run(progress=False, resume=True)
    assert "checkpoint.pkl" in str(info.value) and "without --resume" in str(info.value)


@pytest.mark.runs
def test_resume_continues_bit_identically(tmp_path):
    d = _checkpointed(tmp_path)
    a = spg.Scene.from_dict(d).run(progress=False, resume=True)
    b = spg.Scene.from_dict(scene(scene__end_time=LONG)).run(progress=False)
    assert np.array_equal(a.final.x, b.final.x)


# -- output a user can rely on ------------------------------------------------------------------
@pytest.mark.runs
def test_stress_is_written_as_a_full_tensor(tmp_path):
    d = scene(output={"dir": str(tmp_path), "every": 1e-5})
    spg.Scene.from_dict(d).run(progress=False)
    m = meshio.read(tmp_path / "h_00001.vtu")
    s = m.point_data["stress"]
    assert s.shape[1] == 9
    # plane strain: the out-of-plane normal stress is there, the out-of-plane shears are zero
    assert np.abs(s[:, [2, 5, 6, 7]]).max() == 0.0 and np.abs(s[:, 8]).max() > 0.0
    assert m.point_data["velocity"].shape[1] == 3


@pytest.mark.runs
def test_cli_run_in_a_pipe_prints_progress_and_a_summary(tmp_path, capsys):
    tomli_w = pytest.importorskip("tomli_w")
    d = scene(control={"progress_every": 1e-9}, scene__end_time=2e-5)
    path = tmp_path / "s.toml"
    path.write_bytes(tomli_w.dumps(d).encode())
    assert main(["run", str(path)]) == 0
    cap = capsys.readouterr()
    assert "particles" in cap.err and "steps" in cap.err and "estimates" in cap.err
    assert "[h] step" in cap.err  # progress lines although stderr is not a terminal
    assert "nothing written (no output.dir and no --out)" in cap.out
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 0
    assert "wrote" in capsys.readouterr().out and (tmp_path / "o" / "history.csv").exists()
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    assert (tmp_path / "o" / "energy.png").stat().st_size > 0


def test_spg_check_prints_the_estimate(tmp_path, capsys):
    tomli_w = pytest.importorskip("tomli_w")
    path = tmp_path / "s.toml"
    path.write_bytes(tomli_w.dumps(scene()).encode())
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "ok" in out and "about 33 particles" in out and "steps" in out


def test_estimate_counts_the_particles_the_build_makes():
    """The estimate's particle count is the built cloud's for the built-in shapes (box, cylinder)."""
    from spg.geometry.shapes import SHAPES, build_cloud

    for d in (scene(), scene(geometry__spacing=0.003),
              scene(scene__dim=3, geometry={"shape": "cylinder", "radius": 3.2e-3, "length": 32.4e-3,
                                            "sector": "quarter", "spacing": 0.53e-3}),
              scene(scene__dim=3, geometry={"shape": "cylinder", "radius": 1.0, "length": 2.0, "spacing": 0.3})):
        sc = spg.Scene.from_dict({k: v for k, v in d.items() if k not in ("boundary", "initial")} |
                                 {"scene": d["scene"] | {"effects": []}})
        est = SHAPES.get(sc.geometry["shape"]).estimate(sc.geometry, sc.dim)
        assert est["particles"] == build_cloud(sc.geometry, sc.dim).n
