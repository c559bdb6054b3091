"""Discretization options: every method choice and its default in one place.

:class:`Options` is a frozen dataclass; statics (:class:`spg.LinearModel`), the explicit
engine and the scene files read it (``Options.from_dict`` / ``to_dict`` are the scene
format's ``[discretization]`` table). :data:`REASONS` says why each default is what it is;
the measurements behind them are in ``reports/ablation/ablation.md``.
"""
from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from .errors import InputError, InputTypeError
from .validate import choice, positive_float

APPROXIMATIONS = ("gmf", "rk")
SUPPORTS = ("box", "sphere")
INTEGRATIONS = ("scni", "spg", "dni", "gauss")
STRESS_POINTS = ("corner", "axis")
STABILIZATIONS = ("deviatoric", "full")
NODAL_POINTS = ("particle", "centroid")
ESSENTIALS = ("auto", "strong")
KERNELS = ("axes", "adaptive")

REASONS = {
    "approximation": "convex GMF functions have the weak Kronecker property on hull faces, so essential "
                     "conditions go directly on boundary coefficients; RK is kept for comparison",
    "dilation": "D = 1.5 (box support 1.5 h) is the smallest support with which every GMF point of the "
                "graded and jittered sets of the ablation has a regular linear approximation; larger "
                "supports cost time (neighbours grow like D^d) and bring weakly stabilized modes",
    "support": "tensor-product (box) support, the LS-DYNA default; sphere is kept as an option",
    "integration": "stabilized conforming nodal integration over the median-dual sub-cells: the divergence "
                   "identity holds by construction, so the linear patch test passes and the solution "
                   "converges at optimal rates on irregular particles with a symmetric stiffness "
                   "(reports/ablation); 'spg' (multiple nodal stress points) is the seed paper's scheme. The same "
                   "default serves explicit dynamics: on a graded O-grid in statics (a plate with a hole) the 'spg' "
                   "point rule stalls at an L2 error of 2e-2 while SCNI converges at rate 1.9, and the Taylor bar's "
                   "particles come from such an O-grid; on the Taylor bar (case A, against the extrapolated FE) SCNI "
                   "gives L_f -0.8 / +0.01 % and R_f -5.8 / -2.3 % at 0.8 / 0.53 mm, the 'spg' point rule L_f "
                   "-1.2 / -0.4 % and R_f -5.3 / +0.3 % (not monotone at 0.4 mm); reports/taylor has the levels "
                   "down to the finest run and the other settings' measured effect",
    "stress_points": "corner layout (2^d points): no spurious modes in the free-square spectrum with beta = 1",
    "beta": "beta = 1 with deviatoric stabilization had no intruding modes and the smallest errors in the "
            "ablation; the seed paper's energy has 1/2",
    "stabilization": "deviatoric: the stabilization acts on strain-gradient deviators only, so it adds no "
                     "volumetric constraint and does not lock as nu -> 0.5",
    "vci": "off: smoothing integration is variationally consistent without it; with point rules on "
           "irregular particles it restores the patch test but brings locking back at nu -> 0.5",
    "nodal_points": "interior nodal points at the particles, boundary ones at the nodal-domain centroids "
                    "(strictly inside, where the convex approximation has gradients)",
    "visibility": "off by default (cost: about one more neighbour search; a convex body is unchanged): turn it "
                  "on for bodies with gaps, slits or re-entrant corners, so that no support reaches across the "
                  "outside of the body (Organ, Fleming, Terry, Belytschko 1996)",
    "essential": "auto: Dirichlet data goes on coefficients where the approximation interpolates (GMF on "
                 "convex faces, unchanged there) and is imposed by Nitsche's method elsewhere (concave faces, "
                 "RK), with the penalty from a local eigenvalue bound, so no parameter is tuned; 'strong' "
                 "imposes on coefficients only (wrong on concave faces: reports/patch)",
    "kernel": "axes: supports aligned with the coordinate axes and sized from the nodal spacing of every "
              "reference, as the statics and the Taylor study were verified with; 'adaptive' (supports that "
              "follow the deformation through resets, rotation invariant: spg.approximation.frames) is an "
              "option until a study shows where it pays",
    "gauss_order": "accurate-quadrature Galerkin reference: Gauss points per source-mesh cell "
                   "(Gauss points per direction on every median-dual sub-cell; 2 gives 12 per triangle)",
}


def _choice(name: str, value, allowed) -> str:
    return choice(name, value, allowed)


def _real(name: str, value, lo: float) -> float:
    return positive_float(name, value, min_value=lo, inclusive_min=True)


