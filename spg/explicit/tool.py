"""A rigid convex polygonal tool with Coulomb friction: the condition ``rigid_tool`` (2D).

Scene (``[[boundary]] type = "rigid_tool"``; needs ``"contact"`` in ``scene.effects``, and
``"friction"`` when ``friction > 0``)::

    [[boundary]]
    type = "rigid_tool"
    vertices = [[1.0e-3, 0.3e-3], [1.2e-3, 0.34e-3], [1.2e-3, 1.0e-3], [1.0e-3, 1.0e-3]]  # m
    velocity = [-3.333, 0.0]   # m/s (default zero)
    friction = 0.35            # Coulomb coefficient (default 0)

``vertices``: the corners of a convex polygon (m, at t = 0), in order around it (either sense; at
least three, no two consecutive ones equal, no three consecutive ones on a line). The tool moves
rigidly with the constant ``velocity``: at time t its corners are ``vertices + velocity t``. A
rounded cutting edge is approximated by the polygon: put a few corners on the arc (the polygon
is then inscribed in the rounded tool, inside it by at most ``r (1 - cos(dtheta / 2))`` for corners
``dtheta`` apart on an arc of radius r).

The treatment is the kinematic ("defence node") one of :class:`spg.explicit.conditions.RigidWall`,
applied to *every* particle coefficient (not only the initial boundary ones: a cut creates new
surface), at stage "half" of the step ``t -> t + dt``: a coefficient whose predicted position
``x = X + d^{n+1}`` lies inside the polygon at ``t + dt`` is put back onto the nearest edge. For a
point inside a convex polygon the nearest boundary point is its projection onto the edge of largest
signed distance ``g_k = (x - p_k) . n_k < 0`` (``n_k`` the edge's outward unit normal, ``p_k`` a
corner of it at ``t + dt``); that edge's normal is the contact normal, ``-g / dt`` the normal velocity
change that closes the gap, and with friction the tangential velocity relative to the tool,
``(u - w) - ((u - w) . n) n``, is reduced by at most ``friction`` times the normal change (stick
when it can be removed, slip otherwise). A polygon with one edge on a wall's plane that reaches
beyond the body is :class:`RigidWall` (the same operations on the same numbers; tested in
``tests/unit/test_rigid_tool.py``). Contact work is booked as the integrator books the walls'
("contact": the work of the velocity corrections, so the energy balance stays exact).

Attributes after each step (like :class:`RigidWall`'s): ``active`` (coefficients in contact in the
last step), ``impulse`` (normal impulse of the last step on the body, the sum of ``m dvn``, N s),
``force`` (``impulse / dt``, N), ``impulse_vector`` (the whole impulse of the last step on the body,
normal and friction, (dim,) N s), ``total_impulse`` (its sum over the run, (dim,) N s),
``tool_force`` (the force of the body on the tool in the last step, ``-impulse_vector / dt``,
(dim,) N), ``time`` (the end of the last step, s). In plane strain the forces are per unit
thickness (N per m of width). A study reads the cutting force (the component of ``-tool_force``
along the velocity) and the thrust force (normal to it) from ``tool_force``, or from the change
of ``total_impulse`` over a window divided by its length.

Limitations: 2D only (a 3D scene is refused naming the key); the tool is convex (a concave tool is
the union of convex ones: give several ``rigid_tool`` entries with the same velocity); the nearest
edge is decided at the end of the step, so a coefficient that would travel through more than half
the tool's thickness in one step is pushed out of the far side (a tool moves by ``|w| dt``, far
less than its size, in the cases this is written for).
"""
from __future__ import annotations

import numpy as np

from ..core.errors import InputError, InputTypeError
from ..core.schema import Key, fail, real, vector
from .conditions import CONDITIONS, Condition, book_contact, contact_requirements

#: directions, besides the tool's edge normals and the axes, along which
#: :meth:`RigidTool.check_geometry` measures the overlap of a tool with a curved body
CHECK_DIRECTIONS = 72


