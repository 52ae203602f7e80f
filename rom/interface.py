"""One model protocol for the ROM and the FEM (docs/layout.md, "The shared vocabulary").

A model is built from a :class:`~gyroval.rom.device.Device` and evaluated at an
:class:`~gyroval.rom.device.OperatingPoint` (as pyMOR's ``Model.solve(mu)``):

    statics(op) -> Statics                          static state, pull-in / no equilibrium
    frequencies(op) -> Frequencies                  first linear sense and drive frequencies
    transient(op, freq_hz, start) -> Transient      forced transient to steady state
    periodic_orbit(op, freq_hz, start) -> Orbit     periodic orbit and its Floquet multipliers

Optional keyword arguments (docs/layout.md, "The model protocol") give the report's cached
tasks what they need: a start state (``initial``) and steady-state settings for a transient,
a start state, tolerance and period budget for an orbit, and ``pullin=False`` for statics
without the pull-in search. Results carry the end state for the next start (``final_state``,
``state``) and the solver's counts.

Results share one :class:`Outcome` vocabulary (its values are the CLI's JSON strings) and
carry ``details``: the model's own keys, exactly the CLI JSON of that analysis.
:class:`RomModel` is the ROM's implementation; ``gyroval.fem.protocol_model`` the FEM's.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .device import Device, OperatingPoint
from .errors import UsageError
from .orbit import ORBIT_MAX_PERIODS, ORBIT_TOL


class Outcome(str, enum.Enum):
    """How an analysis ended. CONVERGED (orbit) and STEADY (transient) are the same kind:
    a result reached; the rest are physical limits or failures, all results, not errors."""

    CONVERGED = "converged"
    STEADY = "steady"
    NOT_CONVERGED = "not-converged"
    PULL_IN = "pull-in"
    NO_EQUILIBRIUM = "no-equilibrium"
    FAILED = "failed"

    @property
    def reached(self) -> bool:
        return self in (Outcome.CONVERGED, Outcome.STEADY)


#: the models' own outcome names that differ from the shared ones (the one map): the FEM
#: transient's 'max-periods' and the solvers' 'solver-failure'
NATIVE_OUTCOMES = {"max-periods": Outcome.NOT_CONVERGED, "solver-failure": Outcome.FAILED}


def outcome_of(native: str | Outcome) -> Outcome:
    """The shared Outcome of a model's outcome string (ValueError for an unknown one)."""
    return NATIVE_OUTCOMES.get(native) or Outcome(native)


@dataclass(frozen=True)
class Statics:
    """Static state at an operating point; p, q: beam end / g; deflections: CoM toward each
    electrode, m (nan without equilibrium); pullin_voltage_v: common-bias static pull-in, V."""

    outcome: Outcome             # CONVERGED or NO_EQUILIBRIUM
    p: float
    q: float
    sense_deflection_m: float
    drive_deflection_m: float
    pullin_voltage_v: float
    message: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    #: the pull-in search's final bracket (V; upper None: stable up to its bound); None: not searched
    pullin_bracket_v: tuple[float, float | None] | None = None
    pullin_message: str = ""     # why there is no pull-in voltage (nan), if there is none

    @property
    def has_equilibrium(self) -> bool:
        return self.outcome is Outcome.CONVERGED

    @property
    def has_pullin(self) -> bool:
        return bool(np.isfinite(self.pullin_voltage_v))


@dataclass(frozen=True)
class Frequencies:
    """First linear frequencies about the static state, Hz (sense-like and drive-like mode)."""

    sense_hz: float
    drive_hz: float
    details: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Transient:
    """Forced transient: outcome, periods run, extrema of p, q over the last period (gap units)."""

    outcome: Outcome
    freq_hz: float
    periods: int
    p_max: float
    p_min: float
    q_max: float
    q_min: float
    message: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    wall_s: float = math.nan
    #: drive frequency the model applied, Hz (FEM: freq_hz x the integrator's period correction)
    excitation_hz: float = math.nan
    #: per-period extrema, (periods, 4): p_max, p_min, q_max, q_min (gap units)
    history: np.ndarray | None = field(default=None, repr=False)
    #: state at the end of the last period, a start for the next run (ROM: x (4N,); FEM: FemState)
    final_state: Any = field(default=None, repr=False)


@dataclass(frozen=True)
class Orbit:
    """Periodic orbit: extrema (gap units), stability (None if not converged), Floquet
    multipliers (complex, largest first), residual ||P(x) - x|| / ||x||, cost."""

    outcome: Outcome
    freq_hz: float
    p_max: float
    p_min: float
    q_max: float
    q_min: float
    stable: bool | None
    multipliers: np.ndarray
    residual: float
    periods_integrated: int
    wall_s: float
    message: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    newton_steps: int = 0
    newton_periods: int = 0      # period-map evaluations of the Newton iterations (the rest: multipliers)
    full_newton: bool = False    # the FEM solve was finished on the full-Newton map (fem.orbit.solve_fem_orbit)
    #: the orbit's state at a period start (ROM: x (4N,); FEM: FemState; None if not asked / not converged)
    state: Any = field(default=None, repr=False)
    multiplier_periods: int = 0  # period-map evaluations checking and refining the multipliers
    other_periods: int = 0       # any other period-map evaluations of the solve


