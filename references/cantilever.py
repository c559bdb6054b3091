"""Analytic Timoshenko cantilever under end shear (2D) and its 3D slab.

Geometry and loading (Belytschko, Lu & Gu 1994, IJNME 37:229; docs/method.md section 10)::

    0 <= x <= L,  -D/2 <= y <= D/2,  unit thickness,  I = D^3 / 12,

the edge ``x = 0`` carries the exact displacement (it is *not* clamped), the
edge ``x = L`` carries the parabolic shear traction with resultant ``P`` in
``+y``, top and bottom are traction free.  The closed-form solution (Timoshenko
& Goodier; Belytschko, Lu & Gu 1994) is, with ``E_, nu_`` the effective
constants (plane stress: ``E, nu``; plane strain: ``E/(1-nu^2), nu/(1-nu)``)::

    u_x = -P y / (6 E_ I) [ (6L - 3x) x + (2 + nu_)(y^2 - D^2/4) ]
    u_y =  P / (6 E_ I) [ 3 nu_ y^2 (L - x) + (4 + 5 nu_) D^2 x / 4 + (3L - x) x^2 ]
    sigma_xx = -P (L - x) y / I,   sigma_yy = 0,
    sigma_xy =  P / (2 I) (D^2/4 - y^2).

Sign check: with ``P > 0`` the free end moves in ``+y``; the top fibre
(``y > 0``) is in compression near the support (``sigma_xx < 0``) and the
end resultant ``int sigma_xy dy`` equals ``+P``.  The strains obtained by
differentiating ``u`` equal ``C^-1 sigma`` (checked in
``tests/references/test_cantilever.py``), so these signs are mutually
consistent.

Units are whatever consistent set the inputs use (the standard data set is
dimensionless: ``L = 48, D = 12, E = 3e7, nu = 0.3, P = 1000``);
``P`` is a force per unit thickness.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from .materials import effective_plane_strain_constants, voigt_elasticity

__all__ = ["TimoshenkoBeam", "TimoshenkoSlab", "tensor_to_voigt"]


def _points(x: np.ndarray, dim: int) -> np.ndarray:
    """Return ``x`` as a float array of shape (P, dim) (first ``dim`` columns)."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] < dim:
        raise ValueError(f"points must have shape (P, {dim}), got {x.shape}")
    return x


def tensor_to_voigt(T: np.ndarray, engineering: bool = True) -> np.ndarray:
    """Convert symmetric tensors to Voigt vectors.

    Parameters
    ----------
    T : ndarray, shape (P, d, d)
        Symmetric tensors, ``d`` in {2, 3}.
    engineering : bool
        If True (strains) the shear entries are doubled (``gamma = 2 eps``);
        if False (stresses) they are copied.

    Returns
    -------
    ndarray, shape (P, 3) for d = 2 or (P, 6) for d = 3
        Ordering ``[xx, yy, xy]`` resp. ``[xx, yy, zz, yz, xz, xy]``.
    """
    T = np.asarray(T, dtype=float)
    f = 2.0 if engineering else 1.0
    d = T.shape[-1]
    if d == 2:
        return np.stack([T[..., 0, 0], T[..., 1, 1], f * T[..., 0, 1]], axis=-1)
    if d == 3:
        return np.stack([T[..., 0, 0], T[..., 1, 1], T[..., 2, 2],
                         f * T[..., 1, 2], f * T[..., 0, 2], f * T[..., 0, 1]],
                        axis=-1)
    raise ValueError(f"tensor dimension must be 2 or 3, got {d}")


