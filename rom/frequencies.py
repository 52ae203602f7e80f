"""Linear natural frequencies of the ROM about its static equilibrium (SI, Hz).

Gyroscopic splitting with Omega, electrostatic softening with V_DC
(docs/rom-derivation.md, section 7).
"""

from __future__ import annotations

import numpy as np

from .model import GyroscopeROM
from .params import DeviceParams
from .statics import static_equilibrium


def linear_frequencies(params: DeviceParams, rom: GyroscopeROM | None = None) -> dict[str, float]:
    """Coupled (gyroscopic) and uncoupled first frequencies at the device's Omega and V_DC.

    Keys: ``sense_hz``, ``drive_hz`` (coupled modes nearer to each axis's uncoupled
    frequency), ``sense_uncoupled_hz``, ``drive_uncoupled_hz`` (Omega's gyroscopic
    coupling removed, spin softening and electrostatics kept), ``sense_mechanical_hz``,
    ``drive_mechanical_hz`` (Omega = 0, V_DC = 0: the exact beam + tip-body values).
    Raises ValueError when there is no stable static equilibrium.
    """
    rom = GyroscopeROM(params) if rom is None else rom
    st = static_equilibrium(rom)
    if not st.has_equilibrium:
        raise ValueError("; ".join(r for r in (st.sense.reason, st.drive.reason) if r))
    c = rom.coeffs
    kp, kq = rom.linear_stiffness(st.sense.coordinate, st.drive.coordinate, params.v_dc_v)
    ws, wd = rom.coupled_frequencies_om(kp, kq)
    hz = rom.hz_from_om
    return {
        "sense_hz": float(hz(ws)),
        "drive_hz": float(hz(wd)),
        "sense_uncoupled_hz": float(hz(np.sqrt(kp / c.m_p))),
        "drive_uncoupled_hz": float(hz(np.sqrt(kq / c.m_q))),
        "sense_mechanical_hz": float(hz(np.sqrt(c.k_p / c.m_p))),
        "drive_mechanical_hz": float(hz(np.sqrt(c.k_q / c.m_q))),
        "omega_rad_s": params.omega_rad_s,
        "v_dc_v": params.v_dc_v,
    }
