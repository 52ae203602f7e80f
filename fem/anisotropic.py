"""Anisotropic bending of the exudyn beam (a != b): the ANCF cable carries the sense-plane
bending stiffness E I_z and rotary inertia rho I_z in both planes; this module adds the
difference in the drive plane, along the base-frame z axis n(t) = (0, -sin Omega t, cos Omega t),
which turns with the spinning clamp (the section turns with it: no torsion).

With u = n . r (per node: the base-frame z component of position and slope, Hermite
coordinates [w, w'] of all nodes) the added energies are (docs/fem-model.md, "Rectangular beams";
the ROM's U and T_2 of docs/rom-derivation.md, section 2):

    U_c = 1/2 dEI int (n . r'')^2 dx = 1/2 u^T K0 u,              dEI = E (I_y - I_z)
    T_c = 1/2 rho dI int (n . dr'/dt)^2 dx = 1/2 (n . q_t)^T M0 (n . q_t),  dI = I_y - I_z
    strain-rate damping  c int (n . r'') d/dt(n . r'') dx,       c = beta_d E I_y - beta_s E I_z

so that the drive plane has E I_y, rho I_y and the stiffness-proportional damping beta_d
E I_y (beta_d = 1/(Q w_drive)). K0 = int S''^T S'' dx, M0 = int S'^T S' dx (cubic Hermite,
exact quadrature). Lagrange's equations with n' = dn/dtheta = (0, -cos, -sin), theta = Omega t:

    M0 (n.q_tt) n + Omega M0 [(n'.q_t) n + (n.q_t) n'] + dEI K0 (n.q) n
        + c K0 (n.q_t + Omega n'.q) n = 0                                          (A1)

At Omega = 0 all of (A1) is constant (mass, damping and stiffness matrices of an
``ObjectGenericODE2``); spinning, it is a mass-matrix and force user function with the
analytic Jacobian (``jacobianUserFunction``) of its left-hand side.
"""

from __future__ import annotations

import math

import numpy as np
from exudyn.itemInterface import ObjectGenericODE2

#: Relative difference of a and b below which the beam counts as square (no correction added).
SQUARE_RTOL = 1e-12


