"""Approximation: supports, O(N) neighbour search, RK / GMF shape functions, visibility.

Numba kernels live in :mod:`spg.approximation.kernels` (window, neighbour search, shape functions).
"""
from .neighbors import Neighbors, find_neighbors, support_sizes
from .shape import ShapeFunctions, evaluate

__all__ = ["Neighbors", "ShapeFunctions", "evaluate", "find_neighbors", "support_sizes"]
