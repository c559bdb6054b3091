"""Geometry shapes of scenes: a registry from ``geometry.shape`` to the class that owns the
shape's keys and builds its particle cloud, and the structured generators they use.

Registered: ``"box"`` (``lower``, ``upper``, ``spacing``; structured quad / hex, or ``cell`` =
"tri" / "tet"), ``"cylinder"`` (``radius``, ``length``, ``spacing``, ``sector`` = "full" |
"quarter"; axis z, base at z = 0; an O-grid of the disk extruded along z; 3D) and ``"mesh"``
(``file`` read by meshio, ``scale``). ``jitter`` (fraction of the local spacing, [0, 0.5)) and
``seed`` move interior particles (box, cylinder). A new shape is one module::

    from spg.geometry.shapes import SHAPES, Shape

    @SHAPES.register("sphere")
    class Sphere(Shape):
        SCENE_KEYS = (Key("radius", required=True, lo=0.0, lo_open=True), ...)
        @classmethod
        def build(cls, spec, dim): ...
"""
from __future__ import annotations

import os

import numpy as np

from ..core.errors import InputError
from ..core.registry import Registry
from ..core.schema import Key, fail, real, string, vector
from .jitter import repair
from .particles import ParticleCloud, cell_quality

SHAPES = Registry("geometry shape", "geometry.shape")

#: keys every shape may take (its own SCENE_KEYS add the rest)
COMMON_KEYS = (
    Key("spacing", "real", lo=0.0, lo_open=True, doc="nominal particle spacing (length)"),
    Key("jitter", "real", lo=0.0, hi=0.5, hi_open=True, doc="random offset of interior particles, fraction of the local spacing"),
    Key("seed", "int", lo=0, doc="seed of the jitter"),
    Key("cell", "str", doc="cell type of the generated mesh"),
)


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


def jitter_interior(P, cells, cell_type, jitter, seed, h=None):
    """Move the interior particles by up to ``jitter`` times their local spacing per axis (the
    shortest distance to another node of their cells, which on an O-grid is smaller than the
    nominal spacing near the axis), with the repair of :func:`spg.geometry.jitter.repair`
    (deterministic for a seed). ``P`` (N, d) nodes, ``cells`` (E, nv); returns the moved nodes."""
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
    q0 = cell_quality(P, cells, cell_type)
    hl = np.repeat(hloc[:, None], d, axis=1)
    off, Pj = repair(P, cells, cell_type, off, amplitude, hl, inner, rng, q0, cell_quality, what="geometry.jitter",
                     jitter=jitter)
    return Pj


class Shape:
    """A geometry shape of scenes: its keys, their checks and its cloud.

    ``SCENE_KEYS``: keys of the [geometry] table besides ``shape`` and :data:`COMMON_KEYS`;
    ``REQUIRED``: keys that must be present; ``CELLS``: allowed ``cell`` values per dimension
    (empty: the key is refused).
    """

    name = "shape"
    SCENE_KEYS: tuple = ()
    REQUIRED: tuple = ()
    COMMON: tuple = ("spacing", "jitter", "seed", "cell")
    CELLS: dict = {}

    @classmethod
    def keys(cls) -> set:
        return {k.name for k in cls.SCENE_KEYS} | set(cls.COMMON)

    @classmethod
    def read_scene(cls, g: dict, dim: int) -> dict:
        """Checked spec of the [geometry] table ``g`` (messages name ``geometry.<key>``)."""
        missing = [k for k in cls.REQUIRED if k not in g]
        if missing:
            raise InputError(f"[geometry] shape = {cls.name!r}: missing key(s) {missing}")
        every = set().union(*(s.keys() for _, s in SHAPES.items()))
        bad = sorted((every - cls.keys()) & set(g))
        if bad:
            raise InputError(f"[geometry] shape = {cls.name!r} does not take {bad}")
        spec = {"shape": cls.name}
        spec.update(cls.read_own(g, dim))
        for k in COMMON_KEYS:
            if k.name in g and k.name in cls.COMMON and k.name != "cell":
                spec[k.name] = k.read(g[k.name], f"geometry.{k.name}", dim)
        if "cell" in g:
            spec["cell"] = string("geometry.cell", g["cell"], cls.CELLS.get(dim, ()))
        return spec

    @classmethod
    def read_own(cls, g: dict, dim: int) -> dict:
        """The shape's own keys (default: read SCENE_KEYS)."""
        return {k.name: k.read(g[k.name], f"geometry.{k.name}", dim) for k in cls.SCENE_KEYS if k.name in g}

    @classmethod
    def build(cls, spec: dict, dim: int) -> ParticleCloud:  # pragma: no cover - abstract
        raise NotImplementedError


