"""Particles and their nodal domains (layer 1 of spg).

A :class:`ParticleCloud` holds the reference configuration of an SPG body: particle
coordinates and, for each particle, the exact geometry of its median-dual nodal domain
(volume, centroid, central second-moment tensor), the per-axis nodal spacing used to size
kernel supports, and the body's boundary facets with Gauss points for traction loads and
the variationally consistent (VCI) boundary term.

Units are whatever the user's mesh is in (consistent units throughout spg).

Constructors
------------
* :meth:`ParticleCloud.from_mesh` - a scikit-fem ``MeshTri/MeshQuad/MeshTet/MeshHex`` (order 1)
  or a ``meshio.Mesh`` (cell blocks ``triangle``, ``quad``, ``tetra``, ``hexahedron``).
* :meth:`ParticleCloud.from_arrays` - raw points and connectivity.
* :meth:`ParticleCloud.grid` / :meth:`ParticleCloud.from_axes` - tensor grids (uniform or
  graded), optionally jittered and/or periodic (torus).

Nodal domains
-------------
The nodal domain Omega_I of particle I is its median-dual cell: the union over the cells
adjacent to I of the sub-cell of I (vertex, adjacent edge midpoints, adjacent face
centroids, cell centroid). Each sub-cell is the bilinear/trilinear image of the unit
square/cube; its moments are integrated exactly (tensor Gauss-Legendre for quads/hexes,
closed-form quadratic forms for triangles/tetrahedra) relative to the vertex position and
accumulated per particle, see :mod:`spg.geometry.dualcell`.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import factorial
from typing import Sequence

import numpy as np

from . import dualcell as _dc
from .jitter import repair
from ..core import validate as _val
from ..core.errors import InputError, InputTypeError, InvertedCellError, MeshError


@dataclass(frozen=True, eq=False)
class BoundaryFacets:
    """Boundary facets of a body (edges in 2D, triangles or quadrilaterals in 3D).

    Attributes
    ----------
    nodes : (F, k) int64
        Particle indices of the facet vertices (k = 2 in 2D; 3 or 4 in 3D), ordered so that
        the right-hand rule gives the outward normal (2D: the body lies to the left of the
        directed edge ``nodes[f, 0] -> nodes[f, 1]``).
    area : (F,) float64
        Facet length (2D) or area (3D).
    normal : (F, d) float64
        Outward unit normal.
    centroid : (F, d) float64
        Facet centroid.
    points : (F, q, d) float64
        Gauss points on each facet (q = 3 on edges, 6 (degree 4) on triangles, 9 (3x3) on
        bilinear quadrilaterals).
    weights : (F, q) float64
        Gauss weights; ``weights.sum(axis=1) == area``.
    point_normals : (F, q, d) float64 or None
        Outward unit normal at each Gauss point (equal to ``normal`` on flat facets; on a
        non-planar bilinear quadrilateral the normal of the patch at the point, so that
        ``(weights[..., None] * point_normals).sum(1)`` is the facet's exact area vector and
        closed surfaces integrate ``n`` to zero to round-off).
    """

    nodes: np.ndarray
    area: np.ndarray
    normal: np.ndarray
    centroid: np.ndarray
    points: np.ndarray
    weights: np.ndarray
    point_normals: np.ndarray | None = None

    @property
    def count(self) -> int:
        """Number of facets F."""
        return int(self.area.shape[0])

    @classmethod
    def empty(cls, d: int, k: int, q: int) -> "BoundaryFacets":
        """No facets (periodic clouds), with the right trailing shapes.

        Parameters
        ----------
        d : int
            Spatial dimension.
        k : int
            Vertices per facet.
        q : int
            Gauss points per facet.
        """
        return cls(nodes=np.zeros((0, k), dtype=np.int64), area=np.zeros(0), normal=np.zeros((0, d)),
                   centroid=np.zeros((0, d)), points=np.zeros((0, q, d)), weights=np.zeros((0, q)),
                   point_normals=np.zeros((0, q, d)))


@dataclass(frozen=True, eq=False)
class ParticleCloud:
    """Particles of one body in the reference configuration.

    Attributes
    ----------
    X : (N, d) float64
        Reference coordinates.
    volume : (N,) float64
        Exact volume (area in 2D) of each particle's median-dual nodal domain; sums to the body volume.
    centroid : (N, d) float64
        Centroid of each nodal domain. For a periodic cloud ``centroid[I] - X[I]`` is the
        (small) offset within the torus; the centroid itself is not wrapped into the box.
    second_moment : (N, d, d) float64
        Central second-moment tensor  int_{Omega_I} (X - c_I)(X - c_I)^T dX.
    spacing : (N, d) float64
        Nodal spacing per axis: largest |Delta X_k| over the mesh edges at the particle.
    facets : BoundaryFacets
        Boundary facets (empty arrays, F = 0, for a periodic cloud).
    period : (d,) float64 or None
        Box lengths of a periodic (torus) cloud; ``None`` otherwise.
    cells : (E, nv) int64
        Connectivity of the source mesh (for plotting and references only). Every cell is
        positively oriented; quads counter-clockwise, hexahedra in meshio/VTK node order
        (see :meth:`to_skfem` for a scikit-fem mesh). For a periodic cloud the connectivity
        is wrapped onto the torus.
    cell_type : str
        One of ``"tri"``, ``"quad"``, ``"tet"``, ``"hex"``.
    origin : (d,) float64 or None
        Lower corner of the periodic box (``X`` lies in ``[origin, origin + period)``);
        ``None`` for a non-periodic cloud.
    """

    X: np.ndarray
    volume: np.ndarray
    centroid: np.ndarray
    second_moment: np.ndarray
    spacing: np.ndarray
    facets: BoundaryFacets
    period: np.ndarray | None
    cells: np.ndarray
    cell_type: str
    origin: np.ndarray | None = None

    @property
    def dim(self) -> int:
        """Spatial dimension d (2 or 3)."""
        return int(self.X.shape[1])

    @property
    def n(self) -> int:
        """Number of particles N."""
        return int(self.X.shape[0])

    @property
    def boundary_particles(self) -> np.ndarray:
        """Sorted indices of particles that are vertices of a boundary facet."""
        return np.unique(self.facets.nodes)

    # ------------------------------------------------------------------ convenience
    @property
    def periodic(self) -> bool:
        """``True`` for a torus (periodic) cloud."""
        return self.period is not None

    @property
    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners, each (d,) float64 (length).

        The periodic box ``(origin, origin + period)`` for a torus; otherwise the bounding box
        of the particle coordinates.
        """
        if self.period is not None:
            lo = np.zeros(self.dim) if self.origin is None else np.asarray(self.origin, float)
            return lo.copy(), lo + self.period
        return self.X.min(axis=0), self.X.max(axis=0)

    @property
    def total_volume(self) -> float:
        """Body volume (area in 2D), ``sum(volume)`` (length**d)."""
        return float(self.volume.sum())

    def __repr__(self) -> str:
        kind = "periodic" if self.periodic else f"{self.facets.count} boundary facets"
        return (f"ParticleCloud(n={self.n}, dim={self.dim}, cell_type={self.cell_type!r}, "
                f"cells={self.cells.shape[0]}, periodic={self.periodic}, "
                f"total_volume={self.total_volume:.6g}, {kind})")

    # ------------------------------------------------------------------ export
    def to_meshio(self):
        """The source mesh as a ``meshio.Mesh`` with point data ``volume`` (non-periodic only).

        Returns
        -------
        meshio.Mesh
            Points (N, d) and one cell block (``triangle``, ``quad``, ``tetra`` or ``hexahedron``).
        """
        import meshio

        if self.periodic:
            raise InputError("to_meshio: a periodic cloud has wrapped connectivity and no plain mesh")
        return meshio.Mesh(self.X, [(_MESHIO_NAME[self.cell_type], self.cells)],
                           point_data={"volume": self.volume})

    def to_skfem(self):
        """The source mesh as a scikit-fem mesh on the same nodes (non-periodic only).

        Returns
        -------
        skfem.MeshTri1, skfem.MeshQuad1, skfem.MeshTet1 or skfem.MeshHex1
            Node ``I`` of the mesh is particle ``I`` (hexahedra are re-ordered to scikit-fem's
            node order).
        """
        import skfem

        if self.periodic:
            raise InputError("to_skfem: a periodic cloud has wrapped connectivity and no plain mesh")
        cls = {"tri": skfem.MeshTri1, "quad": skfem.MeshQuad1, "tet": skfem.MeshTet1,
               "hex": skfem.MeshHex1}[self.cell_type]
        t = self.cells
        if self.cell_type == "hex":
            t = t[:, _VTK_TO_SKFEM_HEX]
        return cls(np.ascontiguousarray(self.X.T), np.ascontiguousarray(t.T))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_mesh(cls, mesh, orientation: str | None = None) -> "ParticleCloud":
        """Particles at the nodes of a linear mesh, with exact median-dual nodal domains.

        Parameters
        ----------
        mesh : skfem.Mesh or meshio.Mesh
            scikit-fem ``MeshTri``, ``MeshQuad``, ``MeshTet`` or ``MeshHex`` (order 1; ``mesh.p``
            (d, N), ``mesh.t`` (nv, E)), or a ``meshio.Mesh`` with cell blocks of one of the
            types ``triangle``, ``quad``, ``tetra``, ``hexahedron`` (blocks of lower dimension,
            e.g. boundary lines or triangles of a 3D mesh, are ignored; a z column that is all
            zero is dropped for 2D cells). Coordinates in any consistent length unit.
        orientation : {None, "consistent", "any"}
            See :meth:`from_arrays`. ``None``: ``"any"`` for scikit-fem triangles and
            tetrahedra (scikit-fem stores them with sorted, orientation-free node lists),
            ``"consistent"`` otherwise (meshio files from mesh generators are consistently
            oriented; pass ``"any"`` for a meshio export of a scikit-fem simplex mesh).

        Returns
        -------
        ParticleCloud
            One particle per mesh node, in node order.

        Raises
        ------
        ValueError
            Unsupported mesh type, wrong dimensions, non-finite coordinates, coincident
            particles, nodes not referenced by any cell, zero-volume or inverted cells,
            non-manifold faces. The message names the first offending index.
        """
        points, cells, cell_type, default = _parse_mesh(mesh)
        return cls.from_arrays(points, cells, cell_type, orientation=default if orientation is None else orientation)

    @classmethod
    def from_arrays(cls, points, cells, cell_type: str, orientation: str = "consistent",
                    orphans: str = "refuse") -> "ParticleCloud":
        """Particles at the nodes of a mesh given as arrays.

        Parameters
        ----------
        points : (N, d) array_like of float
            Node coordinates, d = 2 or 3 (length).
        cells : (E, nv) array_like of int
            Connectivity: nv = 3 (tri), 4 (quad, counter-clockwise or consistently clockwise;
            or tet), 8 (hex, meshio/VTK order).
        cell_type : {"tri", "quad", "tet", "hex"}
            Cell type.
        orientation : {"consistent", "any"}
            ``"consistent"``: all cells must have the same orientation (a cell of the other
            sign is reported as inverted; a mesh that is negative throughout is re-ordered).
            ``"any"``: the node order carries no orientation (e.g. scikit-fem's sorted
            simplices): every cell is re-ordered to positive on its own; cells whose
            Jacobian vanishes or changes sign inside are rejected, and an inverted cell is
            detected geometrically, as two neighbours on the same side of their shared face.
        orphans : {"refuse", "keep"}
            ``"refuse"`` (the default, for user input): a point that no cell references is an
            error (an orphaned node). ``"keep"``: such points stay particles with an empty nodal
            domain (volume 0, centroid at the particle, second moment 0, spacing 0), for a
            caller that supplies their domains itself (the reference reset across a crack,
            :func:`spg.geometry.cut.cut_reference`); such a cloud is not ready for integration
            until it has.

        Returns
        -------
        ParticleCloud
            Cells are stored positively oriented (see :attr:`cells`).
        """
        if points is None or isinstance(points, (str, bytes)):
            raise InputTypeError(f"points must be an (N, 2) or (N, 3) array of coordinates, got {points!r}")
        try:
            raw = np.asarray(points)
            if raw.dtype == bool or raw.dtype.kind not in "iuf":
                raise TypeError
            points = raw.astype(float)
        except (TypeError, ValueError):
            raise InputTypeError("points must be an (N, 2) or (N, 3) array of real coordinates, got "
                                 f"{_val.show(points)}") from None
        if not isinstance(cell_type, str):
            raise InputTypeError(f"cell_type must be one of 'tri', 'quad', 'tet', 'hex', got {cell_type!r}")
        if points.ndim != 2 or points.shape[1] not in (2, 3):
            raise InputError(f"points must have shape (N, 2) or (N, 3), got {points.shape}")
        if cell_type not in _dc.CELL_DIM:
            raise InputError(f"unknown cell type {cell_type!r}; expected one of 'tri', 'quad', 'tet', 'hex'")
        d = _dc.CELL_DIM[cell_type]
        if points.shape[1] != d:
            raise InputError(f"cell type {cell_type!r} needs {d}D points, got points of shape {points.shape}")
        if orientation not in ("consistent", "any"):
            raise InputError(f"orientation must be 'consistent' or 'any', got {orientation!r}")
        if orphans not in ("refuse", "keep"):
            raise InputError(f"orphans must be 'refuse' or 'keep', got {orphans!r}")
        cells = _check_cells(cells, cell_type, points.shape[0])
        return _build(points, cells, cell_type, orient_each=orientation == "any", orphans=orphans == "keep")

    @classmethod
    def grid(cls, lower, upper, shape, jitter: float = 0.0, seed: int = 0, periodic: bool = False,
             cell: str = "quad") -> "ParticleCloud":
        """Particles on a uniform tensor grid of a box.

        Parameters
        ----------
        lower, upper : (d,) array_like of float
            Box corners (length), d = 2 or 3, ``upper > lower``.
        shape : (d,) array_like of int
            Number of cells per axis (``shape + 1`` nodes per axis; ``shape`` nodes per axis
            when periodic).
        jitter : float
            Interior nodes (all nodes when periodic) move by a uniform random offset in
            ``[-jitter h_k, jitter h_k]`` along each axis k; ``0 <= jitter < 0.5``.
        seed : int
            Seed of the ``numpy.random.Generator`` (deterministic).
        periodic : bool
            Torus of period ``upper - lower``: no boundary facets, wrapped connectivity.
        cell : {"quad", "tri"} in 2D, {"hex", "tet"} in 3D
            Cell type of the underlying mesh (tri: 2 per grid cell; tet: 6 per grid cell).

        Returns
        -------
        ParticleCloud
        """
        lower = _vector(lower, "lower")
        upper = _vector(upper, "upper")
        if isinstance(shape, (str, bytes)) or (isinstance(shape, np.ndarray) and shape.dtype.kind in "USO"):
            raise InputTypeError(f"shape must be 2 or 3 integers (cells per axis), got {shape!r} (strings are "
                                 "not accepted)")
        if isinstance(shape, (list, tuple)) and any(isinstance(v, (bool, np.bool_)) for v in shape):
            raise InputTypeError(f"shape must be 2 or 3 integers (cells per axis), got {shape!r} (booleans are not "
                                 "accepted)")
        try:
            shape_arr = np.asarray(shape)
        except (TypeError, ValueError):
            raise InputError(f"shape must be 2 or 3 integers (cells per axis), got {shape!r}") from None
        if shape_arr.ndim != 1 or shape_arr.size not in (2, 3):
            raise InputError(f"shape must have 2 or 3 entries, got {shape!r}")
        if lower.size != shape_arr.size or upper.size != shape_arr.size:
            raise InputError(f"lower ({lower.size} entries), upper ({upper.size}) and shape ({shape_arr.size}) "
                             "must have the same length (the dimension)")
        if shape_arr.dtype == bool or shape_arr.dtype.kind not in "iuf":
            raise InputTypeError(f"shape must be integers (cells per axis), got {shape!r}")
        if not np.issubdtype(shape_arr.dtype, np.integer):
            if not np.all(np.isfinite(shape_arr.astype(float))) or np.any(shape_arr != np.round(shape_arr)):
                raise InputError(f"shape must be integers, got {shape!r}")
            shape_arr = shape_arr.astype(np.int64)
        bad = np.flatnonzero(shape_arr <= 0)
        if bad.size:
            raise InputError(f"shape must be positive (cells per axis), got shape[{bad[0]}] = {shape_arr[bad[0]]}")
        bad = np.flatnonzero(~(upper > lower))
        if bad.size:
            k = int(bad[0])
            raise InputError(f"upper must exceed lower on every axis, got lower[{k}] = {lower[k]}, "
                             f"upper[{k}] = {upper[k]}")
        axes = [np.linspace(lower[k], upper[k], int(shape_arr[k]) + 1) for k in range(shape_arr.size)]
        return cls.from_axes(axes, jitter=jitter, seed=seed, periodic=periodic, cell=cell)

    @classmethod
    def from_axes(cls, axes: Sequence, jitter: float = 0.0, seed: int = 0, periodic: bool = False,
                  cell: str = "quad") -> "ParticleCloud":
        """Particles on a (possibly graded) tensor grid.

        Parameters
        ----------
        axes : sequence of d (n_k,) array_like of float
            Strictly increasing node coordinates per axis (length), d = 2 or 3, n_k >= 2. When
            ``periodic``, the last entry of each axis is the image of the first
            (period ``axes[k][-1] - axes[k][0]``) and the particles are ``axes[k][:-1]``.
        jitter : float
            Interior nodes (all nodes when periodic) move by a uniform random offset in
            ``[-jitter h, jitter h]`` along each axis, h the smaller of the two grid intervals
            at the node on that axis; ``0 <= jitter < 0.5`` (so nodes never cross). Uniform
            offsets can still invert a cell (at jitter 0.3 about 1 quad in 10^4 and 1 hex in
            150). The offsets of the nodes of every cell that comes out inverted or nearly
            flat (smallest Jacobian below 1e-3 of the unjittered cell's) are redrawn from the
            same generator (deterministic); after 20 rounds the redrawn amplitude of those
            nodes is also reduced by 0.8 per round. A ``ValueError`` suggesting a smaller
            jitter is raised if no valid grid is found within 200 rounds.
        seed : int
            Seed of the ``numpy.random.Generator`` (deterministic).
        periodic : bool
            Torus: jitter applied periodically consistently, no boundary facets, wrapped
            connectivity, ``period`` and ``origin`` set, ``X`` wrapped into the box.
        cell : {"quad", "tri"} in 2D, {"hex", "tet"} in 3D
            Cell type (tri: each grid quad split along its (0,0)-(1,1) diagonal; tet: 6
            tetrahedra per grid hexahedron around its (0,0,0)-(1,1,1) diagonal, conforming).

        Returns
        -------
        ParticleCloud
        """
        return _grid_cloud(axes, jitter, seed, periodic, cell)


