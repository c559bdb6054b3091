"""Materials behind one protocol (statics: a small-strain tangent; explicit: a finite-strain
update), registered by scene name in :data:`MATERIALS`.

* :mod:`spg.materials.base`: the protocol (:class:`Material`, documented there with shapes and
  units), the registry, the shared Hencky return-map machinery and the parameter checks;
* :mod:`spg.materials.elastic`: :class:`LinearElastic` ("elastic");
* :mod:`spg.materials.j2`: :class:`J2Plasticity` ("j2");
* :mod:`spg.materials.johnson_cook`: :class:`JohnsonCook` ("johnson_cook");
* :mod:`spg.materials.kernels.hencky`: the numba return-map kernel.

A material defined outside :mod:`spg` registers itself with ``@MATERIALS.register("name")``.
"""
from .base import (EFFECTS, MATERIALS, NEWTON_MAXIT, NEWTON_TOL, Material, deviatoric_projector, voigt_isotropic,
                   von_mises)
from .elastic import LinearElastic
from .j2 import J2Plasticity
from .johnson_cook import JohnsonCook

__all__ = ["EFFECTS", "J2Plasticity", "JohnsonCook", "LinearElastic", "MATERIALS", "Material", "NEWTON_MAXIT",
           "NEWTON_TOL", "deviatoric_projector", "voigt_isotropic", "von_mises"]
