"""Periodic orbits of the FEM at one drive frequency, with Floquet multipliers.

* :func:`periodic_orbit` - the orbit of the FEM (fem.period_map.FemPeriodMap, started from a
  ROM orbit mapped onto the beam or from rest) by the generic Newton-Krylov solver
  (rom.continuation.newton_krylov); the ROM's is rom.orbit.rom_periodic_orbit.
* :func:`rom_state_of` - a ROM orbit state on the beam (fem.states.RomState).
The ROM side (RomOrbitFinder, rom_orbits_at, OrbitSummary, STARTS and the solver settings) lives
in rom.orbit and is re-exported here. Outcomes: "converged", "not-converged", "pull-in",
"failed" (a result, never an exception).
"""

from __future__ import annotations

import math
import time

import numpy as np

from gyroval.rom.continuation.newton_krylov import RITZ_TOL, newton_krylov_orbit
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.orbit import (EXTREMA_TOL, ORBIT_MAX_PERIODS, ORBIT_TOL, STARTS, OrbitSummary, RomOrbitFinder,
                               finder_for, rom_orbits_at, solver_outcome, start_state)
from gyroval.rom.device import Device, OperatingPoint

from .period_map import FemPeriodMap
from .settings import STEPS_PER_PERIOD
from .states import FemState, RomState

__all__ = ["EXTREMA_TOL", "ORBIT_MAX_PERIODS", "ORBIT_TOL", "STARTS", "OrbitSummary", "RomOrbitFinder",
           "periodic_orbit", "rom_orbits_at", "rom_state_of"]


def rom_state_of(rom: GyroscopeROM, x: np.ndarray) -> RomState:
    """ROM state x (4N,) (nondimensional time kappa) -> RomState (rates in 1/s) with all N sense
    and drive modal coordinates, so the beam takes the N-mode deflection (fem.states)."""
    return RomState.from_rom(x, rom.kappa_s)


#: solve_fem_orbit restarts Newton-Krylov once, with full Newton in the map's steps, from its last
#: iterate when it stopped this close (relative residual) to the tolerance: a stall at the map's
#: noise (fem.period_map: 1-5e-8 with modified Newton at 0.1 V, 2-7e-9 with full Newton),
#: not a missing orbit
RESTART_BELOW = 1e-6


#: Newton's finite-difference products on the FEM map, relative to the state norm: the multiplier
#: step, so the Krylov multipliers carry the map's noise / 1e-4 (as a central Arnoldi run at that
#: step does) while the forward difference's truncation stays ~1e-7 (docs/fem-model.md, "Multipliers")
NEWTON_FD_STEP = 1e-4
#: ... and on a small orbit (q peak-to-peak below SMALL_ORBIT_Q_PP, / g, in the start's period):
#: there the map's noise / 1e-4 puts ~5e-5 into the Krylov multipliers, while at 1e-3 the noise
#: enters 10x less and the map is still linear enough (docs/fem-model.md, "Multipliers")
SMALL_ORBIT_FD_STEP = 1e-3
SMALL_ORBIT_Q_PP = 0.3


def newton_fd_step(value) -> float:
    """The products' step of an FEM orbit solve from its start's period (a PeriodMapValue, extrema
    (p_max, p_min, q_max, q_min, ...) / g): SMALL_ORBIT_FD_STEP below SMALL_ORBIT_Q_PP, else
    NEWTON_FD_STEP."""
    e = value.extrema
    q_pp = float(e[2] - e[3]) if e is not None and len(e) >= 4 else math.inf
    return SMALL_ORBIT_FD_STEP if q_pp < SMALL_ORBIT_Q_PP else NEWTON_FD_STEP


#: a Newton step after the first that lowers the residual by less than this fraction ends the
#: solve (stalled): at the map's noise (0.1 V, 35 366 Hz: 1.9e-8 -> 1.7e-8, then the full-Newton
#: finish) or where there is no orbit (1 V, 34 683.113 Hz, past the FEM fold: 1.6e-5 -> 1.6e-5);
#: Newton's residual falls at least 4x per step even at a fold (error ratio 1/2)
NEWTON_MIN_DECREASE = 0.2

#: the newton_krylov_orbit settings of every FEM orbit solve
SOLVER_SETTINGS = dict(n_multipliers=6, extrema_tol=EXTREMA_TOL, block_size=None, fd_step=NEWTON_FD_STEP,
                       predict_extrema=True, refine_tol=RITZ_TOL, fd_step_rule=newton_fd_step,
                       min_decrease=NEWTON_MIN_DECREASE)