@dataclass(frozen=True)
class TimoshenkoBeam:
    """Exact 2D Timoshenko cantilever with a parabolic end shear load.

    Parameters
    ----------
    L : float
        Beam length [length]; the support is at ``x = 0``, the load at ``x = L``.
    D : float
        Beam depth [length]; ``-D/2 <= y <= D/2``.
    E : float
        Young's modulus [force / length^2].
    nu : float
        Poisson's ratio [-].
    P : float
        End shear resultant in ``+y`` [force per unit thickness].
    plane : {"stress", "strain"}
        2D assumption.  Stresses do not depend on it; displacements and
        strains use the effective constants ``E_eff``, ``nu_eff``.

    Notes
    -----
    All field methods take points of shape (P, 2) [length] and are
    vectorized.  Strains are full symmetric tensors with tensorial shear
    (``eps_xy = gamma_xy / 2``).
    """

    L: float = 48.0
    D: float = 12.0
    E: float = 3.0e7
    nu: float = 0.3
    P: float = 1000.0
    plane: str = "stress"

    def __post_init__(self):
        if self.plane not in ("stress", "strain"):
            raise ValueError(f"plane must be 'stress' or 'strain', got {self.plane!r}")
        if self.L <= 0 or self.D <= 0 or self.E <= 0:
            raise ValueError("L, D and E must be positive")

    # ------------------------------------------------------------------ data
    @property
    def dim(self) -> int:
        """Spatial dimension (2)."""
        return 2

    @property
    def I(self) -> float:  # noqa: E743 - the standard symbol
        """Second moment of area ``D^3/12`` per unit thickness [length^3]."""
        return self.D ** 3 / 12.0

    @property
    def E_eff(self) -> float:
        """Effective Young's modulus of the displacement formulas [force/length^2]."""
        if self.plane == "stress":
            return self.E
        return effective_plane_strain_constants(self.E, self.nu)[0]

    @property
    def nu_eff(self) -> float:
        """Effective Poisson ratio of the displacement formulas [-]."""
        if self.plane == "stress":
            return self.nu
        return effective_plane_strain_constants(self.E, self.nu)[1]

    @property
    def G(self) -> float:
        """Shear modulus ``E / (2 (1 + nu))`` [force/length^2] (same for both planes)."""
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def lower(self) -> np.ndarray:
        """Lower corner ``(0, -D/2)`` of the beam, shape (2,) [length]."""
        return np.array([0.0, -0.5 * self.D])

    @property
    def upper(self) -> np.ndarray:
        """Upper corner ``(L, D/2)`` of the beam, shape (2,) [length]."""
        return np.array([self.L, 0.5 * self.D])

    def elasticity(self) -> np.ndarray:
        """Voigt elasticity matrix, shape (3, 3) [force/length^2].

        Ordering ``[xx, yy, xy]``, engineering shear strain, plane stress or
        plane strain according to :attr:`plane`.
        """
        return voigt_elasticity(self.E, self.nu, self.plane, dim=2)

    # ---------------------------------------------------------------- fields
    def displacement(self, x: np.ndarray) -> np.ndarray:
        """Exact displacement.

        Parameters
        ----------
        x : ndarray, shape (P, 2)
            Points [length].

        Returns
        -------
        ndarray, shape (P, 2)
            ``(u_x, u_y)`` [length].
        """
        x = _points(x, 2)
        X, Y = x[:, 0], x[:, 1]
        L, D, P, E, nu, I = self.L, self.D, self.P, self.E_eff, self.nu_eff, self.I
        c = P / (6.0 * E * I)
        ux = -c * Y * ((6.0 * L - 3.0 * X) * X + (2.0 + nu) * (Y ** 2 - D ** 2 / 4.0))
        uy = c * (3.0 * nu * Y ** 2 * (L - X) + (4.0 + 5.0 * nu) * D ** 2 * X / 4.0
                  + (3.0 * L - X) * X ** 2)
        return np.stack([ux, uy], axis=1)

    def strain(self, x: np.ndarray) -> np.ndarray:
        """Exact small strain (analytic derivative of :meth:`displacement`).

        Parameters
        ----------
        x : ndarray, shape (P, 2)
            Points [length].

        Returns
        -------
        ndarray, shape (P, 2, 2)
            Symmetric strain tensor [-], tensorial shear ``eps_xy``.
        """
        x = _points(x, 2)
        X, Y = x[:, 0], x[:, 1]
        L, D, P, E, nu, I = self.L, self.D, self.P, self.E_eff, self.nu_eff, self.I
        exx = -P * (L - X) * Y / (E * I)
        eyy = nu * P * (L - X) * Y / (E * I)
        exy = (1.0 + nu) * P / (2.0 * E * I) * (D ** 2 / 4.0 - Y ** 2)
        out = np.empty((x.shape[0], 2, 2))
        out[:, 0, 0] = exx
        out[:, 1, 1] = eyy
        out[:, 0, 1] = out[:, 1, 0] = exy
        return out

    def stress(self, x: np.ndarray) -> np.ndarray:
        """Exact Cauchy stress.

        Parameters
        ----------
        x : ndarray, shape (P, 2)
            Points [length].

        Returns
        -------
        ndarray, shape (P, 2, 2)
            In-plane stress tensor [force/length^2] (``sigma_yy = 0``).
        """
        x = _points(x, 2)
        X, Y = x[:, 0], x[:, 1]
        out = np.zeros((x.shape[0], 2, 2))
        out[:, 0, 0] = -self.P * (self.L - X) * Y / self.I
        out[:, 0, 1] = out[:, 1, 0] = self.P / (2.0 * self.I) * (self.D ** 2 / 4.0 - Y ** 2)
        return out

    def traction(self, x: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Traction ``sigma n`` on a surface with outward unit normal ``n``.

        Parameters
        ----------
        x : ndarray, shape (P, 2)
            Points [length].
        n : ndarray, shape (P, 2) or (2,)
            Unit normals [-].

        Returns
        -------
        ndarray, shape (P, 2)
            Traction [force/length^2].
        """
        s = self.stress(x)
        n = np.broadcast_to(np.asarray(n, dtype=float), (s.shape[0], 2))
        return np.einsum("pij,pj->pi", s, n)

    def energy_density(self, x: np.ndarray) -> np.ndarray:
        """Strain energy density ``1/2 eps : C : eps``.

        Parameters
        ----------
        x : ndarray, shape (P, 2)
            Points [length].

        Returns
        -------
        ndarray, shape (P,)
            Energy per unit volume [force/length^2].
        """
        e = tensor_to_voigt(self.strain(x))
        return 0.5 * np.einsum("pi,ij,pj->p", e, self.elasticity(), e)

    # ------------------------------------------------------------- integrals
    @property
    def tip_deflection(self) -> float:
        """``u_y(L, 0)`` [length] (0.0089 plane stress, 0.008138 plane strain)."""
        return float(self.displacement(np.array([[self.L, 0.0]]))[0, 1])

    @property
    def strain_energy(self) -> float:
        """Total strain energy ``1/2 int sigma:eps dA`` per unit thickness [force*length].

        Closed form ``P^2 L^3 / (6 E_eff I) + 3 P^2 L / (5 G D)`` (bending plus
        shear part); 4.474667 for the standard data set.
        """
        return (self.P ** 2 * self.L ** 3 / (6.0 * self.E_eff * self.I)
                + 0.6 * self.P ** 2 * self.L / (self.G * self.D))

    @property
    def energy_norm(self) -> float:
        """Energy norm ``sqrt(int eps:C:eps dA) = sqrt(2 U)`` [sqrt(force*length)].

        2.99154 for the standard data set.
        """
        return float(np.sqrt(2.0 * self.strain_energy))


@dataclass(frozen=True)
class TimoshenkoSlab:
    """3D plane-strain slab built from the Timoshenko cantilever.

    Domain ``[0, L] x [-D/2, D/2] x [0, W]``.  The field ``u = (u_x, u_y, 0)``
    with the *plane-strain* in-plane displacement of ``beam`` is an exact 3D
    elasticity solution for: ``u_z = 0`` (and zero shear traction) on the faces
    ``z = 0`` and ``z = W``, the exact displacement on ``x = 0``, the exact
    traction ``(0, sigma_xy, 0)`` on ``x = L`` and traction-free faces
    ``y = +-D/2``.  The out-of-plane stress is ``sigma_zz = nu (sigma_xx +
    sigma_yy)``.

    Parameters
    ----------
    beam : TimoshenkoBeam
        Geometry, material and load; its ``plane`` attribute is ignored (the
        slab is always in plane strain).
    W : float
        Slab thickness in ``z`` [length].

    Notes
    -----
    ``P`` is the load per unit thickness, so the total end force is ``P W``.
    """

    beam: TimoshenkoBeam = TimoshenkoBeam()
    W: float = 3.0

    def __post_init__(self):
        if self.W <= 0:
            raise ValueError("W must be positive")

    @property
    def dim(self) -> int:
        """Spatial dimension (3)."""
        return 3

    @cached_property
    def plane_beam(self) -> TimoshenkoBeam:
        """The plane-strain 2D beam that generates the slab field."""
        return replace(self.beam, plane="strain")

    @property
    def lower(self) -> np.ndarray:
        """Lower corner ``(0, -D/2, 0)``, shape (3,) [length]."""
        return np.array([0.0, -0.5 * self.beam.D, 0.0])

    @property
    def upper(self) -> np.ndarray:
        """Upper corner ``(L, D/2, W)``, shape (3,) [length]."""
        return np.array([self.beam.L, 0.5 * self.beam.D, self.W])

    def elasticity(self) -> np.ndarray:
        """3D Voigt elasticity matrix, shape (6, 6) [force/length^2].

        Ordering ``[xx, yy, zz, yz, xz, xy]``, engineering shear strain.
        """
        return voigt_elasticity(self.beam.E, self.beam.nu, None, dim=3)

    def displacement(self, x: np.ndarray) -> np.ndarray:
        """Exact displacement.

        Parameters
        ----------
        x : ndarray, shape (P, 3)
            Points [length].

        Returns
        -------
        ndarray, shape (P, 3)
            ``(u_x, u_y, 0)`` [length].
        """
        x = _points(x, 3)
        out = np.zeros((x.shape[0], 3))
        out[:, :2] = self.plane_beam.displacement(x[:, :2])
        return out

    def strain(self, x: np.ndarray) -> np.ndarray:
        """Exact strain, shape (P, 3, 3) [-] (tensorial shear, ``eps_iz = 0``).

        Parameters
        ----------
        x : ndarray, shape (P, 3)
            Points [length].
        """
        x = _points(x, 3)
        out = np.zeros((x.shape[0], 3, 3))
        out[:, :2, :2] = self.plane_beam.strain(x[:, :2])
        return out

    def stress(self, x: np.ndarray) -> np.ndarray:
        """Exact stress, shape (P, 3, 3) [force/length^2].

        Parameters
        ----------
        x : ndarray, shape (P, 3)
            Points [length].
        """
        x = _points(x, 3)
        out = np.zeros((x.shape[0], 3, 3))
        s = self.plane_beam.stress(x[:, :2])
        out[:, :2, :2] = s
        out[:, 2, 2] = self.beam.nu * (s[:, 0, 0] + s[:, 1, 1])
        return out

    def traction(self, x: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Traction ``sigma n``, shape (P, 3) [force/length^2].

        Parameters
        ----------
        x : ndarray, shape (P, 3)
            Points [length].
        n : ndarray, shape (P, 3) or (3,)
            Outward unit normals [-].
        """
        s = self.stress(x)
        n = np.broadcast_to(np.asarray(n, dtype=float), (s.shape[0], 3))
        return np.einsum("pij,pj->pi", s, n)

    def energy_density(self, x: np.ndarray) -> np.ndarray:
        """Strain energy density ``1/2 eps:C:eps``, shape (P,) [force/length^2]."""
        e = tensor_to_voigt(self.strain(x))
        return 0.5 * np.einsum("pi,ij,pj->p", e, self.elasticity(), e)

    @property
    def tip_deflection(self) -> float:
        """``u_y(L, 0, z)`` [length] (independent of ``z``)."""
        return self.plane_beam.tip_deflection

    @property
    def strain_energy(self) -> float:
        """Total strain energy ``W * U_plane_strain`` [force*length]."""
        return self.W * self.plane_beam.strain_energy

    @property
    def energy_norm(self) -> float:
        """``sqrt(int eps:C:eps dV) = sqrt(2 U)``."""
        return float(np.sqrt(2.0 * self.strain_energy))
