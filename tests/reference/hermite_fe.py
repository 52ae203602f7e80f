"""Independent reference: Hermite-cubic Rayleigh-beam FE with a rigid tip body (one plane).

Nondimensional (EI = rho A = L = 1). Consistent mass, consistent rotary-inertia
matrix (alpha = I/(A L^2)), tip body lumped at the last node with the rigid-body
mass matrix of a body whose CoM is e beyond the node:
    T_tip = 1/2 M (w' + e theta')^2 + 1/2 J theta'^2.
Only numpy/scipy; shares no code with rom.modes.
"""

import numpy as np
from scipy.linalg import eigh


def assemble(n_el: int, alpha: float, mass: float, ecc: float, inertia: float):
    h = 1.0 / n_el
    k_e = np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                    [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]) / h**3
    m_e = np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                    [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]]) * h / 420
    r_e = np.array([[36, 3 * h, -36, 3 * h], [3 * h, 4 * h * h, -3 * h, -h * h],
                    [-36, -3 * h, 36, -3 * h], [3 * h, -h * h, -3 * h, 4 * h * h]]) * alpha / (30 * h)
    n = 2 * (n_el + 1)
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for i in range(n_el):
        s = slice(2 * i, 2 * i + 4)
        K[s, s] += k_e
        M[s, s] += m_e + r_e
    M[-2:, -2:] += mass * np.array([[1, ecc], [ecc, ecc * ecc]]) + inertia * np.array([[0, 0], [0, 1]])
    return K[2:, 2:], M[2:, 2:]  # clamp: w(0) = theta(0) = 0


def eigenvalues_lam(n_el: int, alpha: float, mass: float, ecc: float, inertia: float, n_modes: int = 3):
    """lam_i = (omega_i^2)^(1/4) in the nondimensional units of rom.modes."""
    K, M = assemble(n_el, alpha, mass, ecc, inertia)
    w2 = eigh(K, M, eigvals_only=True, subset_by_index=[0, n_modes - 1])
    return w2**0.25


def static_com_deflection(n_el: int, ecc: float) -> float:
    """CoM deflection under a unit force at the tip-body CoM (force F and moment F e at the node)."""
    K, _ = assemble(n_el, 0.0, 0.0, 0.0, 0.0)
    f = np.zeros(K.shape[0])
    f[-2], f[-1] = 1.0, ecc
    u = np.linalg.solve(K, f)
    return u[-2] + ecc * u[-1]