# ======================================================================================
# implementation
# ======================================================================================
_MESHIO_NAME = {"tri": "triangle", "quad": "quad", "tet": "tetra", "hex": "hexahedron"}
_FROM_MESHIO = {v: k for k, v in _MESHIO_NAME.items()}
# VTK hexahedron node i is scikit-fem hexahedron node _SKFEM_TO_VTK_HEX[i] (scikit-fem HEX_MAPPING)
_SKFEM_TO_VTK_HEX = np.array([0, 3, 6, 2, 1, 5, 7, 4])
_VTK_TO_SKFEM_HEX = np.argsort(_SKFEM_TO_VTK_HEX)
_GRID_CELLS = {2: ("quad", "tri"), 3: ("hex", "tet")}
_COINCIDENT_REL = 1e-12
_DEGENERATE_REL = 1e-12
_WINDING_PAIRS = 2e7  # facet-pair budget of the overlap check (see _check_conforming)


def _vector(v, name: str) -> np.ndarray:
    if v is None or isinstance(v, (str, bytes)):
        raise InputTypeError(f"{name} must be a vector of 2 or 3 coordinates, got {v!r}")
    try:
        a = np.asarray(v)
        if a.dtype == bool or a.dtype.kind not in "iuf":
            raise TypeError
        a = a.astype(float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a vector of 2 or 3 real coordinates, got {v!r}") from None
    if a.ndim != 1 or a.size not in (2, 3):
        raise InputError(f"{name} must be a vector of 2 or 3 coordinates, got {v!r}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite, got {v!r}")
    return a


def _parse_mesh(mesh):
    """(points (N, d) float, cells (E, nv) int, cell_type, orientation) of a scikit-fem or meshio mesh."""
    try:
        import skfem
    except ImportError:  # pragma: no cover - scikit-fem is a dependency
        skfem = None
    if skfem is not None and isinstance(mesh, skfem.Mesh):
        unsupported = tuple(getattr(skfem, n) for n in
                            ("MeshTri2", "MeshQuad2", "MeshTet2", "MeshHex2", "MeshTri1DG", "MeshQuad1DG",
                             "MeshHex1DG", "MeshLine1DG") if hasattr(skfem, n))
        if isinstance(mesh, unsupported):
            raise InputError(f"unsupported scikit-fem mesh type {type(mesh).__name__}: only the linear meshes "
                             "MeshTri1, MeshQuad1, MeshTet1, MeshHex1 are supported")
        for klass, ct in ((skfem.MeshTri1, "tri"), (skfem.MeshQuad1, "quad"), (skfem.MeshTet1, "tet"),
                          (skfem.MeshHex1, "hex")):
            if isinstance(mesh, klass):
                break
        else:
            raise InputError(f"unsupported scikit-fem mesh type {type(mesh).__name__}: only MeshTri1, "
                             "MeshQuad1, MeshTet1, MeshHex1 are supported")
        p = np.asarray(mesh.p, dtype=float)
        t = np.asarray(mesh.t)
        d, nv = _dc.CELL_DIM[ct], _dc.CELL_NV[ct]
        if p.ndim != 2 or p.shape[0] != d:
            raise InputError(f"{type(mesh).__name__}.p must have shape ({d}, N), got {p.shape}")
        if t.ndim != 2 or t.shape[0] != nv:
            raise InputError(f"{type(mesh).__name__}.t must have shape ({nv}, E), got {t.shape}")
        cells = t.T
        if ct == "hex":
            cells = cells[:, _SKFEM_TO_VTK_HEX]
        return p.T, cells, ct, ("any" if _dc.SIMPLEX[ct] else "consistent")

    if type(mesh).__name__ == "Mesh" and hasattr(mesh, "cells") and hasattr(mesh, "points"):
        import meshio

        if isinstance(mesh, meshio.Mesh):
            return _parse_meshio(mesh)
    raise InputError(f"unsupported mesh type {type(mesh).__module__}.{type(mesh).__name__}: pass a scikit-fem "
                     "MeshTri/MeshQuad/MeshTet/MeshHex or a meshio.Mesh (or use ParticleCloud.from_arrays)")


_VOLUME_PREFIX_3D = ("tetra", "hexahedron", "wedge", "pyramid", "penta", "polyhedron")
_VOLUME_PREFIX_2D = ("triangle", "quad", "polygon")


def _parse_meshio(mesh):
    blocks = [(b.type, np.asarray(b.data)) for b in mesh.cells]
    vol3 = [(t, c) for t, c in blocks if t.startswith(_VOLUME_PREFIX_3D)]
    vol2 = [(t, c) for t, c in blocks if t.startswith(_VOLUME_PREFIX_2D)]
    chosen = vol3 if vol3 else vol2
    if not chosen:
        raise InputError(f"meshio mesh has no supported cells (found blocks {[t for t, _ in blocks]}); "
                         "expected 'triangle', 'quad', 'tetra' or 'hexahedron'")
    types = sorted({t for t, _ in chosen})
    if len(types) > 1:
        raise InputError(f"meshio mesh mixes cell types {types}: only one of 'triangle', 'quad', 'tetra', "
                         "'hexahedron' per mesh is supported")
    mtype = types[0]
    if mtype not in _FROM_MESHIO:
        raise InputError(f"unsupported meshio cell type {mtype!r}: expected 'triangle', 'quad', 'tetra' or "
                         "'hexahedron' (linear cells)")
    ct = _FROM_MESHIO[mtype]
    cells = np.concatenate([c for _, c in chosen], axis=0)
    pts = np.asarray(mesh.points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise InputError(f"meshio points must have shape (N, 2) or (N, 3), got {pts.shape}")
    d = _dc.CELL_DIM[ct]
    if d == 2 and pts.shape[1] == 3:
        z = pts[:, 2]
        nz = np.flatnonzero(z != 0)
        if nz.size:
            raise InputError(f"2D cells ({mtype!r}) with non-zero z coordinates (first: point {nz[0]}, "
                             f"z = {z[nz[0]]}): surface meshes in 3D are not supported")
        pts = pts[:, :2]
    if pts.shape[1] != d:
        raise InputError(f"{mtype!r} cells need {d}D points, got points of shape {pts.shape}")
    return pts, cells, ct, "consistent"


def _check_cells(cells, cell_type: str, n_points: int) -> np.ndarray:
    if cells is None or isinstance(cells, (str, bytes)):
        raise InputTypeError(f"cells must be an (E, nv) array of node indices, got {cells!r}")
    try:
        c = np.asarray(cells)
    except (TypeError, ValueError):
        raise InputError(f"cells must be a rectangular (E, nv) array of node indices, got "
                         f"{_val.show(cells)}") from None
    if c.dtype == bool or c.dtype.kind not in "iuf":
        raise InputTypeError(f"cells must hold integer node indices, got dtype {c.dtype}")
    nv = _dc.CELL_NV[cell_type]
    if c.ndim != 2 or c.shape[1] != nv:
        raise MeshError(f"{cell_type!r} cells must have shape (E, {nv}), got {c.shape}")
    if c.shape[0] == 0:
        raise MeshError("the mesh has no cells")
    if not np.issubdtype(c.dtype, np.integer):
        cf = np.asarray(c, dtype=float)
        if not np.all(np.isfinite(cf)) or np.any(cf != np.round(cf)):
            raise MeshError("cell connectivity must be integers")
    c = c.astype(np.int64)
    bad = np.flatnonzero((c < 0).any(axis=1) | (c >= n_points).any(axis=1))
    if bad.size:
        raise MeshError(f"cell {bad[0]} references a node outside 0..{n_points - 1}: {c[bad[0]].tolist()}")
    return c


def _check_points(X: np.ndarray, period: np.ndarray | None, origin: np.ndarray | None,
                  distinct: bool = False) -> None:
    """Finite coordinates and no coincident particles (periodic: modulo the period)."""
    from scipy.spatial import cKDTree

    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise InputError(f"non-finite coordinates at particle {bad[0]}: {X[bad[0]]}")
    if X.shape[0] < 2 or distinct:
        return
    if period is None:
        size = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
        tree = cKDTree(X)
    else:
        size = float(np.linalg.norm(period))
        y = np.mod(X - origin, period)
        y = np.where(y >= period, y - period, y)
        tree = cKDTree(y, boxsize=period)
    r = _COINCIDENT_REL * size
    pairs = tree.query_pairs(r, output_type="ndarray")
    if pairs.shape[0]:
        pairs = np.sort(pairs, axis=1)
        k = np.lexsort((pairs[:, 1], pairs[:, 0]))[0]
        i, j = int(pairs[k, 0]), int(pairs[k, 1])
        raise MeshError(f"coincident particles {i} and {j} (distance {np.linalg.norm(X[i] - X[j]):.3g} below "
                         f"{r:.3g} = {_COINCIDENT_REL:g} x bounding-box size) at {X[i]}")


def _orient(cells: np.ndarray, cell_type: str, jac_min: np.ndarray, jac_max: np.ndarray,
            each: bool = False):
    """Validate cell Jacobians.

    Parameters
    ----------
    cells : (E, nv) int64
        Connectivity.
    cell_type : str
        Cell type.
    jac_min, jac_max : (E,) float64
        Extremes of the signed Jacobian determinant of each cell.
    each : bool
        Orient every cell on its own instead of requiring one orientation.

    Returns
    -------
    cells : (E, nv) int64
        The cells, every one positively oriented.
    flipped : (E,) bool
        Cells that were re-ordered (their signed moments must be negated).
    """
    scale = np.mean(np.abs(np.concatenate([jac_min, jac_max])))
    tol = _DEGENERATE_REL * scale if scale > 0 else 0.0
    pos = jac_min > tol
    neg = jac_max < -tol
    what = "signed volume" if _dc.SIMPLEX[cell_type] else "Jacobian determinant"
    bad = np.flatnonzero(~(pos | neg))
    if bad.size:
        e = int(bad[0])
        if _dc.SIMPLEX[cell_type] or max(abs(jac_min[e]), abs(jac_max[e])) <= tol:
            raise MeshError(f"zero-volume (degenerate) {cell_type} cell {e} (nodes {cells[e].tolist()}): "
                             f"{what} {jac_min[e]:.3g}")
        raise InvertedCellError(f"inverted or degenerate {cell_type} cell {e} (nodes {cells[e].tolist()}): the {what} "
                         f"vanishes or changes sign inside the cell (min {jac_min[e]:.3g}, max {jac_max[e]:.3g}); "
                         "check the node order and that the cell is convex")
    if not each:
        npos = int(pos.sum())
        sign_ref_positive = npos >= cells.shape[0] - npos
        minority = np.flatnonzero(neg if sign_ref_positive else pos)
        if minority.size:
            e = int(minority[0])
            raise InvertedCellError(f"inverted {cell_type} cell {e} (nodes {cells[e].tolist()}): its {what} "
                             f"({jac_min[e]:.3g}) has the opposite sign of the other cells")
    cells = np.array(cells, dtype=np.int64, copy=True)
    if np.any(neg):
        cells[neg] = cells[neg][:, _dc.FLIP[cell_type]]
    return cells, neg


def _build(Xu: np.ndarray, cells_u: np.ndarray, cell_type: str, fold: np.ndarray | None = None,
           n_out: int | None = None, period: np.ndarray | None = None,
           origin: np.ndarray | None = None, X_out: np.ndarray | None = None,
           orient_each: bool = False, prevalidated: bool = False, orphans: bool = False) -> ParticleCloud:
    """Shared constructor.

    Parameters
    ----------
    Xu : (Nu, d) float64
        Node coordinates of the (unwrapped) mesh.
    cells_u : (E, nv) int64
        Connectivity on ``Xu``.
    cell_type : str
        Cell type.
    fold : (Nu,) int64, optional
        Particle receiving each unwrapped node (periodic clouds).
    n_out : int, optional
        Number of particles (periodic clouds).
    period, origin : (d,) float64, optional
        Periodic box.
    X_out : (n_out, d) float64, optional
        Particle coordinates (periodic clouds: wrapped into the box).
    orient_each : bool
        Orient every cell on its own (see :func:`_orient`).
    prevalidated : bool
        The caller guarantees distinct particles and positively oriented, valid cells
        (tensor grids: by construction and by the jitter quality check), which skips the
        coincidence search and the Jacobian checks.
    orphans : bool
        Keep nodes that no cell references, with an empty nodal domain (see
        :meth:`ParticleCloud.from_arrays`), instead of refusing them.
    """
    d = Xu.shape[1]
    if fold is None:
        X = Xu
        n_out = Xu.shape[0]
        _check_points(X, None, None, prevalidated)
        used = np.bincount(cells_u.ravel(), minlength=n_out)
        unused = np.flatnonzero(used == 0)
        if unused.size and not orphans:
            raise MeshError(f"particle {unused[0]} (at {X[unused[0]]}) is not referenced by any cell "
                             f"({unused.size} such nodes); remove orphaned nodes (meshio: "
                             "mesh.remove_orphaned_nodes())")
    else:
        X = X_out
        bad = np.flatnonzero(~np.isfinite(Xu).all(axis=1))
        if bad.size:
            raise InputError(f"non-finite coordinates at node {bad[0]}: {Xu[bad[0]]}")
        _check_points(X, period, origin, prevalidated)

    if not prevalidated:  # validate (and orient) before integrating
        if _dc.SIMPLEX[cell_type]:
            jmin = _dc.simplex_signed_volumes(Xu, cells_u)
            jmax = jmin
        elif cell_type == "quad":  # bilinear det J: its extremes are at the corners
            corner = _dc.box_corner_dets(Xu, cells_u, 2)
            jmin, jmax = corner.min(axis=1), corner.max(axis=1)
        else:
            jmin, jmax = _dc.hex_jacobian_extremes(Xu, cells_u)
        cells_u, _ = _orient(cells_u, cell_type, jmin, jmax, orient_each)
        _check_duplicate_cells(cells_u, cell_type)
    index = cells_u if fold is None else fold[cells_u]
    V, S1, S2, _, _ = _dc.dual_moments(Xu, cells_u, cell_type, index=index, n_out=n_out)

    if orphans:  # an empty nodal domain: centroid at the particle, no moments
        off = np.divide(S1, V[:, None], out=np.zeros_like(S1), where=V[:, None] != 0.0)
    else:
        off = S1 / V[:, None]
    centroid = X + off
    M = S2 - V[:, None, None] * off[:, :, None] * off[:, None, :]
    M = 0.5 * (M + M.transpose(0, 2, 1))
    spacing = _dc.nodal_spacing(Xu, cells_u, cell_type, index=index, n_out=n_out)

    if fold is None:
        faces, _, bad, interior = _dc.boundary_faces(cells_u, cell_type, n_out)
        if bad is not None:
            raise MeshError(f"non-manifold mesh: a face of cell {bad} is shared by more than two cells")
        if not prevalidated and interior.size:
            # without a meaningful node order an inverted cell shows as a fold-over; with a
            # consistent order, two cells on the same side of a shared face overlap
            folded = np.flatnonzero(_dc.folded_faces(X, cells_u, cell_type, interior))
            if folded.size:
                nf = _dc.LOCAL_FACES[cell_type].shape[0]
                pair = interior[folded] // nf
                p = int(np.argmin(pair.min(axis=1)))
                e1, e2 = sorted(pair[p].tolist())
                if orient_each:
                    raise InvertedCellError(f"inverted {cell_type} cell: cells {e1} and {e2} lie on the same side of their "
                                    "shared face (the mesh folds over there)")
                raise MeshError(f"overlapping {cell_type} cells {e1} and {e2}: they lie on the same side of their "
                                "shared face, so the mesh covers that region twice; remove the overlapping cells")
        area, normal, cen, pts, w, pn = _dc.facet_geometry(X, faces)
        facets = BoundaryFacets(nodes=faces, area=area, normal=normal, centroid=cen, points=pts, weights=w,
                                point_normals=pn)
        cells_out = cells_u
    else:
        k = _dc.LOCAL_FACES[cell_type].shape[1]
        q = {2: 3, 3: 6, 4: 9}[k]
        facets = BoundaryFacets.empty(d, k, q)
        cells_out = np.ascontiguousarray(index)
    cloud = ParticleCloud(X=np.ascontiguousarray(X), volume=V, centroid=centroid, second_moment=M,
                          spacing=spacing, facets=facets,
                          period=None if period is None else np.asarray(period, float).copy(),
                          cells=cells_out.astype(np.int64), cell_type=cell_type,
                          origin=None if origin is None else np.asarray(origin, float).copy())
    if fold is None and not prevalidated:
        _check_conforming(cloud)
    return cloud


def _check_duplicate_cells(cells: np.ndarray, cell_type: str) -> None:
    """Refuse cells that repeat another cell's node set (in any order)."""
    key = np.sort(cells, axis=1)
    _, first, inverse, counts = _dc.unique_rows(key, return_index=True, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    dup = np.flatnonzero(counts[inverse] > 1)
    if dup.size:
        e2 = int(dup[first[inverse[dup]] != dup][0])
        e1 = int(first[inverse[e2]])
        raise MeshError(f"duplicate {cell_type} cells {e1} and {e2} (same nodes {sorted(cells[e1].tolist())}): "
                        "every region must be covered by exactly one cell; remove the duplicates")


def _check_conforming(cloud: ParticleCloud) -> None:
    """Refuse hanging nodes / non-conforming contact and overlapping (e.g. nested) cells.

    * A boundary particle that lies on a boundary facet it is not a vertex of is a hanging
      node (its facets and the facet it lies on are inner edges that became boundary).
    * Overlap: the generalised winding number of the boundary surface just inside each
      boundary facet must be 1 (it counts the cells covering the point). It is evaluated at
      every facet while facets x surface triangles <= _WINDING_PAIRS (2e7, about 0.4 s), else
      at an evenly spaced subset of the facets (a nested part is then still found unless all
      of its facets are skipped).
    """
    from . import facets as _fc

    F = cloud.facets
    if F.count == 0:
        return
    part, fac = _fc.hanging_nodes(cloud)
    if part.size:
        i, f = int(part[0]), int(fac[0])
        raise MeshError(f"hanging node: particle {i} at {cloud.X[i]} lies on the boundary facet {f} (nodes "
                        f"{F.nodes[f].tolist()}) without being one of its vertices ({part.size} such nodes); "
                        "the mesh is not conforming there (split the neighbouring cell or merge the nodes)")
    pieces = F.count * (4 if F.nodes.shape[1] == 4 else 1)  # quadrilaterals: 4 triangles each
    stride = max(1, int(np.ceil(F.count * pieces / _WINDING_PAIRS)))
    sel = np.arange(0, F.count, stride)
    size = F.area[sel] ** (1.0 / (cloud.dim - 1))
    centre = cloud.X[F.nodes[sel]].mean(axis=1)  # on the facet (also on a bilinear quadrilateral)
    # a tiny depth, so that the probe stays inside even next to a thin notch or slit
    probe = centre - 1e-7 * size[:, None] * F.normal[sel]
    w = _fc.winding_numbers(cloud, probe)
    bad = np.flatnonzero(np.abs(w - 1.0) > 0.5)
    if bad.size:
        j = int(bad[0])
        f = int(sel[j])
        raise MeshError(f"overlapping cells: the point {probe[j]} just inside boundary facet {f} (nodes "
                        f"{F.nodes[f].tolist()}) is covered {w[j]:.0f} times instead of once (a part nested in "
                        "or overlapping another); every region must be covered by exactly one cell")


# --------------------------------------------------------------------------------------
# tensor grids
# --------------------------------------------------------------------------------------
def _grid_cells(n_nodes: Sequence[int], cell_type: str) -> np.ndarray:
    """Connectivity of a tensor node grid (node id = i0 + n0 (i1 + n1 i2), first axis fastest).

    Returns
    -------
    (E, nv) int64
        Positively oriented cells, grid cells in the same (first axis fastest) order, the
        simplices of one grid cell consecutive.
    """
    d = len(n_nodes)
    strides = np.cumprod([1] + list(n_nodes[:-1])).astype(np.int64)
    cidx = np.meshgrid(*[np.arange(n - 1) for n in n_nodes], indexing="ij")
    base = sum(c.ravel(order="F").astype(np.int64) * s for c, s in zip(cidx, strides))
    box = _dc.BOX_CORNERS[d].astype(np.int64)  # (2^d, d)
    corner_off = box @ strides  # (2^d,)
    if cell_type in ("quad", "hex"):
        local = np.arange(2 ** d)[None, :]
    elif cell_type == "tri":
        local = np.array([[0, 1, 2], [0, 2, 3]])
    else:
        # Kuhn / Freudenthal split: one tet per permutation of the axes along the path
        # (0,0,0) -> e_p0 -> e_p0 + e_p1 -> (1,1,1); orientation fixed by the permutation sign
        import itertools

        lookup = {tuple(r): i for i, r in enumerate(box.tolist())}
        tets = []
        for perm in itertools.permutations(range(3)):
            v = np.zeros(3, dtype=np.int64)
            path = [lookup[tuple(v)]]
            for ax in perm:
                v = v.copy()
                v[ax] = 1
                path.append(lookup[tuple(v)])
            if _dc._parity(perm) < 0:
                path[2], path[3] = path[3], path[2]
            tets.append(path)
        local = np.array(tets)
    nodes = base[:, None, None] + corner_off[local][None, :, :]  # (Ncell, nsub, nv)
    return nodes.reshape(-1, local.shape[1])


def _grid_cell_measure(axes, cell_type: str) -> np.ndarray:
    """Quality (see :func:`_cell_quality`) of the undistorted cells of a tensor grid.

    Returns
    -------
    (E,) float64
        Product of the grid intervals of each cell (det dX/dxi of a box cell), divided by
        d! for the simplices (their volume); cells in the order of :func:`_grid_cells`.
    """
    d = len(axes)
    difs = np.meshgrid(*[np.diff(a) for a in axes], indexing="ij")
    vol = np.prod(np.stack([g.ravel(order="F") for g in difs], axis=1), axis=1)
    nsub = {"quad": 1, "hex": 1, "tri": 2, "tet": 6}[cell_type]
    scale = factorial(d) if _dc.SIMPLEX[cell_type] else 1
    return np.repeat(vol / scale, nsub)


def cell_quality(x: np.ndarray, cells: np.ndarray, cell_type: str) -> np.ndarray:
    """Per-cell quality: signed volume (simplices), smallest corner Jacobian (quads: exact
    minimum of the bilinear det J), smallest det J at corners, mid-points and sub-cell Gauss
    points (hexes: the same points :func:`_orient` checks)."""
    if _dc.SIMPLEX[cell_type]:
        return _dc.simplex_signed_volumes(x, cells)
    if cell_type == "quad":
        return _dc.box_corner_dets(x, cells, 2).min(axis=1)
    return _dc.hex_jacobian_extremes(x, cells)[0]


def _grid_cloud(axes, jitter, seed, periodic, cell) -> ParticleCloud:
    if isinstance(axes, (str, bytes)) or not hasattr(axes, "__len__"):
        raise InputTypeError(f"axes must be a sequence of 2 or 3 1D coordinate arrays, got {axes!r}")
    try:
        raw = [np.asarray(a) for a in axes]
    except (TypeError, ValueError) as exc:
        raise InputError(f"axes must be a sequence of 1D coordinate arrays: {exc}") from None
    for k, a in enumerate(raw):
        if a.dtype == bool or a.dtype.kind not in "iuf":
            raise InputTypeError(f"axes[{k}] must hold real coordinates, got dtype {a.dtype}")
    axes = [a.astype(float) for a in raw]
    d = len(axes)
    if d not in (2, 3):
        raise InputError(f"axes must hold 2 or 3 coordinate arrays (the dimension), got {d}")
    if not isinstance(cell, str):
        raise InputTypeError(f"cell must be a string: 'quad' or 'tri' (2D), 'hex' or 'tet' (3D); got {cell!r}")
    if cell not in ("quad", "tri", "hex", "tet"):
        raise InputError(f"unknown cell {cell!r}; expected 'quad' or 'tri' (2D), 'hex' or 'tet' (3D)")
    if cell not in _GRID_CELLS[d]:
        raise InputError(f"cell {cell!r} does not match the dimension {d}: use {' or '.join(map(repr, _GRID_CELLS[d]))}")
    if isinstance(jitter, (bool, np.bool_)) or not isinstance(jitter, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"jitter must be a real number in [0, 0.5), got {jitter!r} ({type(jitter).__name__})")
    jitter = float(jitter)
    seed = _val.seed_value("seed", seed)
    periodic = _val.bool_value("periodic", periodic)
    if not (0.0 <= jitter < 0.5):
        raise InputError(f"jitter must be in [0, 0.5) (fraction of the local spacing), got {jitter}")
    for k, a in enumerate(axes):
        if a.ndim != 1 or a.size < 2:
            raise MeshError(f"axes[{k}] must be a 1D array of at least 2 coordinates, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise MeshError(f"axes[{k}] has non-finite coordinates (first at {np.flatnonzero(~np.isfinite(a))[0]})")
        bad = np.flatnonzero(np.diff(a) <= 0)
        if bad.size:
            raise InputError(f"axes[{k}] must be strictly increasing; it is not at index {bad[0] + 1}")

    n_u = [a.size for a in axes]  # unwrapped nodes per axis
    grids = np.meshgrid(*axes, indexing="ij")
    Xu = np.stack([g.ravel(order="F") for g in grids], axis=1)
    cells_u = _grid_cells(n_u, cell)
    multi_u = np.stack([g.ravel(order="F") for g in np.meshgrid(*[np.arange(n) for n in n_u], indexing="ij")],
                       axis=1)  # (Nu, d) grid indices

    # local spacing per axis and node: the smaller adjacent interval
    if periodic:
        n_o = [n - 1 for n in n_u]
        hloc_axes = []
        for a in axes:
            dif = np.diff(a)
            hloc_axes.append(np.minimum(dif, np.roll(dif, 1)))
        multi_o = multi_u % np.array(n_o)
        strides_o = np.cumprod([1] + n_o[:-1]).astype(np.int64)
        fold = multi_o @ strides_o
        n_out = int(np.prod(n_o))
        first = np.unique(fold, return_index=True)[1]  # one unwrapped node of each particle
        multi_p = multi_o[first]
        movable = np.ones(n_out, dtype=bool)
    else:
        hloc_axes = []
        for a in axes:
            dif = np.diff(a)
            h = np.empty(a.size)
            h[1:-1] = np.minimum(dif[:-1], dif[1:])
            h[0], h[-1] = dif[0], dif[-1]
            hloc_axes.append(h)
        fold = None
        n_out = Xu.shape[0]
        multi_p = multi_u
        movable = np.all((multi_u > 0) & (multi_u < np.array(n_u) - 1), axis=1)
    hloc = np.stack([hloc_axes[k][multi_p[:, k]] for k in range(d)], axis=1)  # (n_out, d)

    offsets = np.zeros((n_out, d))
    if jitter > 0.0:
        rng = np.random.default_rng(seed)
        offsets = rng.uniform(-1.0, 1.0, size=(n_out, d)) * (jitter * hloc)
        offsets[~movable] = 0.0
        q0 = _grid_cell_measure(axes, cell)  # the quality of the undistorted cells
        amplitude = np.full(n_out, jitter)
        owners = cells_u if fold is None else fold[cells_u]  # particles of each cell
        offsets, Xj = repair(Xu, cells_u, cell, offsets, amplitude, hloc, movable, rng, q0, cell_quality,
                             owners=owners, fold=fold, jitter=jitter)
        Xu = Xj

    # |offset| < h/2 on every axis keeps the nodes strictly ordered, hence distinct, and every
    # cell passed the quality check above (or is an undistorted grid cell)
    if not periodic:
        return _build(Xu, cells_u, cell, prevalidated=True)
    lower = np.array([a[0] for a in axes])
    period = np.array([a[-1] - a[0] for a in axes])
    Xo = Xu[first]
    Xo = lower + np.mod(Xo - lower, period)
    Xo = np.where(Xo >= lower + period, Xo - period, Xo)
    return _build(Xu, cells_u, cell, fold=fold, n_out=n_out, period=period, origin=lower, X_out=Xo,
                  prevalidated=True)
