"""spg: Smoothed Particle Galerkin meshfree solid mechanics.

Particles carry the unknowns; convex generalized meshfree (GMF) shape functions (the default) or
linear reproducing-kernel functions approximate the displacement; nodal integration is stabilized
conforming (SCNI, over the median-dual sub-cells, the default) or the multiple nodal stress points
of SPG. SI units in scenes; any consistent units from Python.

Statics (linear elasticity, 2D plane strain / stress and 3D)::

    import numpy as np, spg
    cloud = spg.ParticleCloud.grid([0, 0], [1.0, 0.2], [20, 4])
    model = spg.LinearModel(cloud, spg.LinearElastic(200e9, 0.3, plane="strain"))
    u = model.solve(dirichlet=[spg.Dirichlet(lambda x: x[:, 0] < 1e-9, value=0.0)],
                    traction=[spg.Traction(lambda x: x[:, 0] > 1 - 1e-9, value=[0.0, -1e6])])

Explicit dynamics (large strain, J2 / Johnson-Cook plasticity, rigid walls, symmetry planes,
reference resets) from a TOML scene: ``spg.Scene.from_toml(path).run()``, or on the command line
``spg check scene.toml`` (validate, estimate the cost) and ``spg run scene.toml [--out DIR]``.
The scene keys are in the docstring of :mod:`spg.scene.scene` (``help(spg.Scene)``); the checks of
a scene in :mod:`spg.scene.checks`.

Layers (one folder each): core -> geometry -> approximation -> integration (the seam: weights,
roles, parents, shape-function values and gradients per integration point) -> materials ->
statics | explicit -> scene. Registries (materials, shapes, conditions, effects) take new
entries without edits of spg: ``spg.materials.MATERIALS``, ``spg.EFFECTS``. The method as implemented, its
references and its verification are documented in the source repository (docs/method.md and the
reports/ of the verification suite).
"""
from .core.jitcache import ensure_consistent as _ensure_consistent

_ensure_consistent()  # before any kernel runs: cached kernels of changed sources are dropped
from .statics.boundary import Dirichlet, Traction  # noqa: E402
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
from .explicit.failure import Failure
from .explicit.tool import RigidTool  # registers the condition 'rigid_tool'
from .explicit.job import Job, RunError, RunResult
from .scene.scene import Scene

__version__ = "0.1.0"

__all__ = [
    "BoundaryFacets", "EFFECTS", "J2Plasticity", "JohnsonCook", "von_mises", "Dirichlet", "Discretization", "IntegrationPoints", "Options", "IntegrationRule", "LinearElastic", "LinearModel", "ParticleCloud",
    "ShapeFunctionError", "ShapeFunctions", "Solution", "Traction", "build_rule", "evaluate",
    "find_neighbors", "support_sizes", "SPGError", "InputError", "InvertedCellError", "InputTypeError", "MeshError",
    "SingularSystemError", "SolverError",
    "Body", "CentralDifference", "EnergyMonitor", "ResetTrigger", "stable_step", "Prescribed", "RigidTool", "RigidWall",
    "Failure", "Job", "RunError", "RunResult", "Scene",
]
