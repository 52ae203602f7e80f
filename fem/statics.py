"""Statics of the exudyn gyroscope model under V_DC at Omega = 0 (SI in, SI out).

:func:`static_equilibrium`, :func:`static_pullin`: voltage stepping from the last stable
state; pull-in by bisection on V_DC, an equilibrium counting as found only if Newton
converges and the projected tangent stiffness is positive definite (stable). Statics run at
Omega = 0: the spin enters the statics only through centrifugal softening,
M Omega^2 / k ~ 2e-7 for the default device (docs/fem-model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import exudyn as exu

from gyroval.rom.errors import UsageError
from gyroval.rom.device import Device, OperatingPoint

from .interrupt import Interruptible
from .model import FemModel, FemOptions, build_model
from .settings import Quiet, static_settings


def solve_static(model: FemModel) -> bool:
    """Static solve from the initial state; on success the result becomes the initial state."""
    try:
        with Quiet(), Interruptible():
            ok = model.mbs.SolveStatic(static_settings(model.n_elements), updateInitialValues=True)
    except exu.ExudynError:
        return False
    return bool(ok)


def linearized_system(model: FemModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, K, N): mass and stiffness in the constraint null space, N maps them back (rows)."""
    with Interruptible():
        mm, kk, _, _, nn = model.mbs.ComputeLinearizedSystem(
            static_settings(model.n_elements), projectIntoConstraintNullspace=True,
            returnConstraintJacobian=True, returnConstraintNullspace=True)
    return mm, 0.5 * (kk + kk.T), nn


def _is_stable(model: FemModel) -> bool:
    _, kk, _ = linearized_system(model)
    return bool(np.linalg.eigvalsh(kk)[0] > 0.0)


def initial_to_current(model: FemModel) -> None:
    sd = model.mbs.systemData
    sd.SetSystemState(sd.GetSystemState(exu.ConfigurationType.Initial), exu.ConfigurationType.Current)


# --- statics ---------------------------------------------------------------------------
@dataclass(frozen=True)
class StaticResult:
    """Static state under V_DC (Omega = 0). Deflections: CoM toward each electrode, m."""

    has_equilibrium: bool
    v_dc_v: float
    sense_deflection_m: float
    drive_deflection_m: float
    p: float
    q: float
    n_elements: int
    reason: str = ""


def static_model(device: Device, n_elements: int, *, damping: bool = False) -> FemModel:
    """The static model: Omega = 0, both biases and v_ac 0 (march_voltage raises them); no
    damping unless asked (a linearisation that needs the damping matrix)."""
    return build_model(device, OperatingPoint(0.0, v_ac_v=0.0, omega_rad_s=0.0),
                       FemOptions(n_elements=n_elements, damping=damping))


def march_voltage(model: FemModel, v_from: float, v_to: float, max_halvings: int = 12, *,
                  scales: tuple[float, float] = (1.0, 1.0)) -> tuple[bool, float]:
    """Step V_DC from v_from (a stable initial state) to v_to; returns (reached, last stable V).
    The sense and drive electrodes get V times ``scales`` (equal biases: (1, 1))."""
    v_ok, dv = v_from, v_to - v_from

    def set_v(v: float) -> None:
        model.set_voltages(v * scales[0], v * scales[1])
    halvings = 0
    while v_ok < v_to:
        v_try = min(v_to, v_ok + dv)
        saved = model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
        set_v(v_try)
        if solve_static(model) and _inside_gap(model) and _is_stable(model):
            v_ok = v_try
            dv *= 1.5
        else:
            model.mbs.systemData.SetSystemState(saved, exu.ConfigurationType.Initial)
            set_v(v_ok)
            dv *= 0.5
            halvings += 1
            if halvings > max_halvings:
                return False, v_ok
    return True, v_ok


def _inside_gap(model: FemModel) -> bool:
    """The solution is physical: the CoM has not passed an electrode (d < g on both axes).
    A large load step can otherwise converge to a spurious equilibrium beyond the plate."""
    initial_to_current(model)
    com = model.com_displacement_m()
    return bool(max(com[1], com[2]) < model.device.gap_m)


def static_result(model: FemModel, v: float, ok: bool, reason: str = "") -> StaticResult:
    if not ok:
        return StaticResult(False, v, math.nan, math.nan, math.nan, math.nan, model.n_elements, reason)
    initial_to_current(model)
    com = model.com_displacement_m()
    p, q = model.pq()
    return StaticResult(True, v, float(com[1]), float(com[2]), p, q, model.n_elements)


def static_equilibrium(device: Device, op: OperatingPoint, n_elements: int = 8) -> StaticResult:
    """Stable static equilibrium under op's biases (v_dc_sense_v on the sense electrode,
    v_dc_drive_v on the drive one; Omega and v_ac do not enter). Unequal biases are marched
    together (both scaled by one load factor)."""
    return equilibrium_model(device, op, n_elements)[1]


