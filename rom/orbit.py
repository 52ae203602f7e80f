"""Periodic orbits of the ROM at one drive frequency, with Floquet multipliers.

* :class:`RomOrbitFinder` / :func:`rom_orbits_at` - the ROM's periodic orbits at freq_hz (lower,
  unstable, upper branch), from its frequency-response curve (rom.frc) corrected by shooting.
* :func:`start_state` - the ROM state a periodic-orbit solve starts from (a branch, or rest).
* :func:`rom_periodic_orbit` - the ROM's orbit by the generic Newton-Krylov solver on its flow
  over one period (rom.continuation.newton_krylov); the FEM's uses the same settings
  (fem.orbit). :class:`OrbitSummary` is the result of both. Outcomes: "converged",
  "not-converged", "pull-in", "failed" (a result, never an exception).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .continuation import Shooting
from .continuation import periodic_orbit as rom_shooting_orbit
from .continuation.newton_krylov import flow_period_map, newton_krylov_orbit
from .device import Device, OperatingPoint
from .errors import UsageError
from .frc import frequency_response, gyroscope_problem
from .model import GyroscopeROM

#: Start choices: a ROM branch at the frequency, or rest (straight beam, voltages on).
STARTS = ("rom-upper", "rom-lower", "rom-unstable", "rest")
#: Newton-Krylov settings of the orbit: relative residual, one-period integrations at most.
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
    fem_state: object | None = field(default=None, repr=False)  # the FEM's converged FemState (fem.orbit)
    newton_periods: int = 0        # period-map evaluations of the Newton iterations (the rest: multipliers)
    full_newton: bool = False      # finished on the FEM's full-Newton map (fem.orbit.solve_fem_orbit)
    state: np.ndarray | None = field(default=None, repr=False)  # the ROM's converged x (4N,)
    multiplier_periods: int = 0    # period-map evaluations spent on refining the multipliers (newton_krylov)
    other_periods: int = 0         # any other period-map evaluations of the solve (e.g. an end state)
    multipliers_converged: bool = False   # every multiplier's Ritz residual <= newton_krylov.RITZ_TOL
    period_rounds: int = 0         # rounds of parallel periods (the wall-time unit; 0: not counted)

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
        self._problem = None   # the ROM's continuation problem, built on first use

    def curve(self, v_ac_v: float):
        """The ROM FRC at v_ac (V), computed on first use."""
        key = float(v_ac_v)
        if key not in self._curves:
            self._curves[key] = frequency_response(self.rom, key)
        return self._curves[key]

    def _crossings(self, freq_hz: float, v_ac_v: float) -> list[tuple[float, np.ndarray]]:
        """Where the ROM FRC crosses freq_hz: (its q amplitude there, the interpolated x(0) (4N,)),
        by increasing amplitude."""
        curve = self.curve(v_ac_v)
        br = curve.branch
        f = curve.array("freq_hz")
        out = []
        for k in np.nonzero(np.diff(np.sign(f - freq_hz)))[0]:
            w = (freq_hz - f[k]) / (f[k + 1] - f[k])
            out.append((curve.points[k].q_max - curve.points[k].q_min, (1 - w) * br.x0[k] + w * br.x0[k + 1]))
        return sorted(out, key=lambda t: t[0])

    def _shoot(self, freq_hz: float, v_ac_v: float, x_guess: np.ndarray) -> np.ndarray | None:
        """The ROM orbit at exactly freq_hz by shooting Newton from x_guess (None: not converged)."""
        if self._problem is None:
            self._problem = gyroscope_problem(self.rom)
        try:
            return rom_shooting_orbit(self._problem, self.rom.par(freq_hz, v_ac_v), x_guess=x_guess)
        except RuntimeError:
            return None

    @staticmethod
    def _labels(n_crossings: int) -> dict[str, int]:
        """Branch label -> index of its crossing (by increasing amplitude)."""
        if n_crossings == 0:
            return {}
        index = {"rom-lower": 0, "rom-upper": n_crossings - 1}
        if n_crossings >= 3:
            index["rom-unstable"] = 1
        return index

    def at(self, freq_hz: float, v_ac_v: float) -> dict[str, np.ndarray]:
        """ROM orbit states x(0) (4N,) (nondimensional, rom.model) at ``freq_hz``, keyed by
        branch: where the ROM FRC crosses freq_hz three times, 'rom-lower' / 'rom-unstable' /
        'rom-upper' by increasing q amplitude of the curve there; where once, 'rom-lower' =
        'rom-upper'. Each crossing is corrected by shooting Newton at exactly freq_hz (tolerance
        1e-12); a label whose correction fails is left out."""
        crossings = self._crossings(freq_hz, v_ac_v)
        shot: dict[int, np.ndarray | None] = {}
        out = {}
        for label, k in self._labels(len(crossings)).items():
            if k not in shot:
                shot[k] = self._shoot(freq_hz, v_ac_v, crossings[k][1])
            if shot[k] is not None:
                out[label] = shot[k]
        return out

    def orbit(self, freq_hz: float, v_ac_v: float, start: str) -> np.ndarray | None:
        """``at(freq_hz, v_ac_v).get(start)`` by one shooting solve: only the crossing that
        ``start`` names is corrected (None: no such crossing, or its correction failed)."""
        crossings = self._crossings(freq_hz, v_ac_v)
        k = self._labels(len(crossings)).get(start)
        return None if k is None else self._shoot(freq_hz, v_ac_v, crossings[k][1])


def rom_orbits_at(rom: GyroscopeROM, freq_hz: float, v_ac_v: float) -> dict[str, np.ndarray]:
    """:meth:`RomOrbitFinder.at` for a single call (computes the ROM FRC)."""
    return RomOrbitFinder(rom).at(freq_hz, v_ac_v)


def start_state(finder: RomOrbitFinder, freq_hz: float, v_ac_v: float, start: str) -> np.ndarray:
    if start not in STARTS:
        raise UsageError(f"--start = {start!r}: must be one of {', '.join(STARTS)}")
    if start == "rest":
        return np.zeros(finder.rom.state_size)
    x = finder.orbit(freq_hz, v_ac_v, start)
    if x is None:
        orbits = finder.at(freq_hz, v_ac_v)
        raise UsageError(f"--start = {start!r}: the ROM has no such orbit at {freq_hz:g} Hz, v_ac = {v_ac_v:g} V "
                         f"(available: {', '.join(sorted(orbits)) or 'none'})")
    return x


def solver_outcome(outcome: str) -> str:
    """The orbit outcome of a newton_krylov result's outcome (its 'solver-failure' is 'failed')."""
    return {"solver-failure": "failed"}.get(outcome, outcome)


