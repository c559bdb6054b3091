"""spg: Smoothed Particle Galerkin meshfree solid mechanics.

Layers (one folder each): core -> geometry -> approximation -> integration (the seam) ->
materials -> statics | explicit -> scene. See README.md for the architecture.
``EFFECTS`` is the effect registry (:data:`spg.explicit.effects.EFFECTS`): the built-in effects and
any registered one.
"""
from .statics.boundary import Dirichlet, Traction
from .core.errors import (InputError, InputTypeError, InvertedCellError, MeshError, ShapeFunctionError, SingularSystemError,
                     SolverError, SPGError)
from .integration.rules import IntegrationRule, build_rule
from .materials import J2Plasticity, JohnsonCook, LinearElastic, von_mises
from .core.options import Options
from .integration.discretization import Discretization, IntegrationPoints
from .statics.model import LinearModel, Solution
from .approximation.neighbors import find_neighbors, support_sizes
from .geometry.particles import BoundaryFacets, ParticleCloud
from .approximation.shape import ShapeFunctions, evaluate
from .explicit.body import Body
from .explicit.integrator import CentralDifference, EnergyMonitor, ResetTrigger, stable_step
from .explicit.conditions import Prescribed, RigidWall
from .explicit.effects import EFFECTS
from .explicit.job import Job, RunError, RunResult
from .scene.scene import Scene

__version__ = "0.1.0"

__all__ = [
    "BoundaryFacets", "EFFECTS", "J2Plasticity", "JohnsonCook", "von_mises", "Dirichlet", "Discretization", "IntegrationPoints", "Options", "IntegrationRule", "LinearElastic", "LinearModel", "ParticleCloud",
    "ShapeFunctionError", "ShapeFunctions", "Solution", "Traction", "build_rule", "evaluate",
    "find_neighbors", "support_sizes", "SPGError", "InputError", "InvertedCellError", "InputTypeError", "MeshError",
    "SingularSystemError", "SolverError",
    "Body", "CentralDifference", "EnergyMonitor", "ResetTrigger", "stable_step", "Prescribed", "RigidWall",
    "Job", "RunError", "RunResult", "Scene",
]
