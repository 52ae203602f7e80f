"""Forced transients and periodic orbits of the reduced solid on its one-period map
(fem.solid.period_map; docs/solid-model.md, "Transient and periodic orbits").

* :func:`solid_map` - the SolidBody at an operating point driven at freq_hz (period-corrected as
  the beam: freq_hz x integrator_frequency_ratio(steps_per_period)) and its SolidPeriodMap.
* :func:`simulate` - the map iterated from a start until the extrema are steady (rom.steady's
  rule, as fem.transient.simulate), pull-in, a failure or ``max_periods``.
* :func:`orbit` - the fixed point by Newton-Krylov preconditioned with the map's linear
  monodromy (fem.solid.orbit_solver; the generic engine rom.continuation.newton_krylov
  without one) with its Floquet multipliers.
* :class:`SolidState` - the modal state at a period start (SI), a hand-off between runs;
  :func:`from_rom_state` maps a ROM state onto the first sense and drive modes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from gyroval.fem import units as U
from gyroval.fem.settings import integrator_frequency_ratio
from gyroval.fem.states import RomState
from gyroval.rom.continuation.newton_krylov import newton_krylov_orbit
from gyroval.rom.orbit import EXTREMA_TOL
from gyroval.rom.steady import orbit_scale, remaining_estimate

from .body import SolidBody
from .period_map import SolidPeriodMap
from .reduced import ReducedBasis


@dataclass(frozen=True)
class SolidState:
    """Modal coordinates ``q`` (m) and rates ``v`` (m/s) of the reduced solid at a period start
    (base frame, drive phase 0)."""

    q: tuple
    v: tuple

    def model(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.q) / U.LENGTH_M, np.asarray(self.v) / U.VELOCITY_M_S


def first_mode_columns(basis: ReducedBasis) -> tuple[int, int]:
    """Columns of the first sense-like (CoM along y) and drive-like (along z) eigenmode."""
    com = basis.points["com"]
    cols = range(basis.n_modes)
    sense = next((j for j in cols if abs(com[1, j]) >= abs(com[2, j])), None)
    drive = next((j for j in cols if abs(com[2, j]) > abs(com[1, j])), None)
    if sense is None or drive is None:
        raise ValueError(f"the reduced basis ({basis.n_modes} clamped modes) has no "
                         f"{'sense' if sense is None else 'drive'}-like mode to map a ROM state onto")
    return sense, drive


def from_rom_state(basis: ReducedBasis, gap_m: float, state: RomState, static: tuple | None = None) -> SolidState:
    """The ROM's beam-end (p, q) and rates on the solid's first sense and drive modes: the
    combination whose beam-end (y, z) displacement is (p g, q g) (and the rates likewise).
    ``static`` = (zeta_static (n,) m, p_static, q_static): the solid's static state and the
    ROM's; only the ROM's motion about its static state is mapped, onto the solid's."""
    s, d = first_mode_columns(basis)
    a = basis.points["beam_end"][1:, [s, d]]
    z0, p0, q0 = static if static is not None else (np.zeros(basis.size), 0.0, 0.0)
    cq = np.linalg.solve(a, gap_m * np.array([state.p - p0, state.q - q0]))
    cv = np.linalg.solve(a, gap_m * np.array([state.dp_dt, state.dq_dt]))
    q, v = np.array(z0, dtype=float), np.zeros(basis.size)
    q[[s, d]] += cq
    v[[s, d]] = cv
    return SolidState(tuple(q), tuple(v))


def solid_map(basis: ReducedBasis, device, op, freq_hz: float, steps_per_period: int,
              period_correction: bool = True, electrodes: dict | None = None) -> SolidPeriodMap:
    from .geometry import PATCHES

    excitation = freq_hz * (integrator_frequency_ratio(steps_per_period) if period_correction else 1.0)
    body = SolidBody(basis, electrodes or PATCHES, device.gap_m, device.permittivity_f_m, device.quality_factor,
                     op.omega_rad_s, op.v_dc_sense_v, op.v_dc_drive_v, op.v_ac_v, excitation)
    return SolidPeriodMap(body, excitation, steps_per_period)


