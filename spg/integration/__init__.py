"""Integration: the seam (:class:`IntegrationPoints`) and the schemes that fill it.

``points`` (the seam table), ``rules`` (point rules: DNI, multiple nodal stress points),
``smoothing`` (SCNI over the median-dual sub-cells), ``gauss`` (cell Gauss quadrature),
``discretization`` (:class:`Discretization`: cloud + options -> points; VCI), ``mass`` (lumped
mass), ``diagnostics`` (integration-constraint residuals).
"""
from .points import CONSISTENCY, STABILIZATION, IntegrationPoints
from .rules import IntegrationRule, build_rule, nodal_points
from .discretization import Discretization

__all__ = ["CONSISTENCY", "STABILIZATION", "Discretization", "IntegrationPoints", "IntegrationRule", "build_rule",
           "nodal_points"]
