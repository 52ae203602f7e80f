"""The bare-cantilever check of the solid discretisation (docs/solid-model.md, "Slender
limit"): a clamped square beam L x h x h without tip body, as hexahedral VectorH1 elements of
order p (one element across the section, graded along x towards the clamp), against the beam
closed forms:

* Euler-Bernoulli: f1 = beta1^2 / (2 pi L^2) sqrt(E I / (rho A)), beta1 = 1.8751040687...
  (1 + cos b cosh b = 0); end deflection under an end shear force F: F L^3 / (3 E I);
* Timoshenko (shear coefficient kappa, rotary inertia): the clamped-free frequency equation
  2 + [b^2 (r^2 - s^2)^2 + 2] cosh(b alpha) cos(b beta)
    - b (r^2 + s^2) / sqrt(1 - b^2 r^2 s^2) sinh(b alpha) sin(b beta) = 0,
  b^2 = rho A L^4 w^2 / (E I), r^2 = I / (A L^2), s^2 = E I / (kappa A G L^2),
  alpha, beta = sqrt(+-(-(r^2 + s^2)) + sqrt((r^2 - s^2)^2 + 4 / b^2)) / sqrt(2)
  (T. C. Huang, J. Appl. Mech. 28 (1961) 579; S. M. Han, H. Benaroya, T. Wei, J. Sound Vib.
  225 (1999) 935, eq. for the clamped-free Timoshenko beam); end deflection
  F L^3 / (3 E I) + F L / (kappa G A); kappa = 10 (1 + nu) / (12 + 11 nu) (Cowper 1966).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import brentq
from scipy.sparse.linalg import LinearOperator, eigsh

from . import _ngsolve
from .material import energy_density, isotropic_voigt

BETA1 = brentq(lambda b: 1.0 + np.cos(b) * np.cosh(b), 1.5, 2.5, xtol=1e-15)


def cowper_kappa(nu: float) -> float:
    """Cowper's shear coefficient of a rectangular section."""
    return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)


def eb_frequency_hz(L: float, h: float, E: float, rho: float) -> float:
    return BETA1**2 / (2 * np.pi * L**2) * np.sqrt(E * h**2 / (12.0 * rho))


def eb_deflection_m(L: float, h: float, E: float, force_n: float) -> float:
    return force_n * L**3 / (3.0 * E * h**4 / 12.0)


def timoshenko_deflection_m(L: float, h: float, E: float, nu: float, force_n: float) -> float:
    G = E / (2 * (1 + nu))
    return eb_deflection_m(L, h, E, force_n) + force_n * L / (cowper_kappa(nu) * G * h * h)


def timoshenko_frequency_hz(L: float, h: float, E: float, nu: float, rho: float) -> float:
    """First clamped-free Timoshenko frequency (Huang's equation, root by Brent to 1e-15)."""
    G, kappa = E / (2 * (1 + nu)), cowper_kappa(nu)
    A, I = h * h, h**4 / 12.0
    r2, s2 = I / (A * L * L), E * I / (kappa * A * G * L * L)

    def eq(b):
        root = np.sqrt((r2 - s2)**2 + 4.0 / b**2)
        al, be = np.sqrt((-(r2 + s2) + root) / 2.0), np.sqrt(((r2 + s2) + root) / 2.0)
        return (2.0 + (b * b * (r2 - s2)**2 + 2.0) * np.cosh(b * al) * np.cos(b * be)
                - b * (r2 + s2) / np.sqrt(1.0 - b * b * r2 * s2) * np.sinh(b * al) * np.sin(b * be))
    b = brentq(eq, 0.5 * BETA1**2, BETA1**2 * 1.0001, xtol=1e-15, rtol=1e-15)
    return b / (2 * np.pi * L * L) * np.sqrt(E * I / (rho * A))


@dataclass(frozen=True)
class CantileverResult:
    """The solid cantilever's first bending frequency (Hz), end deflection (mean over the end
    face, m) under an end shear force along z, and the DOF count."""

    freq_hz: float
    deflection_m: float
    ndof: int


def graded_nodes(L: float, h: float, ratio: float = 1.5, first: float = 0.125, longest: float = 4.0) -> np.ndarray:
    """Node x-coordinates on [0, L]: the first element ``first`` h long at the clamp, each next
    ``ratio`` times longer, capped at ``longest`` h (the clamp's boundary layer is ~h long)."""
    xs, dx = [0.0], first * h
    while xs[-1] < L:
        xs.append(xs[-1] + dx)
        dx = min(dx * ratio, longest * h)
    xs = np.array(xs)
    return xs * (L / xs[-1])


def solid_cantilever(L: float, h: float, E: float, nu: float, rho: float, order: int = 6,
                     force_n: float = 1e-6, **grading) -> CantileverResult:
    """First frequency and end deflection of the clamped h x h x L solid (SI)."""
    ng = _ngsolve.ngsolve()
    from ngsolve.meshes import MakeStructured3DMesh
    xs = graded_nodes(L, h, **grading)
    n = xs.size - 1
    s = np.linspace(0.0, 1.0, n + 1)
    mesh = MakeStructured3DMesh(hexes=True, nx=n, ny=1, nz=1,
                                mapping=lambda x, y, z: (float(np.interp(x, s, xs)), h * (y - 0.5), h * (z - 0.5)))
    fes = ng.VectorH1(mesh, order=order, dirichlet="back")  # back: x = 0
    u, v = fes.TnT()
    C = isotropic_voigt(E, nu)
    k = ng.BilinearForm(fes, symmetric=True)
    k += energy_density(C, u, v) * ng.dx
    m = ng.BilinearForm(fes, symmetric=True)
    m += rho * u * v * ng.dx
    k.Assemble()
    m.Assemble()
    f = ng.LinearForm(fes)
    f += force_n / (h * h) * v[2] * ng.ds("front")  # uniform shear traction on the end face
    f.Assemble()
    mask = np.array(list(fes.FreeDofs()), dtype=bool)
    N = fes.ndof
    K = sp.csr_matrix(k.mat.CSR(), shape=(N, N))[mask][:, mask].tocsr()
    M = sp.csr_matrix(m.mat.CSR(), shape=(N, N))[mask][:, mask].tocsr()
    inv = k.mat.Inverse(fes.FreeDofs(), inverse="sparsecholesky")
    xv, yv = k.mat.CreateColVector(), k.mat.CreateColVector()

    def solve(rhs):
        out = np.zeros(N)
        for _ in range(2):  # Cholesky and one refinement step
            full = np.zeros(N)
            full[mask] = rhs - K @ out[mask]
            xv.FV().NumPy()[:] = full
            yv.data = inv * xv
            out += yv.FV().NumPy()
        return out[mask]
    op = LinearOperator(K.shape, matvec=solve, dtype=float)
    _, vecs = eigsh(K, k=2, M=M, sigma=0.0, OPinv=op, which="LM", tol=1e-14)
    lam = np.einsum("ij,ij->j", vecs, K @ vecs) / np.einsum("ij,ij->j", vecs, M @ vecs)
    disp = solve(f.vec.FV().NumPy()[mask])
    gf = ng.GridFunction(fes)
    gf.vec.FV().NumPy()[mask] = disp
    tip = ng.Integrate(gf[2], mesh, definedon=mesh.Boundaries("front")) / (h * h)
    return CantileverResult(freq_hz=float(np.sqrt(lam.min()) / (2 * np.pi)), deflection_m=float(tip), ndof=N)