@SHAPES.register("box")
class Box(Shape):
    """Axis-aligned box ``[lower, upper]``, structured quad / hex (or tri / tet) cells of ``spacing``."""

    SCENE_KEYS = (Key("lower", "vector", length="dim", doc="lower corner (length)"),
                  Key("upper", "vector", length="dim", doc="upper corner (length)"))
    REQUIRED = ("lower", "upper", "spacing")
    CELLS = {2: ("quad", "tri"), 3: ("hex", "tet")}

    @classmethod
    def read_own(cls, g, dim):
        lo = vector("geometry.lower", g["lower"], dim)
        hi = vector("geometry.upper", g["upper"], dim)
        k = np.flatnonzero(hi <= lo)
        if k.size:
            fail(f"geometry.upper[{k[0]}]", g["upper"][k[0]], f"expected > geometry.lower[{k[0]}] = {g['lower'][k[0]]}")
        return {"lower": lo, "upper": hi}

    @classmethod
    def build(cls, spec, dim):
        lo, hi = spec["lower"], spec["upper"]
        n = np.maximum(1, np.round((hi - lo) / spec["spacing"]).astype(int))
        cell = spec.get("cell") or ("quad" if dim == 2 else "hex")
        return ParticleCloud.grid(lo, hi, n, jitter=spec.get("jitter", 0.0), seed=spec.get("seed", 0), cell=cell)


@SHAPES.register("cylinder")
class Cylinder(Shape):
    """Cylinder of ``radius`` and ``length`` along z from z = 0: an O-grid of the disk (or of the
    quarter disk x, y >= 0 with ``sector = "quarter"``) extruded in hexahedra (3D only)."""

    SCENE_KEYS = (Key("radius", "real", lo=0.0, lo_open=True, doc="radius (length)"),
                  Key("length", "real", lo=0.0, lo_open=True, doc="length along z (length)"),
                  Key("sector", "str", choices=("full", "quarter"), default="full", doc="full or quarter section"))
    REQUIRED = ("radius", "length", "spacing")
    CELLS = {3: ("hex",)}

    @classmethod
    def read_own(cls, g, dim):
        if dim != 3:
            raise InputError(f"[geometry] shape = 'cylinder' needs scene.dim = 3, got {dim}")
        return {"radius": real("geometry.radius", g["radius"], 0.0, lo_open=True),
                "length": real("geometry.length", g["length"], 0.0, lo_open=True),
                "sector": string("geometry.sector", g.get("sector", "full"), ("full", "quarter"))}

    @classmethod
    def build(cls, spec, dim):
        p2, q = disk(spec["radius"], spec["spacing"], spec.get("sector", "full"))
        P, H = extrude(p2, q, spec["length"], spec["spacing"])
        jitter = spec.get("jitter", 0.0)
        if jitter:
            P = jitter_interior(P, H, "hex", jitter, spec.get("seed", 0))
        return ParticleCloud.from_arrays(P, H, "hex", orientation="any")


@SHAPES.register("mesh")
class Mesh(Shape):
    """A mesh file read by meshio (``file``, relative to the scene file), scaled by ``scale``."""

    SCENE_KEYS = (Key("file", "str", doc="mesh file (any format meshio reads)"),
                  Key("scale", "real", lo=0.0, lo_open=True, default=1.0, doc="factor on the coordinates"))
    REQUIRED = ("file",)
    COMMON = ()

    @classmethod
    def read_own(cls, g, dim):
        f = string("geometry.file", g["file"])
        if not os.path.exists(f):
            fail("geometry.file", f, "the mesh file does not exist")
        return {"file": f, "scale": real("geometry.scale", g.get("scale", 1.0), 0.0, lo_open=True)}

    @classmethod
    def build(cls, spec, dim):
        import meshio

        mesh = meshio.read(spec["file"])
        mesh.points = mesh.points * spec.get("scale", 1.0)
        cloud = ParticleCloud.from_mesh(mesh)
        if cloud.dim != dim:
            raise InputError(f"geometry.file = {spec['file']!r} holds a {cloud.dim}D mesh but scene.dim = {dim}")
        return cloud


def build_cloud(geo: dict, dim: int) -> ParticleCloud:
    """The particle cloud of a checked geometry spec (:meth:`Shape.read_scene`)."""
    return SHAPES.get(geo["shape"]).build(geo, dim)


__all__ = ["COMMON_KEYS", "SHAPES", "Box", "Cylinder", "Mesh", "Shape", "build_cloud", "disk", "extrude",
           "jitter_interior", "quarter_disk"]
