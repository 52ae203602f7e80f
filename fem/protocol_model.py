"""The exudyn FEM behind the model protocol (gyroval.rom.interface): a thin wrapper of
gyroval.fem's statics, eigen/ring-down, transient and periodic-orbit functions, each called
with the model's Device and the OperatingPoint (both electrode biases, v_ac, spin).
"""

from __future__ import annotations

import math

from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.errors import UsageError
from gyroval.rom.interface import (Frequencies, Orbit, Outcome, RomModel, Statics, Transient, orbit_details,
                                   orbit_from_summary, outcome_of, pair_sense_drive)

from gyroval.rom.simulate import start_state

from .eigen import modes
from .orbit import ORBIT_MAX_PERIODS, ORBIT_TOL, periodic_orbit
from .ringdown import ringdown
from .settings import STEPS_PER_PERIOD
from .states import FemState, RomState
from .statics import static_equilibrium, static_pullin
from .transient import simulate


class FemProtocolModel:
    """The FEM with ``elements`` beam elements and ``steps_per_period`` time steps per drive
    period (transients, orbits). ``start_modes``: modes of the ROM whose linear response
    starts a transient (``start = 'linear'``) and whose orbit starts a periodic orbit."""

    name = "fem"

    def __init__(self, device: Device, elements: int = 8, steps_per_period: int = STEPS_PER_PERIOD,
                 start_modes: int = 1, period_correction: bool = True, ringdown_periods: int = 120):
        """``period_correction``: the transients' correction of the integrator's period error
        (fem.transient.simulate; False reproduces uncorrected runs). ``ringdown_periods``: the
        length of the ring-down that gives the frequencies at Omega != 0 (fem.ringdown)."""
        if isinstance(elements, bool) or not isinstance(elements, int) or not 1 <= elements <= 256:
            raise UsageError(f"elements = {elements!r}: must be an integer in [1, 256]")
        self.device, self.elements, self.steps_per_period = device, elements, steps_per_period
        self.start_modes, self.period_correction = start_modes, bool(period_correction)
        if isinstance(ringdown_periods, bool) or not isinstance(ringdown_periods, int) or ringdown_periods < 20:
            raise UsageError(f"ringdown_periods = {ringdown_periods!r}: must be an integer >= 20")
        self.ringdown_periods = ringdown_periods

    #: the transient runs any number of whole periods
    fewest_periods = 1

    @property
    def settings(self) -> dict[str, int]:
        return {"elements": self.elements}

    def statics(self, op: OperatingPoint, *, pullin: bool = True) -> Statics:
        """Static state under op's biases and (``pullin``) the common-bias static pull-in by
        bisection (Omega = 0); without it the pull-in fields are nan / None."""
        n = self.elements
        st = static_equilibrium(self.device, op, n_elements=n)
        pi = static_pullin(self.device, n_elements=n) if pullin else None
        v_pi = pi.pullin_voltage_v if pi else math.nan
        details = {"pullin_voltage_v": v_pi, "pullin_bracket_v": pi.bracket_v if pi else None,
                   "v_dc_v": op.v_dc_sense_v, "has_equilibrium": st.has_equilibrium,
                   "sense_deflection_m": st.sense_deflection_m if st.has_equilibrium else None,
                   "drive_deflection_m": st.drive_deflection_m if st.has_equilibrium else None,
                   "message": st.reason, "model": "fem", "elements": n, "has_pullin": bool(pi and pi.has_pullin),
                   "pullin_message": pi.message if pi else "pull-in not searched"}
        if not op.equal_biases:
            details["v_dc_drive_v"] = op.v_dc_drive_v
        outcome = Outcome.CONVERGED if st.has_equilibrium else Outcome.NO_EQUILIBRIUM
        bracket = None if pi is None else (pi.bracket_v[0], pi.bracket_v[1] if math.isfinite(pi.bracket_v[1]) else None)
        return Statics(outcome, st.p, st.q, st.sense_deflection_m, st.drive_deflection_m, v_pi, st.reason, details,
                       bracket, details["pullin_message"] if pi is None or not pi.has_pullin else "")

    def frequencies(self, op: OperatingPoint) -> Frequencies:
        """Eigen solve at Omega = 0; ring-down fit of the two split modes otherwise (paired
        with sense and drive as the ROM's pair). UsageError without a static equilibrium
        (V_DC past the FEM's static pull-in, which may lie below the ROM's)."""
        n = self.elements
        try:
            if op.omega_rad_s == 0.0:
                res = modes(self.device, op, n_elements=n)
            else:
                rd = ringdown(self.device, op, n_elements=n, periods=self.ringdown_periods)
        except UsageError as exc:
            if not str(exc).startswith("no static equilibrium"):
                raise
            raise UsageError(f"v_dc_v = {op.v_dc_sense_v:g}: {exc}; FEM modes need V_DC below it") from None
        if op.omega_rad_s == 0.0:
            details = {"sense_hz": res.sense_hz, "drive_hz": res.drive_hz, "method": "eigen (Omega = 0)"}
        else:
            lo, hi = (float(f) for f in rd.natural_frequencies_hz)  # undamped, integrator error removed
            sense, drive = pair_sense_drive(lo, hi, RomModel(self.device).frequencies(op))
            details = {"sense_hz": sense, "drive_hz": drive, "quality_factors": rd.quality_factors,
                       "method": "ring-down fit (two damped modes, rotating frame)", "fit_rms": rd.fit_rms,
                       "wall_s": rd.wall_s, "fit_quality": rd.fit_quality, "fit_message": rd.fit_message}
        details |= {"model": "fem", "elements": n, "omega_rad_s": op.omega_rad_s, "v_dc_v": op.v_dc_sense_v}
        if not op.equal_biases:
            details["v_dc_drive_v"] = op.v_dc_drive_v
        return Frequencies(details["sense_hz"], details["drive_hz"], details)

    def transient(self, op: OperatingPoint, freq_hz: float, start: str = "linear", max_periods: int = 2000, *,
                  initial: RomState | FemState | None = None, min_periods: int | None = None,
                  steady_rtol: float | None = None, steady_estimate: str | None = None,
                  steady_r_max: float | None = None) -> Transient:
        """From ``initial`` (a ROM state mapped onto the beam, or a FemState), else from rest or
        (``start = 'linear'``) from the ROM's linear response mapped onto the beam (rest if that
        orbit nears the gap: rom.simulate.start_state). Steady state: fem.transient.simulate's
        rule (``min_periods``, ``steady_rtol``, ``steady_estimate``, ``steady_r_max``; None: its defaults)."""
        begin = None
        if initial is None and start == "linear":
            begin, initial = self._linear_start(op, freq_hz)
        elif initial is None and start != "rest":
            raise UsageError(f"start = {start!r}: must be 'linear' or 'rest'")
        given = {"min_periods": min_periods, "steady_rtol": steady_rtol, "steady_estimate": steady_estimate,
                 "steady_r_max": steady_r_max}
        res = simulate(self.device, op, freq_hz, n_elements=self.elements, initial=initial,
                       max_periods=max_periods, steps_per_period=self.steps_per_period,
                       period_correction=self.period_correction, **{k: v for k, v in given.items() if v is not None})
        message = "; ".join(m for m in ((begin.message if begin is not None else ""), res.message) if m)
        outcome = outcome_of(res.outcome)
        details = {"outcome": outcome.value, "freq_hz": freq_hz, "periods": res.periods, "p_max": res.p_max,
                   "p_min": res.p_min, "q_max": res.q_max, "q_min": res.q_min, "wall_s": res.wall_s,
                   "steps": res.steps, "steps_per_s": res.steps_per_s, "steps_per_period": res.steps_per_period,
                   "message": message, "v_ac_v": op.v_ac_v, "model": "fem", "elements": self.elements,
                   "start_replaced": begin.replaced if begin is not None else ""}
        return Transient(outcome, freq_hz, res.periods, res.p_max, res.p_min, res.q_max, res.q_min, message,
                         details, res.wall_s, res.excitation_hz, res.history[:, :4] if len(res.history) else None,
                         res.final_state)

    def _linear_start(self, op: OperatingPoint, freq_hz: float):
        """(the ROM's StartState, it on the beam): the ROM's linear response at freq_hz."""
        rom_model = RomModel(self.device, self.start_modes)
        rom = rom_model.rom(op)
        begin = start_state(rom, rom_model.par(op, freq_hz), "linear")
        x, nd = begin.x, rom.n_dof  # x = (p, q, higher modes..., p', q', ...)
        return begin, RomState(x[0], x[1], x[nd] / rom.kappa_s, x[nd + 1] / rom.kappa_s)

    def periodic_orbit(self, op: OperatingPoint, freq_hz: float, start: str = "rom-upper", *,
                       initial: RomState | FemState | None = None, tol: float = ORBIT_TOL,
                       max_periods: int = ORBIT_MAX_PERIODS, end_state: bool = True,
                       multipliers: bool = True) -> Orbit:
        """fem.orbit.periodic_orbit (Newton-Krylov on the period map, the full-Newton finish)
        from ``start`` or ``initial``; ``state``: the converged FemState (``end_state``);
        ``multipliers`` False: none computed."""
        res = periodic_orbit(self.device, op, freq_hz, n_elements=self.elements, start=start,
                             steps_per_period=self.steps_per_period, tol=tol, max_periods=max_periods,
                             n_modes=self.start_modes, initial=initial, end_state=end_state,
                             multipliers=multipliers)
        return orbit_from_summary(res, orbit_details(res) | {"elements": self.elements}, res.fem_state)

    def frequency_response(self, op: OperatingPoint, options=None, runner=None):
        """The FEM FRC at op by Newton-Picard continuation of FEM orbits on this mesh and step
        (fem.frc.fem_frequency_response) over ``options``' range (a rom.frc.FrcOptions; default
        the ROM's +-3 %), started from the ROM orbit mapped onto the beam: a FrcCurve.
        ``runner``: a fem.parallel.PeriodPool for the independent periods (the same curve)."""
        from .frc import fem_frequency_response

        return fem_frequency_response(self.device, op, n_elements=self.elements,
                                      steps_per_period=self.steps_per_period,
                                      freq_min_hz=getattr(options, "freq_min_hz", None),
                                      freq_max_hz=getattr(options, "freq_max_hz", None), runner=runner)
