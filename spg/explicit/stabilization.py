"""The stabilization of the explicit force: one class per reading, with its state, its stress
and its remap at a reference reset.

The stabilization points ``s`` of a group are compared with their anchor ``a`` (the group's
consistency point); their stress ``Pst_s`` enters the force as
``beta sum_s w_s Pst_s (grad Psi_J(x_s) - grad Psi_J(x_a))`` (:mod:`spg.explicit.body`).

* :class:`MaterialStress` (``stabilization_stress = "material"``, reading a): the material runs
  at every stabilization point with its own history, ``Pst_s = P_s - P_a``; for small-strain
  elasticity this is the linear SPG stabilization with the full C, and in plastic flow it
  softens with the material;
* :class:`ElasticStress` (reading b, ``stabilization_modulus = "elastic"``): co-rotational
  elastic ``Pst_s = R_a [C_stab : sym(R_a^T (F_s - F_a))]`` with ``R_a`` from the polar
  decomposition of the anchor's F (zero for a rigid motion), the elastic ``C_stab`` throughout.
  The strain difference ``F_s - F_a`` of a smooth field is the strain gradient times the
  stress-point offset, so the stabilization energy is about ``beta mu h^2 |grad eps|^2``: an
  O(h^2) perturbation in elasticity, but in developed plastic flow, where the material's tangent
  is the hardening modulus (orders of magnitude below ``mu``), it dominates the material's
  resistance and stiffens the plastic zone (the Taylor bar footprint comes out far too small).
  Its memory is erased by every reference reset (``F`` is relative to the current reference);
* :class:`TangentStress` (reading b, ``"tangent"``, the default): incremental and co-rotational,
  ``Sig += C_t : dE`` with ``dE = d sym(R_a^T (F_s - F_a))``, ``Pst = R_a Sig``, where ``C_t`` is
  the anchor's continuum elastic-plastic tangent of a Mises material,
  ``C_stab - 2 mu 3 mu / (3 mu + H) n (x) n`` while the anchor flows (``n`` the unit deviator of
  its stress, ``H`` the hardening slope, :meth:`spg.materials.Material.flow_data`) and ``C_stab``
  otherwise: elastic (and identical to :class:`ElasticStress`) for elastic bodies and for
  hourglass patterns orthogonal to the flow direction, plastic along it. ``Sig`` (S, 3, 3) is a
  state carried through resets (rotated into the spatial frame, since the new reference starts
  at ``R_a = I``).

``C_stab`` (``Options.stabilization``): "deviatoric" (default) keeps the deviatoric part only,
``lam_s = -2 mu / dim``, ``mu_s = mu`` (no volumetric locking); "full" the whole tensor.
"""
from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from .kernels import explicit as nbx

STAB_READINGS = ("material", "elastic")
#: Modulus of the elastic reading (b): "elastic" (the elastic C_stab throughout, total form) or
#: "tangent" (incremental, the anchor's elastic-plastic tangent; see the module docstring).
STAB_MODULI = ("elastic", "tangent")
#: Defaults: reading (b) with the tangent modulus, the only combination that completes the
#: Taylor bar within 5 % of the FE reference (reports/taylor: reading (a) stops at J < 0 after
#: 5.7 us, reading (b) with the elastic modulus gives a footprint 19 % too small). For elastic
#: bodies without resets the tangent modulus is the elastic one exactly.
DEFAULT_STAB_READING = "elastic"
DEFAULT_STAB_MODULUS = "tangent"


