"""Constitutive models behind one interface.

Every material provides

* ``elasticity(dim)``: the small-strain tangent in Voigt form with engineering shear
  (2D order xx, yy, xy; 3D order xx, yy, zz, yz, xz, xy), used by linear statics and by the
  stable-time-step estimate;
* ``deviatoric_elasticity(dim)``: the part of that tangent acting on the deviator only, used
  by the deviatoric stabilisation (a full-C stabilisation locks as nu -> 0.5);
* ``initial_state(n)`` and ``kirchhoff_stress(F, state, dt)``: the finite-strain update used
  by the explicit solver. ``F`` is (P, 3, 3); it returns the Kirchhoff stress (P, 3, 3) and the
  new history state (a dict of arrays). A J2 return map (Hencky, Simo 1992) implements the
  same two methods with its plastic history in the state dict.

Units: consistent with the user's (e.g. Pa, m, kg, s).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PLANES = ("stress", "strain", None)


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
    raise ValueError(f"dimension must be 2 or 3, got {dim}")


def deviatoric_projector(dim: int) -> np.ndarray:
    """Voigt projector onto the (in-plane in 2D) deviatoric strain, engineering shear."""
    n = dim * (dim + 1) // 2
    # normal block I - (1/d) 1 1^T, shear block identity
    P = np.eye(n)
    P[:dim, :dim] -= 1.0 / dim
    return P


@dataclass(frozen=True)
class LinearElastic:
    """Isotropic linear elasticity.

    Parameters
    ----------
    E : Young's modulus (> 0, stress units).
    nu : Poisson's ratio, -1 < nu < 0.5.
    plane : "stress" or "strain" for 2D models; ``None`` for 3D.
    """

    E: float
    nu: float
    plane: str | None = None

    def __post_init__(self):
        if not np.isfinite(self.E) or self.E <= 0.0:
            raise ValueError(f"Young's modulus must be positive and finite, got E={self.E}")
        if not np.isfinite(self.nu) or not (-1.0 < self.nu < 0.5):
            raise ValueError(f"Poisson's ratio must satisfy -1 < nu < 0.5, got nu={self.nu}")
        if self.plane not in PLANES:
            raise ValueError(f"plane must be 'stress', 'strain' or None (3D), got {self.plane!r}")

    @property
    def lame(self) -> tuple[float, float]:
        """3D Lame parameters (lambda, mu)."""
        mu = self.E / (2.0 * (1.0 + self.nu))
        lam = self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        return lam, mu

    @property
    def bulk_modulus(self) -> float:
        return self.E / (3.0 * (1.0 - 2.0 * self.nu))

    def _check_dim(self, dim: int) -> None:
        if dim == 2 and self.plane is None:
            raise ValueError("a 2D model needs LinearElastic(..., plane='stress' or 'strain')")
        if dim == 3 and self.plane is not None:
            raise ValueError(f"a 3D model needs LinearElastic(..., plane=None), got plane={self.plane!r}")
        if dim not in (2, 3):
            raise ValueError(f"dimension must be 2 or 3, got {dim}")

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
        lam, mu = self.lame_in_plane(dim)
        return float(np.sqrt((lam + 2 * mu) / density))

    # -- finite strain (explicit dynamics) -------------------------------------------------
    def initial_state(self, n: int) -> dict:
        """History variables at ``n`` material points (none for elasticity)."""
        return {}

    def kirchhoff_stress(self, F: np.ndarray, state: dict, dt: float = 0.0):
        """Hencky hyperelasticity: ``tau = lambda tr(ln V) I + 2 mu ln V`` for ``F`` (P, 3, 3).

        Reduces to linear elasticity for small strain and is exact under any rigid rotation.
        Returns ``(tau (P, 3, 3), state)``.
        """
        if self.plane == "stress":
            raise ValueError("finite-strain updates need plane strain or 3D (plane stress is not supported)")
        lam, mu = self.lame
        b = np.einsum("pik,pjk->pij", F, F)
        ev, Q = np.linalg.eigh(b)
        eps = 0.5 * np.log(ev)
        tr = eps.sum(axis=1)
        tau_p = lam * tr[:, None] + 2.0 * mu * eps
        tau = np.einsum("pik,pk,pjk->pij", Q, tau_p, Q)
        return tau, state
