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

    # -- what the scene checks know of the body before it is built ----------------------------
    @classmethod
    def support(cls, spec: dict, dim: int, direction) -> tuple[float, float] | None:
        """``(min, max)`` of ``direction . x`` over the body (exact for the built-in shapes), or
        None when the shape cannot say without building its cloud (its geometry checks are
        then skipped)."""
        return None

    @classmethod
    def estimate(cls, spec: dict, dim: int) -> dict | None:
        """``particles`` (the count the build will give, or close to it) and ``h_min`` (the
        smallest cell size, which sets the stable step) without building, or None."""
        return None


def _corners(lo, hi):
    d = lo.shape[0]
    idx = np.array(np.meshgrid(*([[0, 1]] * d), indexing="ij")).reshape(d, -1).T
    return np.where(idx == 0, lo, hi)


def _sector_support(radius: float, sector: str, a: np.ndarray) -> tuple[float, float]:
    """min and max of ``a . (x, y)`` over the disk (``sector`` "full") or the quarter disk x, y >= 0."""
    r = float(np.linalg.norm(a))
    if sector == "full" or r == 0.0:
        return -radius * r, radius * r
    cand = [0.0, radius * a[0], radius * a[1]]
    th = np.arctan2(a[1], a[0])  # the arc point that maximises (th) and minimises (th + pi)
    for t, sign in ((th, 1.0), (th + np.pi, -1.0)):
        t = (t + 2 * np.pi) % (2 * np.pi)
        if t <= 0.5 * np.pi + 1e-15:
            cand.append(sign * radius * r)
    return min(cand), max(cand)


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

    @classmethod
    def support(cls, spec, dim, direction):
        v = _corners(spec["lower"], spec["upper"]) @ np.asarray(direction, float)
        return float(v.min()), float(v.max())

    @classmethod
    def estimate(cls, spec, dim):
        lo, hi = spec["lower"], spec["upper"]
        n = np.maximum(1.0, np.round((hi - lo) / spec["spacing"]))
        h = float(np.min((hi - lo) / n))
        if (spec.get("cell") or "") in ("tri", "tet"):
            h /= np.sqrt(dim)
        return {"particles": float(np.prod(n + 1.0)), "h_min": h * (1.0 - spec.get("jitter", 0.0))}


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

    @classmethod
    def support(cls, spec, dim, direction):
        a = np.asarray(direction, float)
        lo, hi = _sector_support(spec["radius"], spec.get("sector", "full"), a[:2])
        zl = spec["length"] * a[2]
        return lo + min(0.0, zl), hi + max(0.0, zl)

    @classmethod
    def estimate(cls, spec, dim):
        # the node count of quarter_disk / disk / extrude without building them
        R, h = spec["radius"], spec["spacing"]
        k = max(1.0, round(np.pi * R / (4.0 * h)))
        m = max(1.0, round((R - 0.6 * R) / h))
        quarter = (k + 1.0) ** 2 + (2.0 * k + 1.0) * m
        section = quarter if spec.get("sector", "full") == "quarter" else 4.0 * quarter - 4.0 * (k + m) - 3.0
        nz = max(1.0, round(spec["length"] / h))
        return {"particles": section * (nz + 1.0),
                "h_min": min(0.5 * R / k, (1.0 - 0.5 * np.sqrt(2.0)) * R / m, spec["length"] / nz)
                * (1.0 - spec.get("jitter", 0.0))}


