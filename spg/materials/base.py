"""The material protocol, the registry of materials and the shared Hencky machinery.

A material is one class, registered under the name a scene uses (``[material] model = ...``)::

    from spg.materials import MATERIALS, Material

    @MATERIALS.register("neo_hookean")
    class NeoHookean(Material):
        def __init__(self, E, nu): ...
        def elastic_moduli(self): return lam, mu
        def update(self, F, state, dt=0.0, effects=frozenset()): return tau, dict(state), dw

Statics (:class:`spg.LinearModel`), the explicit engine (:class:`spg.Body`), the job and its
output and the scene parser use only the methods and attributes below; nothing outside
:mod:`spg.materials` reads a material's parameters or the keys of its state. :class:`Material`
gives every method a default except :meth:`~Material.elastic_moduli` and (for explicit
dynamics) :meth:`~Material.update`.

Units are the user's, consistently (e.g. Pa, m, kg, s, K, J/(kg K)): stresses, moduli and the
plastic work per unit reference volume share the stress unit; temperatures are absolute.

Identity and effects
--------------------
* ``name`` (class attribute, str): the registry name (set by ``MATERIALS.register``).
* ``effects_supported`` (class attribute, frozenset): the effects of :data:`EFFECTS` the
  material can supply; ``check_effects(effects) -> frozenset`` returns the effects as a
  frozenset or raises :class:`~spg.core.errors.InputError` naming an unknown or unsupported
  effect (or ``rate_dependence`` / ``thermal_softening`` without ``plasticity``).
* ``check_dim(dim)``: InputError unless the material serves a model of dimension ``dim``
  (2: plane strain unless the material says otherwise, 3).

Small strain (linear statics, the stable-step estimate)
-------------------------------------------------------
* ``elasticity(dim) -> (3, 3) | (6, 6)``: the Voigt tangent with engineering shear (2D order
  xx, yy, xy; 3D xx, yy, zz, yz, xz, xy), stress unit. The default is the isotropic tangent of
  :meth:`~Material.elastic_moduli` (plane strain in 2D).
* ``deviatoric_elasticity(dim)``: ``P_dev C P_dev`` (the deviatoric stabilization; a full-C
  stabilization locks as nu -> 0.5).

Any object with ``elasticity(dim)`` is a statics material; ``check_dim`` and
``deviatoric_elasticity`` are used when present.

Finite strain (explicit dynamics)
---------------------------------
* ``elastic_moduli() -> (lambda, mu)``: 3D Lame parameters of the elastic response (stress
  unit), for the stable step and the stabilization.
* ``state = initial_state(n, effects=frozenset(), temperature=None)``: the history of ``n``
  material points, a dict of numpy arrays with leading dimension ``n`` (an empty dict for a
  material without history). ``temperature`` (scalar or (n,), absolute) is the initial
  temperature where the material carries one.
* ``tau, new_state, dw = update(F, state, dt, effects)``: ``F`` (P, 3, 3) is the deformation
  gradient at the end of the step (plane strain: ``F[:, 2, 2] = 1``, ``F[:, 0:2, 2] =
  F[:, 2, 0:2] = 0``), ``dt >= 0`` the step (time). Returns the Kirchhoff stress ``tau = J
  sigma`` (P, 3, 3), a *new* state dict (new arrays; the input state is never modified, so a
  rejected step or a restart reuses the old dict) and the plastic work increment per unit
  reference volume ``dw`` (P,) (zeros where nothing dissipates). ``update(F, {}, 0.0,
  frozenset())`` of the elastic twin (below) is the elastic response.
* ``elastic(dim) -> Material``: the elastic twin (same elastic constants, no history, no
  effects) whose internal force the stable-step estimate measures.
* ``flow_data(old_state, new_state, n) -> (flowing (n,) bool, H (n,)) | None``: on the first
  ``n`` points, where the step flowed plastically and the hardening slope ``H = d sigma_f / d
  ep`` (stress unit) at the new plastic strain, for the elastic-plastic stabilization tangent;
  None for a material (or a state) without plastic flow.
* ``FIELDS`` (class attribute, tuple of str): the names of the per-point output fields the
  material can ever supply; ``fields(state) -> dict`` the ones this state has, name -> (n,)
  array (views of the state: do not modify). The job and its output read them through
  ``fields`` and list them through ``FIELDS`` (today ``"plastic_strain"``, the equivalent
  logarithmic plastic strain, and ``"temperature"``, absolute).

Scenes
------
* ``SCENE_KEYS`` (class attribute, tuple of :class:`spg.core.schema.Key`): every key of the
  scene's ``[material]`` table the model takes besides ``model`` and ``density``.
* ``from_scene(params, dim, density) -> Material`` (classmethod): the material of a scene;
  ``params`` is the table read against ``SCENE_KEYS`` (:func:`spg.core.schema.read`: checked
  values, absent optional keys without default left out), ``dim`` the scene's dimension
  (2: plane strain), ``density`` the mass density (mass per volume).
* ``scene_requirements() -> tuple of (effect, reason, hint)``: the effects the configured
  material needs the scene to name; the scene refuses a missing one with
  ``f"{reason} but scene.effects does not name '{effect}'{hint}"``.

The Hencky materials
--------------------
:class:`HenckyMaterial` (elasticity, J2, Johnson-Cook) is the multiplicative logarithmic
return map of Simo (1992, CMAME 99:61; Simo & Hughes 1998, *Computational Inelasticity*,
ch. 9) in one numba kernel (:mod:`spg.materials.kernels.hencky`). A scene names the physical
*effects* it wants, a subset of :data:`EFFECTS`:

* ``"plasticity"``: J2 (von Mises) plastic flow with isotropic hardening;
* ``"rate_dependence"``: the strain-rate factor of the flow stress (needs ``"plasticity"``);
* ``"thermal_softening"``: adiabatic heating by plastic work and the thermal softening factor
  of the flow stress (needs ``"plasticity"``).

``LinearElastic`` supplies none (an elastic scene passes ``effects=frozenset()``),
``J2Plasticity`` ``"plasticity"``, ``JohnsonCook`` all three. Without ``"plasticity"`` every
Hencky material is elastic with its ``E`` and ``nu``. The state holds only what the effects
need:

===================  ==========  ==================================================  ============
key                  shape       meaning                                             allocated if
===================  ==========  ==================================================  ============
``"Cp_inv"``         (n, 3, 3)   inverse plastic right Cauchy-Green tensor           plasticity
                                 ``Cp^-1 = Fp^-1 Fp^-T`` (reference configuration,
                                 initially the identity; ``det = 1``)
``"plastic_strain"`` (n,)        equivalent (Mises) logarithmic plastic strain       plasticity
``"temperature"``    (n,)        temperature (initially ``T_room``)                  thermal_softening
===================  ==========  ==================================================  ============

The rate term needs no history (the plastic strain rate is the increment of the step over
``dt``). With ``"rate_dependence"`` a step ``dt = 0`` admits no plastic increment (the rate
factor is unbounded): it returns the elastic trial with the committed history (the explicit
engine's zero-time evaluations at the start and after a reference reset).

Kinematics and return map: multiplicative split ``F = Fe Fp``, trial elastic left
Cauchy-Green tensor ``be_tr = F Cp_inv_n F^T``, elastic Hencky law ``tau = lambda tr(eps_e) 1 +
2 mu eps_e`` with ``eps_e = 1/2 ln be``, and a radial return in principal logarithmic strain
space (isochoric plastic flow: ``det Cp`` is preserved). Without plasticity this is Hencky
hyperelasticity ``tau = lambda tr(ln V) 1 + 2 mu ln V``, which reduces to linear elasticity at
small strain and is exact under rigid rotations. The equivalent plastic strain is the Mises
measure of the logarithmic plastic strain, so in a uniaxial test ``tau_11 = E (eps - ep)``
exactly.

Flow stresses (Kirchhoff, vs the equivalent log plastic strain ``ep``):

* ``J2Plasticity``: ``sigma_y + H ep`` (closed-form return, exact for linear hardening);
* ``JohnsonCook`` (Johnson & Cook 1983): ``(A + B ep^n)(1 + C ln(max(epdot/eps_dot0, 1)))
  (1 - T*^m)``, ``T* = (T - T_room)/(T_melt - T_room)`` clamped to [0, 1], ``epdot = dep/dt``
  (rate factor only with ``"rate_dependence"``, softening factor only with
  ``"thermal_softening"``); scalar Newton iteration on the plastic increment, safeguarded by
  bisection inside the bracket ``[0, f_trial/(3 mu)]``, converged when the residual is below
  ``NEWTON_TOL`` times the trial Mises stress (or the bracket has collapsed to round-off), at
  most ``NEWTON_MAXIT`` iterations (both read from this module at every update); failure
  raises :class:`~spg.core.errors.SolverError` naming the point.

Thermal coupling is staggered (isothermal split): the flow stress of a step uses the
temperature at its start, then ``T += taylor_quinney * dw / (density * heat_capacity)``.
``dw = tau_{n+1} : d eps^p = q_{n+1} dep`` is the plastic work of the step.
"""
from __future__ import annotations

