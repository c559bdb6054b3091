"""A reference configuration cut by a crack: source-mesh cells left out, their material carried.

A reference reset (:meth:`spg.explicit.body.Body.reset`) rebuilds the nodal domains of the
particles on the source mesh at the moved particles. Once a crack has opened, a cell whose
vertices lie on its two sides (or that holds a free mass point) is stretched across the gap or
inverted, and the moved mesh is refused. :func:`cut_reference` builds the new reference without
those cells (the caller says which it keeps) and carries their material with the particles:

* the median-dual sub-cell of vertex I in a left-out cell is the part of the cell nearest to I,
  the material on I's side of a crack that passes between the vertices; its volume ``V``, first
  moment ``S1 = int (X - X_I) dX`` and second moment ``S2 = int (X - X_I)(X - X_I)^T dX`` (about
  the particle) are integrated exactly in the reference where the cell was last valid
  (:func:`spg.geometry.dualcell.dual_moments`), summed per particle, and from then on mapped
  with the particle's own deformation gradient ``F_I`` at every reset:

      V' = J_I V,    S1' = J_I F_I S1,    S2' = J_I F_I S2 F_I^T,    J_I = det F_I,

  exact for a homogeneous deformation, and first order in the variation of F over the
  sub-cell otherwise (the same first-order map that carries the integration points' history);
* the nodal domain of a particle is the dual cell of its kept cells on the moved particles plus
  its carried sub-cells: the volume, centroid and central second moment of the union. A
  particle that keeps no cell has only carried sub-cells (a free mass point: its value is 1
  and its gradient 0, so ``F_I = I`` and its domain moves rigidly with it); its nodal spacing,
  which sizes its support, is its spacing in the previous reference.

So every particle keeps a nodal domain of positive volume, the integration points of a point
rule keep their number and grouping, and the integrated volume of each piece of the body is the
material it holds (``sum V = sum J V`` of the previous reference for a homogeneous motion); the
lumped masses are not touched (the caller keeps them).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from . import dualcell as _dc
from .particles import BoundaryFacets, ParticleCloud
from ..core.errors import MeshError


@dataclasses.dataclass(frozen=True, eq=False)
class Carried:
    """Sub-cells of left-out cells, summed per particle, about the particle (current reference).

    Attributes
    ----------
    volume : (N,) float64 (length**d).
    first : (N, d) float64, ``int (X - X_I) dX`` (length**(d+1)).
    second : (N, d, d) float64, ``int (X - X_I)(X - X_I)^T dX`` (length**(d+2)).
    cells : int, the number of left-out cells so far.
    """

    volume: np.ndarray
    first: np.ndarray
    second: np.ndarray
    cells: int

    def pushed(self, F: np.ndarray) -> "Carried":
        """The carried sub-cells mapped with the per-particle deformation gradients ``F`` (N, d, d)."""
        J = np.linalg.det(F)
        first = J[:, None] * np.einsum("nij,nj->ni", F, self.first)
        second = J[:, None, None] * np.einsum("nij,njk,nlk->nil", F, self.second, F)
        second = 0.5 * (second + np.swapaxes(second, 1, 2))
        return Carried(J * self.volume, first, second, self.cells)


def subcell_moments(cloud: ParticleCloud, cells: np.ndarray) -> Carried:
    """Per-particle sums of the moments (about the particle) of the sub-cells of ``cells``
    ((E', nv) int64, positively oriented cells of ``cloud``'s mesh) in ``cloud``'s configuration."""
    V, S1, S2, _, _ = _dc.dual_moments(cloud.X, cells, cloud.cell_type, n_out=cloud.n)
    return Carried(V, S1, S2, int(cells.shape[0]))


def cut_reference(old: ParticleCloud, x: np.ndarray, keep: np.ndarray, F: np.ndarray,
                  carried: Carried | None = None) -> tuple[ParticleCloud, Carried]:
    """The new reference at the moved particles ``x`` (N, d) on the cells of ``old`` selected by
    ``keep`` ((E,) bool over ``old.cells``), with the material of the cells left out carried by
    their vertices (module docstring).

    Parameters
    ----------
    old : the current reference (its cells are valid there).
    x : (N, d) the particles' current positions (length), the same order.
    keep : (E,) bool, the cells of ``old.cells`` the new reference keeps (none: a cloud of free
        particles without cells or boundary facets).
    F : (N, d, d) the deformation gradient of each particle from ``old`` to ``x``.
    carried : the sub-cells left out at earlier resets, in ``old`` (None: none).

    Returns
    -------
    (cloud, carried) : the new :class:`ParticleCloud` (cells ``old.cells[keep]``) and the carried
    sub-cells in it (all left-out cells so far).

    Raises
    ------
    MeshError / InvertedCellError : a kept cell is inverted or degenerate at ``x`` (from
    :meth:`ParticleCloud.from_arrays`), or a particle is left without volume.
    """
    keep = np.asarray(keep, dtype=bool)
    N = old.n
    if keep.shape != (old.cells.shape[0],):
        raise MeshError(f"keep must have one entry per cell ({old.cells.shape[0]}), got shape {keep.shape}")
    gone = subcell_moments(old, old.cells[~keep])
    if carried is not None:
        gone = Carried(gone.volume + carried.volume, gone.first + carried.first, gone.second + carried.second,
                       gone.cells + carried.cells)
    gone = gone.pushed(np.ascontiguousarray(F, dtype=float))
    if keep.any():
        mesh = ParticleCloud.from_arrays(x, old.cells[keep], old.cell_type, orphans="keep")
    else:  # every cell lies across the crack (all particles free): no mesh, only carried domains
        x = np.ascontiguousarray(x, dtype=float)
        k = _dc.LOCAL_FACES[old.cell_type].shape[1]
        mesh = ParticleCloud(X=x, volume=np.zeros(N), centroid=x.copy(), second_moment=np.zeros((N, old.dim, old.dim)),
                             spacing=np.zeros_like(x), facets=BoundaryFacets.empty(old.dim, k, old.facets.points.shape[1]),
                             period=None, cells=np.zeros((0, old.cells.shape[1]), dtype=np.int64),
                             cell_type=old.cell_type)
    Vm = mesh.volume
    off = mesh.centroid - mesh.X
    V = Vm + gone.volume
    bad = np.flatnonzero(~(V > 0.0))
    if bad.size:
        raise MeshError(f"particle {bad[0]} has no volume in the cut reference ({bad.size} such): it keeps no cell "
                        "and carries no sub-cell")
    S1 = Vm[:, None] * off + gone.first
    S2 = mesh.second_moment + Vm[:, None, None] * off[:, :, None] * off[:, None, :] + gone.second
    c = S1 / V[:, None]
    M = S2 - V[:, None, None] * c[:, :, None] * c[:, None, :]
    M = 0.5 * (M + np.swapaxes(M, 1, 2))
    spacing = mesh.spacing.copy()
    orphan = np.bincount(mesh.cells.ravel(), minlength=N) == 0
    spacing[orphan] = old.spacing[orphan]
    cloud = dataclasses.replace(mesh, volume=V, centroid=mesh.X + c, second_moment=M, spacing=spacing,
                                facets=_surface_facets(mesh.facets, old.facets))
    return cloud, gone


def _surface_facets(new: BoundaryFacets, old: BoundaryFacets) -> BoundaryFacets:
    """The facets of ``new`` that are facets of ``old`` too (the same vertex set): the body's
    surface without the faces that leaving cells out exposed. Those faces are not the surface of
    the material: the carried sub-cells reach beyond them to about the middle of the left-out
    cells, and the crack itself is the failure effect's (its broken pairs, which no
    approximation crosses); as facets they would put the carried material outside the body
    (nodal points and stress points outside it, supports cut off by the visibility criterion)."""
    if new.count == 0 or old.count == 0:
        return BoundaryFacets.empty(new.normal.shape[1], new.nodes.shape[1], new.points.shape[1])
    kb, ka = np.sort(old.nodes, axis=1), np.sort(new.nodes, axis=1)
    inv = np.asarray(_dc.unique_rows(np.concatenate([kb, ka]), return_inverse=True)[1]).reshape(-1)
    b, a = inv[: kb.shape[0]], inv[kb.shape[0]:]
    on = np.isin(a, b)
    return BoundaryFacets(nodes=new.nodes[on], area=new.area[on], normal=new.normal[on], centroid=new.centroid[on],
                          points=new.points[on], weights=new.weights[on],
                          point_normals=None if new.point_normals is None else new.point_normals[on])


__all__ = ["Carried", "cut_reference", "subcell_moments"]