def resolve_stabilization(reading: str, modulus: str | None, prefix: str = "") -> str:
    """Check a (reading, modulus) pair and return the modulus (``None``: the default of the
    reading, "tangent" for "elastic"; reading "material" has no modulus of its own, "elastic"
    stands for none). ``prefix`` goes before the key names in the messages (a scene's table)."""
    if reading not in STAB_READINGS:
        raise InputError(f"{prefix}stabilization_stress must be one of {STAB_READINGS}, got {reading!r}")
    if modulus is None:
        return DEFAULT_STAB_MODULUS if reading == "elastic" else "elastic"
    if modulus not in STAB_MODULI:
        raise InputError(f"{prefix}stabilization_modulus must be one of {STAB_MODULI}, got {modulus!r}")
    if modulus != "elastic" and reading != "elastic":
        raise InputError(f"{prefix}stabilization_modulus = {modulus!r} needs stabilization_stress = 'elastic', "
                         f"got {reading!r}")
    return modulus


def stabilization_moduli(lam: float, mu: float, dim: int, kind: str) -> tuple[float, float]:
    """Lame parameters ``(lam_s, mu_s)`` of ``C_stab`` for ``Options.stabilization`` = ``kind``."""
    return (-2.0 * mu / dim, mu) if kind == "deviatoric" else (lam, mu)


class Stabilization:
    """A reading of the stabilization: its state, its stress at the stabilization points and its
    remap through a reference reset.

    Parameters: the 3D Lame parameters ``lam``, ``mu`` of the material, ``dim``, the
    ``Options.stabilization`` kind ("deviatoric" | "full") and ``n_stab`` (S), the number of
    stabilization points.
    """

    reading = ""
    modulus = "elastic"
    #: the material runs at the stabilization points too (their history is the material's)
    material_at_stabilization_points = False
    #: the stabilization's own state is carried point by point through resets
    carries_history = False

    def __init__(self, lam: float, mu: float, dim: int, kind: str, n_stab: int):
        self.mu = mu
        self.dim = dim
        self.deviatoric = kind == "deviatoric"
        self.lam_s, self.mu_s = stabilization_moduli(lam, mu, dim, kind)

    @property
    def state(self) -> dict | None:
        """The stabilization's own history (None: it has none)."""
        return None

    def needs_rotations(self) -> bool:
        """Whether :meth:`stress` reads the anchors' rotations ``R_a``."""
        return True

    def prepare(self, material, old_state: dict, sig: np.ndarray, new_state: dict, n_cons: int):
        """Per-evaluation data from the material update (None: nothing)."""
        return None

    def stress(self, F, P, Ra, anchor, n_cons: int, data, Pst) -> None:
        """Fill ``Pst`` (S, 3, 3) from ``F`` (P, 3, 3), the material's ``P`` and ``Ra`` (n_cons, 3, 3)."""
        raise NotImplementedError

    def commit(self, data) -> None:
        """Accept the evaluation of ``data`` (see :meth:`prepare`)."""

    def remap(self, F, perm, anchor, n_cons: int) -> None:
        """After a reference reset: ``perm`` (P,) new point -> old point (None: identity),
        ``F`` (P, 3, 3) the last committed deformation gradients of the old reference."""


class MaterialStress(Stabilization):
    """Reading (a): ``Pst_s = P_s - P_a`` from the material at every stabilization point."""

    reading = "material"
    material_at_stabilization_points = True

    def needs_rotations(self) -> bool:
        return self.deviatoric

    def stress(self, F, P, Ra, anchor, n_cons, data, Pst):
        nbx.material_stabilization(P, Ra, n_cons, anchor, self.dim, self.deviatoric, Pst)


class ElasticStress(Stabilization):
    """Reading (b), elastic modulus: ``Pst_s = R_a [C_stab : sym(R_a^T (F_s - F_a))]``."""

    reading = "elastic"

    def stress(self, F, P, Ra, anchor, n_cons, data, Pst):
        nbx.elastic_stabilization(F, Ra, n_cons, anchor, self.dim, self.lam_s, self.mu_s, Pst)


