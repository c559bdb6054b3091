"""Constitutive models behind one interface.

Small strain (linear statics)
-----------------------------
* ``elasticity(dim)``: the small-strain tangent in Voigt form with engineering shear
  (2D order xx, yy, xy; 3D order xx, yy, zz, yz, xz, xy), used by linear statics and by the
  stable-time-step estimate;
* ``deviatoric_elasticity(dim)``: the part of that tangent acting on the deviator only, used
  by the deviatoric stabilisation (a full-C stabilisation locks as nu -> 0.5);
* ``elastic_moduli()``: the 3D Lame parameters ``(lambda, mu)``;
* ``wave_speed(density, dim)``: the dilatational wave speed ``sqrt((lambda + 2 mu) / rho)``.

Finite strain (explicit dynamics): the material protocol
--------------------------------------------------------
A scene names the physical *effects* it wants, a subset of :data:`EFFECTS`:

* ``"plasticity"``: J2 (von Mises) plastic flow with isotropic hardening;
* ``"rate_dependence"``: the strain-rate factor of the flow stress (needs ``"plasticity"``);
* ``"thermal_softening"``: adiabatic heating by plastic work and the thermal softening factor
  of the flow stress (needs ``"plasticity"``).

Every material has

* ``effects_supported``: frozenset of the effects it can supply. Asking for any other effect
  raises :class:`~spg.core.errors.InputError` naming it (``LinearElastic`` supplies none, so an
  elastic scene passes ``effects=frozenset()``; ``J2Plasticity`` supplies ``"plasticity"``;
  ``JohnsonCook`` all three). Without ``"plasticity"`` every material is Hencky-elastic with
  its ``E`` and ``nu``.
* ``state = initial_state(n, effects=frozenset())``: the history of ``n`` material points, a
  dict of numpy arrays holding only what the effects need:

  ===================  ==========  ==================================================  ============
  key                  shape       meaning                                             allocated if
  ===================  ==========  ==================================================  ============
  ``"Cp_inv"``         (n, 3, 3)   inverse plastic right Cauchy-Green tensor           plasticity
                                   ``Cp^-1 = Fp^-1 Fp^-T`` (reference configuration,
                                   initially the identity; ``det = 1``)
  ``"plastic_strain"`` (n,)        equivalent (Mises) logarithmic plastic strain       plasticity
  ``"temperature"``    (n,)        temperature (initially ``T_room``)                  thermal_softening
  ===================  ==========  ==================================================  ============

  Elasticity allocates nothing (an empty dict); the rate term needs no history (the plastic
  strain rate is the increment of the step over ``dt``).
* ``tau, state_new, dw = update(F, state, dt, effects)``: ``F`` (P, 3, 3) is the deformation
  gradient at the end of the step (plane strain: ``F[:, 2, 2] = 1``, ``F[:, 0:2, 2] =
  F[:, 2, 0:2] = 0``). Returns the Kirchhoff stress ``tau = J sigma`` (P, 3, 3), a *new* state
  dict (new arrays; the input state is never modified, so a rejected step or a restart just
  reuses the old dict) and the plastic work increment per unit reference volume ``dw`` (P,)
  (zeros for elastic points). With ``"rate_dependence"`` a step ``dt = 0`` admits no plastic increment (the
  rate factor is unbounded): it returns the elastic trial with the committed history (the
  explicit engine's zero-time evaluations at the start and after a reference reset).

Kinematics and return map (Simo 1992, CMAME 99:61; Simo & Hughes 1998, *Computational
Inelasticity*, ch. 9): multiplicative split ``F = Fe Fp``, trial elastic left Cauchy-Green
tensor ``be_tr = F Cp_inv_n F^T``, elastic Hencky law ``tau = lambda tr(eps_e) 1 + 2 mu eps_e``
with ``eps_e = 1/2 ln be``, and a radial return in principal logarithmic strain space (isochoric
plastic flow: ``det Cp`` is preserved). Without plasticity this is Hencky hyperelasticity
``tau = lambda tr(ln V) 1 + 2 mu ln V``, which reduces to linear elasticity at small strain and
is exact under rigid rotations. The equivalent plastic strain is the Mises measure of the
logarithmic plastic strain, so in a uniaxial test ``tau_11 = E (eps - ep)`` exactly.

Flow stresses (Kirchhoff, vs the equivalent log plastic strain ``ep``):

* ``J2Plasticity``: ``sigma_y + H ep`` (closed-form return, exact for linear hardening);
* ``JohnsonCook`` (Johnson & Cook 1983): ``(A + B ep^n)(1 + C ln(max(epdot/eps_dot0, 1)))
  (1 - T*^m)``, ``T* = (T - T_room)/(T_melt - T_room)`` clamped to [0, 1], ``epdot = dep/dt``
  (rate factor only with ``"rate_dependence"``, softening factor only with
  ``"thermal_softening"``); scalar Newton iteration on the plastic increment, safeguarded by
  bisection inside the bracket ``[0, f_trial/(3 mu)]``, converged when the residual is below
  ``NEWTON_TOL`` times the trial Mises stress (or the bracket has collapsed to round-off), at
  most ``NEWTON_MAXIT`` iterations; failure raises :class:`~spg.core.errors.SolverError` naming the
  point.

Thermal coupling is staggered (isothermal split): the flow stress of a step uses the
temperature at its start, then ``T += taylor_quinney * dw / (density * heat_capacity)``.
``dw = tau_{n+1} : d eps^p = q_{n+1} dep`` is the plastic work of the step.

Units: consistent with the user's (e.g. Pa, m, kg, s, K, J/(kg K)); ``E``, ``A``, ``B``,
``yield_stress``, ``hardening``, stresses and ``dw`` share the stress unit; temperatures are
absolute (``T_room``, ``T_melt``).
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .kernels.hencky import BAD_F, NOT_CONVERGED, hencky_update
from ..core.errors import InputError, InputTypeError, SolverError

PLANES = ("stress", "strain", None)

#: Effects a scene can ask a material for.
EFFECTS = frozenset({"plasticity", "rate_dependence", "thermal_softening"})

#: Johnson-Cook Newton iteration: residual tolerance relative to the trial Mises stress.
NEWTON_TOL = 1e-13
#: Johnson-Cook Newton iteration cap (bisection-safeguarded; ~55 bisections reach round-off).
NEWTON_MAXIT = 100


def voigt_isotropic(lam: float, mu: float, dim: int) -> np.ndarray:
    """Isotropic Voigt elasticity (engineering shear) for Lame parameters ``lam``, ``mu``."""
    if dim == 2:
        return np.array([[lam + 2 * mu, lam, 0.0], [lam, lam + 2 * mu, 0.0], [0.0, 0.0, mu]])
    if dim == 3:
        C = np.zeros((6, 6))
        C[:3, :3] = lam
        C[np.arange(3), np.arange(3)] = lam + 2 * mu
        C[np.arange(3, 6), np.arange(3, 6)] = mu
        return C
    raise InputError(f"dimension must be 2 or 3, got {dim}")


def deviatoric_projector(dim: int) -> np.ndarray:
    """Voigt projector onto the (in-plane in 2D) deviatoric strain, engineering shear."""
    n = dim * (dim + 1) // 2
    # normal block I - (1/d) 1 1^T, shear block identity
    P = np.eye(n)
    P[:dim, :dim] -= 1.0 / dim
    return P


def von_mises(tau: np.ndarray) -> np.ndarray:
    """Mises equivalent ``sqrt(3/2 |dev tau|^2)`` of stresses (..., 3, 3)."""
    tau = np.asarray(tau, dtype=float)
    dev = tau - np.trace(tau, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) / 3.0
    return np.sqrt(1.5 * np.einsum("...ij,...ij->...", dev, dev))


# -- parameter checks ---------------------------------------------------------------------------

def _real(name: str, value, *, what: str = "") -> float:
    """``value`` as a finite float; InputTypeError for None / bool / complex / strings / arrays."""
    label = f"{what} {name}".strip()
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InputTypeError(f"{label} must be a real number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not np.isfinite(v):
        raise InputError(f"{label} must be finite, got {name}={value!r}")
    return v


def _positive(name, value, what=""):
    v = _real(name, value, what=what)
    if v <= 0.0:
        raise InputError(f"{(what + ' ' + name).strip()} must be positive, got {name}={value!r}")
    return v


def _nonnegative(name, value, what=""):
    v = _real(name, value, what=what)
    if v < 0.0:
        raise InputError(f"{(what + ' ' + name).strip()} must be >= 0, got {name}={value!r}")
    return v


def _optional_positive(name, value, what=""):
    return None if value is None else _positive(name, value, what)


def _check_elastic(obj) -> None:
    """Validate and normalise ``obj.E`` and ``obj.nu`` (frozen dataclasses)."""
    E = _real("E", obj.E, what="Young's modulus")
    if E <= 0.0:
        raise InputError(f"Young's modulus must be positive and finite, got E={obj.E!r}")
    nu = _real("nu", obj.nu, what="Poisson's ratio")
    if not (-1.0 < nu < 0.5):
        raise InputError(f"Poisson's ratio must satisfy -1 < nu < 0.5, got nu={obj.nu!r}")
    object.__setattr__(obj, "E", E)
    object.__setattr__(obj, "nu", nu)


def _set(obj, name, value):
    object.__setattr__(obj, name, value)


# -- shared finite-strain machinery ---------------------------------------------------------------

class _Hencky:
    """Isotropic Hencky elasticity and the protocol; subclasses set the flow-stress parameters."""

    effects_supported: ClassVar[frozenset] = frozenset()

    # -- elastic constants -------------------------------------------------------------------
    @property
    def lame(self) -> tuple[float, float]:
        """3D Lame parameters (lambda, mu)."""
        mu = self.E / (2.0 * (1.0 + self.nu))
        lam = self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        return lam, mu

    @property
    def bulk_modulus(self) -> float:
        return self.E / (3.0 * (1.0 - 2.0 * self.nu))

    def elastic_moduli(self) -> tuple[float, float]:
        """3D Lame parameters ``(lambda, mu)`` of the elastic response (stable-step estimate)."""
        return self.lame

    # -- protocol ----------------------------------------------------------------------------
    def _check_effects(self, effects) -> frozenset:
        if isinstance(effects, str):
            effects = (effects,)
        try:
            eff = frozenset(effects)
        except TypeError:
            raise InputTypeError(f"effects must be a set of effect names, got {effects!r}") from None
        for e in eff:
            if not isinstance(e, str):
                raise InputTypeError(f"effects must be strings, got {e!r}")
        unknown = sorted(eff - EFFECTS)
        if unknown:
            raise InputError(f"unknown effect(s) {unknown}; known effects: {sorted(EFFECTS)}")
        missing = sorted(eff - self.effects_supported)
        if missing:
            have = sorted(self.effects_supported) or "none"
            raise InputError(f"{type(self).__name__} cannot supply the effect(s) {missing} "
                             f"(supported: {have})")
        for e in ("rate_dependence", "thermal_softening"):
            if e in eff and "plasticity" not in eff:
                raise InputError(f"effect '{e}' needs 'plasticity' in the same scene")
        if "thermal_softening" in eff:
            self._check_thermal()
        return eff

    def _check_thermal(self) -> None:  # pragma: no cover - only JohnsonCook supplies it
        pass

    def _initial_temperature(self) -> float:  # pragma: no cover
        raise NotImplementedError

    def initial_state(self, n: int, effects=frozenset(), temperature=None) -> dict:
        """History of ``n`` material points for ``effects`` (see the module docstring).

        ``temperature`` (scalar or (n,)) sets the initial temperature with
        ``"thermal_softening"`` (default ``T_room``); it is ignored otherwise.
        """
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Integral):
            raise InputTypeError(f"number of points n must be an integer, got {n!r}")
        if n < 0:
            raise InputError(f"number of points n must be >= 0, got n={n}")
        n = int(n)
        eff = self._check_effects(effects)
        state = {}
        if "plasticity" in eff:
            state["Cp_inv"] = np.tile(np.eye(3), (n, 1, 1))
            state["plastic_strain"] = np.zeros(n)
        if "thermal_softening" in eff:
            if temperature is None:
                T = np.full(n, self._initial_temperature())
            else:
                T = np.broadcast_to(np.asarray(temperature, dtype=float), (n,)).copy()
                if not np.all(np.isfinite(T)):
                    raise InputError("initial temperature must be finite")
            state["temperature"] = T
        return state

    def _kernel_params(self) -> dict:
        """Flow-stress parameters of the kernel (elastic materials: unused)."""
        return dict(A=1.0, B=0.0, nexp=1.0, C=0.0, epsdot0=1.0, mexp=1.0, T_room=0.0, T_melt=1.0,
                    heat=0.0, linear=True)

    def update(self, F, state: dict, dt: float = 0.0, effects=frozenset()):
        """One step of the finite-strain update: ``(tau (P, 3, 3), new state, dw (P,))``.

        See the module docstring for the meaning of the arguments and results.
        """
        eff = self._check_effects(effects)
        if np.iscomplexobj(F):
            raise InputTypeError("deformation gradient F must be real, got a complex array")
        try:
            F = np.ascontiguousarray(F, dtype=float)
        except (TypeError, ValueError):
            raise InputTypeError(f"deformation gradient F must be a real (P, 3, 3) array") from None
        if F.ndim != 3 or F.shape[1:] != (3, 3):
            raise InputError(f"deformation gradient F must have shape (P, 3, 3), got {F.shape}")
        P = F.shape[0]
        dt = _real("dt", dt, what="time step")
        if dt < 0.0:
            raise InputError(f"time step dt must be >= 0, got dt={dt}")
        plastic = "plasticity" in eff
        rate = "rate_dependence" in eff
        thermal = "thermal_softening" in eff
        if not isinstance(state, dict):
            raise InputTypeError(f"state must be a dict from initial_state, got {type(state).__name__}")

        def get(key, shape):
            if key not in state:
                raise InputError(f"state has no '{key}' (needed by the effects {sorted(eff)}); "
                                 f"make it with initial_state(n, effects)")
            a = np.ascontiguousarray(state[key], dtype=float)
            if a.shape != shape:
                raise InputError(f"state['{key}'] must have shape {shape}, got {a.shape}")
            return a

        empty1, empty3 = np.empty(0), np.empty((0, 3, 3))
        Cp_inv = get("Cp_inv", (P, 3, 3)) if plastic else empty3
        ep = get("plastic_strain", (P,)) if plastic else empty1
        T = get("temperature", (P,)) if thermal else empty1
        tau = np.empty((P, 3, 3))
        Cp_new = np.empty((P, 3, 3)) if plastic else empty3
        ep_new = np.empty(P) if plastic else empty1
        T_new = np.empty(P) if thermal else empty1
        dw = np.empty(P)
        status = np.empty(P, dtype=np.int64)
        k = self._kernel_params()
        lam, mu = self.lame
        hencky_update(F, Cp_inv, ep, T, dt, lam, mu, k["A"], k["B"], k["nexp"], k["C"], k["epsdot0"],
                      k["mexp"], k["T_room"], k["T_melt"], k["heat"], plastic, rate, thermal,
                      k["linear"], NEWTON_TOL, NEWTON_MAXIT, tau, Cp_new, ep_new, T_new, dw, status)
        bad = np.flatnonzero(status == BAD_F)
        if bad.size:
            p = int(bad[0])
            raise InputError(f"deformation gradient at point {p} is not admissible (det F = "
                             f"{np.linalg.det(F[p]):.6g} must be positive and finite; "
                             f"{bad.size} point(s) affected)")
        unconv = np.flatnonzero(status == NOT_CONVERGED)
        if unconv.size:
            p = int(unconv[0])
            raise SolverError(f"{type(self).__name__} return map did not converge at point {p} "
                              f"in {NEWTON_MAXIT} iterations ({unconv.size} point(s) affected)")
        new = {key: np.array(val, copy=True) for key, val in state.items()}
        if plastic:
            new["Cp_inv"] = Cp_new
            new["plastic_strain"] = ep_new
        if thermal:
            new["temperature"] = T_new
        return tau, new, dw


@dataclass(frozen=True)
class LinearElastic(_Hencky):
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

    def __post_init__(self):
        _check_elastic(self)
        if not (self.plane is None or isinstance(self.plane, str)) or self.plane not in PLANES:
            raise InputError(f"plane must be 'stress', 'strain' or None (3D), got {self.plane!r}")

    def _check_dim(self, dim: int) -> None:
        if dim == 2 and self.plane is None:
            raise InputError("a 2D model needs LinearElastic(..., plane='stress' or 'strain')")
        if dim == 3 and self.plane is not None:
            raise InputError(f"a 3D model needs LinearElastic(..., plane=None), got plane={self.plane!r}")
        if dim not in (2, 3):
            raise InputError(f"dimension must be 2 or 3, got {dim}")

    def lame_in_plane(self, dim: int) -> tuple[float, float]:
        """Lame parameters of the 2D (plane stress / strain) or 3D model."""
        self._check_dim(dim)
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

    update.__doc__ = _Hencky.update.__doc__

    def kirchhoff_stress(self, F: np.ndarray, state: dict, dt: float = 0.0):
        """Hencky Kirchhoff stress of ``F`` (P, 3, 3): ``(tau, state)`` (kept for old callers)."""
        tau, state, _ = self.update(F, state, dt)
        return tau, state


class _Plastic(_Hencky):
    """Elastic constants and small-strain tangents of the plasticity models (plane strain / 3D)."""

    def elasticity(self, dim: int) -> np.ndarray:
        """Elastic Voigt matrix, plane strain in 2D (3x3) or 3D (6x6), engineering shear."""
        if dim not in (2, 3):
            raise InputError(f"dimension must be 2 or 3, got {dim}")
        return voigt_isotropic(*self.lame, dim)

    def deviatoric_elasticity(self, dim: int) -> np.ndarray:
        """``P_dev C P_dev`` of :meth:`elasticity`."""
        P = deviatoric_projector(dim)
        return P @ self.elasticity(dim) @ P

    def wave_speed(self, density: float | None = None, dim: int = 3) -> float:
        """Dilatational wave speed ``sqrt((lambda + 2 mu)/rho)`` (3D / plane strain);
        ``density`` defaults to the material's."""
        if density is None:
            density = self.density
            if density is None:
                raise InputError(f"wave_speed needs a density ({type(self).__name__} has none)")
        density = _positive("density", density)
        if dim not in (2, 3):
            raise InputError(f"dimension must be 2 or 3, got {dim}")
        lam, mu = self.lame
        return float(np.sqrt((lam + 2 * mu) / density))