import numbers
from typing import ClassVar

import numpy as np

from ..core.errors import InputError, InputTypeError, SolverError
from ..core.registry import Registry
from ..core.schema import Key
from .kernels.hencky import BAD_F, NOT_CONVERGED, hencky_update

PLANES = ("stress", "strain", None)

#: Effects a scene can ask a material for.
EFFECTS = frozenset({"plasticity", "rate_dependence", "thermal_softening"})

#: Johnson-Cook Newton iteration: residual tolerance relative to the trial Mises stress.
NEWTON_TOL = 1e-13
#: Johnson-Cook Newton iteration cap (bisection-safeguarded; ~55 bisections reach round-off).
NEWTON_MAXIT = 100

#: Scene name (``[material] model``) -> material class. Built-ins: "elastic", "j2",
#: "johnson_cook"; ``@MATERIALS.register("name")`` adds one (``MATERIALS.unregister`` removes it).
MATERIALS = Registry("material", "material.model")


def voigt_isotropic(lam: float, mu: float, dim: int) -> np.ndarray:
    """Isotropic Voigt elasticity (engineering shear) for Lame parameters ``lam``, ``mu``
    (stress unit): (3, 3) in 2D, (6, 6) in 3D."""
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
    """Mises equivalent ``sqrt(3/2 |dev tau|^2)`` of stresses (..., 3, 3) -> (...)."""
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


