"""Scenes: a TOML (or dict) description of an explicit run -> validated objects -> a run.

>>> scene = spg.Scene.from_toml("verification/scenes/elastic_wave.toml")
>>> result = scene.run()
>>> result.history[["time", "kinetic", "energy_error"]]

SI units throughout. Tables and keys (unknown keys, unknown effects, missing fields, wrong
types and out-of-range values are refused before any work, with a message naming the key,
the value and what is allowed):

``[scene]``: ``name`` (str), ``dim`` (2 = plane strain | 3), ``end_time`` (> 0), ``effects``
(list of :data:`EFFECTS`; ``"elasticity"`` is implied).

``[geometry]``: ``shape`` = "box" (``lower``, ``upper``) | "cylinder" (``radius``, ``length``;
axis z, base at z = 0; ``sector`` = "full" | "quarter"; 3D) | "mesh" (``file`` read by meshio,
``scale``); ``spacing`` (> 0, box and cylinder: structured quad / hex mesh, an O-grid of the
disk for the cylinder); optional ``jitter``, ``seed``, ``cell`` ("quad"/"hex" default, "tri"
or "tet" for boxes).

``[discretization]``: the keys of :class:`spg.Options`, ``stabilization_stress`` =
"elastic" (default) | "material" (the two readings of the stabilization, see :mod:`spg.explicit.body`),
``stabilization_modulus`` = "tangent" (default) | "elastic" (reading "elastic" only) and
``reset`` (table: the keys of :class:`spg.explicit.integrator.ResetTrigger`).

``[material]``: ``model`` = "elastic" | "j2" | "johnson_cook"; ``density``, ``E``, ``nu``;
j2: ``yield_stress``, ``hardening``; johnson_cook: ``A``, ``B``, ``n``, ``C``, ``eps_dot0``,
``m``, ``T_room``, ``T_melt``, ``heat_capacity``, ``taylor_quinney``.

``[initial]``: ``velocity`` (vector), ``angular_velocity`` (vector; 2D a scalar) about
``center``, ``temperature``.

``[[boundary]]``: ``type`` = "rigid_wall" (``point``, ``normal`` into the body, ``friction``)
| "symmetry" (``plane`` = "x" | "y" | "z", optional ``position``, default 0) | "velocity"
(``where`` = {axis, value}, ``velocity``, optional ``components``) | "fixed" (``where``).

``[body_force]``: ``acceleration`` (vector, m/s^2).

``[output]``: ``dir`` (without it nothing is written), ``every`` (time), ``fields``,
``checkpoint_every`` (steps).

``[control]``: ``energy_limit`` (0.05), ``energy_warning`` (0.02), ``dt_every`` (300),
``safety`` (:data:`spg.explicit.integrator.SAFETY`, 0.8: why in its docstring).

Effects: ``elasticity`` (implied), ``plasticity``, ``rate_dependence``,
``thermal_softening``, ``contact``, ``friction``, ``symmetry``, ``body_force``. Only what a
scene names is built; a scene that uses something it did not name (a wall without
``contact``, friction > 0 without ``friction``, a symmetry plane without ``symmetry``, a
body force without ``body_force``, a Johnson-Cook rate term C > 0 without
``rate_dependence``, a plastic model without ``plasticity``) or names an effect its material
cannot supply is refused.
"""
from __future__ import annotations

import copy
import numbers
import os
import tomllib

import numpy as np

from ..explicit.body import DEFAULT_STAB_READING, STAB_MODULI, STAB_READINGS, Body, resolve_stabilization
from ..explicit.conditions import Prescribed, RigidWall, select
from ..explicit.integrator import SAFETY, ResetTrigger
from ..core.errors import InputError, InputTypeError
from ..explicit.job import Job
from ..materials import EFFECTS as MATERIAL_EFFECTS, J2Plasticity, JohnsonCook, LinearElastic
from ..core.options import Options
from ..explicit.output import FIELDS, SeriesWriter
from ..geometry.particles import ParticleCloud

