"""Matrices of the N-mode ROM (docs/rom-derivation.md, section 10, R3-R5).

``modal_matrices``: the bilinear forms of the kinetic and potential energies on the exact
modes, per plane, in modal coordinates. ``system_matrices``: the same in the ROM's
coordinates z = (p, q, a_2..a_N, b_2..b_N) (``coordinate_map``), with the products the
right-hand side needs precomputed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modes import ModeShape
from .params import DeviceParams


@dataclass(frozen=True)
class ModalMatrices:
    """Per-plane matrices in modal coordinates (docs, R3-R4), each (N, N); index i = mode i + 1.

    ``*_s``: sense plane (a_i), ``*_d``: drive plane (b_j); ``gyro[i, j]`` couples sense mode i
    with drive mode j; ``com_s[i]`` = phiY_i, ``com_d[j]`` = psiZ_j (CoM factors).
    """

    mass_s: np.ndarray
    mass_d: np.ndarray
    stiff_s: np.ndarray
    stiff_d: np.ndarray
    centrifugal_s: np.ndarray
    centrifugal_d: np.ndarray
    damping_s: np.ndarray
    damping_d: np.ndarray
    gyro: np.ndarray
    com_s: np.ndarray
    com_d: np.ndarray

    @property
    def n_modes(self) -> int:
        return len(self.com_s)



@dataclass(frozen=True)
class SystemMatrices:
    """(R5) in the generalised coordinates z, each (n, n) or (n,), n = 2N; ``gyro`` is skew."""

    mass: np.ndarray
    stiff: np.ndarray         # K - Om^2 S (elastic minus centrifugal)
    damping: np.ndarray
    gyro: np.ndarray          # Gy: the term is -Om Gy z'
    e_s: np.ndarray           # sense CoM deflection / g = e_s . z; force direction
    e_d: np.ndarray
    acc_disp: np.ndarray      # -M^-1 (K - Om^2 S)
    acc_vel: np.ndarray       # -M^-1 (C - Om Gy)
    f_s: np.ndarray           # M^-1 e_s
    f_d: np.ndarray           # M^-1 e_d
    outer_s: np.ndarray       # f_s e_s^T (electrostatic stiffness direction, per unit dF/du)
    outer_d: np.ndarray       # f_d e_d^T
    acc_stiff: np.ndarray     # -M^-1 K        (acc_disp = acc_stiff + Om^2 acc_cent)
    acc_cent: np.ndarray      # M^-1 S         (centrifugal, ~Om^2)
    acc_damp: np.ndarray      # -M^-1 C        (acc_vel = acc_damp + Om acc_gyro)
    acc_gyro: np.ndarray      # M^-1 Gy        (gyroscopic, ~Om)


def _pairs(fun, modes_a: list[ModeShape], modes_b: list[ModeShape]) -> np.ndarray:
    return np.array([[fun(a, b) for b in modes_b] for a in modes_a])


def modal_matrices(params: DeviceParams, phis: list[ModeShape], psis: list[ModeShape],
                   beta_s: float, beta_d: float) -> ModalMatrices:
    """The bilinear forms of T and U (docs, section 2) on the exact modes: (R3-R4).

    Damping: C = beta K per plane (stiffness-proportional, the FEM's strain-rate damping) with
    beta = c_1/k_1 = 1/(Q omega_1) given per plane: mode i has zeta_i = zeta_1 omega_i / omega_1.
    """
    L, A, rho = params.beam_length_m, params.beam_area_m2, params.density_kg_m3
    big_m = params.tip_mass_kg / (rho * A * L)
    j11, j22, j33 = (j / (rho * A * L**3) for j in params.tip_inertia_kg_m2)
    a_z, a_y = phis[0].plane.alpha, psis[0].plane.alpha
    ratio = params.second_moment_z_m4 / params.second_moment_y_m4

    def plane(modes, alpha, j_bend, j_spin_minus):
        def mass(a, b):
            return a.integral(0, b) + alpha * a.integral(1, b) + big_m * a.com * b.com + j_bend * a.tip(1) * b.tip(1)

        def cent(a, b):
            return (a.integral(0, b) - alpha * a.integral(1, b) + big_m * a.com * b.com
                    - j_spin_minus * a.tip(1) * b.tip(1))
        return _pairs(mass, modes, modes), _pairs(cent, modes, modes), _pairs(lambda a, b: a.integral(2, b), modes, modes)

    m_s, s_s, k_s = plane(phis, a_z, j33, j11 - j22)
    m_d, s_d, k_d = plane(psis, a_y, j22, j11 - j33)
    k_s = ratio * k_s
    gyro = _pairs(lambda a, b: 2 * a.integral(0, b) + 2 * big_m * a.com * b.com
                  + (j22 + j33 - j11) * a.tip(1) * b.tip(1), phis, psis)
    return ModalMatrices(mass_s=m_s, mass_d=m_d, stiff_s=k_s, stiff_d=k_d, centrifugal_s=s_s,
                         centrifugal_d=s_d, damping_s=k_s * beta_s,
                         damping_d=k_d * beta_d, gyro=gyro,
                         com_s=np.array([a.com for a in phis]), com_d=np.array([b.com for b in psis]))


def coordinate_map(n_modes: int) -> np.ndarray:
    """T (2N, 2N): modal coordinates (a_1..a_N, b_1..b_N) = T z, z = (p, q, a_2..a_N, b_2..b_N)."""
    n = n_modes
    t = np.zeros((2 * n, 2 * n))
    sense = [0] + list(range(2, n + 1))          # z indices of (p, a_2, ..., a_N)
    drive = [1] + list(range(n + 1, 2 * n))      # z indices of (q, b_2, ..., b_N)
    for offset, idx in ((0, sense), (n, drive)):
        t[offset, idx[0]] = 1.0
        for k in range(1, n):
            t[offset, idx[k]] = -1.0                 # a_1 = p - sum_{i>=2} a_i
            t[offset + k, idx[k]] = 1.0
    return t


def plane_indices(n_modes: int) -> tuple[list[int], list[int]]:
    """z indices of the sense coordinates (p, a_2..) and of the drive ones (q, b_2..)."""
    n = n_modes
    return [0] + list(range(2, n + 1)), [1] + list(range(n + 1, 2 * n))


def system_matrices(modal: ModalMatrices, omega: float) -> SystemMatrices:
    """(R5) in z: M = T^T blockdiag(M_s, M_d) T etc.; Gy = T^T [[0, G], [-G^T, 0]] T."""
    n = modal.n_modes
    t = coordinate_map(n)
    zero = np.zeros((n, n))

    def block(a, b):
        return t.T @ np.block([[a, zero], [zero, b]]) @ t
    mass = block(modal.mass_s, modal.mass_d)
    stiff = block(modal.stiff_s - omega**2 * modal.centrifugal_s, modal.stiff_d - omega**2 * modal.centrifugal_d)
    elastic, centrifugal = block(modal.stiff_s, modal.stiff_d), block(modal.centrifugal_s, modal.centrifugal_d)
    damping = block(modal.damping_s, modal.damping_d)
    gyro = t.T @ np.block([[zero, modal.gyro], [-modal.gyro.T, zero]]) @ t
    e_s = t.T @ np.concatenate([modal.com_s, np.zeros(n)])
    e_d = t.T @ np.concatenate([np.zeros(n), modal.com_d])
    if n == 1:  # diagonal mass: divide, as (R1-R2) do
        inv = np.diag(1.0 / np.diag(mass))
    else:
        inv = np.linalg.inv(mass)
    return SystemMatrices(mass=mass, stiff=stiff, damping=damping, gyro=gyro, e_s=e_s, e_d=e_d,
                          acc_disp=-inv @ stiff, acc_vel=-inv @ (damping - omega * gyro),
                          f_s=inv @ e_s, f_d=inv @ e_d, outer_s=np.outer(inv @ e_s, e_s),
                          outer_d=np.outer(inv @ e_d, e_d), acc_stiff=-inv @ elastic,
                          acc_cent=inv @ centrifugal, acc_damp=-inv @ damping, acc_gyro=inv @ gyro)