def _kernel_array(a) -> np.ndarray:
    """``a`` as a writeable C-contiguous float64 array (the kernel's one compile signature; a
    read-only input is copied, never written)."""
    a = np.ascontiguousarray(a, dtype=float)
    return a if a.flags.writeable else a.copy()


def _count(n) -> int:
    """The number of points ``n`` of :meth:`Material.initial_state` (an integer >= 0)."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Integral):
        raise InputTypeError(f"number of points n must be an integer, got {n!r}")
    if n < 0:
        raise InputError(f"number of points n must be >= 0, got n={n}")
    return int(n)


#: The scene keys of the isotropic elastic constants (every Hencky material takes them).
ELASTIC_KEYS = (
    Key("E", "real", required=True, lo=1e-6, hi=1e16,
        doc="Young's modulus (Pa; scenes are SI: 1e-6 <= E <= 1e16)"),
    Key("nu", "real", required=True, lo=-1.0, lo_open=True, hi=0.5, hi_open=True,
        doc="Poisson's ratio (-), -1 < nu < 0.5"),
)


# -- the protocol -----------------------------------------------------------------------------------

class Material:
    """Base class of the material protocol (see the module docstring for every method).

    A subclass defines at least :meth:`elastic_moduli` (and :meth:`update` for explicit
    dynamics); the defaults are those of an isotropic material without history or effects.
    """

    #: registry name, set by ``MATERIALS.register``
    name: ClassVar[str] = ""
    #: effects of :data:`EFFECTS` the material can supply
    effects_supported: ClassVar[frozenset] = frozenset()
    #: names of the per-point output fields the material can ever supply (see :meth:`fields`)
    FIELDS: ClassVar[tuple] = ()
    #: keys of the scene's [material] table besides "model" and "density"
    SCENE_KEYS: ClassVar[tuple] = ()

    # -- identity and effects ------------------------------------------------------------------
    def check_effects(self, effects) -> frozenset:
        """``effects`` (a set of effect names, or one name) as a frozenset; InputError for an
        unknown or unsupported effect, or a rate / thermal effect without ``plasticity``."""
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

    def _check_thermal(self) -> None:
        """Hook: refuse ``"thermal_softening"`` if a parameter it needs is missing."""

    def check_dim(self, dim: int) -> None:
        """InputError unless the material serves a ``dim``-dimensional model (2: plane strain, 3)."""
        if dim not in (2, 3):
            raise InputError(f"dimension must be 2 or 3, got {dim}")

    # -- small strain --------------------------------------------------------------------------
    def elasticity(self, dim: int) -> np.ndarray:
        """Elastic Voigt matrix, plane strain in 2D (3x3) or 3D (6x6), engineering shear
        (stress unit), from :meth:`elastic_moduli`."""
        if dim not in (2, 3):
            raise InputError(f"dimension must be 2 or 3, got {dim}")
        return voigt_isotropic(*self.elastic_moduli(), dim)

    def deviatoric_elasticity(self, dim: int) -> np.ndarray:
        """``P_dev C P_dev`` of :meth:`elasticity`: zero on volumetric strain."""
        P = deviatoric_projector(dim)
        return P @ self.elasticity(dim) @ P

    # -- finite strain ---------------------------------------------------------------------------
    def elastic_moduli(self) -> tuple[float, float]:
        """3D Lame parameters ``(lambda, mu)`` of the elastic response (stress unit)."""
        raise NotImplementedError(f"{type(self).__name__} must define elastic_moduli() -> (lambda, mu)")

    def initial_state(self, n: int, effects=frozenset(), temperature=None) -> dict:
        """History of ``n`` material points for ``effects``: none by default (an empty dict)."""
        _count(n)
        self.check_effects(effects)
        return {}

    def update(self, F, state: dict, dt: float = 0.0, effects=frozenset()):
        """One step: ``(tau (P, 3, 3) Kirchhoff, new state dict, dw (P,))`` (module docstring)."""
        raise NotImplementedError(f"{type(self).__name__} must define update(F, state, dt, effects) "
                                  f"for finite-strain (explicit) analyses")

    def elastic(self, dim: int) -> "Material":
        """The elastic twin of the stable-step estimate: by default the Hencky
        :class:`~spg.materials.LinearElastic` of :meth:`elastic_moduli` (plane strain in 2D)."""
        lam, mu = self.elastic_moduli()
        E = mu * (3.0 * lam + 2.0 * mu) / (lam + mu)
        nu = lam / (2.0 * (lam + mu))
        return MATERIALS.get("elastic")(E, nu, plane="strain" if dim == 2 else None)  # LinearElastic

    def flow_data(self, old_state: dict, new_state: dict, n: int):
        """``(flowing (n,) bool, H (n,))`` of the first ``n`` points, or None (no plastic flow)."""
        return None

    def fields(self, state: dict) -> dict:
        """Per-point output fields of ``state``: the names of :attr:`FIELDS` it holds -> arrays."""
        return {k: state[k] for k in self.FIELDS if k in state}

    # -- scenes ----------------------------------------------------------------------------------
    @classmethod
    def from_scene(cls, params: dict, dim: int, density: float) -> "Material":
        """The material of a scene's checked ``[material]`` keys (default ``cls(**params)``)."""
        return cls(**params)

    def scene_requirements(self) -> tuple:
        """``(effect, reason, hint)`` of every effect the scene must name (default none)."""
        return ()


