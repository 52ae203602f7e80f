"""The N-mode gyroscope ROM (docs/rom-derivation.md, eqs. R1-R2 for N = 1, R3-R5 for N modes).

Nondimensional time t_hat = t / kappa, kappa = sqrt(rho A L^4 / (E I_y)) (the seed's
kappa of eq. 6, which must be a square root). N exact beam + tip-body modes per bending
plane: v = g sum_i phi_i(xi) a_i(t) (sense, y), w = g sum_j psi_j(xi) b_j(t) (drive, z),
every mode normalised to phi_i(1) = 1, so p = v(L)/g = sum_i a_i and q = w(L)/g = sum_j b_j.
The generalised coordinates are

    z = (p, q, a_2, ..., a_N, b_2, ..., b_N)      (a_1 = p - sum_{i>=2} a_i, b_1 likewise)

and the state is x = (z, z') with ' = d/dt_hat (size 4N; for N = 1, x = (p, q, p', q')).

    M z'' + (C - Om Gy) z' + (K - Om^2 S) z = nu V_s^2 e_s / (1 - e_s.z)^2 + nu V_d(t)^2 e_d / (1 - e_d.z)^2   (R5)

    V_s = V_DC + dV_s,  V_d(t) = V_DC + dV_d + v_ac cos(Om_e t_hat),  Om = kappa Omega,  Om_e = kappa Omega_e,

with e_s.z = sum_i phiY_i a_i the sense CoM deflection / g (and e_d.z the drive one). For
N = 1 this is (R1-R2). The parameter vector ``par``, in the order ``PAR_NAMES`` (indices in
``PAR_INDEX``; docs/rom-derivation.md, section 11):

    om_e      nondimensional excitation frequency kappa Omega_e (the period is 2 pi / om_e)
    v_ac      drive-electrode AC amplitude, V
    v_dc      common DC bias of both electrodes, V (continuing it moves both biases)
    om        nondimensional base spin Om = kappa Omega (centrifugal ~Om^2, gyroscopic ~Om)
    dv_sense  sense-electrode bias offset, V: V_s = v_dc + dv_sense
    dv_drive  drive-electrode bias offset, V: V_d = v_dc + dv_drive (+ v_ac cos)

Equal biases are dv_sense = dv_drive = 0; ``par`` and ``par_at`` build v_dc = the sense bias,
dv_sense = 0, dv_drive = V_d - V_s.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, replace

import numpy as np

from .device import Device, OperatingPoint
from .errors import UsageError
from .modal_matrices import ModalMatrices, SystemMatrices, modal_matrices, plane_indices, system_matrices
from .modes import ModeShape, drive_plane, sense_plane
from .params import DeviceParams

__all__ = ["PAR_NAMES", "PAR_INDEX", "MAX_MODES", "RomCoefficients", "GyroscopeROM", "ModalMatrices", "SystemMatrices",
           "plane_indices"]

PAR_NAMES = ("om_e", "v_ac", "v_dc", "om", "dv_sense", "dv_drive")

#: index of each entry of ``par`` (see the module docstring)
PAR_INDEX = {name: i for i, name in enumerate(PAR_NAMES)}

#: Mode counts per bending plane the ROM accepts (8 modes: lam_8 ~ 25, f_8 ~ 600 f_1).
MAX_MODES = 8


@dataclass(frozen=True)
class RomCoefficients:
    """Nondimensional coefficients of the first mode pair (mass unit rho A L g^2, stiffness
    E I_y g^2 / L^3): the single-mode ROM (R1-R2), and the [0, 0] entries of ModalMatrices."""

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


#: RomCoefficients field -> (ModalMatrices field, entry) that it is the first-mode value of
_FIRST_ENTRY = {"m_p": ("mass_s", (0, 0)), "m_q": ("mass_d", (0, 0)), "k_p": ("stiff_s", (0, 0)),
                "k_q": ("stiff_d", (0, 0)), "s_p": ("centrifugal_s", (0, 0)),
                "s_q": ("centrifugal_d", (0, 0)), "c_p": ("damping_s", (0, 0)),
                "c_q": ("damping_d", (0, 0)), "gyro": ("gyro", (0, 0)), "phi_com": ("com_s", (0,)),
                "psi_com": ("com_d", (0,))}


def _matvec(a: np.ndarray, z: np.ndarray) -> np.ndarray:
    """a @ z; for up to 2 columns (N = 1) column by column, so that z (n,) and stacked z (n, k)
    round identically (as the single-mode ROM did); BLAS for N > 1 (speed)."""
    if a.shape[1] > 2:
        return a @ z
    shape = (a.shape[0],) + (1,) * (z.ndim - 1)
    out = a[:, 0].reshape(shape) * z[0]
    for j in range(1, a.shape[1]):
        out = out + a[:, j].reshape(shape) * z[j]
    return out


def _col(v: np.ndarray, like: np.ndarray) -> np.ndarray:
    return v.reshape(v.shape + (1,) * like.ndim)


class GyroscopeROM:
    """The ROM of one device with ``n_modes`` modes per plane: coefficients, right-hand side,
    Jacobians, linear frequencies. ``n_modes = 1`` is the seed's single-mode model."""

    def __init__(self, params: DeviceParams, n_modes: int = 1):
        if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or not 1 <= n_modes <= MAX_MODES:
            raise UsageError(f"n_modes = {n_modes!r}: must be an integer in [1, {MAX_MODES}]")
        self.params = params
        self.n_modes = int(n_modes)
        self.sense_modes: list[ModeShape] = sense_plane(params).modes(self.n_modes)
        self.drive_modes: list[ModeShape] = drive_plane(params).modes(self.n_modes)
        self.sense_mode, self.drive_mode = self.sense_modes[0], self.drive_modes[0]
        self.coeffs = _coefficients(params, self.sense_mode, self.drive_mode)
        c = self.coeffs
        self.modal = modal_matrices(params, self.sense_modes, self.drive_modes, c.c_p / c.k_p, c.c_q / c.k_q)
        self.system = system_matrices(self.modal, self.coeffs.omega)

    @classmethod
    def of(cls, device: Device, op: OperatingPoint, n_modes: int = 1) -> "GyroscopeROM":
        """The ROM of ``device`` at ``op``: the one way from (Device, OperatingPoint) to the
        ROM's parameters, ``params`` = DeviceParams.from_parts(device, op) (v_dc_v the sense
        bias, v_dc_drive_v the drive bias, op's v_ac and spin)."""
        return cls(DeviceParams.from_parts(device, op), n_modes)

    @property
    def n_dof(self) -> int:
        """Generalised coordinates z: 2N."""
        return 2 * self.n_modes

    @property
    def state_size(self) -> int:
        """State x = (z, z'): 4N."""
        return 4 * self.n_modes

    def with_coefficients(self, **changes: float) -> "GyroscopeROM":
        """A copy with some first-mode coefficients replaced (e.g. a deliberately perturbed ROM);
        the matching [0, 0] entries of the modal matrices follow."""
        other = copy.copy(self)
        other.coeffs = replace(self.coeffs, **changes)
        modal = {}
        for name, value in changes.items():
            if name in _FIRST_ENTRY:
                field_name, idx = _FIRST_ENTRY[name]
                arr = modal.get(field_name, getattr(self.modal, field_name)).copy()
                arr[idx] = value
                modal[field_name] = arr
        other.modal = replace(self.modal, **modal)
        other.system = system_matrices(other.modal, other.coeffs.omega)
        return other

    def at_operating_point(self, **changes: float) -> "GyroscopeROM":
        """The same coefficients at another operating point (``omega_rad_s``, ``v_dc_v``,
        ``v_dc_drive_v``, ``v_ac_v``; ``v_dc_v`` alone sets both biases, as
        DeviceParams.replace); only Om = kappa Omega depends on it, the modes do not."""
        bad = set(changes) - {"omega_rad_s", "v_dc_v", "v_dc_drive_v", "v_ac_v"}
        if bad:
            raise UsageError(f"at_operating_point: {sorted(bad)} are not operating-point fields")
        other = copy.copy(self)
        other.params = self.params.replace(**changes)
        if other.params.omega_rad_s != self.params.omega_rad_s:
            other.coeffs = replace(self.coeffs, omega=self.coeffs.kappa_s * other.params.omega_rad_s)
            other.system = system_matrices(self.modal, other.coeffs.omega)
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

    def par(self, freq_hz: float, v_ac_v: float) -> np.ndarray:
        """Parameter vector (PAR_NAMES), shape (6,), at the ROM's own operating point (its
        params: sense bias v_dc_v, drive bias v_dc_drive_v; its spin) with drive amplitude
        ``v_ac_v`` (V): (om_e, v_ac, V_s, Om, 0, V_d - V_s). Another operating point:
        :meth:`par_at`, or the ROM :meth:`at_operating_point`."""
        p = self.params
        return self._par(freq_hz, v_ac_v, p.v_dc_v, p.v_dc_drive_v - p.v_dc_v, self.coeffs.omega)

    def par_at(self, freq_hz: float, op) -> np.ndarray:
        """Parameter vector (PAR_NAMES) of an OperatingPoint ``op`` (rom.device: both biases,
        v_ac, spin) at excitation ``freq_hz`` (Hz): (om_e, v_ac, V_s, kappa Omega, 0, V_d - V_s)."""
        return self._par(freq_hz, op.v_ac_v, op.v_dc_sense_v, op.v_dc_drive_v - op.v_dc_sense_v,
                         self.kappa_s * float(op.omega_rad_s))

    def _par(self, freq_hz: float, v_ac_v: float, v_s: float, dv_d: float, om: float) -> np.ndarray:
        return np.array([self.om_from_hz(freq_hz), v_ac_v, float(v_s), om, 0.0, float(dv_d)], dtype=float)

    def unpack(self, par: np.ndarray) -> tuple:
        """(om_e, v_ac, V_s, V_d0, Om) from ``par``: V_s the sense bias, V_d0 the drive bias
        (without v_ac), Om = kappa Omega."""
        if len(par) != len(PAR_NAMES):
            raise UsageError(f"par has {len(par)} entries: must be {len(PAR_NAMES)} {PAR_NAMES}")
        om_e, v_ac, v_dc, om, dv_s, dv_d = par
        return om_e, v_ac, v_dc + dv_s, v_dc + dv_d, om

    def _acc(self, om: float) -> tuple[np.ndarray, np.ndarray]:
        """(-M^-1 (K - Om^2 S), -M^-1 (C - Om Gy)) at spin Om; the ROM's own Om reuses the
        matrices precomputed by system_matrices (the same values, without the sums)."""
        s = self.system
        if om == self.coeffs.omega:
            return s.acc_disp, s.acc_vel
        return s.acc_stiff + om**2 * s.acc_cent, s.acc_damp + om * s.acc_gyro

    # --- right-hand side (R5) ------------------------------------------------------------
    def _forces(self, z: np.ndarray):
        """(1/(1-u_s)^2, 1/(1-u_d)^2, u_s, u_d) at z; u = CoM deflection / g."""
        s = self.system
        u_s, u_d = _matvec(s.e_s[None, :], z)[0], _matvec(s.e_d[None, :], z)[0]
        return 1.0 / (1.0 - u_s) ** 2, 1.0 / (1.0 - u_d) ** 2, u_s, u_d

    def rhs(self, t, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        """x' = f(t_hat, x, par), x = (z, z'); shape (4N,), or (4N, k) for x (4N, k), t (k,)."""
        s, nu, n = self.system, self.coeffs.nu, self.n_dof
        x = np.asarray(x, dtype=float)
        z, dz = x[:n], x[n:]
        om_e, v_ac, v_s, v_d0, om = self.unpack(par)
        acc_disp, acc_vel = self._acc(om)
        vd = v_d0 + v_ac * np.cos(om_e * t)
        gs, gd, _, _ = self._forces(z)
        ddz = (_matvec(acc_disp, z) + _matvec(acc_vel, dz) + _col(s.f_s, gs) * (nu * v_s**2 * gs)
               + _col(s.f_d, gd) * (nu * vd**2 * gd))
        return np.concatenate([dz, ddz])

    def jac_x(self, t, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        """df/dx, shape (4N, 4N), or (4N, 4N, k) for stacked x (4N, k) and t (k,)."""
        s, nu, n = self.system, self.coeffs.nu, self.n_dof
        x = np.asarray(x, dtype=float)
        om_e, v_ac, v_s, v_d0, om = self.unpack(par)
        acc_disp, acc_vel = self._acc(om)
        vd = v_d0 + v_ac * np.cos(om_e * np.asarray(t))
        _, _, u_s, u_d = self._forces(x[:n])
        ks = 2.0 * nu * v_s**2 / (1.0 - u_s) ** 3   # d/du of nu V^2/(1-u)^2
        kd = 2.0 * nu * vd**2 / (1.0 - u_d) ** 3
        extra = x.shape[1:]
        shape = (n, n) + (1,) * len(extra)
        out = np.zeros((2 * n, 2 * n) + extra)
        out[:n, n:] = np.eye(n).reshape(shape)
        out[n:, :n] = (acc_disp.reshape(shape) + s.outer_s.reshape(shape) * ks
                       + s.outer_d.reshape(shape) * kd)
        out[n:, n:] = acc_vel.reshape(shape)
        return out

    def jac_par(self, t, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        """df/dpar at fixed t_hat, columns PAR_NAMES (om_e, v_ac, v_dc, om, dv_sense, dv_drive);
        shape (4N, 6) or (4N, 6, k)."""
        s, nu, n = self.system, self.coeffs.nu, self.n_dof
        x = np.asarray(x, dtype=float)
        t = np.asarray(t)
        om_e, v_ac, v_s, v_d0, om = self.unpack(par)
        cs, sn = np.cos(om_e * t), np.sin(om_e * t)
        vd = v_d0 + v_ac * cs
        gs, gd, _, _ = self._forces(x[:n])
        out = np.zeros((2 * n, len(PAR_NAMES)) + x.shape[1:])
        dfs = _col(s.f_s, gs) * (nu * gs * 2.0 * v_s)  # d(acceleration)/d(V_s)
        dfd = _col(s.f_d, gd) * (nu * gd * 2.0 * vd)   # d(acceleration)/d(V_d)
        out[n:, 0] = dfd * (-v_ac * sn * t)
        out[n:, 1] = dfd * cs
        out[n:, 2] = dfs + dfd
        # d/dOm of -M^-1 (K - Om^2 S) z - M^-1 (C - Om Gy) z' (R5)
        out[n:, 3] = _matvec(2.0 * om * s.acc_cent, x[:n]) + _matvec(s.acc_gyro, x[n:])
        out[n:, 4] = dfs
        out[n:, 5] = dfd
        return out

    def jac_t(self, t, x: np.ndarray, par: np.ndarray) -> np.ndarray:
        """df/dt_hat (explicit time dependence of the drive), shape (4N,) or (4N, k)."""
        s, nu, n = self.system, self.coeffs.nu, self.n_dof
        x = np.asarray(x, dtype=float)
        t = np.asarray(t)
        om_e, v_ac, _, v_d0, _ = self.unpack(par)
        vd = v_d0 + v_ac * np.cos(om_e * t)
        _, gd, _, _ = self._forces(x[:n])
        out = np.zeros((2 * n,) + x.shape[1:])
        out[n:] = _col(s.f_d, gd) * (nu * gd * 2.0 * vd * (-v_ac * om_e * np.sin(om_e * t)))
        return out

    def point_derivatives(self, t: float, x: np.ndarray, par: np.ndarray) -> tuple:
        """(f (4N,), df/dx (4N, 4N), df/dpar (4N, 6), df/dt_hat (4N,)) at one point (t_hat a
        scalar): :meth:`rhs`, :meth:`jac_x`, :meth:`jac_par`, :meth:`jac_t` of the stacked x
        (4N, 1) computed together (the shooting integrator's variational right-hand side), with
        the same arithmetic, so the values are theirs bit for bit."""
        s, nu, n = self.system, self.coeffs.nu, self.n_dof
        x = np.asarray(x, dtype=float)[:, None]
        t = np.array([t], dtype=float)
        om_e, v_ac, v_s, v_d0, om = self.unpack(par)
        acc_disp, acc_vel = self._acc(om)
        z, dz = x[:n], x[n:]
        cs, sn = np.cos(om_e * t), np.sin(om_e * t)
        vd = v_d0 + v_ac * cs
        gs, gd, u_s, u_d = self._forces(z)
        # rhs
        ddz = (_matvec(acc_disp, z) + _matvec(acc_vel, dz) + _col(s.f_s, gs) * (nu * v_s**2 * gs)
               + _col(s.f_d, gd) * (nu * vd**2 * gd))
        f = np.concatenate([dz, ddz])[:, 0]
        # jac_x
        ks = 2.0 * nu * v_s**2 / (1.0 - u_s) ** 3
        kd = 2.0 * nu * vd**2 / (1.0 - u_d) ** 3
        shape = (n, n, 1)
        jx = np.zeros((2 * n, 2 * n, 1))
        jx[:n, n:] = np.eye(n).reshape(shape)
        jx[n:, :n] = (acc_disp.reshape(shape) + s.outer_s.reshape(shape) * ks + s.outer_d.reshape(shape) * kd)
        jx[n:, n:] = acc_vel.reshape(shape)
        # jac_par
        jp = np.zeros((2 * n, len(PAR_NAMES), 1))
        dfs = _col(s.f_s, gs) * (nu * gs * 2.0 * v_s)
        dfd = _col(s.f_d, gd) * (nu * gd * 2.0 * vd)
        jp[n:, 0] = dfd * (-v_ac * sn * t)
        jp[n:, 1] = dfd * cs
        jp[n:, 2] = dfs + dfd
        jp[n:, 3] = _matvec(2.0 * om * s.acc_cent, z) + _matvec(s.acc_gyro, dz)
        jp[n:, 4] = dfs
        jp[n:, 5] = dfd
        # jac_t
        jt = np.zeros((2 * n, 1))
        jt[n:] = _col(s.f_d, gd) * (nu * gd * 2.0 * vd * (-v_ac * om_e * sn))
        return f, jx[:, :, 0], jp[:, :, 0], jt[:, 0]

    # --- gap -----------------------------------------------------------------------------
    def com_gap_fraction(self, x: np.ndarray) -> tuple[float, float]:
        """(u_p, u_q): tip-body CoM deflections toward the electrodes, in units of g."""
        _, _, u_s, u_d = self._forces(np.asarray(x, dtype=float)[:self.n_dof])
        return u_s, u_d

    def com_max_bound(self, zmax: np.ndarray, zmin: np.ndarray) -> tuple[float, float]:
        """Upper bounds of max_t u_p, max_t u_q from per-coordinate extrema of z (exact for N = 1)."""
        s = self.system
        return (float(np.sum(np.where(s.e_s > 0, s.e_s * zmax, s.e_s * zmin))),
                float(np.sum(np.where(s.e_d > 0, s.e_d * zmax, s.e_d * zmin))))

    # --- linear frequencies ---------------------------------------------------------------
    def linear_stiffness(self, p_static: float, q_static: float, v_dc_v: float,
                         v_dc_drive_v: float) -> tuple[float, float]:
        """First-mode tangent stiffnesses (k_p,eff, k_q,eff) about a static state (single-mode
        model), incl. centrifugal softening and the electrostatic negative stiffness
        2 nu V^2 phiY^2/(1-u)^3; V = v_dc_v on the sense electrode, v_dc_drive_v on the drive one."""
        c = self.coeffs
        v_d = v_dc_drive_v
        kp = c.k_p - c.omega**2 * c.s_p - 2 * c.nu * v_dc_v**2 * c.phi_com**2 / (1 - c.phi_com * p_static) ** 3
        kq = c.k_q - c.omega**2 * c.s_q - 2 * c.nu * v_d**2 * c.psi_com**2 / (1 - c.psi_com * q_static) ** 3
        return kp, kq

    def tangent_stiffness(self, z_static: np.ndarray, v_dc_v: float, v_dc_drive_v: float) -> np.ndarray:
        """K - Om^2 S - sum 2 nu V^2 e e^T / (1-u)^3 about a static state z (2N,): (2N, 2N);
        V as in :meth:`linear_stiffness`."""
        s, nu = self.system, self.coeffs.nu
        v_d = v_dc_drive_v
        _, _, u_s, u_d = self._forces(np.asarray(z_static, dtype=float))
        return (s.stiff - 2 * nu * (v_dc_v**2 * np.outer(s.e_s, s.e_s) / (1 - u_s) ** 3
                                    + v_d**2 * np.outer(s.e_d, s.e_d) / (1 - u_d) ** 3))

    def coupled_frequencies_om(self, kp: float, kq: float) -> tuple[float, float]:
        """Undamped gyroscopic frequencies of the single-mode model (sense-like, drive-like).

        det(K - w^2 M + i w Om G J) = 0 with J skew:
        m_p m_q w^4 - (k_p m_q + k_q m_p + (G Om)^2) w^2 + k_p k_q = 0.
        Each root is assigned to the axis whose uncoupled frequency sqrt(k/m) is nearer.
        """
        c = self.coeffs
        if kp <= 0 or kq <= 0:
            raise UsageError(f"tangent stiffness not positive (k_p = {kp:.3g}, k_q = {kq:.3g}):"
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
    """Evaluate the coefficients of (R1-R2) from the exact first modes (docs, section 4)."""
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
