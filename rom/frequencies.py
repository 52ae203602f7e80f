"""Linear natural frequencies of the ROM about its static equilibrium (SI, Hz).

Gyroscopic splitting with Omega, electrostatic softening with V_DC
(docs/rom-derivation.md, section 7): the undamped linearisation of (R5) about the static
state z0, M z'' - Om Gy z' + K_t z = 0 (F2), whose 2N frequencies are the eigenvalues
+-i w of the first-order system; for N = 1 the quartic (F1).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import eigh

from .errors import UsageError
from .modal_matrices import plane_indices
from .model import GyroscopeROM
from .params import DeviceParams
from .statics import static_state


def gyroscopic_frequencies_om(rom: GyroscopeROM, k_t: np.ndarray) -> np.ndarray:
    """The 2N undamped frequencies (ascending, nondimensional) of M z'' - Om Gy z' + K_t z = 0."""
    s = rom.system
    n = rom.n_dof
    minv = np.linalg.inv(s.mass)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k_t, rom.coeffs.omega * minv @ s.gyro]])
    ev = np.linalg.eigvals(a)
    w = np.sort(ev.imag[ev.imag > 0])
    if len(w) != n or np.max(np.abs(ev.real)) > 1e-9 * np.max(np.abs(ev)):
        raise UsageError("linearised ROM is not a stable undamped gyroscopic system: "
                         "no stable static equilibrium")
    return w


def plane_frequencies_om(rom: GyroscopeROM, k_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each plane's frequencies without the gyroscopic coupling (sense, drive), ascending."""
    out = []
    for idx in plane_indices(rom.n_modes):
        k, m = k_t[np.ix_(idx, idx)], rom.system.mass[np.ix_(idx, idx)]
        lam = eigh(k, m, eigvals_only=True)
        if lam[0] <= 0:
            raise UsageError(f"tangent stiffness not positive ({lam[0]:.3g}): no stable static equilibrium")
        out.append(np.sqrt(lam))
    return out[0], out[1]


def linear_frequencies(params: DeviceParams, rom: GyroscopeROM | None = None) -> dict[str, float]:
    """Coupled (gyroscopic) and uncoupled first frequencies at the ROM's Omega and params' biases.

    Keys: ``sense_hz``, ``drive_hz`` (coupled modes nearer to each axis's uncoupled
    frequency), ``sense_uncoupled_hz``, ``drive_uncoupled_hz`` (Omega's gyroscopic
    coupling removed, spin softening and electrostatics kept), ``sense_mechanical_hz``,
    ``drive_mechanical_hz`` (Omega = 0, V_DC = 0: the exact beam + tip-body values).
    For N = 1 the closed form (F1); for N > 1 the eigenvalues of (F2), first pair.
    Biases: params.v_dc_v on the sense electrode, params.v_dc_drive_v on the drive one (key
    ``v_dc_drive_v`` added when they differ). ``rom``: a ROM of params' device (default: built).
    Raises ValueError when there is no stable static equilibrium.
    """
    rom = GyroscopeROM(params) if rom is None else rom
    v_s, v_d = params.v_dc_v, params.v_dc_drive_v
    st = static_state(rom, v_s, v_d)
    if not st.has_equilibrium:
        raise UsageError("; ".join(r for r in (st.sense.reason, st.drive.reason) if r))
    c = rom.coeffs
    if rom.n_modes == 1:
        kp, kq = rom.linear_stiffness(st.sense.coordinate, st.drive.coordinate, v_s, v_d)
        ws, wd = rom.coupled_frequencies_om(kp, kq)
        s_unc, d_unc = np.sqrt(kp / c.m_p), np.sqrt(kq / c.m_q)
    else:
        k_t = rom.tangent_stiffness(st.coordinates(), v_s, v_d)
        s_all, d_all = plane_frequencies_om(rom, k_t)
        s_unc, d_unc = s_all[0], d_all[0]
        lo, hi = gyroscopic_frequencies_om(rom, k_t)[:2]
        ws, wd = (lo, hi) if abs(lo - s_unc) + abs(hi - d_unc) <= abs(hi - s_unc) + abs(lo - d_unc) else (hi, lo)
    hz = rom.hz_from_om
    return {
        "sense_hz": float(hz(ws)),
        "drive_hz": float(hz(wd)),
        "sense_uncoupled_hz": float(hz(s_unc)),
        "drive_uncoupled_hz": float(hz(d_unc)),
        "sense_mechanical_hz": float(hz(np.sqrt(c.k_p / c.m_p))),
        "drive_mechanical_hz": float(hz(np.sqrt(c.k_q / c.m_q))),
        "omega_rad_s": params.omega_rad_s,
        "v_dc_v": params.v_dc_v,
    } | ({} if params.equal_biases else {"v_dc_drive_v": v_d})