def start_vector(fmap: SolidPeriodMap, state: SolidState | None) -> np.ndarray:
    """z of a start at ``state`` (None: rest, the undeformed solid)."""
    if state is None:
        return fmap.vector_from_state(np.zeros(fmap.n), np.zeros(fmap.n))
    return fmap.vector_from_state(*state.model())


def state_of(fmap: SolidPeriodMap, value) -> SolidState:
    q, v = value.modal
    return SolidState(tuple(q * U.LENGTH_M), tuple(v * U.VELOCITY_M_S))


@dataclass(frozen=True)
class SolidTransient:
    outcome: str                 # 'steady', 'pull-in', 'max-periods', 'solver-failure'
    periods: int
    extrema: np.ndarray          # last period's 8 extrema (/ g)
    history: np.ndarray          # (periods, 8)
    final_state: SolidState | None
    wall_s: float
    excitation_hz: float
    message: str = ""


def decay_per_period(basis: ReducedBasis, quality_factor: float, freq_hz: float) -> float:
    """exp(-pi f_1 / (Q f_e)): the first modes' free decay per drive period (modal damping)."""
    return math.exp(-math.pi * float(basis.clamped_hz[0]) / (quality_factor * freq_hz))


def simulate(fmap: SolidPeriodMap, z0: np.ndarray, max_periods: int, min_periods: int = 20,
             steady_rtol: float = 1e-5, steady_periods: int = 5, steady_estimate: str = "change",
             r_min: float = 0.0) -> SolidTransient:
    """Iterate the map from z0 until steady (fem.transient.simulate's two rules), pull-in, a
    failure or ``max_periods``."""
    t0 = time.perf_counter()
    hist, z, value, outcome = [], z0, None, "max-periods"
    for k in range(int(max_periods)):
        value = fmap(z)
        hist.append(value.extrema)
        if value.outcome != "ok":
            outcome = value.outcome
            break
        z = value.state
        if len(hist) >= max(min_periods, steady_periods + 1):
            a = np.array(hist[-(steady_periods + 3):])
            if steady_estimate == "change":
                d = np.max(np.abs(np.diff(a[-(steady_periods + 1):], axis=0)))
                steady = d <= steady_rtol * orbit_scale(a[-1])[0]
            else:
                est = remaining_estimate(a, r_min)[3:]
                steady = len(est) >= steady_periods and bool(np.all(est <= steady_rtol))
            if steady:
                outcome = "steady"
                break
    h = np.array(hist)
    final = state_of(fmap, value) if value is not None and value.outcome == "ok" else None
    msg = value.message if value is not None and value.outcome != "ok" else ""
    return SolidTransient(outcome, len(hist), h[-1] if len(h) else np.full(8, math.nan), h, final,
                          time.perf_counter() - t0, fmap.excitation_hz, msg)


def orbit(fmap: SolidPeriodMap, z0: np.ndarray, tol: float, max_periods: int, m_lin: np.ndarray | None = None,
          multipliers: bool = True):
    """Newton-Krylov on the map from z0 with 6 dominant multipliers (none without ``multipliers``,
    preconditioned solver only): preconditioned by the linear monodromy ``m_lin``
    (fem.solid.orbit_solver), or plain (rom.continuation) without it."""
    if m_lin is not None:
        from .orbit_solver import preconditioned_orbit

        return preconditioned_orbit(fmap, z0, m_lin, tol=tol, max_periods=max_periods, extrema_tol=EXTREMA_TOL,
                                    n_multipliers=6 if multipliers else 0)
    return newton_krylov_orbit(fmap, z0, tol=tol, max_periods=max_periods, n_multipliers=6, extrema_tol=EXTREMA_TOL,
                               krylov_dim=fmap.dim)
