"""Linear elasticity tensors of the solid (docs/solid-model.md, "Material"), as 6 x 6 Voigt
matrices (numpy, Pa) and as NGSolve CoefficientFunctions.

Voigt order (xx, yy, zz, yz, xz, xy) with engineering shear strains (gamma = 2 eps_ij), so
sigma = C gamma and the strain energy density is gamma^T C gamma / 2.

* isotropic: lambda = E nu / ((1 + nu)(1 - 2 nu)), mu = E / (2 (1 + nu));
* cubic: C11, C12, C44 in the crystal axes, rotated so that the beam axis x lies along
  <100> (no rotation) or <110> (45 deg about [001]: x = [110], y = [-110], z = [001]);
  the directional Young's modulus 1/E(n) = S11 - 2 (S11 - S12 - S44/2)(n1^2 n2^2 + n2^2 n3^2
  + n3^2 n1^2) (S = C^-1 in the crystal axes) gives 130.13 / 169.10 GPa along [100] / [110].
"""

from __future__ import annotations

import numpy as np

from gyroval.rom.device import Device

from . import _ngsolve
from .settings import SolidSettings

_VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


def isotropic_voigt(youngs_modulus_pa: float, poissons_ratio: float) -> np.ndarray:
    """6 x 6 isotropic stiffness (Pa)."""
    E, nu = youngs_modulus_pa, poissons_ratio
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    C = np.zeros((6, 6))
    C[:3, :3] = lam
    C[range(3), range(3)] = lam + 2 * mu
    C[range(3, 6), range(3, 6)] = mu
    return C


def cubic_voigt(c11: float, c12: float, c44: float) -> np.ndarray:
    """6 x 6 cubic stiffness in the crystal axes (Pa)."""
    C = np.zeros((6, 6))
    C[:3, :3] = c12
    C[range(3), range(3)] = c11
    C[range(3, 6), range(3, 6)] = c44
    return C


def to_tensor(C: np.ndarray) -> np.ndarray:
    """Voigt 6 x 6 -> 3 x 3 x 3 x 3 stiffness tensor."""
    T = np.zeros((3, 3, 3, 3))
    for I, (i, j) in enumerate(_VOIGT):
        for J, (k, l) in enumerate(_VOIGT):
            for a, b in ((i, j), (j, i)):
                for c, d in ((k, l), (l, k)):
                    T[a, b, c, d] = C[I, J]
    return T


def to_voigt(T: np.ndarray) -> np.ndarray:
    """3 x 3 x 3 x 3 stiffness tensor -> Voigt 6 x 6."""
    return np.array([[T[i, j, k, l] for (k, l) in _VOIGT] for (i, j) in _VOIGT])


def rotate(C: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The stiffness in the frame whose axes are the rows of R (given in the crystal axes):
    C'_ijkl = R_ia R_jb R_kc R_ld C_abcd."""
    return to_voigt(np.einsum("ia,jb,kc,ld,abcd->ijkl", R, R, R, R, to_tensor(C)))


def beam_frame(crystal_direction: str) -> np.ndarray:
    """Rows: the beam's x, y, z axes in the crystal axes (x along <100> or <110>, z = [001])."""
    if crystal_direction == "100":
        return np.eye(3)
    s = np.sqrt(0.5)
    return np.array([[s, s, 0.0], [-s, s, 0.0], [0.0, 0.0, 1.0]])


def directional_modulus_pa(C: np.ndarray, n) -> float:
    """Young's modulus along the unit vector n of the frame C is given in: 1 / (n n : S : n n)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    S = np.linalg.inv(np.asarray(C, float))  # engineering shear strains: S acts on Voigt stress
    m = np.array([n[0]**2, n[1]**2, n[2]**2, n[1] * n[2], n[0] * n[2], n[0] * n[1]])  # Voigt stress of n n
    return 1.0 / float(m @ S @ m)


def cubic_directional_modulus_pa(c11: float, c12: float, c44: float, n) -> float:
    """Closed form 1/E(n) = S11 - 2 (S11 - S12 - S44/2) (n1^2 n2^2 + n2^2 n3^2 + n3^2 n1^2)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    d = (c11 - c12) * (c11 + 2 * c12)
    s11, s12, s44 = (c11 + c12) / d, -c12 / d, 1.0 / c44
    g = n[0]**2 * n[1]**2 + n[1]**2 * n[2]**2 + n[2]**2 * n[0]**2
    return 1.0 / (s11 - 2 * (s11 - s12 - 0.5 * s44) * g)


def stiffness_voigt(device: Device, settings: SolidSettings) -> np.ndarray:
    """The solid's 6 x 6 stiffness in the beam frame (Pa): isotropic from the device's E and
    poissons_ratio, or cubic silicon rotated to settings.crystal_direction."""
    if settings.material == "isotropic":
        return isotropic_voigt(device.youngs_modulus_pa, device.poissons_ratio)
    C = cubic_voigt(settings.c11_pa, settings.c12_pa, settings.c44_pa)
    return rotate(C, beam_frame(settings.crystal_direction))


def strain_voigt(u):
    """Engineering strain (xx, yy, zz, 2yz, 2xz, 2xy) of an NGSolve vector field, a 6-vector CF."""
    ng = _ngsolve.ngsolve()
    e = ng.Sym(ng.Grad(u))
    return ng.CoefficientFunction((e[0, 0], e[1, 1], e[2, 2], 2 * e[1, 2], 2 * e[0, 2], 2 * e[0, 1]))


def energy_density(C: np.ndarray, u, v, scale: float = 1.0):
    """The bilinear strain-energy density gamma(v)^T (C / scale) gamma(u) as a CF."""
    ng = _ngsolve.ngsolve()
    Ccf = ng.CoefficientFunction(tuple(float(c) / scale for c in np.asarray(C).ravel()), dims=(6, 6))
    return ng.InnerProduct(Ccf * strain_voigt(u), strain_voigt(v))
