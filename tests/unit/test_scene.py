"""Scenes: validation messages (each refused input names the key, the value and what is
allowed), the shipped scene files, the shape builders and the console entry."""
import glob
import os

import meshio
import numpy as np
import pytest

import spg
from tests.unit.scene_changes import with_changes
from spg.scene.cli import main
from spg.scene import build_cloud, disk

SCENES = sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "..", "verification", "scenes", "*.toml")))

BASE = {
    "scene": {"name": "t", "dim": 2, "end_time": 1e-4, "effects": []},
    "geometry": {"shape": "box", "lower": [0.0, 0.0], "upper": [0.1, 0.02], "spacing": 0.01},
    "material": {"model": "elastic", "density": 1000.0, "E": 1e8, "nu": 0.3},
    "initial": {"velocity": [1.0, 0.0]},
}


def scene(**changes):
    """BASE with changes (:func:`tests.unit.scene_changes.with_changes`)."""
    return with_changes(BASE, **changes)


WALL = [{"type": "rigid_wall", "point": [0.0, 0.0], "normal": [1.0, 0.0]}]

BAD = [
    # (changes, exception, words the message must contain)
    (dict(extra={"a": 1}), spg.InputError, ["unknown table", "extra", "allowed"]),
    (dict(scene__colour="red"), spg.InputError, ["[scene]", "colour", "allowed"]),
    (dict(geometry__radius=1.0), spg.InputError, ["box", "radius"]),
    (dict(scene__effects=["plasticity", "magic"]), spg.InputError, ["scene.effects", "magic", "contact"]),
    (dict(scene__effects="contact"), spg.InputTypeError, ["scene.effects", "list"]),
    (dict(material__E=None), spg.InputError, ["[material]", "missing", "E"]),
    (dict(material=None), spg.InputError, ["missing table", "material"]),
    (dict(geometry__spacing=None), spg.InputError, ["missing", "spacing"]),
    (dict(scene__dim="2"), spg.InputError, ["scene.dim", "'2'", "2 (plane strain) or 3"]),
    (dict(scene__dim=4), spg.InputError, ["scene.dim", "4", "2 (plane strain) or 3"]),
    (dict(material__E="stiff"), spg.InputTypeError, ["material.E", "stiff", "real number"]),
    (dict(material__E=0.0), spg.InputError, ["material.E", "0.0", ">= 1e-06"]),
    (dict(material__E=-5.0), spg.InputError, ["material.E", "-5.0", ">= 1e-06"]),
    (dict(material__nu=0.5), spg.InputError, ["material.nu", "0.5", "< 0.5"]),
    (dict(material__nu=-1.0), spg.InputError, ["material.nu", "-1.0", "> -1"]),
    (dict(material__density=0.0), spg.InputError, ["material.density", "0.0", ">= 1e-06"]),
    (dict(scene__end_time=0.0), spg.InputError, ["scene.end_time", "0.0", "> 0"]),
    (dict(scene__end_time=-1.0), spg.InputError, ["scene.end_time", "-1.0", "> 0"]),
    (dict(geometry__spacing=0.0), spg.InputError, ["geometry.spacing", "0.0", "> 0"]),
    (dict(geometry__spacing=-0.01), spg.InputError, ["geometry.spacing", "-0.01", "> 0"]),
    (dict(geometry__lower=[0.0]), spg.InputTypeError, ["geometry.lower", "2 numbers"]),
    (dict(material__model="rubber"), spg.InputError, ["material.model", "rubber", "johnson_cook"]),
    (dict(discretization={"integration": "magic"}), spg.InputError, ["integration", "magic", "scni"]),
    (dict(discretization={"colour": 1}), spg.InputError, ["[discretization]", "colour", "allowed"]),
    (dict(discretization={"reset": {"stretch": 0.9}}), spg.InputError, ["reset.stretch", "0.9", "> 1"]),
    (dict(discretization={"stabilization_modulus": "secant"}), spg.InputError,
     ["stabilization_modulus", "secant", "tangent"]),
    (dict(discretization={"stabilization_stress": "material", "stabilization_modulus": "tangent"}), spg.InputError,
     ["stabilization_modulus", "'tangent'", "stabilization_stress = 'elastic'", "'material'"]),
    (dict(boundary=WALL), spg.InputError, ["rigid_wall", "contact", "scene.effects"]),
    (dict(scene__effects=["contact"], boundary=[{"type": "rigid_wall", "point": [0.0, 0.0], "normal": [0.0, 0.0]}]),
     spg.InputError, ["boundary[0].normal", "[0.0, 0.0]", "non-zero length"]),
    (dict(scene__effects=["contact"], boundary=[dict(WALL[0], friction=0.3)]), spg.InputError,
     ["friction", "0.3", "'friction' in scene.effects"]),
    (dict(scene__effects=["contact"], boundary=[{"type": "rigid_wall", "point": [0.0, 0.0]}]), spg.InputError,
     ["missing", "normal"]),
    (dict(boundary=[{"type": "glue"}]), spg.InputError, ["boundary[0].type", "glue", "rigid_wall"]),
    (dict(boundary=[{"type": "symmetry", "plane": "x"}]), spg.InputError, ["symmetry", "scene.effects"]),
    (dict(scene__effects=["symmetry"], boundary=[{"type": "symmetry", "plane": "z"}]), spg.InputError,
     ["boundary[0].plane", "'z'", "['x', 'y']"]),
    (dict(boundary=[{"type": "velocity", "where": {"axis": "x", "value": 0.0}, "velocity": [1.0, 0.0],
                     "components": ["q"]}]), spg.InputError, ["components", "'q'", "['x', 'y']"]),
    (dict(body_force={"acceleration": [0.0, -9.81]}), spg.InputError, ["body_force", "scene.effects"]),
    (dict(scene__effects=["plasticity"]), spg.InputError, ["LinearElastic", "plasticity", "supported"]),
    (dict(material={"model": "j2", "density": 1000.0, "E": 1e8, "nu": 0.3, "yield_stress": 1e6, "hardening": 0.0}),
     spg.InputError, ["j2", "plasticity", "scene.effects"]),
    (dict(scene__effects=["plasticity"], material={"model": "johnson_cook", "density": 1000.0, "E": 1e8, "nu": 0.3,
                                                   "A": 1e6, "B": 1e6, "n": 0.3, "C": 0.02}),
     spg.InputError, ["material.C", "0.02", "rate_dependence"]),
    (dict(scene__effects=["plasticity"], material={"model": "j2", "density": 1000.0, "E": 1e8, "nu": 0.3,
                                                   "yield_stress": 1e6}), spg.InputError, ["missing", "hardening"]),
    (dict(scene__effects=["plasticity", "thermal_softening"],
          material={"model": "johnson_cook", "density": 1000.0, "E": 1e8, "nu": 0.3, "A": 1e6, "B": 1e6, "n": 0.3}),
     spg.InputError, ["thermal_softening", "heat_capacity"]),
    (dict(initial__temperature=300.0), spg.InputError, ["initial.temperature", "thermal_softening"]),
    (dict(geometry={"shape": "mesh", "file": "/nonexistent/bar.vtu"}), spg.InputError,
     ["geometry.file", "/nonexistent/bar.vtu", "does not exist"]),
    (dict(geometry={"shape": "cylinder", "radius": 1.0, "length": 1.0, "spacing": 0.5}), spg.InputError,
     ["cylinder", "dim = 3"]),
    (dict(geometry__shape="sphere"), spg.InputError, ["geometry.shape", "sphere", "box"]),
    (dict(output={"every": -1.0}), spg.InputError, ["output.every", "-1.0", "> 0"]),
    (dict(output={"fields": ["pressure"]}), spg.InputError, ["output.fields", "pressure", "displacement"]),
]


