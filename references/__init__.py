"""Independent reference solutions for the SPG verification suite.

Modules
-------
cantilever
    Analytic Timoshenko cantilever (2D) and the 3D plane-strain slab.
materials
    Voigt elasticity matrices (independent of :mod:`spg`).
errors
    Background-quadrature error norms shared by SPG and FE.
fem
    scikit-fem reference solutions with the same boundary conditions.

Further reference modules of this package document themselves.
"""

from .cantilever import TimoshenkoBeam, TimoshenkoSlab, tensor_to_voigt
from .materials import voigt_elasticity
from .errors import (background_quadrature, cantilever_quadrature,
                     relative_errors, strain_to_voigt)

__all__ = [
    "TimoshenkoBeam",
    "TimoshenkoSlab",
    "tensor_to_voigt",
    "voigt_elasticity",
    "background_quadrature",
    "cantilever_quadrature",
    "relative_errors",
    "strain_to_voigt",
]