@runtime_checkable
class Model(Protocol):
    """A gyroscope model built from a Device; ``name`` is 'rom' or 'fem'; ``settings``: its
    discretisation, as the CLI's JSON echoes it ({'modes': N} or {'elements': N});
    ``fewest_periods``: the smallest ``max_periods`` its transient takes."""

    name: str
    device: Device
    settings: dict[str, int]
    fewest_periods: int

    def statics(self, op: OperatingPoint, *, pullin: bool = True) -> Statics: ...

    def frequencies(self, op: OperatingPoint) -> Frequencies: ...

    def transient(self, op: OperatingPoint, freq_hz: float, start: str = "linear", max_periods: int = 5000, *,
                  initial: Any = None, min_periods: int | None = None, steady_rtol: float | None = None,
                  steady_estimate: str | None = None) -> Transient: ...

    def periodic_orbit(self, op: OperatingPoint, freq_hz: float, start: str = "rom-upper", *,
                       initial: Any = None, tol: float = ORBIT_TOL, max_periods: int = ORBIT_MAX_PERIODS,
                       end_state: bool = True) -> Orbit: ...

    def frequency_response(self, op: OperatingPoint, options: Any = None) -> Any: ...


def pair_sense_drive(low_hz: float, high_hz: float, reference: Frequencies) -> tuple[float, float]:
    """(sense, drive) of two measured frequencies, ordered as the reference model's pair."""
    return (low_hz, high_hz) if reference.sense_hz <= reference.drive_hz else (high_hz, low_hz)


def orbit_from_summary(res, details: dict[str, Any], state: Any = None) -> Orbit:
    """An Orbit from an OrbitSummary (rom.orbit: the result type of both models' orbit solves)."""
    return Orbit(outcome_of(res.outcome), res.freq_hz, res.p_max, res.p_min, res.q_max, res.q_min, res.stable,
                 res.multipliers, res.residual, res.periods_integrated, res.wall_s, res.message, details,
                 res.newton_steps, res.newton_periods, res.full_newton, state, res.multiplier_periods,
                 res.other_periods)


def orbit_details(res) -> dict[str, Any]:
    """The `gyroval orbit --json` keys of an OrbitSummary (without 'elements')."""
    return {"outcome": res.outcome, "freq_hz": res.freq_hz, "v_ac_v": res.v_ac_v, "model": res.model,
            "start": res.start, "p_max": res.p_max, "p_min": res.p_min, "q_max": res.q_max, "q_min": res.q_min,
            "stable": res.stable, "multipliers": [[float(m.real), float(m.imag)] for m in res.multipliers],
            "residual": res.residual, "periods_integrated": res.periods_integrated,
            "newton_steps": res.newton_steps, "wall_s": res.wall_s, "message": res.message,
            "newton_periods": res.newton_periods, "multiplier_periods": res.multiplier_periods,
            "other_periods": res.other_periods, "multipliers_converged": res.multipliers_converged}