@pytest.mark.parametrize("changes,exc,words", BAD, ids=[",".join(c) for c, _, _ in BAD])
def test_bad_scene_is_refused_with_a_message(changes, exc, words):
    with pytest.raises(exc) as info:
        spg.Scene.from_dict(scene(**changes))
    msg = str(info.value)
    for w in words:
        assert w in msg, (w, msg)


def test_bad_scene_fails_before_any_work(monkeypatch):
    # validation must not build particles: a failing build would mean work was done
    import spg.scene.scene as sc

    def boom(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("built particles before validation finished")

    monkeypatch.setattr(sc, "build_cloud", boom)
    with pytest.raises(spg.InputError):
        spg.Scene.from_dict(scene(material__nu=0.7))
    spg.Scene.from_dict(scene())  # a good scene validates without building either


def test_good_base_scene_runs():
    res = spg.Scene.from_dict(scene()).run(progress=False)
    assert list(res.history.columns) == ["time", "dt", "kinetic", "internal", "plastic_work", "stabilization",
                                         "external_work", "contact_work", "reset_work", "energy_error"]
    f = res.final
    n = f.X.shape[0]
    assert f.x.shape == f.u.shape == f.v.shape == (n, 2) and f.mass.shape == (n,)
    assert f.stress.shape == (n, 2, 2) and f.J.shape == (n,)
    assert res.steps > 0 and res.wall_time > 0 and res.resets == 0
    # momentum of the uniform initial velocity is kept (rigid translation)
    assert np.allclose(f.mass @ f.v, [f.mass.sum(), 0.0], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("path", SCENES, ids=[os.path.basename(p) for p in SCENES])
def test_shipped_scenes_validate(path):
    s = spg.Scene.from_toml(path)
    assert s.end_time > 0
    assert main(["check", path]) == 0


def test_shipped_scene_set_is_complete():
    names = {os.path.basename(p) for p in SCENES}
    assert {"taylor_a.toml", "elastic_wave.toml", "spinning_body.toml", "elastic_bar_wall.toml"} <= names


def test_cli_check_reports_errors(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text('[scene]\ndim = 2\nend_time = 1.0\n[geometry]\nshape = "box"\nlower = [0.0, 0.0]\n'
                 'upper = [1.0, 1.0]\nspacing = 0.5\n[material]\nmodel = "elastic"\ndensity = 1.0\nE = -1.0\nnu = 0.3\n')
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    assert "material.E" in err and "-1.0" in err
    assert main(["check", str(tmp_path / "missing.toml")]) == 2


def test_cli_run_writes_output(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[scene]\nname = "tiny"\ndim = 2\nend_time = 2e-5\n[geometry]\nshape = "box"\nlower = [0.0, 0.0]\n'
                 'upper = [0.1, 0.02]\nspacing = 0.01\n[material]\nmodel = "elastic"\ndensity = 1000.0\nE = 1e8\n'
                 'nu = 0.3\n[initial]\nvelocity = [1.0, 0.0]\n[output]\nevery = 1e-5\n')
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--quiet"]) == 0
    assert (out / "history.csv").exists() and (out / "tiny.pvd").exists()
    frames = sorted(out.glob("tiny_*.vtu"))
    assert len(frames) >= 2
    m = meshio.read(frames[-1])
    assert {"displacement", "velocity", "stress", "J"} <= set(m.point_data)
    assert "plastic_strain" not in m.point_data  # elastic scene: no plastic field


def test_cylinder_meshes_cover_the_disk():
    # O-grid: the cells tile the inscribed polygon of the arc nodes exactly (2k arc segments per
    # quarter, k = round(pi R / (4 h))): area = n/2 R^2 sin(2 pi / n) per full turn, to round-off.
    R, h = 1.0, 0.25
    k = round(np.pi * R / (4 * h))
    for sector, frac in (("quarter", 0.25), ("full", 1.0)):
        p, q = disk(R, h, sector)
        x, y = p[q].transpose(2, 0, 1)
        area = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
        assert np.all(area > 0)  # counter-clockwise, none degenerate
        n = 8 * k
        assert np.isclose(area.sum(), frac * 0.5 * n * R * R * np.sin(2 * np.pi / n), rtol=1e-12)
        assert np.isclose(np.hypot(*p.T).max(), R)
    cloud = build_cloud({"shape": "cylinder", "radius": R, "length": 2.0, "spacing": h, "sector": "quarter"}, 3)
    n = 8 * k
    assert np.isclose(cloud.total_volume, 0.25 * 0.5 * n * R * R * np.sin(2 * np.pi / n) * 2.0, rtol=1e-12)
    assert cloud.X[:, 2].min() == 0.0 and np.isclose(cloud.X[:, 2].max(), 2.0)


def test_mesh_geometry(tmp_path):
    c = spg.ParticleCloud.grid([0, 0], [2.0, 1.0], (4, 2))
    f = tmp_path / "m.vtu"
    meshio.Mesh(np.column_stack([c.X, np.zeros(c.n)]), [("quad", c.cells)]).write(f)
    d = scene(geometry={"shape": "mesh", "file": str(f), "scale": 0.05})
    job = spg.Scene.from_dict(d).build()
    assert np.isclose(job.body.cloud.total_volume, 2.0 * 0.05 * 0.05)
