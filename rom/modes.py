"""Exact bending modes of a cantilever carrying an eccentric rigid tip body.

One bending plane at a time, nondimensional (xi = x/L). Rayleigh beam
(docs/rom-derivation.md, eqs. M1-M4):

    phi'''' + alpha lam^4 phi'' - lam^4 phi = 0,          0 < xi < 1
    phi(0) = phi'(0) = 0
    phi'''(1) + alpha lam^4 phi'(1) + M lam^4 (phi(1) + e phi'(1)) = 0
    phi''(1) - lam^4 (J phi'(1) + M e (phi(1) + e phi'(1)))  = 0

with lam^4 = rho A omega^2 L^4 / (E I), alpha = I / (A L^2) (0 without rotary
inertia), M = M_tip / (rho A L), e = e / L, J = J_tip / (rho A L^3). Shapes are
normalised to phi(1) = 1. The general solution is written in the bounded basis
exp(r(xi-1)), exp(-r xi), cos(k xi), sin(k xi) so that no cancellation of
cosh/sinh occurs for higher modes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import NumericalFailure
from .device import Device

#: Gauss-Legendre order for modal integrals; with 96 nodes the integrals of the
#: first modes are exact to rounding (tests compare with 192 nodes).
QUAD_NODES = 96


@dataclass(frozen=True)
class PlaneBeam:
    """Nondimensional data of one bending plane (see module docstring)."""

    alpha: float      # I/(A L^2), beam rotary inertia; 0 for Euler-Bernoulli
    mass: float       # M_tip/(rho A L)
    ecc: float        # e/L
    inertia: float    # J_tip/(rho A L^3), about the CoM, axis normal to the plane

    def __post_init__(self) -> None:
        for name in ("alpha", "mass", "ecc", "inertia"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(f"PlaneBeam.{name} = {getattr(self, name)!r}: must be finite and >= 0")

    # --- characteristic roots ---------------------------------------------------------
    def wavenumbers(self, lam: float) -> tuple[float, float]:
        """(r, k): s^4 + alpha lam^4 s^2 - lam^4 = 0 has roots +-r, +-i k."""
        l4 = lam**4
        disc = np.sqrt((self.alpha * l4) ** 2 + 4.0 * l4)
        r2 = 2.0 * l4 / (self.alpha * l4 + disc)  # = (-alpha l4 + disc)/2 without cancellation
        k2 = 0.5 * (self.alpha * l4 + disc)
        return float(np.sqrt(r2)), float(np.sqrt(k2))

    def _basis(self, lam: float, xi: np.ndarray, order: int) -> np.ndarray:
        """Derivative ``order`` of the 4 basis functions at xi; shape (len(xi), 4)."""
        r, k = self.wavenumbers(lam)
        xi = np.atleast_1d(np.asarray(xi, dtype=float))
        e1 = r**order * np.exp(r * (xi - 1.0))
        e2 = (-r) ** order * np.exp(-r * xi)
        # d^n/dxi^n cos(k xi) = k^n cos(k xi + n pi/2), same for sin
        c = k**order * np.cos(k * xi + order * np.pi / 2)
        s = k**order * np.sin(k * xi + order * np.pi / 2)
        return np.stack([e1, e2, c, s], axis=-1)

    def boundary_matrix(self, lam: float) -> np.ndarray:
        """4x4 matrix of the clamp and tip conditions; singular at eigenvalues."""
        l4 = lam**4
        b0 = [self._basis(lam, 0.0, n)[0] for n in range(2)]
        b1 = [self._basis(lam, 1.0, n)[0] for n in range(4)]
        com = b1[0] + self.ecc * b1[1]  # CoM displacement of the tip body
        shear = b1[3] + self.alpha * l4 * b1[1] + self.mass * l4 * com
        moment = b1[2] - l4 * (self.inertia * b1[1] + self.mass * self.ecc * com)
        rows = np.array([b0[0], b0[1], shear / max(1.0, lam**3), moment / max(1.0, lam**2)])
        return rows

    def characteristic(self, lam: float) -> float:
        """Frequency function: det of the (bounded) boundary matrix."""
        return float(np.linalg.det(self.boundary_matrix(lam)))

    # --- eigenvalues -------------------------------------------------------------------
    def eigenvalues(self, n_modes: int, lam_step: float = 0.02) -> np.ndarray:
        """First ``n_modes`` roots lam_i of the frequency equation, ascending.

        The determinant is scanned from lam = lam_step with a step far below the
        root spacing (> ~pi/(1+alpha...) for these operators) and every sign change
        refined by Brent's method to machine precision. Each root is a simple
        eigenvalue of a self-adjoint problem, so every root is a sign change.
        """
        if n_modes < 1:
            raise ValueError(f"n_modes = {n_modes}: must be >= 1")
        # scipy loads here, not at import: rom.params imports this module for its device checks,
        # and the CLI's parser must start without scipy (tests/test_validation_imports.py)
        from scipy.optimize import brentq

        roots: list[float] = []
        lo = lam_step
        f_lo = self.characteristic(lo)
        while len(roots) < n_modes:
            hi = lo + lam_step
            f_hi = self.characteristic(hi)
            if f_lo == 0.0:
                roots.append(lo)
            elif f_lo * f_hi < 0.0:
                roots.append(brentq(self.characteristic, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=200))
            lo, f_lo = hi, f_hi
            if lo > 1e3:
                raise NumericalFailure("frequency equation: roots not found below lam = 1000")
        return np.array(roots[:n_modes])

    def mode(self, lam: float) -> "ModeShape":
        """Mode shape at eigenvalue lam, normalised to phi(1) = 1."""
        _, _, vt = np.linalg.svd(self.boundary_matrix(lam))
        coef = vt[-1]
        tip = float(self._basis(lam, 1.0, 0)[0] @ coef)
        if abs(tip) < 1e-8 * np.abs(coef).max():
            raise ValueError(f"mode at lam = {lam}: beam end is a node, phi(1) = 1 impossible")
        return ModeShape(self, lam, coef / tip)

    def modes(self, n_modes: int) -> list["ModeShape"]:
        return [self.mode(lam) for lam in self.eigenvalues(n_modes)]


@dataclass(frozen=True, eq=False)
class ModeShape:
    """phi(xi) = sum coef_j basis_j(xi), with phi(1) = 1."""

    plane: PlaneBeam
    lam: float
    coef: np.ndarray

    def __call__(self, xi: np.ndarray, order: int = 0) -> np.ndarray:
        """d^order phi / dxi^order at xi (array)."""
        return self.plane._basis(self.lam, xi, order) @ self.coef

    def tip(self, order: int = 0) -> float:
        return float(self(np.array([1.0]), order)[0])

    @property
    def com(self) -> float:
        """phi(1) + e phi'(1): tip-body CoM displacement per unit beam-end deflection."""
        return self.tip(0) + self.plane.ecc * self.tip(1)

    @cached_property
    def _quad(self) -> tuple[np.ndarray, np.ndarray]:
        x, w = np.polynomial.legendre.leggauss(QUAD_NODES)
        return 0.5 * (x + 1.0), 0.5 * w

    def integral(self, order: int, other: "ModeShape | None" = None, nodes: int | None = None) -> float:
        """int_0^1 phi^(order) other^(order) dxi (other defaults to self)."""
        if nodes is None:
            xi, w = self._quad
        else:
            x, w = np.polynomial.legendre.leggauss(nodes)
            xi, w = 0.5 * (x + 1.0), 0.5 * w
        other = self if other is None else other
        return float(np.sum(w * self(xi, order) * other(xi, order)))

    def modal_mass(self) -> float:
        """Hybrid mass operator <phi, phi>: beam + rotary + tip body (units rho A L)."""
        p = self.plane
        return (self.integral(0) + p.alpha * self.integral(1) + p.mass * self.com**2
                + p.inertia * self.tip(1) ** 2)