class RomModel:
    """The ROM with ``n_modes`` modes per plane behind the model protocol. The modes depend on
    the device only; each operating point reuses them (GyroscopeROM.at_operating_point)."""

    name = "rom"

    def __init__(self, device: Device, n_modes: int = 1):
        from .model import GyroscopeROM

        self.device, self.n_modes = device, n_modes
        self._base = GyroscopeROM.of(device, OperatingPoint(0.0, v_ac_v=0.0, omega_rad_s=0.0), n_modes)

    @classmethod
    def of_rom(cls, rom) -> "RomModel":
        """The protocol over an existing GyroscopeROM (e.g. one with changed coefficients,
        GyroscopeROM.with_coefficients); each operating point reuses its modes and coefficients."""
        model = cls.__new__(cls)
        model.device, model.n_modes, model._base = rom.params.device, rom.n_modes, rom
        return model

    @property
    def settings(self) -> dict[str, int]:
        return {"modes": self.n_modes}

    @property
    def fewest_periods(self) -> int:
        from .simulate import SimulationOptions

        return SimulationOptions.min_periods

    def rom(self, op: OperatingPoint):
        """The GyroscopeROM at op (spin, both biases, v_ac)."""
        return self._base.at_operating_point(omega_rad_s=op.omega_rad_s, v_dc_v=op.v_dc_sense_v,
                                             v_dc_drive_v=op.v_dc_drive_v, v_ac_v=op.v_ac_v)

    def par(self, op: OperatingPoint, freq_hz: float) -> np.ndarray:
        """The ROM parameter vector (rom.model.PAR_NAMES) of op at excitation ``freq_hz``."""
        return self.rom(op).par(freq_hz, op.v_ac_v)

    def statics(self, op: OperatingPoint, *, pullin: bool = True) -> Statics:
        """``pullin`` is moot here: the ROM's pull-in voltage comes with its statics (rom.statics)."""
        from .statics import static_equilibrium

        st = static_equilibrium(self.rom(op))
        message = "; ".join(r for r in (st.sense.reason, st.drive.reason) if r)
        details = {"pullin_voltage_v": st.pullin_voltage_v, "sense_pullin_voltage_v": st.sense.pullin_voltage_v,
                   "drive_pullin_voltage_v": st.drive.pullin_voltage_v,
                   "pullin_deflection_m": st.sense.pullin_deflection_m, "v_dc_v": op.v_dc_sense_v,
                   "has_equilibrium": st.has_equilibrium, "sense_deflection_m": st.sense.deflection_m,
                   "drive_deflection_m": st.drive.deflection_m, "message": message}
        if not op.equal_biases:
            details["v_dc_drive_v"] = op.v_dc_drive_v
        outcome = Outcome.CONVERGED if st.has_equilibrium else Outcome.NO_EQUILIBRIUM
        return Statics(outcome, st.sense.coordinate, st.drive.coordinate, st.sense.deflection_m,
                       st.drive.deflection_m, st.pullin_voltage_v, message, details)

    def frequencies(self, op: OperatingPoint) -> Frequencies:
        """Raises UsageError without a stable static equilibrium (rom.frequencies)."""
        from .frequencies import linear_frequencies

        rom = self.rom(op)
        res = linear_frequencies(rom.params, rom)
        return Frequencies(res["sense_hz"], res["drive_hz"], res)

    def transient(self, op: OperatingPoint, freq_hz: float, start: str = "linear", max_periods: int = 5000, *,
                  initial: Any = None, min_periods: int | None = None, steady_rtol: float | None = None,
                  steady_estimate: str | None = None) -> Transient:
        """rom.simulate.simulate_par from ``initial`` (x (4N,) at a period start) or else from
        ``start``; ``min_periods``, ``steady_rtol``: SimulationOptions' (None: its defaults);
        the steady state is always the Aitken estimate (rom.steady)."""
        import time

        from .simulate import SimulationOptions, simulate_par

        if not np.isfinite(freq_hz) or freq_hz <= 0:
            raise UsageError(f"freq_hz = {freq_hz!r}: must be a finite positive frequency")
        if steady_estimate not in (None, "aitken"):
            raise UsageError(f"steady_estimate = {steady_estimate!r}: the ROM's steady state is 'aitken'")
        given = {"min_periods": min_periods, "tol": steady_rtol}
        opts = SimulationOptions(max_periods=max_periods, start=start,
                                 **{k: v for k, v in given.items() if v is not None})
        t0 = time.perf_counter()
        res = simulate_par(self.rom(op), freq_hz, self.par(op, freq_hz),
                           None if initial is None else np.asarray(initial, dtype=float), options=opts)
        wall = time.perf_counter() - t0
        details = res.to_dict() | {"v_ac_v": op.v_ac_v, "model": "rom"}
        return Transient(outcome_of(res.outcome), res.freq_hz, res.periods, res.p_max, res.p_min, res.q_max,
                         res.q_min, res.message, details, wall, float(freq_hz), res.history, res.state)

    def periodic_orbit(self, op: OperatingPoint, freq_hz: float, start: str = "rom-upper", *,
                       initial: Any = None, tol: float = ORBIT_TOL, max_periods: int = ORBIT_MAX_PERIODS,
                       end_state: bool = True) -> Orbit:
        """The ROM's orbit by Newton-Krylov on its flow (rom.orbit, any mode count), from
        ``start`` or a state ``initial`` (x (4N,)); ``state``: the converged x."""
        from .orbit import rom_periodic_orbit

        res = rom_periodic_orbit(self.device, op, freq_hz, start=start,
                                 tol=tol, max_periods=max_periods, n_modes=self.n_modes, initial=initial)
        return orbit_from_summary(res, orbit_details(res), res.state if end_state else None)

    def frequency_response(self, op: OperatingPoint, options=None):
        """The FRC at op (v_ac, biases, spin) by pseudo-arclength continuation of ROM orbits
        (rom.frc.frequency_response; ``options`` a FrcOptions: range, discretisation): a FrcCurve."""
        from .frc import FrcOptions, frequency_response

        return frequency_response(self.rom(op), op.v_ac_v, options or FrcOptions())