EFFECTS = ("elasticity", "plasticity", "rate_dependence", "thermal_softening", "contact", "friction",
           "symmetry", "body_force")

TABLES = {
    "scene": {"name", "dim", "end_time", "effects"},
    "geometry": {"shape", "lower", "upper", "radius", "length", "sector", "file", "scale", "spacing", "jitter",
                 "seed", "cell"},
    "discretization": set(Options().to_dict()) | {"stabilization_stress", "stabilization_modulus", "reset"},
    "material": {"model", "density", "E", "nu", "yield_stress", "hardening", "A", "B", "n", "C", "eps_dot0", "m",
                 "T_room", "T_melt", "heat_capacity", "taylor_quinney"},
    "initial": {"velocity", "angular_velocity", "center", "temperature"},
    "boundary": None,  # array of tables, checked per type
    "body_force": {"acceleration"},
    "output": {"dir", "every", "fields", "checkpoint_every"},
    "control": {"energy_limit", "energy_warning", "dt_every", "safety"},
}
REQUIRED_TABLES = ("scene", "geometry", "material")
BOUNDARY_KEYS = {
    "rigid_wall": ({"type", "point", "normal", "friction"}, {"point", "normal"}),
    "symmetry": ({"type", "plane", "position"}, {"plane"}),
    "velocity": ({"type", "where", "velocity", "components"}, {"where", "velocity"}),
    "fixed": ({"type", "where"}, {"where"}),
}
MODELS = {
    "elastic": ({"model", "density", "E", "nu"}, set()),
    "j2": ({"model", "density", "E", "nu", "yield_stress", "hardening"}, {"yield_stress", "hardening"}),
    "johnson_cook": ({"model", "density", "E", "nu", "A", "B", "n", "C", "eps_dot0", "m", "T_room", "T_melt",
                      "heat_capacity", "taylor_quinney"}, {"A", "B", "n"}),
}
AXES = {"x": 0, "y": 1, "z": 2}


# -- checking helpers ----------------------------------------------------------------------------
def _fail(key, value, allowed, cls=InputError):
    raise cls(f"{key} = {value!r} is not allowed: {allowed}")


