"""Geometry: the particle cloud from a mesh (median-dual volumes, centroids, moments, facets),
its generators and the facet search.

``spg.geometry.particles`` (:class:`ParticleCloud`), ``spg.geometry.dualcell`` (exact median-dual
cell quantities), ``spg.geometry.facets`` (boundary facets, normals, winding numbers).
"""
from .particles import BoundaryFacets, ParticleCloud

__all__ = ["BoundaryFacets", "ParticleCloud"]