class TangentStress(ElasticStress):
    """Reading (b), tangent modulus: ``Sig += C_t : dE``, ``Pst = R_a Sig`` (state ``Sigma``, ``E``).

    Without :meth:`prepare` data (the elastic twin of the stable-step estimate) the stress is
    the elastic one of :class:`ElasticStress`.
    """

    modulus = "tangent"
    carries_history = True

    def __init__(self, lam, mu, dim, kind, n_stab):
        super().__init__(lam, mu, dim, kind, n_stab)
        self.current = dict(Sigma=np.zeros((n_stab, 3, 3)), E=np.zeros((n_stab, 3, 3)))
        self.spare = None  # the arrays of the replaced state, reused by the next evaluation

    def __getstate__(self) -> dict:
        """Pickle (checkpoint) without the spare buffers (scratch, rebuilt on use)."""
        state = dict(self.__dict__)
        state["spare"] = None
        return state

    @property
    def state(self) -> dict:
        return self.current

    def prepare(self, material, old_state, sig, new_state, n_cons):
        """Flow direction and tangent factor of every anchor."""
        nc = n_cons
        gamma = np.zeros(nc)
        ndir = np.zeros((1, 3, 3))  # read only where gamma > 0: none without plastic flow
        flow = material.flow_data(old_state, new_state, nc)  # None: no plastic flow
        if flow is not None:
            flowing, H = flow
            ndir = np.empty((nc, 3, 3))
            nbx.flow_directions(sig, np.ascontiguousarray(flowing), np.ascontiguousarray(H, dtype=float),
                                float(self.mu), ndir, gamma)
        new = self.spare
        if new is None:
            S = self.current["Sigma"].shape[0]
            # E is written in the in-plane block only: the rest stays zero in every reuse
            new = dict(Sigma=np.empty((S, 3, 3)), E=np.zeros((S, 3, 3)))
        return dict(ndir=np.ascontiguousarray(ndir), gamma=gamma, old=self.current, new=new)

    def stress(self, F, P, Ra, anchor, n_cons, data, Pst):
        if data is None:
            super().stress(F, P, Ra, anchor, n_cons, data, Pst)
            return
        o, n = data["old"], data["new"]
        nbx.tangent_stabilization((F, Ra, n_cons, anchor), self.dim, (self.lam_s, self.mu_s, float(self.mu)),
                                  (data["ndir"], data["gamma"]), (o["Sigma"], o["E"], n["Sigma"], n["E"]), Pst)

    def commit(self, data):
        if data is not None:
            # the replaced state's arrays take the next evaluation (nothing else holds them)
            self.spare, self.current = self.current, data["new"]

    def remap(self, F, perm, anchor, n_cons):
        # the incremental stabilization stress lives in the frame of the anchor's rotation R_a;
        # the new reference starts at R_a = I, so rotate it into the spatial frame
        nc = n_cons
        Ra = np.empty((nc, 3, 3))
        nbx.polar_rotations(np.ascontiguousarray(F[:nc]), self.dim, Ra)
        R = Ra[anchor[nc:]]
        Sig = self.current["Sigma"][perm[nc:] - nc]
        self.current = dict(Sigma=np.einsum("sim,smn,sjn->sij", R, Sig, R), E=np.zeros_like(Sig))
        self.spare = None


#: (reading, modulus) -> class
READINGS = {("material", "elastic"): MaterialStress, ("elastic", "elastic"): ElasticStress,
            ("elastic", "tangent"): TangentStress}


def make_stabilization(reading: str, modulus: str | None, lam: float, mu: float, dim: int, kind: str,
                       n_stab: int) -> Stabilization:
    """The stabilization of a (reading, modulus) pair (checked by :func:`resolve_stabilization`)."""
    modulus = resolve_stabilization(reading, modulus)
    return READINGS[(reading, modulus)](lam, mu, dim, kind, n_stab)


__all__ = ["DEFAULT_STAB_MODULUS", "DEFAULT_STAB_READING", "ElasticStress", "MaterialStress", "READINGS",
           "STAB_MODULI", "STAB_READINGS", "Stabilization", "TangentStress", "make_stabilization",
           "resolve_stabilization", "stabilization_moduli"]
