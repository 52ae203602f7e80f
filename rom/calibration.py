"""The single-mode ROM calibrated on a reference model (docs/solid-model.md, "The ROM calibrated
on the solid", eqs. C1-C4): per bending plane the modal stiffness and mass from the reference's
first frequencies at rest and under a bias (Omega = 0), so that the ROM reproduces both; every
other coefficient (electrostatic nu, CoM factor, centrifugal, gyroscopic) is the seed's. The
default ROM is untouched: this is an option built on top of it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import UsageError
from .model import GyroscopeROM
from .params import DeviceParams


@dataclass(frozen=True)
class Calibration:
    """What the ROM is fitted to (SI): the reference's first sense / drive frequencies (Hz) at
    Omega = 0, V_DC = 0 and at Omega = 0 under the common bias ``v_dc_v`` (V); ``source`` names
    the reference (e.g. the solid's settings)."""

    sense_hz: float
    drive_hz: float
    sense_biased_hz: float
    drive_biased_hz: float
    v_dc_v: float
    source: str = ""

    def __post_init__(self) -> None:
        for name in ("sense_hz", "drive_hz", "sense_biased_hz", "drive_biased_hz", "v_dc_v"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise UsageError(f"calibration {name} = {v!r}: must be a finite number > 0")

    def to_dict(self) -> dict:
        return asdict(self)


def calibrated_rom(params: DeviceParams, cal: Calibration) -> GyroscopeROM:
    """The single-mode ROM of ``params`` with k, m, c of each plane from ``cal`` (C1-C4):

        r  = 1 - (f_V / f_0)^2,  u = r / (2 + r)                          (C1: F1 / S1 at Omega = 0)
        k' = nu phi_Y^2 V^2 / (u (1 - u)^2)                               (C2: S1)
        m' = k' / (2 pi f_0 kappa)^2                                      (C3: F1 at V = 0)
        c' = sqrt(k' m') / Q                                              (C4)

    (phi_Y -> psi_Z, k_p -> k_q for the drive plane); f_0 the reference's frequency at rest,
    f_V under the bias V. A biased frequency not below the one at rest, or one softened to
    the fold (u >= 1/3), has no ROM to match: a UsageError."""
    rom = GyroscopeROM(params, n_modes=1)
    c, q_f, v = rom.coeffs, params.quality_factor, cal.v_dc_v
    changes = {}
    for plane, com, f0, fv in (("p", c.phi_com, cal.sense_hz, cal.sense_biased_hz),
                               ("q", c.psi_com, cal.drive_hz, cal.drive_biased_hz)):
        r = 1.0 - (fv / f0) ** 2
        u = r / (2.0 + r)                                                         # (C1)
        if not 0.0 < u < 1.0 / 3.0:
            raise UsageError(f"calibration biased frequency {fv!r} Hz against {f0!r} Hz at rest: must be below it "
                             f"and above the fold's (electrostatic softening r = {r:.3g} must lie in (0, 1))")
        k = c.nu * com**2 * v**2 / (u * (1.0 - u) ** 2)                           # (C2)
        m = k / (2.0 * math.pi * f0 * c.kappa_s) ** 2                             # (C3)
        changes |= {f"k_{plane}": k, f"m_{plane}": m, f"c_{plane}": float(np.sqrt(k * m) / q_f)}   # (C4)
    return rom.with_coefficients(**changes)
