"""Static equilibrium and static pull-in of the ROM (docs/rom-derivation.md, section 6).

Each axis is statically independent (the gyroscopic term acts on velocities). With
u = phiY p the CoM deflection in units of g, the static balance of (R1) reads

    k u (1 - u)^2 = nu phiY^2 V^2,    k = k_p - Om^2 s_p  (tangent-free stiffness),

whose stable branch u in [0, 1/3) ends at the fold u = 1/3 (static pull-in),
V_PI^2 = 4 k / (27 nu phiY^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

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


def _axis(rom: GyroscopeROM, axis: str, v_dc_v: float) -> AxisStatics:
    c = rom.coeffs
    k, s, shape = (c.k_p, c.s_p, c.phi_com) if axis == "sense" else (c.k_q, c.s_q, c.psi_com)
    k_eff = k - c.omega**2 * s
    gap = rom.params.gap_m
    if k_eff <= 0:
        return AxisStatics(axis, False, np.nan, np.nan, 0.0, gap * PULLIN_FRACTION,
                           f"spin softening exceeds the elastic stiffness (k = {k_eff:.3g})")
    load = c.nu * shape**2 * v_dc_v**2 / k_eff  # right-hand side of u (1-u)^2 = load
    v_pi = float(np.sqrt(4.0 * k_eff / (27.0 * c.nu * shape**2)))
    if load >= 4.0 / 27.0:
        return AxisStatics(axis, False, np.nan, np.nan, v_pi, gap * PULLIN_FRACTION,
                           f"no static equilibrium: V_DC = {v_dc_v:g} V is at or above the "
                           f"{axis} pull-in voltage {v_pi:.6g} V")
    u = 0.0 if load == 0.0 else brentq(lambda u: u * (1 - u) ** 2 - load, 0.0, PULLIN_FRACTION,
                                       xtol=1e-16, rtol=1e-15)
    return AxisStatics(axis, True, u / shape, u * gap, v_pi, gap * PULLIN_FRACTION)


def static_equilibrium(rom: GyroscopeROM, v_dc_v: float | None = None) -> StaticResult:
    """Stable static state under V_DC on both electrodes (default: the device's V_DC)."""
    v = rom.params.v_dc_v if v_dc_v is None else float(v_dc_v)
    return StaticResult(sense=_axis(rom, "sense", v), drive=_axis(rom, "drive", v))


def static_residual(rom: GyroscopeROM, p: float, q: float, v_dc_v: float) -> np.ndarray:
    """Static residual of (R1-R2) at rest, shape (2,): used by tests as a second method."""
    x = np.array([p, q, 0.0, 0.0])
    return rom.rhs(0.0, x, np.array([0.0, 0.0, v_dc_v]))[2:]


def beam_pullin_voltage_v(params: DeviceParams, axis: str = "sense") -> float:
    """Static pull-in of the exact Euler-Bernoulli beam + rigid tip body at Omega = 0, V.

    Independent of the single-mode ROM: the CoM stiffness is the closed-form
    k = E I / (L^3 f) with f = rom.modes.static_flexibility (a linear beam), and the
    parallel-plate fold gives V_PI = sqrt(8 k g^3 / (27 eps0 A)). (Spin softening is
    neglected: Omega^2/omega_1^2 ~ 1e-8 at the default 100 rad/s.)
    """
    from .modes import drive_plane, sense_plane, static_flexibility

    if axis not in ("sense", "drive"):
        raise ValueError(f"axis = {axis!r}: must be 'sense' or 'drive'")
    plane, second_moment = ((sense_plane(params), params.second_moment_z_m4) if axis == "sense"
                            else (drive_plane(params), params.second_moment_y_m4))
    k = params.youngs_modulus_pa * second_moment / (params.beam_length_m**3 * static_flexibility(plane))
    return float(np.sqrt(8 * k * params.gap_m**3 / (27 * params.permittivity_f_m * params.electrode_area_m2)))
