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

from gyroval.rom.params import DeviceParams

from .model import FemModel, FemOptions, build_model
from .settings import Quiet, static_settings


def solve_static(model: FemModel) -> bool:
    """Static solve from the initial state; on success the result becomes the initial state."""
    try:
        with Quiet():
            ok = model.mbs.SolveStatic(static_settings(model.n_elements), updateInitialValues=True)
    except exu.ExudynError:
        return False
    return bool(ok)


def linearized_system(model: FemModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, K, N): mass and stiffness in the constraint null space, N maps them back (rows)."""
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


def static_model(params: DeviceParams, n_elements: int) -> FemModel:
    return build_model(params, FemOptions(n_elements=n_elements, omega_rad_s=0.0, v_dc_v=0.0, v_ac_v=0.0,
                                          damping=False))


def march_voltage(model: FemModel, v_from: float, v_to: float, max_halvings: int = 12) -> tuple[bool, float]:
    """Step V_DC from v_from (a stable initial state) to v_to; returns (reached, last stable V)."""
    v_ok, dv = v_from, v_to - v_from
    halvings = 0
    while v_ok < v_to:
        v_try = min(v_to, v_ok + dv)
        saved = model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
        model.set_voltages(v_try)
        if solve_static(model) and _inside_gap(model) and _is_stable(model):
            v_ok = v_try
            dv *= 1.5
        else:
            model.mbs.systemData.SetSystemState(saved, exu.ConfigurationType.Initial)
            model.set_voltages(v_ok)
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
    return bool(max(com[1], com[2]) < model.params.gap_m)


def static_result(model: FemModel, v: float, ok: bool, reason: str = "") -> StaticResult:
    if not ok:
        return StaticResult(False, v, math.nan, math.nan, math.nan, math.nan, model.n_elements, reason)
    initial_to_current(model)
    com = model.com_displacement_m()
    p, q = model.pq()
    return StaticResult(True, v, float(com[1]), float(com[2]), p, q, model.n_elements)


def static_equilibrium(params: DeviceParams, n_elements: int = 8, v_dc_v: float | None = None) -> StaticResult:
    """Stable static equilibrium under V_DC on both electrodes (default: params.v_dc_v)."""
    v = params.v_dc_v if v_dc_v is None else float(v_dc_v)
    model = static_model(params, n_elements)
    reached, v_last = march_voltage(model, 0.0, abs(v))
    if not reached:
        return static_result(model, v, False, f"no static equilibrium at V_DC = {v:g} V: the stable branch ends "
                                        f"between {v_last:.6g} V and {v:g} V (static pull-in)")
    return static_result(model, v, True)


@dataclass(frozen=True)
class PullinResult:
    """Static pull-in (Omega = 0): V_DC on both electrodes at which the stable branch ends."""

    pullin_voltage_v: float          # midpoint of the final bracket
    bracket_v: tuple[float, float]   # (last stable, first without stable equilibrium)
    sense_deflection_m: float        # CoM deflection at the last stable state
    drive_deflection_m: float
    n_elements: int
    static_solves: int


def static_pullin(params: DeviceParams, n_elements: int = 8, rtol: float = 1e-5,
                  v_start_v: float = 5.0) -> PullinResult:
    """Bisection on V_DC for the end of the stable static branch (relative width ``rtol``)."""
    model = static_model(params, n_elements)
    solves = 0
    v_lo, v_hi = 0.0, None
    v = v_start_v
    while v_hi is None:  # bracket by doubling
        reached, v_last = march_voltage(model, v_lo, v)
        solves += 1
        if reached:
            v_lo, v = v, 2.0 * v
        else:
            v_lo, v_hi = v_last, v
        if v > 1e6:
            raise RuntimeError("static pull-in: no loss of equilibrium below 1e6 V")
    state_lo = model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
    while (v_hi - v_lo) > rtol * v_hi:
        v_mid = 0.5 * (v_lo + v_hi)
        model.mbs.systemData.SetSystemState(state_lo, exu.ConfigurationType.Initial)
        model.set_voltages(v_lo)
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
