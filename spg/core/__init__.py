"""Core: errors, argument validation, method options, Voigt notation, registries.

Nothing here depends on another layer of :mod:`spg`.
"""