@dataclass(frozen=True)
class J2Plasticity(_Plastic):
    """J2 (von Mises) plasticity with linear isotropic hardening, Hencky elasticity.

    Parameters
    ----------
    E, nu : Young's modulus (> 0) and Poisson's ratio (-1 < nu < 0.5).
    yield_stress : initial (Kirchhoff) yield stress ``sigma_y > 0``.
    hardening : plastic modulus ``H = d sigma_f / d ep >= 0`` (0: perfect plasticity); in a
        uniaxial test the tangent modulus is ``E H / (E + H)``.
    density : optional mass density (> 0), for :meth:`wave_speed`.

    Effects supported: ``"plasticity"`` (without it the response is Hencky-elastic).
    """

    E: float
    nu: float
    yield_stress: float
    hardening: float
    density: float | None = None

    effects_supported: ClassVar[frozenset] = frozenset({"plasticity"})

    def __post_init__(self):
        _check_elastic(self)
        _set(self, "yield_stress", _positive("yield_stress", self.yield_stress, "yield stress"))
        _set(self, "hardening", _nonnegative("hardening", self.hardening, "hardening modulus"))
        _set(self, "density", _optional_positive("density", self.density))

    def flow_stress(self, plastic_strain) -> np.ndarray:
        """``sigma_y + H ep``."""
        return self.yield_stress + self.hardening * np.asarray(plastic_strain, dtype=float)

    def _kernel_params(self) -> dict:
        return dict(A=self.yield_stress, B=self.hardening, nexp=1.0, C=0.0, epsdot0=1.0, mexp=1.0,
                    T_room=0.0, T_melt=1.0, heat=0.0, linear=True)


@dataclass(frozen=True)
class JohnsonCook(_Plastic):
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

    def _kernel_params(self) -> dict:
        heat = 0.0
        if self.density is not None and self.heat_capacity is not None:
            heat = self.taylor_quinney / (self.density * self.heat_capacity)
        return dict(A=self.A, B=self.B, nexp=self.n, C=self.C, epsdot0=self.eps_dot0, mexp=self.m,
                    T_room=self.T_room, T_melt=self.T_melt, heat=heat, linear=False)


__all__ = ["EFFECTS", "J2Plasticity", "JohnsonCook", "LinearElastic", "von_mises",
           "voigt_isotropic", "deviatoric_projector"]
