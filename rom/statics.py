"""Static equilibrium and static pull-in of the ROM (docs/rom-derivation.md, section 6).

Each plane is statically independent (the gyroscopic term acts on velocities). With N modes
per plane, K_e = K - Om^2 S (modal, N x N), the CoM factors c = (phiY_1..phiY_N) and
u = c.a the CoM deflection in units of g, the static balance of (R5) is

    K_e a = c nu V^2 / (1 - u)^2   =>   a = K_e^-1 c u / h,   u (1 - u)^2 = nu h V^2,   (S1)

h = c^T K_e^-1 c the modal CoM flexibility (h = phiY^2 / k for N = 1). The N-dimensional
static branch is the one-parameter family a(u): its stable part u in [0, 1/3) ends at the
fold u = 1/3 (static pull-in), V_PI^2 = 4 / (27 nu h)   (S2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .errors import UsageError
from .model import GyroscopeROM
from .params import DeviceParams

PULLIN_FRACTION = 1.0 / 3.0  # CoM deflection / gap at the static fold


@dataclass(frozen=True)
class AxisStatics:
    """Static state of one axis. ``deflection_m`` is the CoM deflection toward the electrode."""

    axis: str
    has_equilibrium: bool
    coordinate: float          # p (or q): beam-end deflection / g; nan without equilibrium
    deflection_m: float        # CoM deflection, m; nan without equilibrium
    pullin_voltage_v: float    # static pull-in voltage of this axis, V
    pullin_deflection_m: float  # CoM deflection at pull-in (g/3), m
    reason: str = ""
    modal: tuple = ()          # modal amplitudes (a_1..a_N) or (b_1..b_N); () without equilibrium


@dataclass(frozen=True)
class StaticResult:
    sense: AxisStatics
    drive: AxisStatics

    @property
    def has_equilibrium(self) -> bool:
        return self.sense.has_equilibrium and self.drive.has_equilibrium

    @property
    def pullin_voltage_v(self) -> float:
        """Lowest V_DC (on both electrodes) at which static equilibrium is lost."""
        return min(self.sense.pullin_voltage_v, self.drive.pullin_voltage_v)

    def coordinates(self) -> np.ndarray:
        """The static state in the ROM's coordinates z = (p, q, a_2..a_N, b_2..b_N), shape (2N,)."""
        if not self.has_equilibrium:
            raise UsageError("no static equilibrium: " + "; ".join(r for r in (self.sense.reason, self.drive.reason) if r))
        a, b = np.array(self.sense.modal), np.array(self.drive.modal)
        return np.concatenate([[self.sense.coordinate, self.drive.coordinate], a[1:], b[1:]])


def _plane_data(rom: GyroscopeROM, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """(K - Om^2 S, CoM factors) of one plane in modal coordinates."""
    m, om = rom.modal, rom.coeffs.omega
    if axis == "sense":
        return m.stiff_s - om**2 * m.centrifugal_s, m.com_s
    return m.stiff_d - om**2 * m.centrifugal_d, m.com_d


def _axis(rom: GyroscopeROM, axis: str, v_dc_v: float) -> AxisStatics:
    c = rom.coeffs
    k_eff, com = _plane_data(rom, axis)
    gap = rom.params.gap_m
    if rom.n_modes == 1:
        k_min = float(k_eff[0, 0])
    else:
        k_min = float(np.linalg.eigvalsh(0.5 * (k_eff + k_eff.T))[0])
    if k_min <= 0:
        return AxisStatics(axis, False, np.nan, np.nan, 0.0, gap * PULLIN_FRACTION,
                           f"spin softening exceeds the elastic stiffness (k = {k_min:.3g})")
    # modal CoM flexibility h = c^T K_e^-1 c (N = 1: phiY^2 / k, written so)
    direction = com / k_eff[0, 0] if rom.n_modes == 1 else np.linalg.solve(k_eff, com)
    h = com[0] ** 2 / k_eff[0, 0] if rom.n_modes == 1 else float(com @ direction)
    load = c.nu * h * v_dc_v**2  # right-hand side of u (1-u)^2 = load
    v_pi = float(np.sqrt(4.0 / (27.0 * c.nu * h)))
    if load >= 4.0 / 27.0:
        return AxisStatics(axis, False, np.nan, np.nan, v_pi, gap * PULLIN_FRACTION,
                           f"no static equilibrium: V_DC = {v_dc_v:g} V is at or above the "
                           f"{axis} pull-in voltage {v_pi:.6g} V")
    u = 0.0 if load == 0.0 else brentq(lambda u: u * (1 - u) ** 2 - load, 0.0, PULLIN_FRACTION,
                                       xtol=1e-16, rtol=1e-15)
    modal = direction * (u / h) if rom.n_modes > 1 else np.array([u / com[0]])
    return AxisStatics(axis, True, float(np.sum(modal)), u * gap, v_pi, gap * PULLIN_FRACTION,
                       modal=tuple(float(a) for a in modal))


def static_equilibrium(rom: GyroscopeROM) -> StaticResult:
    """Stable static state at the ROM's operating point: its params' sense bias v_dc_v and
    drive bias v_dc_drive_v (another bias: ``rom.at_operating_point(v_dc_v=...)``)."""
    return static_state(rom, rom.params.v_dc_v, rom.params.v_dc_drive_v)


def static_state(rom: GyroscopeROM, v_dc_sense_v: float, v_dc_drive_v: float) -> StaticResult:
    """Stable static state under explicit electrode biases (V), each plane under its own (S1)."""
    return StaticResult(sense=_axis(rom, "sense", float(v_dc_sense_v)),
                        drive=_axis(rom, "drive", float(v_dc_drive_v)))


def static_equilibrium_at(rom: GyroscopeROM, par: np.ndarray) -> tuple[GyroscopeROM, StaticResult]:
    """(the ROM at par's spin Om, its static state under par's two biases): the statics of
    the operating point a parameter vector (rom.model.PAR_NAMES) describes."""
    _, _, v_s, v_d, om = rom.unpack(par)
    if om != rom.coeffs.omega:
        rom = rom.at_operating_point(omega_rad_s=float(om) / rom.kappa_s)
    return rom, static_state(rom, float(v_s), float(v_d))


def beam_pullin_voltage_v(params: DeviceParams, axis: str = "sense") -> float:
    """Static pull-in of the exact Euler-Bernoulli beam + rigid tip body at Omega = 0, V.

    Independent of the single-mode ROM: the CoM stiffness is the closed-form
    k = E I / (L^3 f) with f = rom.modes.static_flexibility (a linear beam), and the
    parallel-plate fold gives V_PI = sqrt(8 k g^3 / (27 eps0 A)). (Spin softening is
    neglected: Omega^2/omega_1^2 ~ 1e-8 at the default 100 rad/s.)
    """
    from .modes import drive_plane, sense_plane, static_flexibility

    if axis not in ("sense", "drive"):
        raise UsageError(f"axis = {axis!r}: must be 'sense' or 'drive'")
    plane, second_moment = ((sense_plane(params), params.second_moment_z_m4) if axis == "sense"
                            else (drive_plane(params), params.second_moment_y_m4))
    k = params.youngs_modulus_pa * second_moment / (params.beam_length_m**3 * static_flexibility(plane))
    return float(np.sqrt(8 * k * params.gap_m**3 / (27 * params.permittivity_f_m * params.electrode_area_m2)))