def solve_fem_orbit(fmap: FemPeriodMap, z0: np.ndarray, tol: float = ORBIT_TOL,
                    max_periods: int = ORBIT_MAX_PERIODS, multipliers: bool = True):
    """Newton-Krylov on the FEM period map from z0, with 6 dominant multipliers (block GMRES
    with the map's parallel periods, fmap.batch_width per round, when it has a runner); a solve
    stalled at the modified-Newton map's noise is finished once on the full-Newton map within the
    same total budget. Returns (newton_krylov result, periods integrated in all, whether the
    solve was finished on the full-Newton map, periods spent on the multipliers in all, rounds
    of parallel periods in all: the wall-time unit, = periods on one worker). ``multipliers``
    False: none (no period spent on them)."""
    res = newton_krylov_orbit(fmap, z0, tol=tol, max_periods=max_periods, multipliers=multipliers, **SOLVER_SETTINGS)
    periods, full_newton, mult, rounds = res.periods_integrated, False, res.multiplier_periods, res.period_rounds
    if res.outcome == "not-converged" and res.residual <= RESTART_BELOW and fmap.evaluations < 2 * max_periods:
        # newton_krylov stops when a Newton step fails to decrease the residual: at 0.1 V off
        # resonance it stalled at 1.2e-8 / 1.3e-8, at the modified-Newton map's noise
        fmap.full_newton = True
        res = newton_krylov_orbit(fmap, res.state, tol=tol, max_periods=max_periods, multipliers=multipliers,
                                  **SOLVER_SETTINGS)
        periods, full_newton, mult = periods + res.periods_integrated, True, mult + res.multiplier_periods
        rounds += res.period_rounds
    return res, periods, full_newton, mult, rounds


def periodic_orbit(device: Device, op: OperatingPoint, freq_hz: float, n_elements: int = 8, start: str = "rom-upper",
                   steps_per_period: int = STEPS_PER_PERIOD,
                   tol: float = ORBIT_TOL, max_periods: int = ORBIT_MAX_PERIODS, n_modes: int = 1,
                   rom_orbits: RomOrbitFinder | None = None, initial: RomState | FemState | None = None,
                   end_state: bool = True, runner=None, multipliers: bool = True) -> OrbitSummary:
    """The FEM's (``n_elements``, ``steps_per_period``) periodic orbit at ``freq_hz`` (Hz) and
    op's v_ac (V), two biases and spin, started from ``start`` (see STARTS: the
    ``n_modes``-mode ROM's orbit with all its modes mapped onto the beam).
    ``rom_orbits``: a RomOrbitFinder of the same device and mode count, to reuse its ROM curves
    over calls (default: a new one). The FEM's converged state is returned as ``fem_state`` (the
    period end state P(z) of the fixed point z, from the solver's last map evaluation: no extra
    period; None unless converged or with ``end_state`` False). ``initial``: the FEM's start state instead of
    ``start`` (a ROM state mapped onto the beam, or a FemState; ``start`` is then "initial").
    ``runner``: a fem.parallel.PeriodPool: the Newton steps' independent periods run on it
    (block GMRES, its workers per round; the same orbit to the solver's tolerance).
    ``multipliers`` False: no Floquet multipliers (the orbit alone, fewer periods).
    Bad input raises UsageError (a ValueError) naming the option; outcomes are returned."""
    v_ac = float(op.v_ac_v)
    if initial is None:
        rom_orbits = finder_for(device, op, n_modes, rom_orbits)
        initial = rom_state_of(rom_orbits.rom, start_state(rom_orbits, freq_hz, v_ac, start))
    else:
        start = "initial"
    t0 = time.perf_counter()
    fmap = FemPeriodMap(device, op, freq_hz, n_elements=n_elements, steps_per_period=steps_per_period,
                        runner=runner)
    z0 = fmap.vector_from_state(initial)
    res, periods, full_newton, mult, rounds = solve_fem_orbit(fmap, z0, tol, max_periods, multipliers)
    e = res.extrema if res.extrema is not None else np.full(8, math.nan)
    extrema = tuple(float(v) for v in e[:4])
    fem_state, n_el = None, n_elements
    if res.outcome == "converged" and end_state:
        fem_state = res.map_value.fem_state
    outcome = solver_outcome(res.outcome)
    wall = time.perf_counter() - t0
    return OrbitSummary("fem", float(freq_hz), v_ac, outcome, *[float(v) for v in extrema], res.multipliers,
                        float(res.residual), periods, res.newton_steps, wall, start, n_el,
                        res.message, fem_state, int(periods - mult), full_newton, None, int(mult),
                        int(fmap.evaluations - periods), bool(res.multipliers_converged), int(rounds))
