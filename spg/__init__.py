"""spg: Smoothed Particle Galerkin meshfree solid mechanics.

Layers (one module each): particles -> neighbours -> shape functions -> integration ->
assembly -> solvers. See README.md for the architecture.
"""
from .boundary import Dirichlet, Traction
from .errors import (InputError, InputTypeError, InvertedCellError, MeshError, ShapeFunctionError, SingularSystemError,
                     SolverError, SPGError)
from .integration import IntegrationRule, build_rule
from .materials import EFFECTS, J2Plasticity, JohnsonCook, LinearElastic, von_mises
from .options import Options
from .discretization import Discretization, IntegrationPoints
from .model import LinearModel, Solution
from .neighbors import find_neighbors, support_sizes
from .particles import BoundaryFacets, ParticleCloud
from .shape import ShapeFunctions, evaluate
from .body import Body
from .dynamics import CentralDifference, EnergyMonitor, ResetTrigger, stable_step
from .contact import Prescribed, RigidWall
from .job import Job, RunError, RunResult
from .scene import Scene

__version__ = "0.1.0"

__all__ = [
    "BoundaryFacets", "EFFECTS", "J2Plasticity", "JohnsonCook", "von_mises", "Dirichlet", "Discretization", "IntegrationPoints", "Options", "IntegrationRule", "LinearElastic", "LinearModel", "ParticleCloud",
    "ShapeFunctionError", "ShapeFunctions", "Solution", "Traction", "build_rule", "evaluate",
    "find_neighbors", "support_sizes", "SPGError", "InputError", "InvertedCellError", "InputTypeError", "MeshError",
    "SingularSystemError", "SolverError",
    "Body", "CentralDifference", "EnergyMonitor", "ResetTrigger", "stable_step", "Prescribed", "RigidWall",
    "Job", "RunError", "RunResult", "Scene",
]