def rom_periodic_orbit(device: Device, op: OperatingPoint, freq_hz: float, start: str = "rom-upper",
                       tol: float = ORBIT_TOL, max_periods: int = ORBIT_MAX_PERIODS, n_modes: int = 1,
                       rom_orbits: RomOrbitFinder | None = None, initial: np.ndarray | None = None) -> OrbitSummary:
    """The ``n_modes``-mode ROM's periodic orbit at ``freq_hz`` (Hz) and op's v_ac (V),
    biases (sense v_dc_sense_v, drive v_dc_drive_v) and spin, by Newton-Krylov on its
    one-period flow from ``start`` (see STARTS) or from the state ``initial`` (x (4N,); then
    ``start`` is reported as "initial")."""
    v_ac = float(op.v_ac_v)
    rom_orbits = finder_for(device, op, n_modes, rom_orbits)
    rom = rom_orbits.rom
    if initial is None:
        x_rom = start_state(rom_orbits, freq_hz, v_ac, start)
    else:
        x_rom, start = np.asarray(initial, dtype=float), "initial"
    t0 = time.perf_counter()
    par = rom.par(freq_hz, v_ac)
    problem = gyroscope_problem(rom)
    res = newton_krylov_orbit(flow_period_map(problem, par), x_rom, tol=tol, max_periods=max_periods,
                              n_multipliers=4)
    ext = (np.full(4, math.nan), np.full(4, math.nan))
    if res.outcome == "converged":
        sh = Shooting()
        ext = sh.extrema(problem, sh.unknowns_from_orbit(problem, res.state, par), par)
    extrema = (ext[0][0], ext[1][0], ext[0][1], ext[1][1])
    wall = time.perf_counter() - t0
    return OrbitSummary("rom", float(freq_hz), v_ac, solver_outcome(res.outcome), *[float(v) for v in extrema],
                        res.multipliers, float(res.residual), res.periods_integrated, res.newton_steps, wall, start,
                        0, res.message, None, res.newton_periods, False,
                        res.state if res.outcome == "converged" else None, res.multiplier_periods,
                        res.periods_integrated - res.newton_periods - res.multiplier_periods,
                        res.multipliers_converged)


def finder_for(device: Device, op: OperatingPoint, n_modes: int, rom_orbits: RomOrbitFinder | None) -> RomOrbitFinder:
    """``rom_orbits``, checked to be of this device, op's biases and spin and this mode count
    (its curves take v_ac as an argument), or a new RomOrbitFinder of the ROM at op."""
    if rom_orbits is None:
        return RomOrbitFinder(GyroscopeROM.of(device, op, n_modes))
    own = rom_orbits.rom.params
    if (own.device != device or own.operating.replace(v_ac_v=op.v_ac_v) != op
            or rom_orbits.rom.n_modes != n_modes):
        raise UsageError("rom_orbits: a RomOrbitFinder of another device or mode count (its ROM curves do not apply)")
    return rom_orbits
