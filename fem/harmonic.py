"""Linear harmonic response of the exudyn gyroscope model at Omega = 0: the steady response to the
first harmonic of the drive force about the static equilibrium under V_DC,

    X = (K - w^2 M + i w D)^-1 F,

with M, K, D from exudyn's ComputeLinearizedSystem projected into the constraint null space
(K includes the electrostatic softening of the static state) and F the drive electrode's force
linearised in v_ac: the first harmonic of eps0 A (V_DC + v_ac cos w t)^2 / (2 (g - d_z)^2) at the
CoM, 2 k V_DC v_ac / (g - d_z)^2 along the drive axis, V_DC the drive electrode's bias (the
v_ac^2 terms, a static shift and a second harmonic, are v_ac / (4 V_DC) of it). The reference of the periodic orbit in the linear
limit; at Omega != 0 the base frame turns and a linearisation about a static state
does not apply.
"""

from __future__ import annotations

import math

import numpy as np
import exudyn as exu

from gyroval.rom.device import Device, OperatingPoint

from . import units as U
from .interrupt import Interruptible
from .settings import static_settings
from .statics import equilibrium_model, initial_to_current


def drive_amplitude_linear(device: Device, op: OperatingPoint, freq_hz: float, n_elements: int = 8) -> float:
    """|q| of the linear harmonic response at ``freq_hz`` (Hz) to op's v_ac (V) at op's biases:
    the beam-end drive deflection amplitude / g at Omega = 0 (the orbit's (q_max - q_min) / 2
    in the linear limit). Raises ValueError if op.omega_rad_s != 0 or there is no static
    equilibrium."""
    if op.omega_rad_s != 0.0:
        raise ValueError(f"omega_rad_s = {op.omega_rad_s!r}: the linear harmonic response needs Omega = 0")
    v_ac_v, v_d = op.v_ac_v, op.v_dc_drive_v
    model, st = equilibrium_model(device, op, n_elements, damping=True)
    if not st.has_equilibrium:
        raise ValueError(f"v_dc_v = {op.v_dc_sense_v!r}: {st.reason}")
    initial_to_current(model)
    with Interruptible():
        mm, kk, dd, _, nn = model.mbs.ComputeLinearizedSystem(
            static_settings(n_elements), projectIntoConstraintNullspace=True, returnConstraintJacobian=True,
            returnConstraintNullspace=True)
    sd = model.mbs.systemData
    com = model.com_displacement_m()
    k_el = 0.5 * device.permittivity_f_m * device.electrode_area_m2
    fz1 = 2.0 * k_el * v_d * v_ac_v / (device.gap_m - com[2]) ** 2
    # generalized force of the CoM force: (dCoM_z/dq)^T fz, dCoM/dq by central differences of the
    # CoM position (step 1e-4 um: truncation and round-off both < 1e-9 relative)
    q0 = np.array(sd.GetODE2Coordinates())
    jz = np.zeros(len(q0))
    step = 1e-4
    for i in range(len(q0)):
        for sgn in (1.0, -1.0):
            qq = q0.copy()
            qq[i] += sgn * step
            sd.SetODE2Coordinates(list(qq))
            pos = model.mbs.GetObjectOutputBody(model.tip_body, exu.OutputVariableType.Position,
                                                localPosition=[model.ecc, 0.0, 0.0])
            jz[i] += sgn * pos[2] / (2.0 * step)
    sd.SetODE2Coordinates(list(q0))
    f_red = nn @ (jz * U.to_model(fz1, "force"))
    w = U.to_model(2.0 * math.pi * freq_hz, "rate")
    x = nn.T @ np.linalg.solve(kk - w * w * mm + 1j * w * dd, f_red)
    jb = model.mbs.GetNodeODE2Index(model.beam_nodes[-1])
    return float(abs(x[jb + 2]) * U.to_si(1.0, "length") / device.gap_m)