@dataclass(frozen=True)
class Options:
    """Method options of a discretization (all defaults in one place; see :data:`REASONS`).

    Attributes
    ----------
    approximation : "gmf" (convex, default) or "rk" (linear reproducing kernel).
    dilation : normalized support size D (a float, or one value per axis), >= 1.0; supports are
        ``a_Ik = D_k h_Ik`` with the nodal spacing h.
    support : kernel support shape, "box" (tensor product) or "sphere".
    integration : "scni" (stabilized conforming nodal integration over the median-dual
        sub-cells, default), "spg" (multiple nodal stress points), "dni" (direct nodal
        integration, unstable), "gauss" (Gauss quadrature on the source-mesh cells: the
        integration-error-free reference of the same approximation).
    stress_points : "corner" or "axis" layout of the "spg" stress points.
    beta : weight of the stabilization (>= 0); scni and spg.
    stabilization : "deviatoric" or "full" elasticity in the stabilization term.
    vci : first-order variationally consistent correction of the nodal test gradients
        (point rules only; the stiffness becomes non-symmetric).
    nodal_points : "particle" or "centroid" placement of the nodal points (values for mass and
        body force; the point rules' gradients).
    gauss_order : quadrature order of ``integration="gauss"``.
    visibility : drop (point, particle) pairs whose segment crosses the outside of the body
        (:mod:`spg.approximation.visibility`), so that kernels do not reach across gaps and slits.
    essential : "auto" (coefficients where the approximation interpolates, Nitsche's method
        where it does not: :mod:`spg.statics.nitsche`) or "strong" (coefficients only; GMF only).
    kernel : "axes" (default: axis-aligned supports sized from the nodal spacing of each
        reference) or "adaptive" (explicit dynamics: supports in per-particle frames that follow
        the deformation through reference resets, :mod:`spg.approximation.frames`).
    """

    approximation: str = "gmf"
    dilation: object = 1.5
    support: str = "box"
    integration: str = "scni"
    stress_points: str = "corner"
    beta: float = 1.0
    stabilization: str = "deviatoric"
    vci: bool = False
    nodal_points: str = "particle"
    gauss_order: int = 2
    visibility: bool = False
    essential: str = "auto"
    kernel: str = "axes"

    def __post_init__(self):
        _choice("approximation", self.approximation, APPROXIMATIONS)
        _choice("support", self.support, SUPPORTS)
        _choice("integration", self.integration, INTEGRATIONS)
        _choice("stress_points", self.stress_points, STRESS_POINTS)
        _choice("stabilization", self.stabilization, STABILIZATIONS)
        _choice("nodal_points", self.nodal_points, NODAL_POINTS)
        _choice("essential", self.essential, ESSENTIALS)
        _choice("kernel", self.kernel, KERNELS)
        object.__setattr__(self, "beta", _real("beta", self.beta, 0.0))
        if not isinstance(self.vci, (bool, np.bool_)):
            raise InputTypeError(f"vci must be True or False, got {self.vci!r}")
        object.__setattr__(self, "vci", bool(self.vci))
        if not isinstance(self.visibility, (bool, np.bool_)):
            raise InputTypeError(f"visibility must be True or False, got {self.visibility!r}")
        object.__setattr__(self, "visibility", bool(self.visibility))
        dil = self.dilation
        if isinstance(dil, (list, tuple, np.ndarray)):
            vals = tuple(_real(f"dilation[{k}]", v, 1.0) for k, v in enumerate(np.asarray(dil, dtype=object).ravel()))
            if len(vals) not in (2, 3):
                raise InputError(f"dilation must be a number or 2 / 3 values (one per axis), got {dil!r}")
            object.__setattr__(self, "dilation", vals)
        else:
            object.__setattr__(self, "dilation", _real("dilation", dil, 1.0))
        if isinstance(self.gauss_order, (bool, np.bool_)) or not isinstance(self.gauss_order, numbers.Integral) \
                or not 1 <= int(self.gauss_order) <= 10:
            raise InputError(f"gauss_order must be an integer in 1..10, got {self.gauss_order!r}")
        object.__setattr__(self, "gauss_order", int(self.gauss_order))
        if self.vci and self.integration in ("scni", "gauss"):
            raise InputError(f"vci=True applies to the point rules 'spg' and 'dni'; integration="
                             f"{self.integration!r} is variationally consistent without it")

    @property
    def petrov_galerkin(self) -> bool:
        """True when test and trial gradients differ (VCI): the stiffness is non-symmetric."""
        return self.vci

    def replace(self, **changes) -> "Options":
        """A copy with some options changed (validated)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise InputError(f"unknown option(s) {sorted(unknown)}; allowed: {[f.name for f in fields(self)]}")
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain dict (the scene format's ``[discretization]`` table)."""
        d = asdict(self)
        if isinstance(d["dilation"], tuple):
            d["dilation"] = list(d["dilation"])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Options":
        """Options from a dict; unknown keys are refused with the list of allowed ones."""
        if not isinstance(d, dict):
            raise InputTypeError(f"options must be a dict, got {type(d).__name__}")
        return cls().replace(**d)


DEFAULTS = Options()
