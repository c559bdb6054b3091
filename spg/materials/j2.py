"""``J2Plasticity`` (scene name "j2"): von Mises plasticity with linear isotropic hardening on
the Hencky return map (closed-form radial return; see :mod:`spg.materials.base`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..core.schema import Key
from .base import (ELASTIC_KEYS, MATERIALS, PlasticHenckyMaterial, _check_elastic, _nonnegative,
                   _optional_positive, _positive, _set)


@MATERIALS.register("j2")
@dataclass(frozen=True)
class J2Plasticity(PlasticHenckyMaterial):
    """J2 (von Mises) plasticity with linear isotropic hardening, Hencky elasticity.

    Parameters
    ----------
    E, nu : Young's modulus (> 0, stress unit) and Poisson's ratio (-1 < nu < 0.5).
    yield_stress : initial (Kirchhoff) yield stress ``sigma_y > 0`` (stress unit).
    hardening : plastic modulus ``H = d sigma_f / d ep >= 0`` (stress unit; 0: perfect
        plasticity); in a uniaxial test the tangent modulus is ``E H / (E + H)``.
    density : optional mass density (> 0, mass per volume), for :meth:`wave_speed`.

    Effects supported: ``"plasticity"`` (without it the response is Hencky-elastic).
    Output fields: ``"plastic_strain"`` (with ``"plasticity"``).
    """

    E: float
    nu: float
    yield_stress: float
    hardening: float
    density: float | None = None

    effects_supported: ClassVar[frozenset] = frozenset({"plasticity"})
    FIELDS: ClassVar[tuple] = ("plastic_strain",)
    SCENE_KEYS: ClassVar[tuple] = ELASTIC_KEYS + (
        Key("yield_stress", "real", required=True, doc="initial yield stress sigma_y > 0 (stress unit)"),
        Key("hardening", "real", required=True,
            doc="linear hardening modulus H = d sigma_f / d ep >= 0 (stress unit; 0: perfect plasticity)"),
    )

    def __post_init__(self):
        _check_elastic(self)
        _set(self, "yield_stress", _positive("yield_stress", self.yield_stress, "yield stress"))
        _set(self, "hardening", _nonnegative("hardening", self.hardening, "hardening modulus"))
        _set(self, "density", _optional_positive("density", self.density))

    def flow_stress(self, plastic_strain) -> np.ndarray:
        """``sigma_y + H ep``."""
        return self.yield_stress + self.hardening * np.asarray(plastic_strain, dtype=float)

    def _kernel_params(self) -> tuple[tuple, bool]:
        return (self.yield_stress, self.hardening, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0), True

    # -- scenes ------------------------------------------------------------------------------
    @classmethod
    def from_scene(cls, params: dict, dim: int, density: float) -> "J2Plasticity":
        """``J2Plasticity(E, nu, yield_stress, hardening, density=density)``."""
        return cls(params["E"], params["nu"], params["yield_stress"], params["hardening"], density=density)


__all__ = ["J2Plasticity"]