@SHAPES.register("mesh")
class Mesh(Shape):
    """A mesh file read by meshio (``file``, relative to the scene file), scaled by ``scale``."""

    SCENE_KEYS = (Key("file", "str", doc="mesh file (any format meshio reads)"),
                  Key("scale", "real", lo=0.0, lo_open=True, default=1.0, doc="factor on the coordinates"))
    REQUIRED = ("file",)
    COMMON = ()

    #: a cell whose volume^(1/d) is below this fraction of its longest edge is refused as degenerate
    DEGENERATE = 1e-3

    @classmethod
    def read_own(cls, g, dim):
        f = string("geometry.file", g["file"])
        if not os.path.exists(f):
            fail("geometry.file", f, "the mesh file does not exist")
        if os.path.isdir(f):
            fail("geometry.file", f, "expected a mesh file, found a directory")
        spec = {"file": f, "scale": real("geometry.scale", g.get("scale", 1.0), 0.0, lo_open=True)}
        points, cells, cell_type = cls._read(spec, dim)
        spec["_points"] = points  # for the geometry checks and the estimate (the build reads the file again)
        spec["_h_min"] = cls._check_cells(spec["file"], points, cells, cell_type)
        return spec

    @staticmethod
    def _read(spec, dim):
        """Points (N, dim), cells and cell type of the mesh file; every failure an InputError
        naming ``geometry.file``."""
        import meshio

        from .particles import _parse_mesh

        f = spec["file"]
        try:
            mesh = meshio.read(f)
        except SystemExit:  # meshio's format guess exits on an unknown extension
            fail("geometry.file", f, "meshio cannot tell the format of this file from its extension")
        except Exception as exc:  # meshio raises many kinds (ReadError, UnicodeDecodeError, ValueError, ...)
            fail("geometry.file", f, f"meshio cannot read it ({type(exc).__name__}: {str(exc)[:200]})")
        try:
            points, cells, cell_type, _ = _parse_mesh(mesh)
        except Exception as exc:  # unsupported cells, bad shapes, indices out of range
            fail("geometry.file", f, f"not a mesh spg can use ({type(exc).__name__}: {str(exc)[:200]})")
        points = np.asarray(points, float) * spec["scale"]
        if points.shape[1] != dim:
            raise InputError(f"geometry.file = {f!r} holds a {points.shape[1]}D mesh but scene.dim = {dim}")
        if not np.all(np.isfinite(points)):
            fail("geometry.file", f, "the mesh has non-finite coordinates")
        return points, np.asarray(cells, np.int64), cell_type

    @classmethod
    def _check_cells(cls, f, points, cells, cell_type) -> float:
        """Refuse degenerate cells by index; return the smallest cell height (volume over the
        largest edge^(d-1)), which sets the stable step."""
        d = points.shape[1]
        if cells.size == 0 or cells.min() < 0 or cells.max() >= points.shape[0]:
            fail("geometry.file", f, "the mesh has no cells, or cells that refer to missing points")
        X = points[cells]  # (E, nv, d)
        edges = np.linalg.norm(X[:, :, None, :] - X[:, None, :, :], axis=-1).max(axis=(1, 2))
        vol = np.abs(cell_quality(points, cells, cell_type))
        ratio = np.where(edges > 0, vol ** (1.0 / d) / np.where(edges > 0, edges, 1.0), 0.0)
        bad = np.flatnonzero(~(ratio >= cls.DEGENERATE))
        if bad.size:
            e = int(bad[0])
            fail("geometry.file", f, f"cell {e} ({cell_type}) is degenerate: volume^(1/{d}) / longest edge = "
                                     f"{ratio[e]:.3g} < {cls.DEGENERATE:g} ({bad.size} such cell(s))")
        return float(np.min(vol / edges ** (d - 1)))

    @classmethod
    def build(cls, spec, dim):
        import meshio

        mesh = meshio.read(spec["file"])
        mesh.points = mesh.points * spec.get("scale", 1.0)
        cloud = ParticleCloud.from_mesh(mesh)
        if cloud.dim != dim:
            raise InputError(f"geometry.file = {spec['file']!r} holds a {cloud.dim}D mesh but scene.dim = {dim}")
        return cloud

    @classmethod
    def support(cls, spec, dim, direction):
        v = spec["_points"] @ np.asarray(direction, float)
        return float(v.min()), float(v.max())

    @classmethod
    def estimate(cls, spec, dim):
        return {"particles": float(spec["_points"].shape[0]), "h_min": spec["_h_min"]}


def build_cloud(geo: dict, dim: int) -> ParticleCloud:
    """The particle cloud of a checked geometry spec (:meth:`Shape.read_scene`)."""
    return SHAPES.get(geo["shape"]).build(geo, dim)


__all__ = ["COMMON_KEYS", "SHAPES", "Box", "Cylinder", "Mesh", "Shape", "build_cloud", "disk", "extrude",
           "jitter_interior", "quarter_disk"]