def hybrid_inner(a: ModeShape, b: ModeShape) -> float:
    """Mass-operator inner product <a, b> of two modes of the same plane."""
    p = a.plane
    return (a.integral(0, b) + p.alpha * a.integral(1, b) + p.mass * a.com * b.com
            + p.inertia * a.tip(1) * b.tip(1))


# --- the device's two planes ----------------------------------------------------------
def sense_plane(params: Device) -> PlaneBeam:
    """Bending in y (v, sense): I_z = b a^3/12, tip inertia J33 (about z)."""
    return _plane(params, params.second_moment_z_m4, params.tip_inertia_kg_m2[2])


def drive_plane(params: Device) -> PlaneBeam:
    """Bending in z (w, drive): I_y = a b^3/12, tip inertia J22 (about y)."""
    return _plane(params, params.second_moment_y_m4, params.tip_inertia_kg_m2[1])


def _plane(params: Device, second_moment: float, inertia: float) -> PlaneBeam:
    L, A, rho = params.beam_length_m, params.beam_area_m2, params.density_kg_m3
    alpha = second_moment / (A * L**2) if params.rotary_inertia else 0.0
    return PlaneBeam(alpha=alpha, mass=params.tip_mass_kg / (rho * A * L),
                     ecc=params.eccentricity_m / L, inertia=inertia / (rho * A * L**3))


def natural_frequency_hz(params: Device, lam: float, second_moment: float) -> float:
    """f = lam^2 sqrt(E I / (rho A L^4)) / (2 pi)."""
    L = params.beam_length_m
    return lam**2 * np.sqrt(params.youngs_modulus_pa * second_moment
                            / (params.beam_mass_per_length_kg_m * L**4)) / (2 * np.pi)


def first_frequencies_hz(params: Device, n_modes: int = 1) -> dict[str, np.ndarray]:
    """Exact natural frequencies (Omega = 0, V = 0) of each plane, Hz."""
    return {
        "sense": np.array([natural_frequency_hz(params, lam, params.second_moment_z_m4)
                           for lam in sense_plane(params).eigenvalues(n_modes)]),
        "drive": np.array([natural_frequency_hz(params, lam, params.second_moment_y_m4)
                           for lam in drive_plane(params).eigenvalues(n_modes)]),
    }


def static_flexibility(plane: PlaneBeam) -> float:
    """CoM deflection per unit force at the CoM, units L^3/(E I): statics of the plane.

    A tip-body force F at x = L + e gives a shear F and moment F e at the beam end:
    v(L) = F L^3/(3EI) + F e L^2/(2EI), v'(L) = F L^2/(2EI) + F e L/(EI); the CoM moves
    v(L) + e v'(L) (Euler-Bernoulli statics, closed form).
    """
    e = plane.ecc
    v, dv = 1.0 / 3.0 + e / 2.0, 0.5 + e
    return v + e * dv
