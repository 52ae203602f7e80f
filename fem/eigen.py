"""Natural frequencies of the exudyn gyroscope model linearised about the static equilibrium
under V_DC at Omega = 0: static solve, then the linearised M, K projected into the null space
of the constraint Jacobian (exudyn ComputeLinearizedSystem) and the symmetric generalized
eigenproblem K x = w^2 M x (scipy eigh)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl

from gyroval.rom.errors import UsageError
from gyroval.rom.device import Device, OperatingPoint

from . import units as U
from .statics import StaticResult, equilibrium_model, linearized_system


@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies about the static equilibrium under V_DC (Omega = 0)."""

    frequencies_hz: np.ndarray     # ascending, shape (n_modes,)
    axis: tuple[str, ...]          # 'sense' (y) or 'drive' (z) or 'axial': dominant tip motion
    sense_hz: float                # first mode dominated by y
    drive_hz: float                # first mode dominated by z
    static: StaticResult
    n_elements: int


def modes(device: Device, op: OperatingPoint, n_elements: int = 8, n_modes: int = 6) -> ModalResult:
    """Eigenfrequencies linearised about the static equilibrium at Omega = 0 under op's
    biases (v_dc_sense_v on the sense electrode, v_dc_drive_v on the drive one; op's spin
    and v_ac do not enter). UsageError without a static equilibrium there."""
    model, st = equilibrium_model(device, op, n_elements)   # one static model, marched to the biases
    if not st.has_equilibrium:
        raise UsageError(st.reason)
    mm, kk, nn = linearized_system(model)
    w2, vec = sl.eigh(kk, mm)
    full = nn.T @ vec                       # mode shapes in ODE2 coordinates
    i0 = model.mbs.GetNodeODE2Index(model.beam_nodes[-1])
    axes = []
    for k in range(len(w2)):
        tip = np.abs(full[i0:i0 + 3, k])
        axes.append(("axial", "sense", "drive")[int(np.argmax(tip))])
    f = np.sqrt(np.maximum(w2, 0.0)) / (2 * math.pi) * U.RATE_1_S
    sense = next(f[k] for k in range(len(f)) if axes[k] == "sense")
    drive = next(f[k] for k in range(len(f)) if axes[k] == "drive")
    return ModalResult(f[:n_modes], tuple(axes[:n_modes]), float(sense), float(drive), st, n_elements)
