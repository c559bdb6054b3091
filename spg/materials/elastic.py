"""``LinearElastic`` (scene name "elastic"): isotropic linear elasticity, Hencky at finite strain.

Small strain: the Voigt tangent of the Lame parameters ``lambda = E nu / ((1 + nu)(1 - 2 nu))``,
``mu = E / (2 (1 + nu))``; in 2D ``plane="strain"`` uses them as they are and
``plane="stress"`` replaces ``lambda`` by ``2 lambda mu / (lambda + 2 mu)``. Finite strain:
``tau = lambda tr(ln V) 1 + 2 mu ln V`` (no history, no effects; see :mod:`spg.materials.base`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..core.errors import InputError
from .base import (ELASTIC_KEYS, MATERIALS, PLANES, HenckyMaterial, _check_elastic, _positive, deviatoric_projector,
                   voigt_isotropic)


@MATERIALS.register("elastic")
@dataclass(frozen=True)
class LinearElastic(HenckyMaterial):
    """Isotropic linear elasticity; at finite strain the Hencky model.

    Parameters
    ----------
    E : Young's modulus (> 0, stress units).
    nu : Poisson's ratio, -1 < nu < 0.5.
    plane : "stress" or "strain" for 2D models; ``None`` for 3D. The finite-strain
        :meth:`update` supports plane strain and 3D only.

    Finite strain: ``tau = lambda tr(ln V) 1 + 2 mu ln V`` (no history, no effects).
    """

    E: float
    nu: float
    plane: str | None = None

    effects_supported: ClassVar[frozenset] = frozenset()
    FIELDS: ClassVar[tuple] = ()
    SCENE_KEYS: ClassVar[tuple] = ELASTIC_KEYS

    def __post_init__(self):
        _check_elastic(self)
        if not (self.plane is None or isinstance(self.plane, str)) or self.plane not in PLANES:
            raise InputError(f"plane must be 'stress', 'strain' or None (3D), got {self.plane!r}")

    def check_dim(self, dim: int) -> None:
        """InputError unless ``plane`` fits the dimension (set in 2D, None in 3D)."""
        if dim == 2 and self.plane is None:
            raise InputError("a 2D model needs LinearElastic(..., plane='stress' or 'strain')")
        if dim == 3 and self.plane is not None:
            raise InputError(f"a 3D model needs LinearElastic(..., plane=None), got plane={self.plane!r}")
        if dim not in (2, 3):
            raise InputError(f"dimension must be 2 or 3, got {dim}")

    def lame_in_plane(self, dim: int) -> tuple[float, float]:
        """Lame parameters of the 2D (plane stress / strain) or 3D model."""
        self.check_dim(dim)
        lam, mu = self.lame
        if dim == 2 and self.plane == "stress":
            lam = 2.0 * lam * mu / (lam + 2.0 * mu)
        return lam, mu

    def elasticity(self, dim: int) -> np.ndarray:
        """Voigt elasticity matrix (3x3 in 2D, 6x6 in 3D), engineering shear."""
        return voigt_isotropic(*self.lame_in_plane(dim), dim)

    def deviatoric_elasticity(self, dim: int) -> np.ndarray:
        """``P_dev C P_dev``: zero on volumetric strain, 2 mu on the deviator."""
        P = deviatoric_projector(dim)
        return P @ self.elasticity(dim) @ P

    def wave_speed(self, density: float, dim: int) -> float:
        """Dilatational wave speed sqrt((lambda + 2 mu)/rho) of the model."""
        density = _positive("density", density)
        lam, mu = self.lame_in_plane(dim)
        return float(np.sqrt((lam + 2 * mu) / density))

    def update(self, F, state: dict, dt: float = 0.0, effects=frozenset()):
        if self.plane == "stress":
            raise InputError("finite-strain updates need plane strain or 3D "
                             "(LinearElastic(..., plane='stress') is not supported)")
        return super().update(F, state, dt, effects)

    update.__doc__ = HenckyMaterial.update.__doc__

    def kirchhoff_stress(self, F: np.ndarray, state: dict, dt: float = 0.0):
        """Hencky Kirchhoff stress of ``F`` (P, 3, 3): ``(tau, state)`` (kept for old callers)."""
        tau, state, _ = self.update(F, state, dt)
        return tau, state

    # -- scenes ------------------------------------------------------------------------------
    @classmethod
    def from_scene(cls, params: dict, dim: int, density: float) -> "LinearElastic":
        """``LinearElastic(E, nu)``, plane strain in 2D (the density is the body's, not the material's)."""
        return cls(params["E"], params["nu"], plane="strain" if dim == 2 else None)


__all__ = ["LinearElastic"]