def polygon(vertices, key: str = "vertices") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The checked convex polygon of ``vertices`` ((K, 2) m, in order, either sense): returns
    ``(P, N, c)``, the corners in counter-clockwise order (K, 2), the edges' outward unit normals
    (K, 2) (edge k from ``P[k]`` to ``P[k+1]``) and ``c = (N * P).sum(1)`` (K,), so the polygon is
    ``N x <= c``. InputError naming ``key`` for fewer than three corners, repeated or collinear
    consecutive corners, a non-convex or self-intersecting polygon, or non-finite numbers."""
    try:
        P = np.array(vertices, dtype=float)
    except (TypeError, ValueError):
        fail(key, vertices, "expected a list of [x, y] corners (m)", InputTypeError)
    if P.ndim != 2 or P.shape[1] != 2:
        fail(key, vertices, "expected a list of [x, y] corners (m), two numbers each", InputTypeError)
    if P.shape[0] < 3:
        fail(key, vertices, f"a polygon needs at least 3 corners, got {P.shape[0]}")
    if not np.all(np.isfinite(P)):
        k = int(np.flatnonzero(~np.all(np.isfinite(P), axis=1))[0])
        fail(f"{key}[{k}]", vertices[k], "expected finite numbers (m)")
    E = np.roll(P, -1, axis=0) - P
    L = np.hypot(E[:, 0], E[:, 1])
    size = float(np.max(np.ptp(P, axis=0)))
    if not size > 0 or np.any(L <= 1e-12 * size):
        k = int(np.argmin(L))
        fail(f"{key}[{(k + 1) % len(P)}]", list(P[(k + 1) % len(P)]), f"equals the corner before it, {key}[{k}]")
    area2 = float(np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1]))
    if area2 < 0:  # clockwise: reverse to counter-clockwise
        P = P[::-1].copy()
        E = np.roll(P, -1, axis=0) - P
        L = np.hypot(E[:, 0], E[:, 1])
    turn = E[:, 0] * np.roll(E[:, 1], -1) - E[:, 1] * np.roll(E[:, 0], -1)  # cross of consecutive edges
    tol = 1e-12 * np.max(L) ** 2
    if np.any(np.abs(turn) <= tol):
        k = int(np.argmin(np.abs(turn)))
        raise InputError(f"{key}: the corners around corner {(k + 1) % len(P)} (in counter-clockwise order) lie on "
                         "one line; drop the middle one")
    # convex and simple: every turn to the left and the edge directions go once around
    angle = np.arctan2(E[:, 1], E[:, 0])
    total = float(np.sum(np.mod(np.roll(angle, -1) - angle, 2 * np.pi)))
    if np.any(turn < 0) or abs(total - 2 * np.pi) > 1e-9:
        raise InputError(f"{key} = {np.asarray(vertices).tolist()}: the polygon is not convex (or its corners are "
                         "not in order around it); a rigid_tool is a convex polygon, a concave tool several "
                         "rigid_tool entries")
    N = np.column_stack([E[:, 1], -E[:, 0]]) / L[:, None]
    return P, N, np.sum(N * P, axis=1)


@CONDITIONS.register("rigid_tool")
class RigidTool(Condition):
    """Rigid convex polygon ``vertices`` ((K, 2) m) moving with the constant ``velocity`` (m/s,
    (2,)), Coulomb ``friction`` (>= 0) on the velocity relative to it (see the module docstring).
    ``particles``: the coefficients it acts on (default: all)."""

    kind = "contact"
    SCENE_KEYS = (
        Key("vertices", "any", required=True,
            doc="corners of the convex tool polygon at t = 0 (m), a list of [x, y] in order around it (2D only)"),
        Key("velocity", "vector", length="dim", doc="constant tool velocity (m/s; default zero)"),
        Key("friction", "real", default=0.0, lo=0.0,
            doc="Coulomb friction coefficient on the velocity relative to the tool (needs 'friction' if > 0)"),
    )

    @classmethod
    def read_scene(cls, table, key, dim):
        cls.check_scene_keys(table, key)
        if dim != 2:
            raise InputError(f"{key}.vertices: type = 'rigid_tool' is 2D only (a polygon); scene.dim = {dim!r}")
        v = table["vertices"]
        if not isinstance(v, list):
            fail(f"{key}.vertices", v, "expected a list of [x, y] corners (m)", InputTypeError)
        for i, c in enumerate(v):
            if not isinstance(c, list) or len(c) != 2:
                fail(f"{key}.vertices[{i}]", c, "expected [x, y], two numbers (m)", InputTypeError)
            for j, a in enumerate(c):
                real(f"{key}.vertices[{i}][{j}]", a)
        P, _, _ = polygon(v, f"{key}.vertices")
        spec = {"type": cls.name, "vertices": P, "friction": real(f"{key}.friction", table.get("friction", 0.0), 0.0)}
        if "velocity" in table:
            spec["velocity"] = vector(f"{key}.velocity", table["velocity"], dim)
        return spec

    @classmethod
    def scene_requirements(cls, spec, key):
        return contact_requirements(cls.name, spec, key)

    @classmethod
    def overlap(cls, P: np.ndarray, normals: np.ndarray, support) -> float:
        """How deep (m) the convex body of support function ``support(n) -> (min, max)`` of ``n . x``
        and the convex polygon ``P`` overlap: the smallest, over the directions ``u`` (the polygon's
        edge normals, the axes and :data:`CHECK_DIRECTIONS` more), of ``max_body(u . x) - min_tool(u . x)``;
        <= 0 when they are apart or touch (an upper bound of the true depth: separating axes)."""
        a = np.linspace(0.0, 2 * np.pi, CHECK_DIRECTIONS, endpoint=False)
        U = np.vstack([-normals, np.eye(2), -np.eye(2), np.column_stack([np.cos(a), np.sin(a)])])
        depth = np.inf
        for u in U:
            depth = min(depth, support(u)[1] - float(np.min(P @ u)))
        return float(depth)

    @classmethod
    def check_geometry(cls, spec, key, body):
        """The tool may touch the body at t = 0 but not overlap it by more than ``body.tol`` (m)."""
        P = spec["vertices"]
        _, N, _ = polygon(P, f"{key}.vertices")
        depth = cls.overlap(P, N, body.support)
        if depth > body.tol:
            raise InputError(f"{key}.vertices: the tool overlaps the body by {depth:.4g} m at t = 0 (a tool may touch "
                             f"the body, not start inside it; tolerance {body.tol:.3g} m); move the tool")

    @classmethod
    def from_scene(cls, spec, X, dim, tol):
        return cls(spec["vertices"], spec.get("velocity"), spec["friction"])

    def __init__(self, vertices, velocity=None, friction: float = 0.0, particles=None):
        self.vertices, self.normals, self.offsets = polygon(vertices)
        self.friction = float(friction)
        if not (np.isfinite(self.friction) and self.friction >= 0.0):
            raise InputError(f"rigid tool friction must be a finite number >= 0, got {friction!r}")
        if velocity is None:
            self.velocity = None
        else:
            w = np.asarray(velocity, dtype=float)
            if w.shape != (2,) or not np.all(np.isfinite(w)):
                raise InputError(f"rigid tool velocity must be 2 finite numbers (m/s), got {list(np.ravel(velocity))}")
            self.velocity = w
        self.particles = None if particles is None else np.asarray(particles, dtype=np.int64)
        self.active = 0
        self.impulse = 0.0
        self.force = 0.0
        self.impulse_vector = np.zeros(2)
        self.total_impulse = np.zeros(2)
        self.tool_force = np.zeros(2)
        self.time = 0.0

    def corners(self, t: float) -> np.ndarray:
        """The polygon's corners at time ``t`` (s), (K, 2) m, counter-clockwise."""
        return self.vertices if self.velocity is None else self.vertices + self.velocity * t

    def gaps(self, x: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """For positions ``x`` (M, 2) at time ``t``: the largest signed edge distance ``g`` (M,) (m;
        < 0 inside the polygon, then ``-g`` the distance to its boundary) and that edge's index (M,)."""
        if x.shape[0] == 0:
            return np.zeros(0), np.zeros(0, dtype=np.int64)
        P = self.corners(t)
        s = np.empty((x.shape[0], P.shape[0]))
        for e in range(P.shape[0]):  # a few edges; vectorised over the particles
            s[:, e] = (x - P[e]) @ self.normals[e]
        k = np.argmax(s, axis=1)
        return s[np.arange(x.shape[0]), k], k

    def apply(self, integ, dt, stage):
        if stage != "half":
            return
        body = integ.body
        self.time = integ.time + dt
        idx = np.arange(body.cloud.X.shape[0]) if self.particles is None else self.particles
        x = body.cloud.X[idx] + integ.d[idx]
        P = self.corners(self.time)
        lo, hi = P.min(axis=0), P.max(axis=0)
        near = np.flatnonzero(np.all((x > lo) & (x < hi), axis=1))  # the bounding box first
        g, k = self.gaps(x[near], self.time)
        hit = g < 0.0
        self.active = int(hit.sum())
        if not self.active:
            self.impulse = 0.0
            self.force = 0.0
            self.impulse_vector = np.zeros(2)
            self.tool_force = np.zeros(2)
            return
        j = idx[near[hit]]
        n = self.normals[k[hit]]  # (A, 2): each coefficient's contact normal
        dvn = -g[hit] / dt  # normal velocity change that closes the gap
        book_contact(self, integ, j, dvn, n, self.velocity, dt)
        self.tool_force = -self.impulse_vector / dt


__all__ = ["CHECK_DIRECTIONS", "RigidTool", "polygon"]