def equilibrium_model(device: Device, op: OperatingPoint, n_elements: int = 8, *,
                      damping: bool = False) -> tuple[FemModel, StaticResult]:
    """(the static model marched to op's biases, its :func:`static_equilibrium`): with an
    equilibrium the model's initial state is it (the linearisation point of fem.eigen and
    fem.harmonic; ``damping``: the model's damping, for a damped linearisation).

    One model is built (at 0 V) and its biases raised in place: the march is what finds the
    stable branch. A single Newton solve at the full bias from the straight beam takes a
    load step that can converge to a spurious equilibrium past the electrode or to the
    unstable branch near pull-in (:func:`_inside_gap`, :func:`_is_stable`), so the bias is
    stepped from 0 V with step halving."""
    v, v_d = op.v_dc_sense_v, op.v_dc_drive_v
    model = static_model(device, n_elements, damping=damping)
    if v_d == v:
        reached, v_last = march_voltage(model, 0.0, abs(v))
    else:
        top = max(abs(v), abs(v_d))
        reached, v_last = march_voltage(model, 0.0, top, scales=(abs(v) / top, abs(v_d) / top))
        v_last *= abs(v) / top  # the sense bias reached
    if not reached:
        return model, static_result(model, v, False, f"no static equilibrium at V_DC = {v:g} V: the stable "
                                                     f"branch ends between {v_last:.6g} V and {v:g} V (static pull-in)")
    return model, static_result(model, v, True)


@dataclass(frozen=True)
class PullinResult:
    """Static pull-in (Omega = 0): V_DC on both electrodes at which the stable branch ends."""

    pullin_voltage_v: float          # midpoint of the final bracket; NaN without pull-in
    bracket_v: tuple[float, float]   # (last stable, first without stable equilibrium); (last, inf)
    sense_deflection_m: float        # CoM deflection at the last stable state
    drive_deflection_m: float
    n_elements: int
    static_solves: int
    has_pullin: bool = True          # False: stable up to search_bound_v (an outcome, not an error)
    search_bound_v: float = math.inf

    @property
    def message(self) -> str:
        return "" if self.has_pullin else f"no pull-in below {self.search_bound_v:g} V"


#: relative width of the pull-in bisection's final bracket (static_pullin's default rtol)
PULLIN_RTOL = 1e-5


def static_pullin(device: Device, n_elements: int = 8, rtol: float = PULLIN_RTOL,
                  v_start_v: float = 5.0, max_v: float = 1e6) -> PullinResult:
    """Bisection on V_DC (one bias on both electrodes) for the end of the stable static
    branch (relative width ``rtol``).
    A branch still stable at ``max_v`` (the bracketing's bound) is the outcome
    ``has_pullin = False`` ("no pull-in below max_v V"), with the state there."""
    if not (math.isfinite(max_v) and 0 < v_start_v <= max_v):
        raise UsageError(f"v_start_v = {v_start_v!r}, max_v = {max_v!r}: need 0 < v_start_v <= max_v < inf")
    model = static_model(device, n_elements)
    solves = 0
    v_lo, v_hi = 0.0, None
    v = v_start_v
    while v_hi is None:  # bracket by doubling, the last try at max_v
        reached, v_last = march_voltage(model, v_lo, v)
        solves += 1
        if reached and v >= max_v:
            res = static_result(model, v, True)
            return PullinResult(math.nan, (v, math.inf), res.sense_deflection_m, res.drive_deflection_m,
                                n_elements, solves, has_pullin=False, search_bound_v=max_v)
        if reached:
            v_lo, v = v, min(2.0 * v, max_v)
        else:
            v_lo, v_hi = v_last, v
    state_lo = model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
    while (v_hi - v_lo) > rtol * v_hi:
        v_mid = 0.5 * (v_lo + v_hi)
        model.mbs.systemData.SetSystemState(state_lo, exu.ConfigurationType.Initial)
        model.set_voltages(v_lo, v_lo)
        reached, v_last = march_voltage(model, v_lo, v_mid, max_halvings=4)
        solves += 1
        if reached:
            v_lo, state_lo = v_mid, model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
        else:
            v_hi = v_mid
            if v_last > v_lo:
                v_lo, state_lo = v_last, model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
    model.mbs.systemData.SetSystemState(state_lo, exu.ConfigurationType.Initial)
    res = static_result(model, v_lo, True)
    return PullinResult(0.5 * (v_lo + v_hi), (v_lo, v_hi), res.sense_deflection_m, res.drive_deflection_m,
                        n_elements, solves)
