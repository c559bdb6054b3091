"""Numba kernels of this layer: jitted array code only (no Python objects)."""
