"""Periodic orbits at one drive frequency, FEM and ROM, with Floquet multipliers (issue 10).

* :func:`rom_orbits_at` - the ROM's periodic orbits at freq_hz (lower, unstable, upper
  branch), from the ROM frequency-response curve (rom.frc) corrected by shooting at freq_hz.
* :func:`periodic_orbit` - the orbit of the FEM (fem.period_map.FemPeriodMap) or of the ROM
  (its flow over one period) by the generic Newton-Krylov solver
  (rom.continuation.newton_krylov), started from a ROM orbit mapped onto the beam or from rest.
  Outcomes: "converged", "not-converged", "pull-in", "failed" (a result, never an exception).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from gyroval.rom.continuation import Shooting
from gyroval.rom.continuation import periodic_orbit as rom_shooting_orbit
from gyroval.rom.continuation.newton_krylov import flow_period_map, newton_krylov_orbit
from gyroval.rom.errors import UsageError
from gyroval.rom.frc import frequency_response, gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

from .period_map import FemPeriodMap
from .settings import STEPS_PER_PERIOD
from .states import FemState, RomState

#: Start choices: a ROM branch at the frequency, or rest (straight beam, voltages on).
STARTS = ("rom-upper", "rom-lower", "rom-unstable", "rest")
#: Newton-Krylov settings of the orbit (issue 10 target: residual <= 1e-8 in <= 30 periods).
ORBIT_TOL = 1e-8
ORBIT_MAX_PERIODS = 60
#: change of the per-period extrema between the last two Newton iterates, / their spread: the
#: transient's steady_rtol (fem.transient.simulate), the same measure of "the extrema settled"
EXTREMA_TOL = 1e-5


@dataclass(frozen=True)
class OrbitSummary:
    """A periodic orbit at one drive frequency. p, q: beam end (ROM: tip) / g; multipliers:
    complex, largest modulus first; residual ||P(x) - x|| / ||x||; wall_s: solver time."""

    model: str
    freq_hz: float
    v_ac_v: float
    outcome: str
    p_max: float
    p_min: float
    q_max: float
    q_min: float
    multipliers: np.ndarray
    residual: float
    periods_integrated: int
    newton_steps: int
    wall_s: float
    start: str
    n_elements: int = 0
    message: str = ""
    fem_state: FemState | None = field(default=None, repr=False)

    @property
    def stable(self) -> bool | None:
        if len(self.multipliers) == 0 or self.outcome != "converged":
            return None
        return bool(np.max(np.abs(self.multipliers)) < 1.0)


class RomOrbitFinder:
    """The ROM's periodic orbits at given drive frequencies for one device: its ROM
    frequency-response curve (rom.frc, the expensive part: ~1 s per v_ac) is computed once per
    v_ac and kept in this object, so that callers solving many orbits reuse it."""

    def __init__(self, rom: GyroscopeROM, curves: dict | None = None):
        """``curves``: ROM FRCs already computed, keyed by v_ac (V) (rom.frc.frequency_response
        of this ``rom`` at default options)."""
        self.rom = rom
        self._curves: dict[float, object] = {float(k): c for k, c in (curves or {}).items()}

    def curve(self, v_ac_v: float):
        """The ROM FRC at v_ac (V), computed on first use."""
        key = float(v_ac_v)
        if key not in self._curves:
            self._curves[key] = frequency_response(self.rom, key)
        return self._curves[key]

    def at(self, freq_hz: float, v_ac_v: float) -> dict[str, np.ndarray]:
        """ROM orbit states x(0) (4N,) (nondimensional, rom.model) at ``freq_hz``, keyed by
        branch: where the ROM FRC crosses freq_hz three times, 'rom-lower' / 'rom-unstable' /
        'rom-upper' by increasing q amplitude; where once, 'rom-lower' = 'rom-upper'. Each
        crossing is corrected by shooting Newton at exactly freq_hz (tolerance 1e-12)."""
        curve = self.curve(v_ac_v)
        br = curve.branch
        f = curve.array("freq_hz")
        ks = np.nonzero(np.diff(np.sign(f - freq_hz)))[0]
        problem = gyroscope_problem(self.rom)
        par = self.rom.par(freq_hz, v_ac_v)
        found = []
        for k in ks:
            w = (freq_hz - f[k]) / (f[k + 1] - f[k])
            x_guess = (1 - w) * br.x0[k] + w * br.x0[k + 1]
            try:
                x = rom_shooting_orbit(problem, par, x_guess=x_guess)
            except RuntimeError:
                continue
            found.append((curve.points[k].q_max - curve.points[k].q_min, x))
        found.sort(key=lambda t: t[0])
        if not found:
            return {}
        out = {"rom-lower": found[0][1], "rom-upper": found[-1][1]}
        if len(found) >= 3:
            out["rom-unstable"] = found[1][1]
        return out


def rom_orbits_at(rom: GyroscopeROM, freq_hz: float, v_ac_v: float) -> dict[str, np.ndarray]:
    """:meth:`RomOrbitFinder.at` for a single call (computes the ROM FRC)."""
    return RomOrbitFinder(rom).at(freq_hz, v_ac_v)


def rom_state_of(rom: GyroscopeROM, x: np.ndarray) -> RomState:
    """ROM state x (4N,) (nondimensional time kappa) -> RomState (rates in 1/s) with all N sense
    and drive modal coordinates, so the beam takes the N-mode deflection (fem.states)."""
    return RomState.from_rom(x, rom.kappa_s)


def _start_state(finder: RomOrbitFinder, freq_hz: float, v_ac_v: float, start: str) -> np.ndarray:
    if start not in STARTS:
        raise UsageError(f"--start = {start!r}: must be one of {', '.join(STARTS)}")
    if start == "rest":
        return np.zeros(finder.rom.state_size)
    orbits = finder.at(freq_hz, v_ac_v)
    if start not in orbits:
        raise UsageError(f"--start = {start!r}: the ROM has no such orbit at {freq_hz:g} Hz, v_ac = {v_ac_v:g} V "
                         f"(available: {', '.join(sorted(orbits)) or 'none'})")
    return orbits[start]


def periodic_orbit(params: DeviceParams, freq_hz: float, v_ac_v: float | None = None, model: str = "fem",
                   n_elements: int = 8, start: str = "rom-upper", steps_per_period: int = STEPS_PER_PERIOD,
                   tol: float = ORBIT_TOL, max_periods: int = ORBIT_MAX_PERIODS, n_modes: int = 1,
                   rom_orbits: RomOrbitFinder | None = None) -> OrbitSummary:
    """The periodic orbit at ``freq_hz`` (Hz) and v_ac (V; default the device's) of the FEM
    (``n_elements``, ``steps_per_period``) or the ``n_modes``-mode ROM, started from ``start``
    (see STARTS; the FEM from that ROM's orbit with all its modes mapped onto the beam).
    ``rom_orbits``: a RomOrbitFinder of the same device and mode count, to reuse its ROM curves
    over calls (default: a new one). The FEM's converged state is returned as ``fem_state`` (the
    period end state after one more period from the fixed point; None unless converged).
    Bad input raises UsageError (a ValueError) naming the option; outcomes are returned."""
    if model not in ("fem", "rom"):
        raise UsageError(f"--model = {model!r}: must be 'fem' or 'rom'")
    v_ac = params.v_ac_v if v_ac_v is None else float(v_ac_v)
    if rom_orbits is None:
        rom_orbits = RomOrbitFinder(GyroscopeROM(params, n_modes=n_modes))
    elif rom_orbits.rom.params != params or rom_orbits.rom.n_modes != n_modes:
        raise UsageError("rom_orbits: a RomOrbitFinder of another device or mode count (its ROM curves do not apply)")
    rom = rom_orbits.rom
    x_rom = _start_state(rom_orbits, freq_hz, v_ac, start)
    t0 = time.perf_counter()
    if model == "rom":
        par = rom.par(freq_hz, v_ac)
        problem = gyroscope_problem(rom)
        res = newton_krylov_orbit(flow_period_map(problem, par), x_rom, tol=tol, max_periods=max_periods,
                                  n_multipliers=4)
        ext = (np.full(4, math.nan), np.full(4, math.nan))
        if res.outcome == "converged":
            sh = Shooting()
            ext = sh.extrema(problem, sh.unknowns_from_orbit(problem, res.state, par), par)
        extrema = (ext[0][0], ext[1][0], ext[0][1], ext[1][1])
        fem_state, n_el = None, 0
    else:
        fmap = FemPeriodMap(params, freq_hz, v_ac_v=v_ac, n_elements=n_elements, steps_per_period=steps_per_period)
        z0 = fmap.vector_from_state(rom_state_of(rom, x_rom))
        res = newton_krylov_orbit(fmap, z0, tol=tol, max_periods=max_periods, n_multipliers=6,
                                  extrema_tol=EXTREMA_TOL)
        e = res.extrema if res.extrema is not None else np.full(8, math.nan)
        extrema = tuple(float(v) for v in e[:4])
        fem_state, n_el = None, n_elements
        if res.outcome == "converged":
            fem_state = fmap(res.state).fem_state
    outcome = {"solver-failure": "failed"}.get(res.outcome, res.outcome)
    wall = time.perf_counter() - t0
    return OrbitSummary(model, float(freq_hz), v_ac, outcome, *[float(v) for v in extrema], res.multipliers,
                        float(res.residual), res.periods_integrated, res.newton_steps, wall, start, n_el,
                        res.message, fem_state)