# -- shared finite-strain machinery ---------------------------------------------------------------

class HenckyMaterial(Material):
    """Isotropic Hencky elasticity and the return-map kernel; subclasses set ``E``, ``nu`` and
    the flow-stress parameters (:meth:`_kernel_params`)."""

    effects_supported: ClassVar[frozenset] = frozenset()
    SCENE_KEYS: ClassVar[tuple] = ELASTIC_KEYS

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

    def elastic(self, dim: int) -> "Material":
        """The elastic twin: ``LinearElastic(E, nu)``, plane strain in 2D (Hencky, no history)."""
        return MATERIALS.get("elastic")(self.E, self.nu, plane="strain" if dim == 2 else None)  # LinearElastic

    # -- protocol ----------------------------------------------------------------------------
    def _initial_temperature(self) -> float:  # pragma: no cover
        raise NotImplementedError

    def initial_state(self, n: int, effects=frozenset(), temperature=None) -> dict:
        """History of ``n`` material points for ``effects`` (see the module docstring).

        ``temperature`` (scalar or (n,)) sets the initial temperature with
        ``"thermal_softening"`` (default ``T_room``); it is ignored otherwise.
        """
        n = _count(n)
        eff = self.check_effects(effects)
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

    def _kernel_params(self) -> tuple[tuple, bool]:
        """Flow-stress parameters of the kernel, ``((A, B, nexp, C, epsdot0, mexp, T_room, T_melt,
        heat), linear)`` (elastic materials: unused)."""
        return (1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0), True

    def update(self, F, state: dict, dt: float = 0.0, effects=frozenset()):
        """One step of the finite-strain update: ``(tau (P, 3, 3), new state, dw (P,))``.

        See the module docstring for the meaning of the arguments and results.
        """
        eff = self.check_effects(effects)
        if np.iscomplexobj(F):
            raise InputTypeError("deformation gradient F must be real, got a complex array")
        try:
            F = _kernel_array(F)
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
            a = _kernel_array(state[key])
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
        flow, linear = self._kernel_params()
        lam, mu = self.lame
        # one compile signature: float64 tuples, bool flags, (float, int) Newton controls
        hencky_update(F, (Cp_inv, ep, T), dt, (float(lam), float(mu)), tuple(float(v) for v in flow),
                      (bool(plastic), bool(rate), bool(thermal), bool(linear)),
                      (float(NEWTON_TOL), int(NEWTON_MAXIT)), (tau, Cp_new, ep_new, T_new, dw, status))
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


