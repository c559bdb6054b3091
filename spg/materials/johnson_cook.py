"""``JohnsonCook`` (scene name "johnson_cook"): Johnson-Cook (1983) thermo-viscoplasticity on
the Hencky return map (bracketed Newton iteration; see :mod:`spg.materials.base`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..core.errors import InputError
from ..core.schema import Key
from .base import (ELASTIC_KEYS, MATERIALS, PlasticHenckyMaterial, _check_elastic, _nonnegative,
                   _optional_positive, _positive, _real, _set)


@MATERIALS.register("johnson_cook")
@dataclass(frozen=True)
class JohnsonCook(PlasticHenckyMaterial):
    """Johnson-Cook (1983) thermo-viscoplasticity on the Hencky return map.

    Flow stress ``(A + B ep^n)(1 + C ln(max(epdot/eps_dot0, 1)))(1 - T*^m)``,
    ``T* = clip((T - T_room)/(T_melt - T_room), 0, 1)``.

    Parameters
    ----------
    E, nu : Young's modulus (> 0) and Poisson's ratio (-1 < nu < 0.5).
    A : initial yield stress (> 0); B : hardening coefficient (>= 0); n : hardening exponent
        (>= 0; ``ep^0 = 1``).
    C : strain-rate coefficient (>= 0), used with ``"rate_dependence"``; eps_dot0 : reference
        plastic strain rate (> 0, 1/time).
    m : thermal softening exponent (> 0); T_room < T_melt : room and melting temperatures
        (absolute, T_room >= 0); used with ``"thermal_softening"``.
    heat_capacity : specific heat (> 0, energy/(mass temperature)); taylor_quinney : fraction
        of plastic work converted to heat, in [0, 1]; density : mass density (> 0).
        ``"thermal_softening"`` needs both ``density`` and ``heat_capacity``.

    Effects supported: ``"plasticity"``, ``"rate_dependence"``, ``"thermal_softening"``.
    Output fields: ``"plastic_strain"`` (with ``"plasticity"``), ``"temperature"`` (with
    ``"thermal_softening"``).
    """

    E: float
    nu: float
    A: float
    B: float
    n: float
    C: float = 0.0
    eps_dot0: float = 1.0
    m: float = 1.0
    T_room: float = 293.0
    T_melt: float = 1793.0
    heat_capacity: float | None = None
    taylor_quinney: float = 0.9
    density: float | None = None

    effects_supported: ClassVar[frozenset] = frozenset(
        {"plasticity", "rate_dependence", "thermal_softening"})
    FIELDS: ClassVar[tuple] = ("plastic_strain", "temperature")
    # ranges are the constructor's (its messages name the parameter); absent optional keys take
    # the constructor's defaults
    SCENE_KEYS: ClassVar[tuple] = ELASTIC_KEYS + (
        Key("A", "real", required=True, doc="initial yield stress A > 0 (stress unit)"),
        Key("B", "real", required=True, doc="hardening coefficient B >= 0 (stress unit)"),
        Key("n", "real", required=True, doc="hardening exponent n >= 0 (-)"),
        Key("C", "real", doc="strain-rate coefficient C >= 0 (-; default 0); C > 0 needs the effect "
                             "'rate_dependence'"),
        Key("eps_dot0", "real", lo=1e-6, hi=1e12,
            doc="reference plastic strain rate (1/s; default 1; 1e-6 <= eps_dot0 <= 1e12, the range in which "
                "the rate factor's return map is well-posed in double precision)"),
        Key("m", "real", doc="thermal softening exponent m > 0 (-; default 1)"),
        Key("T_room", "real", doc="room temperature T_room >= 0 (absolute temperature; default 293)"),
        Key("T_melt", "real", doc="melting temperature T_melt > T_room (absolute temperature; default 1793)"),
        Key("heat_capacity", "real",
            doc="specific heat > 0 (energy / (mass temperature)); needed by 'thermal_softening'"),
        Key("taylor_quinney", "real",
            doc="fraction of the plastic work converted to heat, in [0, 1] (-; default 0.9)"),
    )

    def __post_init__(self):
        _check_elastic(self)
        w = "Johnson-Cook"
        _set(self, "A", _positive("A", self.A, w + " yield stress"))
        _set(self, "B", _nonnegative("B", self.B, w + " hardening coefficient"))
        _set(self, "n", _nonnegative("n", self.n, w + " hardening exponent"))
        _set(self, "C", _nonnegative("C", self.C, w + " strain-rate coefficient"))
        _set(self, "eps_dot0", _positive("eps_dot0", self.eps_dot0, w + " reference strain rate"))
        _set(self, "m", _positive("m", self.m, w + " thermal softening exponent"))
        _set(self, "T_room", _nonnegative("T_room", self.T_room, "room temperature"))
        _set(self, "T_melt", _real("T_melt", self.T_melt, what="melting temperature"))
        if self.T_melt <= self.T_room:
            raise InputError(f"melting temperature T_melt must exceed T_room, got "
                             f"T_melt={self.T_melt!r} <= T_room={self.T_room!r}")
        _set(self, "heat_capacity", _optional_positive("heat_capacity", self.heat_capacity,
                                                       "heat capacity"))
        tq = _real("taylor_quinney", self.taylor_quinney, what="Taylor-Quinney coefficient")
        if not (0.0 <= tq <= 1.0):
            raise InputError(f"Taylor-Quinney coefficient taylor_quinney must lie in [0, 1], "
                             f"got taylor_quinney={self.taylor_quinney!r}")
        _set(self, "taylor_quinney", tq)
        _set(self, "density", _optional_positive("density", self.density))

    def _check_thermal(self) -> None:
        missing = [k for k in ("density", "heat_capacity") if getattr(self, k) is None]
        if missing:
            raise InputError(f"effect 'thermal_softening' needs JohnsonCook({', '.join(missing)}=...) "
                             f"for the adiabatic heating dT = taylor_quinney dw / (density heat_capacity)")

    def _initial_temperature(self) -> float:
        return self.T_room

    def flow_stress(self, plastic_strain, plastic_strain_rate=None, temperature=None) -> np.ndarray:
        """Johnson-Cook flow stress; the rate factor only if ``plastic_strain_rate`` is given and
        the softening factor only if ``temperature`` is given."""
        ep = np.asarray(plastic_strain, dtype=float)
        s = self.A + self.B * ep ** self.n
        if plastic_strain_rate is not None:
            x = np.maximum(np.asarray(plastic_strain_rate, dtype=float) / self.eps_dot0, 1.0)
            s = s * (1.0 + self.C * np.log(x))
        if temperature is not None:
            Ts = np.clip((np.asarray(temperature, dtype=float) - self.T_room)
                         / (self.T_melt - self.T_room), 0.0, 1.0)
            s = s * (1.0 - Ts ** self.m)
        return s

    def _kernel_params(self) -> tuple[tuple, bool]:
        heat = 0.0
        if self.density is not None and self.heat_capacity is not None:
            heat = self.taylor_quinney / (self.density * self.heat_capacity)
        return (self.A, self.B, self.n, self.C, self.eps_dot0, self.m, self.T_room, self.T_melt, heat), False

    # -- scenes ------------------------------------------------------------------------------
    @classmethod
    def from_scene(cls, params: dict, dim: int, density: float) -> "JohnsonCook":
        """``JohnsonCook(density=density, **params)`` (absent optional keys: the defaults above)."""
        return cls(density=density, **params)

    def scene_requirements(self) -> tuple:
        req = super().scene_requirements()
        if self.C > 0:
            req += (("rate_dependence", f"material.C = {self.C!r} is a Johnson-Cook rate term",
                     " (set C = 0 or add the effect)"),)
        return req


__all__ = ["JohnsonCook"]
