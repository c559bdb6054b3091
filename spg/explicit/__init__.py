"""Explicit large-strain dynamics: the body, its stabilization, the central-difference
integrator, kinematic conditions, effects, the run loop (job) and its output.

Numba kernels live in :mod:`spg.explicit.kernels`.
"""