def _real(key, value, lo=None, lo_open=False, hi=None, hi_open=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        _fail(key, value, "expected a real number", InputTypeError)
    v = float(value)
    if not np.isfinite(v):
        _fail(key, value, "expected a finite number")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        _fail(key, value, f"expected a number {'>' if lo_open else '>='} {lo}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        _fail(key, value, f"expected a number {'<' if hi_open else '<='} {hi}")
    return v


def _int(key, value, lo=None):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        _fail(key, value, "expected an integer", InputTypeError)
    if lo is not None and value < lo:
        _fail(key, value, f"expected an integer >= {lo}")
    return int(value)


def _str(key, value, allowed=None):
    if not isinstance(value, str):
        _fail(key, value, f"expected a string{'' if allowed is None else ' out of ' + str(list(allowed))}",
              InputTypeError)
    if allowed is not None and value not in allowed:
        _fail(key, value, f"expected one of {list(allowed)}")
    return value


def _vector(key, value, n):
    if not isinstance(value, (list, tuple)) or len(value) != n:
        _fail(key, value, f"expected a list of {n} numbers", InputTypeError)
    return np.array([_real(f"{key}[{i}]", v) for i, v in enumerate(value)])


def _table(d, name):
    t = d.get(name, {})
    if not isinstance(t, dict):
        _fail(f"[{name}]", t, "expected a table", InputTypeError)
    return t


def _keys(table, name, allowed, required=()):
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise InputError(f"[{name}]: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    missing = [k for k in required if k not in table]
    if missing:
        raise InputError(f"[{name}]: missing key(s) {missing} (required: {list(required)})")


# -- geometry ------------------------------------------------------------------------------------
def quarter_disk(radius: float, spacing: float):
    """Structured quad O-grid of the quarter disk x, y >= 0 (points (n, 2), quads (E, 4)).

    A central square of side R/2 with ``k x k`` cells and one outer block of ``2k x m`` cells
    whose radial lines join the square's outer edges to the arc (``k`` from the arc length,
    ``m`` from the radial gap).
    """
    R = radius
    k = max(1, int(round(np.pi * R / (4.0 * spacing))))
    s = 0.5 * R
    m = max(1, int(round((R - s * 1.2) / spacing)))
    pts, index = [], {}

    def node(key, xy):
        if key not in index:
            index[key] = len(pts)
            pts.append(xy)
        return index[key]

    sq = np.empty((k + 1, k + 1), dtype=np.int64)
    for i in range(k + 1):
        for j in range(k + 1):
            sq[i, j] = node(("s", i, j), (s * i / k, s * j / k))
    # outer block: boundary parameter t = 0..2k along the square edge x = s (up) then y = s (left)
    ring = np.empty((2 * k + 1, m + 1), dtype=np.int64)
    for t in range(2 * k + 1):
        if t <= k:
            inner, key = (s, s * t / k), ("s", k, t)
        else:
            inner, key = (s * (2 * k - t) / k, s), ("s", 2 * k - t, k)
        th = 0.5 * np.pi * t / (2 * k)
        outer = (R * np.cos(th), R * np.sin(th))
        for j in range(m + 1):
            if j == 0:
                ring[t, j] = index[key]
            else:
                a = j / m
                ring[t, j] = node(("r", t, j), ((1 - a) * inner[0] + a * outer[0], (1 - a) * inner[1] + a * outer[1]))
    cells = []
    for i in range(k):
        for j in range(k):
            cells.append((sq[i, j], sq[i + 1, j], sq[i + 1, j + 1], sq[i, j + 1]))
    for t in range(2 * k):
        for j in range(m):
            cells.append((ring[t, j], ring[t, j + 1], ring[t + 1, j + 1], ring[t + 1, j]))
    return np.array(pts, dtype=float), np.array(cells, dtype=np.int64)


def disk(radius: float, spacing: float, sector: str):
    """Quad O-grid of the full disk or the quarter disk (points, quads)."""
    p, c = quarter_disk(radius, spacing)
    if sector == "quarter":
        return p, c
    allp, allc = [], []
    off = 0
    for q in range(4):
        th = 0.5 * np.pi * q
        Rm = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        allp.append(p @ Rm.T)
        allc.append(c + off)
        off += p.shape[0]
    P = np.vstack(allp)
    C = np.vstack(allc)
    key = np.round(P / (1e-9 * radius)).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    return P[first], inv[C]


def extrude(points2, quads, length: float, spacing: float):
    """Hexahedra by extruding a quad mesh along z from 0 to ``length``."""
    nz = max(1, int(round(length / spacing)))
    n = points2.shape[0]
    z = np.linspace(0.0, length, nz + 1)
    P = np.vstack([np.column_stack([points2, np.full(n, zk)]) for zk in z])
    H = []
    for k in range(nz):
        b, t = quads + k * n, quads + (k + 1) * n
        H.append(np.hstack([b, t]))
    return P, np.vstack(H)


def build_cloud(geo: dict, dim: int) -> ParticleCloud:
    shape = geo["shape"]
    jitter, seed = geo.get("jitter", 0.0), geo.get("seed", 0)
    if shape == "box":
        lo, hi = geo["lower"], geo["upper"]
        n = np.maximum(1, np.round((hi - lo) / geo["spacing"]).astype(int))
        cell = geo.get("cell") or ("quad" if dim == 2 else "hex")
        return ParticleCloud.grid(lo, hi, n, jitter=jitter, seed=seed, cell=cell)
    if shape == "cylinder":
        p2, q = disk(geo["radius"], geo["spacing"], geo.get("sector", "full"))
        P, H = extrude(p2, q, geo["length"], geo["spacing"])
        if jitter:
            P = _jitter_interior(P, H, "hex", jitter, seed, geo["spacing"])
        return ParticleCloud.from_arrays(P, H, "hex", orientation="any")
    import meshio

    mesh = meshio.read(geo["file"])
    mesh.points = mesh.points * geo.get("scale", 1.0)
    cloud = ParticleCloud.from_mesh(mesh)
    if cloud.dim != dim:
        raise InputError(f"geometry.file = {geo['file']!r} holds a {cloud.dim}D mesh but scene.dim = {dim}")
    return cloud


def _jitter_interior(P, cells, cell_type, jitter, seed, h):
    """Move the interior particles by up to ``jitter`` times their local spacing per axis (the
    shortest distance to another node of their cells, which on an O-grid is smaller than the
    nominal ``h`` near the axis). Particles of cells that become inverted or flat (quality below
    1e-3 of the undistorted cell's) are redrawn from the same generator, and after 20 rounds
    their amplitude shrinks, as in :meth:`spg.ParticleCloud.grid`; deterministic for a seed."""
    from ..geometry.particles import _QUALITY_MIN, _REDRAW_ROUNDS, _RESAMPLE_ROUNDS, _SHRINK, _cell_quality

    cloud = ParticleCloud.from_arrays(P, cells, cell_type, orientation="any")
    N, d = P.shape
    inner = np.ones(N, dtype=bool)
    inner[cloud.boundary_particles] = False
    cells = np.asarray(cells)
    dist = np.linalg.norm(P[cells][:, :, None, :] - P[cells][:, None, :, :], axis=-1)
    dist[dist == 0.0] = np.inf
    hloc = np.full(N, np.inf)
    np.minimum.at(hloc, cells.reshape(-1), dist.min(axis=2).reshape(-1))
    rng = np.random.default_rng(seed)
    amplitude = np.where(inner, jitter, 0.0)
    off = rng.uniform(-1.0, 1.0, size=(N, d)) * (amplitude * hloc)[:, None]
    q0 = _cell_quality(P, cells, cell_type)
    sign = np.sign(q0)
    q = sign * _cell_quality(P + off, cells, cell_type)
    bad = np.flatnonzero(q < _QUALITY_MIN * np.abs(q0))
    rounds = 0
    while bad.size:
        nodes = np.unique(cells[bad])
        nodes = nodes[inner[nodes]]
        if rounds == _RESAMPLE_ROUNDS or nodes.size == 0:
            raise InputError(f"geometry.jitter = {jitter} keeps producing inverted or flat {cell_type} cells "
                             f"(e.g. cell {int(bad[0])}); use a smaller jitter")
        if rounds >= _REDRAW_ROUNDS:
            amplitude[nodes] *= _SHRINK
        off[nodes] = rng.uniform(-1.0, 1.0, size=(nodes.size, d)) * (amplitude[nodes] * hloc[nodes])[:, None]
        q = sign * _cell_quality(P + off, cells, cell_type)
        bad = np.flatnonzero(q < _QUALITY_MIN * np.abs(q0))
        rounds += 1
    return P + off


# -- the scene -----------------------------------------------------------------------------------
class Scene:
    """A validated scene (see the module docstring). Build with :meth:`from_toml` or
    :meth:`from_dict`; :meth:`run` builds the body and runs it."""

    def __init__(self, data: dict, source: str | None = None):
        self.raw = copy.deepcopy(data)
        self.source = source
        self._validate(self.raw)

    @classmethod
    def from_toml(cls, path) -> "Scene":
        path = os.fspath(path)
        if not os.path.exists(path):
            raise InputError(f"scene file {path!r} does not exist")
        with open(path, "rb") as fh:
            try:
                data = tomllib.load(fh)
            except tomllib.TOMLDecodeError as exc:
                raise InputError(f"scene file {path!r} is not valid TOML: {exc}") from None
        base = os.path.dirname(os.path.abspath(path))
        geo = data.get("geometry", {})
        if isinstance(geo, dict) and isinstance(geo.get("file"), str) and not os.path.isabs(geo["file"]):
            geo["file"] = os.path.join(base, geo["file"])
        return cls(data, source=path)

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        if not isinstance(d, dict):
            raise InputTypeError(f"a scene must be a dict of tables, got {type(d).__name__}")
        return cls(d)

    # -- validation ------------------------------------------------------------------------------
    def _validate(self, d):
        unknown = sorted(set(d) - set(TABLES))
        if unknown:
            raise InputError(f"unknown table(s) {unknown}; allowed: {sorted(TABLES)}")
        for t in REQUIRED_TABLES:
            if t not in d:
                raise InputError(f"missing table [{t}] (required: {list(REQUIRED_TABLES)})")
        sc = _table(d, "scene")
        _keys(sc, "scene", TABLES["scene"], ("dim", "end_time"))
        self.name = _str("scene.name", sc.get("name", "scene"))
        if sc["dim"] not in (2, 3) or isinstance(sc["dim"], bool):
            _fail("scene.dim", sc["dim"], "expected 2 (plane strain) or 3")
        self.dim = dim = int(sc["dim"])
        self.end_time = _real("scene.end_time", sc["end_time"], 0.0, lo_open=True)
        eff = sc.get("effects", [])
        if not isinstance(eff, list):
            _fail("scene.effects", eff, f"expected a list out of {list(EFFECTS)}", InputTypeError)
        for e in eff:
            if not isinstance(e, str) or e not in EFFECTS:
                _fail("scene.effects", e, f"expected effects out of {list(EFFECTS)}")
        self.effects = frozenset(eff) | {"elasticity"}

        # geometry
        g = _table(d, "geometry")
        _keys(g, "geometry", TABLES["geometry"], ("shape",))
        shape = _str("geometry.shape", g["shape"], ("box", "cylinder", "mesh"))
        geo = {"shape": shape}
        need = {"box": ("lower", "upper", "spacing"), "cylinder": ("radius", "length", "spacing"),
                "mesh": ("file",)}[shape]
        missing = [k for k in need if k not in g]
        if missing:
            raise InputError(f"[geometry] shape = {shape!r}: missing key(s) {missing}")
        extra = {"box": {"radius", "length", "sector", "file", "scale"},
                 "cylinder": {"lower", "upper", "file", "scale"},
                 "mesh": {"lower", "upper", "radius", "length", "sector", "spacing", "jitter", "seed", "cell"}}[shape]
        bad = sorted(extra & set(g))
        if bad:
            raise InputError(f"[geometry] shape = {shape!r} does not take {bad}")
        if shape == "box":
            geo["lower"] = _vector("geometry.lower", g["lower"], dim)
            geo["upper"] = _vector("geometry.upper", g["upper"], dim)
            k = np.flatnonzero(geo["upper"] <= geo["lower"])
            if k.size:
                _fail(f"geometry.upper[{k[0]}]", g["upper"][k[0]], f"expected > geometry.lower[{k[0]}] = {g['lower'][k[0]]}")
        elif shape == "cylinder":
            if dim != 3:
                raise InputError(f"[geometry] shape = 'cylinder' needs scene.dim = 3, got {dim}")
            geo["radius"] = _real("geometry.radius", g["radius"], 0.0, lo_open=True)
            geo["length"] = _real("geometry.length", g["length"], 0.0, lo_open=True)
            geo["sector"] = _str("geometry.sector", g.get("sector", "full"), ("full", "quarter"))
        else:
            f = _str("geometry.file", g["file"])
            if not os.path.exists(f):
                _fail("geometry.file", f, "the mesh file does not exist")
            geo["file"] = f
            geo["scale"] = _real("geometry.scale", g.get("scale", 1.0), 0.0, lo_open=True)
        if "spacing" in g:
            geo["spacing"] = _real("geometry.spacing", g["spacing"], 0.0, lo_open=True)
        if "jitter" in g:
            geo["jitter"] = _real("geometry.jitter", g["jitter"], 0.0, hi=0.5, hi_open=True)
        if "seed" in g:
            geo["seed"] = _int("geometry.seed", g["seed"], 0)
        if "cell" in g:
            allowed = {2: ("quad", "tri"), 3: ("hex", "tet")}[dim] if shape == "box" else (("hex",) if shape == "cylinder" else ())
            geo["cell"] = _str("geometry.cell", g["cell"], allowed)
        self.geometry = geo

        # discretization
        disc = dict(_table(d, "discretization"))
        _keys(disc, "discretization", TABLES["discretization"])
        self.stabilization_stress = _str("discretization.stabilization_stress",
                                         disc.pop("stabilization_stress", DEFAULT_STAB_READING), STAB_READINGS)
        modulus = disc.pop("stabilization_modulus", None)
        if modulus is not None:
            modulus = _str("discretization.stabilization_modulus", modulus, STAB_MODULI)
        self.stabilization_modulus = resolve_stabilization(self.stabilization_stress, modulus, "discretization.")
        reset = disc.pop("reset", None)
        if reset is not None and not isinstance(reset, dict):
            _fail("discretization.reset", reset, "expected a table of " + str(list(ResetTrigger.KEYS)), InputTypeError)
        try:
            self.reset = ResetTrigger.from_dict(reset)
            self.options = Options.from_dict(disc)
        except TypeError as exc:
            raise InputTypeError(f"[discretization]: {exc}") from None
        except InputError as exc:
            raise type(exc)(f"[discretization]: {exc}") from None

        # material
        m = _table(d, "material")
        _keys(m, "material", TABLES["material"], ("model", "density", "E", "nu"))
        model = _str("material.model", m["model"], tuple(MODELS))
        allowed, required = MODELS[model]
        _keys(m, f"material (model = {model!r})", allowed, tuple(required))
        self.density = _real("material.density", m["density"], 0.0, lo_open=True)
        E = _real("material.E", m["E"], 0.0, lo_open=True)
        nu = _real("material.nu", m["nu"], -1.0, lo_open=True, hi=0.5, hi_open=True)
        params = {k: _real(f"material.{k}", v) for k, v in m.items() if k not in ("model", "density", "E", "nu")}
        try:
            if model == "elastic":
                mat = LinearElastic(E, nu, plane="strain" if dim == 2 else None)
            elif model == "j2":
                mat = J2Plasticity(E, nu, params["yield_stress"], params["hardening"], density=self.density)
            else:
                mat = JohnsonCook(E, nu, density=self.density, **params)
        except InputError as exc:
            raise type(exc)(f"[material]: {exc}") from None
        self.material = mat
        self.model = model
        if model != "elastic" and "plasticity" not in self.effects:
            raise InputError(f"material.model = {model!r} is plastic but scene.effects does not name 'plasticity'")
        if model == "johnson_cook" and mat.C > 0 and "rate_dependence" not in self.effects:
            raise InputError(f"material.C = {mat.C!r} is a Johnson-Cook rate term but scene.effects does not name "
                             f"'rate_dependence' (set C = 0 or add the effect)")
        self.material_effects = frozenset(self.effects & MATERIAL_EFFECTS)
        try:
            mat.check_effects(self.material_effects)
        except InputError as exc:
            raise InputError(f"scene.effects = {sorted(self.effects)}: {exc}") from None

        # initial
        ini = _table(d, "initial")
        _keys(ini, "initial", TABLES["initial"])
        self.velocity = _vector("initial.velocity", ini["velocity"], dim) if "velocity" in ini else np.zeros(dim)
        self.angular_velocity = None
        if "angular_velocity" in ini:
            if dim == 2:
                self.angular_velocity = np.array([0.0, 0.0, _real("initial.angular_velocity", ini["angular_velocity"])])
            else:
                self.angular_velocity = _vector("initial.angular_velocity", ini["angular_velocity"], 3)
        self.center = _vector("initial.center", ini["center"], dim) if "center" in ini else None
        self.temperature = None
        if "temperature" in ini:
            if "thermal_softening" not in self.effects:
                raise InputError("initial.temperature is given but scene.effects does not name 'thermal_softening'")
            self.temperature = _real("initial.temperature", ini["temperature"], 0.0)

        # boundary
        bnd = d.get("boundary", [])
        if isinstance(bnd, dict):
            bnd = [bnd]
        if not isinstance(bnd, list):
            _fail("boundary", bnd, "expected an array of tables [[boundary]]", InputTypeError)
        self.boundary = []
        for i, b in enumerate(bnd):
            key = f"boundary[{i}]"
            if not isinstance(b, dict):
                _fail(key, b, "expected a table", InputTypeError)
            if "type" not in b:
                raise InputError(f"[{key}]: missing key 'type' (one of {list(BOUNDARY_KEYS)})")
            typ = _str(f"{key}.type", b["type"], tuple(BOUNDARY_KEYS))
            allowed, required = BOUNDARY_KEYS[typ]
            _keys(b, f"{key} (type = {typ!r})", allowed, tuple(sorted(required)))
            spec = {"type": typ}
            if typ == "rigid_wall":
                if "contact" not in self.effects:
                    raise InputError(f"[{key}] type = 'rigid_wall' needs 'contact' in scene.effects")
                spec["point"] = _vector(f"{key}.point", b["point"], dim)
                nrm = _vector(f"{key}.normal", b["normal"], dim)
                if not np.linalg.norm(nrm) > 0:
                    _fail(f"{key}.normal", b["normal"], "the wall normal must have non-zero length")
                spec["normal"] = nrm
                fr = _real(f"{key}.friction", b.get("friction", 0.0), 0.0)
                if fr > 0 and "friction" not in self.effects:
                    raise InputError(f"{key}.friction = {fr!r} > 0 needs 'friction' in scene.effects")
                spec["friction"] = fr
            elif typ == "symmetry":
                if "symmetry" not in self.effects:
                    raise InputError(f"[{key}] type = 'symmetry' needs 'symmetry' in scene.effects")
                spec["axis"] = AXES[_str(f"{key}.plane", b["plane"], tuple("xyz"[:dim]))]
                spec["position"] = _real(f"{key}.position", b.get("position", 0.0))
            else:
                w = b["where"]
                if not isinstance(w, dict):
                    _fail(f"{key}.where", w, "expected a table {axis = 'x'|'y'|'z', value = number}", InputTypeError)
                _keys(w, f"{key}.where", {"axis", "value"}, ("axis", "value"))
                spec["axis"] = AXES[_str(f"{key}.where.axis", w["axis"], tuple("xyz"[:dim]))]
                spec["value"] = _real(f"{key}.where.value", w["value"])
                if typ == "velocity":
                    spec["velocity"] = _vector(f"{key}.velocity", b["velocity"], dim)
                    comps = b.get("components", list("xyz"[:dim]))
                    if not isinstance(comps, list) or not comps:
                        _fail(f"{key}.components", comps, f"expected a list out of {list('xyz'[:dim])}", InputTypeError)
                    spec["components"] = [AXES[_str(f"{key}.components", c, tuple("xyz"[:dim]))] for c in comps]
            self.boundary.append(spec)

        bf = _table(d, "body_force")
        _keys(bf, "body_force", TABLES["body_force"], ("acceleration",) if bf else ())
        self.acceleration = None
        if bf:
            if "body_force" not in self.effects:
                raise InputError("[body_force] is given but scene.effects does not name 'body_force'")
            self.acceleration = _vector("body_force.acceleration", bf["acceleration"], dim)

        out = _table(d, "output")
        _keys(out, "output", TABLES["output"])
        self.out_dir = _str("output.dir", out["dir"]) if "dir" in out else None
        self.output_every = _real("output.every", out["every"], 0.0, lo_open=True) if "every" in out else None
        fields = out.get("fields", list(FIELDS))
        if not isinstance(fields, list):
            _fail("output.fields", fields, f"expected a list out of {list(FIELDS)}", InputTypeError)
        for f in fields:
            if not isinstance(f, str) or f not in FIELDS:
                _fail("output.fields", f, f"expected fields out of {list(FIELDS)}")
        self.fields = fields
        self.checkpoint_every = _int("output.checkpoint_every", out.get("checkpoint_every", 0), 0)

        ctl = _table(d, "control")
        _keys(ctl, "control", TABLES["control"])
        self.energy_limit = _real("control.energy_limit", ctl.get("energy_limit", 0.05), 0.0, lo_open=True)
        self.energy_warning = _real("control.energy_warning", ctl.get("energy_warning", 0.02), 0.0, lo_open=True)
        self.dt_every = _int("control.dt_every", ctl.get("dt_every", 300), 0)
        self.safety = _real("control.safety", ctl.get("safety", SAFETY), 0.0, lo_open=True, hi=1.0)

    # -- build and run ---------------------------------------------------------------------------
    def build(self, out_dir: str | None = None) -> Job:
        """Particles, body, conditions and the :class:`spg.explicit.job.Job` (no steps yet)."""
        cloud = build_cloud(self.geometry, self.dim)
        body = Body(cloud, self.material, self.density, self.options, effects=self.material_effects,
                    stabilization_stress=self.stabilization_stress, temperature=self.temperature,
                    stabilization_modulus=self.stabilization_modulus)
        X = cloud.X
        v = np.tile(self.velocity, (cloud.n, 1))
        if self.angular_velocity is not None:
            c = self.center if self.center is not None else (body.mass @ X) / body.mass.sum()
            r = np.zeros((cloud.n, 3))
            r[:, : self.dim] = X - c
            v += np.cross(self.angular_velocity, r)[:, : self.dim]
        size = float(np.max(X.max(0) - X.min(0)))
        tol = 1e-8 * size
        conds = []
        for b in self.boundary:
            if b["type"] == "rigid_wall":
                conds.append(RigidWall(b["point"], b["normal"], b["friction"]))
            elif b["type"] == "symmetry":
                conds.append(Prescribed(select(X, b["axis"], b["position"], tol), [b["axis"]], np.zeros(self.dim),
                                        label="symmetry", position=[b["position"]]))
            elif b["type"] == "velocity":
                conds.append(Prescribed(select(X, b["axis"], b["value"], tol), b["components"], b["velocity"]))
            else:
                conds.append(Prescribed(select(X, b["axis"], b["value"], tol), list(range(self.dim)),
                                        np.zeros(self.dim), label="fixed"))
        for b, c in zip(self.boundary, conds):
            if isinstance(c, Prescribed) and c.particles.size == 0:
                raise InputError(f"boundary {b['type']!r} selects no particle (axis {'xyz'[b['axis']]} = "
                                 f"{b.get('value', b.get('position'))})")
        external = BodyForce(body, self.acceleration) if self.acceleration is not None else None
        out_dir = out_dir if out_dir is not None else self.out_dir
        writer = SeriesWriter(out_dir, self.name, cloud.X, self.fields) if out_dir else None
        job = Job(body, v, self.end_time, conds, external, reset=self.reset, output_every=self.output_every,
                  writer=writer, checkpoint_every=self.checkpoint_every, checkpoint_dir=out_dir,
                  dt_every=self.dt_every, energy_limit=self.energy_limit, energy_warning=self.energy_warning,
                  name=self.name)
        job.safety = self.safety
        return job

    def run(self, progress=None, resume: bool = False, out: str | None = None, max_steps: int | None = None):
        """Build and run; returns :class:`spg.explicit.job.RunResult`."""
        job = self.build(out)
        return job.run(progress=progress, resume=resume, max_steps=max_steps)


class BodyForce:
    """Constant body force ``m_J g`` on the coefficients (lumped, as the mass)."""

    def __init__(self, body, acceleration):
        self.mass = body.mass
        self.g = np.asarray(acceleration, dtype=float)

    def __call__(self, t):
        return self.mass[:, None] * self.g[None, :]


__all__ = ["EFFECTS", "Scene", "BodyForce", "build_cloud", "disk", "extrude", "quarter_disk"]