def hermite_scalar_matrices(n_elements: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """(K0, M0) = (int S''^T S'' dx, int S'^T S' dx) of a scalar cubic-Hermite field on
    n_elements equal elements of total ``length``; coordinates [value, slope] per node,
    shape (2 (n+1))^2 each. Exact (5-point Gauss on at most quartic integrands)."""
    h = length / n_elements
    xg, wg = np.polynomial.legendre.leggauss(5)
    nd = 2 * (n_elements + 1)
    k0, m0 = np.zeros((nd, nd)), np.zeros((nd, nd))
    for i in range(n_elements):
        sl = slice(2 * i, 2 * i + 4)
        for xx, ww in zip(xg, wg):
            xi = 0.5 * (xx + 1.0)
            d1 = np.array([(-6 * xi + 6 * xi**2) / h, 1 - 4 * xi + 3 * xi**2,
                           (6 * xi - 6 * xi**2) / h, -2 * xi + 3 * xi**2])
            d2 = np.array([(-6 + 12 * xi) / h**2, (-4 + 6 * xi) / h, (6 - 12 * xi) / h**2, (-2 + 6 * xi) / h])
            k0[sl, sl] += 0.5 * h * ww * np.outer(d2, d2)
            m0[sl, sl] += 0.5 * h * ww * np.outer(d1, d1)
    return k0, m0


def is_square(width_m: float, thickness_m: float) -> bool:
    return math.isclose(width_m, thickness_m, rel_tol=SQUARE_RTOL)


class DrivePlaneCorrection:
    """The terms (A1) on the beam nodes after the clamp (``NodePointSlope1``: [x, y, z, x', y', z']).

    ``d_ei``: E (I_y - I_z); ``d_rho_i``: rho (I_y - I_z) (0 without rotary inertia);
    ``c_damp``: beta_d E I_y - beta_s E I_z; ``omega``: spin rate; all in model units.
    """

    def __init__(self, n_elements: int, length: float, d_ei: float, d_rho_i: float, c_damp: float,
                 omega: float) -> None:
        # the clamped node 0 is left out: the clamp holds its coordinates at zero, so its
        # columns act on zeros and its rows would only load the clamp (a smaller dense object:
        # exudyn assembles a GenericODE2 densely at every residual)
        k0, m0 = (x[2:, 2:] for x in hermite_scalar_matrices(n_elements, length))
        self.k, self.c, self.m = d_ei * k0, c_damp * k0, d_rho_i * m0
        self.omega = float(omega)
        self.n_scalar = 2 * n_elements
        self.n_coords = 3 * self.n_scalar
        self._blocks = {name: [self._embed(a, i, j) for i in (1, 2) for j in (1, 2)]
                        for name, a in (("k", self.k), ("c", self.c), ("m", self.m))}
        # every matrix of (A1) is quadratic in (sin, cos) of theta: X0 + X1 cos 2theta + X2 sin 2theta,
        # the three parts from theta = 0, pi/4, pi/2; stored side by side as [M | -J_q | -J_v]
        a, b, c = (np.hstack([m, -jq, -jv]) for m, jq, jv in
                   (self.matrices_at(th) for th in (0.0, 0.25 * math.pi, 0.5 * math.pi)))
        self._harmonics = np.stack([0.5 * (a + c), 0.5 * (a - c), b - 0.5 * (a + c)]).reshape(3, -1)
        self._cache: tuple[float, np.ndarray] | None = None

    def add_to(self, mbs, nodes: list) -> int:
        """Add one ``ObjectGenericODE2`` on the beam nodes ``nodes`` (all, in order, the clamped
        one first: it is left out); its object index."""
        nodes = list(nodes[1:])
        if self.omega == 0.0:   # n = e_z: constant matrices
            mm, kk, cc = self.matrices_at(0.0)
            return mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=mm, stiffnessMatrix=kk,
                                                   dampingMatrix=cc))
        zero = np.zeros((self.n_coords, self.n_coords))
        return mbs.AddObject(ObjectGenericODE2(
            nodeNumbers=nodes, massMatrix=zero, forceUserFunction=self.force,
            massMatrixUserFunction=self.mass_matrix, jacobianUserFunction=self.jacobian))

    def _embed(self, a: np.ndarray, i: int, j: int) -> np.ndarray:
        """The scalar matrix ``a`` between components i (rows) and j (columns) of all nodes."""
        full = np.zeros((self.n_scalar, 3, self.n_scalar, 3))
        full[:, i, :, j] = a
        return full.reshape(self.n_coords, self.n_coords)

    def _outer(self, name: str, left: tuple[float, float], right: tuple[float, float]) -> np.ndarray:
        """Matrix ``name`` (x) left right^T; left, right = (y, z) components of two unit vectors."""
        yy, yz, zy, zz = self._blocks[name]
        return (left[0] * right[0]) * yy + (left[0] * right[1]) * yz + (left[1] * right[0]) * zy \
            + (left[1] * right[1]) * zz

    def matrices_at(self, theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, J_q, J_v) of (A1) at base angle theta: mass, d(LHS)/dq, d(LHS)/dq_t; the LHS
        without the mass term is J_q q + J_v q_t. n = (0, -sin, cos), n' = (0, -cos, -sin)."""
        s, c = math.sin(theta), math.cos(theta)
        n, m, w = (-s, c), (-c, -s), self.omega
        jq = self._outer("k", n, n) + w * self._outer("c", n, m)
        jv = self._outer("c", n, n) + w * (self._outer("m", n, m) + self._outer("m", m, n))
        return self._outer("m", n, n), jq, jv

    def mass_and_jacobians_at(self, t: float) -> np.ndarray:
        """[M | -J_q | -J_v] at theta = Omega t (from the harmonics), cached for the residuals of
        one step; shape (n_coords, 3 n_coords)."""
        if self._cache is None or self._cache[0] != t:
            w = np.array([1.0, math.cos(2.0 * self.omega * t), math.sin(2.0 * self.omega * t)])
            self._cache = (t, (w @ self._harmonics).reshape(self.n_coords, 3 * self.n_coords))
        return self._cache[1]

    def mass_matrix(self, mbs, t, itemNumber, q, q_t):
        return self.mass_and_jacobians_at(t)[:, :self.n_coords]

    def force(self, mbs, t, itemNumber, q, q_t):
        """Right-hand side: minus the terms of (A1) other than M q_tt, -(J_q q + J_v q_t); (n_coords,)."""
        return self.mass_and_jacobians_at(t)[:, self.n_coords:] @ np.array(list(q) + list(q_t))

    def jacobian(self, mbs, t, itemNumber, q, q_t, fODE2, fODE2_t):
        """fODE2 J_q + fODE2_t J_v (exudyn's Jacobian of the object's left-hand side)."""
        x, n = self.mass_and_jacobians_at(t), self.n_coords
        return -(fODE2 * x[:, n:2 * n] + fODE2_t * x[:, 2 * n:])
