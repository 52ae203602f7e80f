"""Single-mode two-degree-of-freedom gyroscope ROM (docs/rom-derivation.md, eqs. R1-R2).

Nondimensional time t_hat = t / kappa, kappa = sqrt(rho A L^4 / (E I_y)) (the seed's
kappa of eq. 6, which must be a square root). Coordinates p = v(L)/g (sense, y) and
q = w(L)/g (drive, z); state x = (p, q, p', q') with ' = d/dt_hat.

    m_p p'' + c_p p' + (k_p - Om^2 s_p) p - G Om q' = nu V_s^2      phiY / (1 - phiY p)^2   (R1)
    m_q q'' + c_q q' + (k_q - Om^2 s_q) q + G Om p' = nu V_d(t)^2   psiZ / (1 - psiZ q)^2   (R2)

    V_s = V_DC,  V_d(t) = V_DC + v_ac cos(Om_e t_hat),  Om = kappa Omega,  Om_e = kappa Omega_e.

Continuation parameters, in this order: ``PAR_NAMES`` = (om_e, v_ac, v_dc), with om_e
the nondimensional excitation frequency and the voltages in volts.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, replace

import numpy as np

from .modes import ModeShape, drive_plane, sense_plane
from .params import DeviceParams

PAR_NAMES = ("om_e", "v_ac", "v_dc")


@dataclass(frozen=True)
class RomCoefficients:
    """Nondimensional ROM coefficients (mass unit rho A L g^2, stiffness E I_y g^2 / L^3)."""

    m_p: float      # Lambda + alpha_z Lambda' + M phiY^2 + J33 phi'(1)^2
    m_q: float      # Gamma + alpha_y Gamma' + M psiZ^2 + J22 psi'(1)^2
    k_p: float      # (I_z/I_y) Lambda''
    k_q: float      # Gamma''
    s_p: float      # centrifugal: Lambda - alpha_z Lambda' + M phiY^2 - (J11 - J22) phi'(1)^2
    s_q: float      # centrifugal: Gamma - alpha_y Gamma' + M psiZ^2 - (J11 - J33) psi'(1)^2
    gyro: float     # G = 2 Pi + 2 M phiY psiZ + (J22 + J33 - J11) phi'(1) psi'(1)
    c_p: float      # m_p sqrt(k_p/m_p) / Q
    c_q: float      # m_q sqrt(k_q/m_q) / Q
    nu: float       # eps0 A L^3 / (2 E I_y g^3), A = e h
    phi_com: float  # phiY = phi(1) + e phi'(1)
    psi_com: float  # psiZ = psi(1) + e psi'(1)
    omega: float    # Om = kappa Omega (base spin)
    kappa_s: float  # time scale kappa (seconds)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


class GyroscopeROM:
    """The ROM of one device: coefficients, right-hand side, Jacobians, linear frequencies."""

    def __init__(self, params: DeviceParams):
        self.params = params
        self.sense_mode: ModeShape = sense_plane(params).modes(1)[0]
        self.drive_mode: ModeShape = drive_plane(params).modes(1)[0]
        self.coeffs = _coefficients(params, self.sense_mode, self.drive_mode)

    def with_coefficients(self, **changes: float) -> "GyroscopeROM":
        """A copy with some coefficients replaced (e.g. a deliberately perturbed ROM)."""
        other = copy.copy(self)
        other.coeffs = replace(self.coeffs, **changes)
        return other

    def at_operating_point(self, **changes: float) -> "GyroscopeROM":
        """The same coefficients at another operating point (``omega_rad_s``, ``v_dc_v``,
        ``v_ac_v``); only Om = kappa Omega depends on it, the modes do not."""
        bad = set(changes) - {"omega_rad_s", "v_dc_v", "v_ac_v"}
        if bad:
            raise ValueError(f"at_operating_point: {sorted(bad)} are not operating-point fields")
        other = copy.copy(self)
        other.params = self.params.replace(**changes)
        other.coeffs = replace(self.coeffs, omega=self.coeffs.kappa_s * other.params.omega_rad_s)
        return other

    # --- units -------------------------------------------------------------------------
    @property
    def kappa_s(self) -> float:
        return self.coeffs.kappa_s

    def om_from_hz(self, freq_hz: float | np.ndarray) -> float | np.ndarray:
        """Nondimensional angular frequency kappa * 2 pi f."""
        return 2.0 * np.pi * np.asarray(freq_hz) * self.kappa_s

    def hz_from_om(self, om: float | np.ndarray) -> float | np.ndarray:
        return np.asarray(om) / (2.0 * np.pi * self.kappa_s)

    def par(self, freq_hz: float, v_ac_v: float | None = None, v_dc_v: float | None = None) -> np.ndarray:
        """Parameter vector (om_e, v_ac, v_dc); voltages default to the device's."""
        return np.array([self.om_from_hz(freq_hz),
                         self.params.v_ac_v if v_ac_v is None else v_ac_v,
                         self.params.v_dc_v if v_dc_v is None else v_dc_v], dtype=float)

    # --- right-hand side (R1-R2) ----------------------------------------------------------
    def rhs(self, t, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        """x' = f(t_hat, x, par), x = (p, q, p', q'); shape (4,), or (4, k) for x (4, k), t (k,)."""
        c = self.coeffs
        p, q, dp, dq = x
        om_e, v_ac, v_dc = par
        vd = v_dc + v_ac * np.cos(om_e * t)
        fp = c.nu * v_dc**2 * c.phi_com / (1.0 - c.phi_com * p) ** 2
        fq = c.nu * vd**2 * c.psi_com / (1.0 - c.psi_com * q) ** 2
        kp = c.k_p - c.omega**2 * c.s_p
        kq = c.k_q - c.omega**2 * c.s_q
        ddp = (fp - c.c_p * dp - kp * p + c.gyro * c.omega * dq) / c.m_p
        ddq = (fq - c.c_q * dq - kq * q - c.gyro * c.omega * dp) / c.m_q
        return np.array([dp, dq, ddp, ddq])

    def jac_x(self, t, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        """df/dx, shape (4, 4), or (4, 4, k) for stacked x (4, k) and t (k,)."""
        c = self.coeffs
        x = np.asarray(x, dtype=float)
        p, q = x[0], x[1]
        om_e, v_ac, v_dc = par
        vd = v_dc + v_ac * np.cos(om_e * np.asarray(t))
        kp = c.k_p - c.omega**2 * c.s_p
        kq = c.k_q - c.omega**2 * c.s_q
        g = c.gyro * c.omega
        out = np.zeros((4, 4) + x.shape[1:])
        out[0, 2] = out[1, 3] = 1.0
        out[2, 0] = (2.0 * c.nu * v_dc**2 * c.phi_com**2 / (1.0 - c.phi_com * p) ** 3 - kp) / c.m_p
        out[3, 1] = (2.0 * c.nu * vd**2 * c.psi_com**2 / (1.0 - c.psi_com * q) ** 3 - kq) / c.m_q
        out[2, 2] = -c.c_p / c.m_p
        out[2, 3] = g / c.m_p
        out[3, 2] = -g / c.m_q
        out[3, 3] = -c.c_q / c.m_q
        return out

    def jac_par(self, t, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        """df/dpar at fixed t_hat, columns (om_e, v_ac, v_dc); shape (4, 3) or (4, 3, k)."""
        c = self.coeffs
        x = np.asarray(x, dtype=float)
        t = np.asarray(t)
        p, q = x[0], x[1]
        om_e, v_ac, v_dc = par
        cs, sn = np.cos(om_e * t), np.sin(om_e * t)
        vd = v_dc + v_ac * cs
        gp = c.nu * c.phi_com / (1.0 - c.phi_com * p) ** 2 / c.m_p
        gq = c.nu * c.psi_com / (1.0 - c.psi_com * q) ** 2 / c.m_q
        out = np.zeros((4, 3) + x.shape[1:])
        out[3, 0] = gq * 2.0 * vd * (-v_ac * sn * t)
        out[3, 1] = gq * 2.0 * vd * cs
        out[2, 2] = gp * 2.0 * v_dc
        out[3, 2] = gq * 2.0 * vd
        return out

    def jac_t(self, t, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        """df/dt_hat (explicit time dependence of the drive), shape (4,) or (4, k)."""
        c = self.coeffs
        x = np.asarray(x, dtype=float)
        t = np.asarray(t)
        q = x[1]
        om_e, v_ac, v_dc = par
        vd = v_dc + v_ac * np.cos(om_e * t)
        gq = c.nu * c.psi_com / (1.0 - c.psi_com * q) ** 2 / c.m_q
        out = np.zeros((4,) + x.shape[1:])
        out[3] = gq * 2.0 * vd * (-v_ac * om_e * np.sin(om_e * t))
        return out

    # --- gap -----------------------------------------------------------------------------
    def com_gap_fraction(self, x: np.ndarray) -> tuple[float, float]:
        """(u_p, u_q): tip-body CoM deflections toward the electrodes, in units of g."""
        return self.coeffs.phi_com * x[0], self.coeffs.psi_com * x[1]

    # --- linear frequencies ---------------------------------------------------------------
    def linear_stiffness(self, p_static: float, q_static: float, v_dc_v: float) -> tuple[float, float]:
        """Tangent stiffnesses (k_p,eff, k_q,eff) about a static state, incl. centrifugal
        softening and the electrostatic negative stiffness 2 nu V^2 phiY^2/(1-u)^3."""
        c = self.coeffs
        kp = c.k_p - c.omega**2 * c.s_p - 2 * c.nu * v_dc_v**2 * c.phi_com**2 / (1 - c.phi_com * p_static) ** 3
        kq = c.k_q - c.omega**2 * c.s_q - 2 * c.nu * v_dc_v**2 * c.psi_com**2 / (1 - c.psi_com * q_static) ** 3
        return kp, kq

    def coupled_frequencies_om(self, kp: float, kq: float) -> tuple[float, float]:
        """Undamped gyroscopic frequencies (sense-like, drive-like), nondimensional.

        det(K - w^2 M + i w Om G J) = 0 with J skew:
        m_p m_q w^4 - (k_p m_q + k_q m_p + (G Om)^2) w^2 + k_p k_q = 0.
        Each root is assigned to the axis whose uncoupled frequency sqrt(k/m) is nearer.
        """
        c = self.coeffs
        if kp <= 0 or kq <= 0:
            raise ValueError(f"tangent stiffness not positive (k_p = {kp:.3g}, k_q = {kq:.3g}):"
                             " no stable static equilibrium")
        g2 = (c.gyro * c.omega) ** 2
        a, b, cc = c.m_p * c.m_q, kp * c.m_q + kq * c.m_p + g2, kp * kq
        disc = np.sqrt(max(b * b - 4 * a * cc, 0.0))
        w2_hi = (b + disc) / (2 * a)
        w2_lo = cc / (a * w2_hi)  # product of roots, no cancellation
        lo, hi = np.sqrt(w2_lo), np.sqrt(w2_hi)
        sense_unc, drive_unc = np.sqrt(kp / c.m_p), np.sqrt(kq / c.m_q)
        if abs(lo - sense_unc) + abs(hi - drive_unc) <= abs(hi - sense_unc) + abs(lo - drive_unc):
            return float(lo), float(hi)
        return float(hi), float(lo)


def _coefficients(params: DeviceParams, phi: ModeShape, psi: ModeShape) -> RomCoefficients:
    """Evaluate the coefficients of (R1-R2) from the exact modes (docs, section 4)."""
    L, A, rho, E = params.beam_length_m, params.beam_area_m2, params.density_kg_m3, params.youngs_modulus_pa
    i_y, i_z = params.second_moment_y_m4, params.second_moment_z_m4
    mass_unit, inertia_unit = rho * A * L, rho * A * L**3
    big_m = params.tip_mass_kg / mass_unit
    j11, j22, j33 = (j / inertia_unit for j in params.tip_inertia_kg_m2)
    a_z, a_y = phi.plane.alpha, psi.plane.alpha  # already 0 when rotary inertia is off
    d_phi, d_psi = phi.tip(1), psi.tip(1)
    phi_c, psi_c = phi.com, psi.com
    m_p = phi.integral(0) + a_z * phi.integral(1) + big_m * phi_c**2 + j33 * d_phi**2
    m_q = psi.integral(0) + a_y * psi.integral(1) + big_m * psi_c**2 + j22 * d_psi**2
    k_p = (i_z / i_y) * phi.integral(2)
    k_q = psi.integral(2)
    kappa = np.sqrt(rho * A * L**4 / (E * i_y))
    q_f = params.quality_factor
    g = params.gap_m
    return RomCoefficients(
        m_p=m_p, m_q=m_q, k_p=k_p, k_q=k_q,
        s_p=phi.integral(0) - a_z * phi.integral(1) + big_m * phi_c**2 - (j11 - j22) * d_phi**2,
        s_q=psi.integral(0) - a_y * psi.integral(1) + big_m * psi_c**2 - (j11 - j33) * d_psi**2,
        gyro=2 * phi.integral(0, psi) + 2 * big_m * phi_c * psi_c + (j22 + j33 - j11) * d_phi * d_psi,
        c_p=np.sqrt(k_p * m_p) / q_f, c_q=np.sqrt(k_q * m_q) / q_f,
        nu=params.permittivity_f_m * params.electrode_area_m2 * L**3 / (2 * E * i_y * g**3),
        phi_com=phi_c, psi_com=psi_c,
        omega=kappa * params.omega_rad_s, kappa_s=kappa,
    )
