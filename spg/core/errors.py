"""Exceptions raised by spg.

Every error the library raises on purpose derives from :class:`SPGError`, so a caller can
catch spg's own failures without catching unrelated ones. The subclasses also derive from the
built-in class a caller would expect (``ValueError`` for bad input, ``TypeError`` for an
argument of the wrong kind, ``numpy.linalg.LinAlgError`` for a singular or unconverged
linear system), so ``except ValueError`` keeps working.
"""
from __future__ import annotations

import numpy as np


class SPGError(Exception):
    """Base class of the errors spg raises deliberately."""


class InputError(SPGError, ValueError):
    """An argument has an allowed type but a value that is not allowed (the message names it)."""


class InputTypeError(SPGError, TypeError):
    """An argument has a type that is not allowed (the message names it and what is allowed)."""


class MeshError(InputError):
    """A mesh or particle set that cannot define a body (inverted, duplicate or overlapping cells,
    hanging nodes, ...)."""


class InvertedCellError(MeshError):
    """A cell of the mesh is inverted (negative Jacobian) or degenerate."""


class ShapeFunctionError(InputError):
    """A shape function could not be evaluated at some point (the message names the point)."""


class SingularSystemError(SPGError, np.linalg.LinAlgError):
    """The linear system is singular (free rigid-body modes, a free body part) or its solve failed."""


class SolverError(SPGError, np.linalg.LinAlgError):
    """An iterative solve did not converge or a direct solve left a large residual."""


__all__ = ["SPGError", "InputError", "InputTypeError", "MeshError", "InvertedCellError", "ShapeFunctionError",
           "SingularSystemError", "SolverError"]