class PlasticHenckyMaterial(HenckyMaterial):
    """The plasticity models on the Hencky return map (plane strain / 3D): a flow stress
    ``flow_stress(ep)`` (stress unit), the plastic output fields and the flow data of the
    elastic-plastic stabilization tangent."""

    FIELDS: ClassVar[tuple] = ("plastic_strain",)

    #: step of the one-sided difference of :meth:`hardening_slope` (plastic strain, -)
    HARDENING_STEP: ClassVar[float] = 1e-6

    def flow_stress(self, plastic_strain) -> np.ndarray:  # pragma: no cover - subclasses
        raise NotImplementedError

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

    def hardening_slope(self, ep) -> np.ndarray:
        """Hardening slope ``d sigma_f / d ep`` (stress unit) at the plastic strains ``ep`` (n,):
        the forward difference of :meth:`flow_stress` (without rate and thermal factors) over
        :attr:`HARDENING_STEP`, clipped at 0."""
        h = self.HARDENING_STEP
        return np.maximum((np.asarray(self.flow_stress(ep + h)) - np.asarray(self.flow_stress(ep))) / h, 0.0)

    def flow_data(self, old_state: dict, new_state: dict, n: int):
        """``(flowing, H)`` of the first ``n`` points: ``flowing`` where the plastic strain grew
        in the step, ``H`` the hardening slope at the new plastic strain; None without the
        ``"plasticity"`` effect (no plastic strain in the state)."""
        if "plastic_strain" not in new_state:
            return None
        ep_new = new_state["plastic_strain"][:n]
        flowing = ep_new > old_state["plastic_strain"][:n]
        return flowing, self.hardening_slope(ep_new)

    def scene_requirements(self) -> tuple:
        return (("plasticity", f"material.model = {self.name!r} is plastic", ""),)


__all__ = ["EFFECTS", "ELASTIC_KEYS", "HenckyMaterial", "MATERIALS", "Material", "NEWTON_MAXIT", "NEWTON_TOL",
           "PlasticHenckyMaterial", "deviatoric_projector", "voigt_isotropic", "von_mises"]
