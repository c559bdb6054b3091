"""Isotropic linear-elastic material matrices for the reference solutions.

This module is deliberately independent of :mod:`spg`: the verification
references must not share code with the method they verify.

Voigt ordering and shear convention (used throughout :mod:`references`)
------------------------------------------------------------------------
* 2D: ``[xx, yy, xy]``
* 3D: ``[xx, yy, zz, yz, xz, xy]``

Strains are *engineering* strains in Voigt form (``gamma_xy = 2 eps_xy``),
stresses are the plain tensor components, so that
``sigma_voigt = C @ eps_voigt`` and ``sigma:eps = sigma_voigt . eps_voigt``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "lame_parameters",
    "plane_stress_lame",
    "model_lame",
    "effective_plane_strain_constants",
    "voigt_elasticity",
]

_PLANES = ("stress", "strain")


def lame_parameters(E: float, nu: float) -> tuple[float, float]:
    """Three-dimensional Lamé parameters.

    Parameters
    ----------
    E : float
        Young's modulus [force / length^2].
    nu : float
        Poisson's ratio [-], ``-1 < nu < 0.5``.

    Returns
    -------
    lam, mu : float
        First Lamé parameter and shear modulus [force / length^2].
    """
    if not (-1.0 < nu < 0.5):
        raise ValueError(f"Poisson ratio must lie in (-1, 0.5), got {nu}")
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    mu = E / (2.0 * (1.0 + nu))
    return lam, mu


def plane_stress_lame(E: float, nu: float) -> tuple[float, float]:
    """Lamé parameters of the 2D plane-stress constitutive law.

    Plane stress is obtained from the 3D law with the reduced first Lamé
    parameter ``lambda* = 2 lambda mu / (lambda + 2 mu)`` (``= E nu/(1-nu^2)``);
    ``mu`` is unchanged.

    Parameters
    ----------
    E : float
        Young's modulus [force / length^2].
    nu : float
        Poisson's ratio [-].

    Returns
    -------
    lam_star, mu : float
        Reduced first Lamé parameter and shear modulus [force / length^2].
    """
    lam, mu = lame_parameters(E, nu)
    return 2.0 * lam * mu / (lam + 2.0 * mu), mu


def model_lame(E: float, nu: float, plane: str | None = None) -> tuple[float, float]:
    """Lamé parameters of the constitutive law of a 2D or 3D model.

    Parameters
    ----------
    E : float
        Young's modulus [force / length^2].
    nu : float
        Poisson's ratio [-], ``-1 < nu < 0.5``.
    plane : {"stress", "strain", None}
        ``"stress"``: the plane-stress law (:func:`plane_stress_lame`);
        ``"strain"`` (2D) or ``None`` (3D): the 3D parameters (:func:`lame_parameters`).

    Returns
    -------
    lam, mu : float
        First Lamé parameter (reduced for plane stress) and shear modulus.
    """
    if plane == "stress":
        return plane_stress_lame(E, nu)
    if plane not in ("strain", None):
        raise ValueError(f"plane must be 'stress' or 'strain', got {plane!r}")
    return lame_parameters(E, nu)


def effective_plane_strain_constants(E: float, nu: float) -> tuple[float, float]:
    """Effective constants ``E' = E/(1-nu^2)``, ``nu' = nu/(1-nu)``.

    With these, the plane-strain 2D stress-strain relation has the algebraic
    form of the plane-stress relation.

    Parameters
    ----------
    E : float
        Young's modulus [force / length^2].
    nu : float
        Poisson's ratio [-].

    Returns
    -------
    E_eff, nu_eff : float
        Effective modulus [force / length^2] and Poisson ratio [-].
    """
    return E / (1.0 - nu * nu), nu / (1.0 - nu)


def voigt_elasticity(E: float, nu: float, plane: str | None = "stress",
                     dim: int = 2) -> np.ndarray:
    """Isotropic elasticity matrix in Voigt notation (engineering shear).

    Parameters
    ----------
    E : float
        Young's modulus [force / length^2].
    nu : float
        Poisson's ratio [-].
    plane : {"stress", "strain"} or None
        2D assumption; ignored for ``dim == 3``.
    dim : {2, 3}
        Spatial dimension.

    Returns
    -------
    C : ndarray, shape (3, 3) for ``dim == 2`` or (6, 6) for ``dim == 3``
        Elasticity matrix [force / length^2] with ``sigma = C @ eps``,
        ordering ``[xx, yy, xy]`` resp. ``[xx, yy, zz, yz, xz, xy]`` and
        engineering shear strains.
    """
    if dim == 3:
        lam, mu = lame_parameters(E, nu)
        C = np.zeros((6, 6))
        C[:3, :3] = lam
        C[np.arange(3), np.arange(3)] = lam + 2.0 * mu
        C[np.arange(3, 6), np.arange(3, 6)] = mu
        return C
    if dim != 2:
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    if plane not in _PLANES:
        raise ValueError(f"plane must be one of {_PLANES}, got {plane!r}")
    lam, mu = model_lame(E, nu, plane)
    C = np.array([[lam + 2.0 * mu, lam, 0.0],
                  [lam, lam + 2.0 * mu, 0.0],
                  [0.0, 0.0, mu]])
    return C
