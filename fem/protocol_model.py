"""The exudyn FEM behind the model protocol (gyroval.rom.interface): a thin wrapper of
gyroval.fem's statics, eigen/ring-down, transient and periodic-orbit functions.

Operating points with two different electrode biases reach every analysis (statics,
frequencies, transient, periodic orbit) through the combined DeviceParams (legacy_params).
"""

from __future__ import annotations

from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.errors import UsageError
from gyroval.rom.interface import (Frequencies, Orbit, Outcome, RomModel, Statics, Transient, legacy_params,
                                   orbit_details, orbit_from_summary, outcome_of, pair_sense_drive)

from gyroval.rom.simulate import start_state

from .eigen import modes
from .orbit import periodic_orbit
from .ringdown import ringdown
from .settings import STEPS_PER_PERIOD
from .states import RomState
from .statics import static_equilibrium, static_pullin
from .transient import simulate


class FemProtocolModel:
    """The FEM with ``elements`` beam elements and ``steps_per_period`` time steps per drive
    period (transients, orbits). ``start_modes``: modes of the ROM whose linear response
    starts a transient (``start = 'linear'``) and whose orbit starts a periodic orbit."""

    name = "fem"

    def __init__(self, device: Device, elements: int = 8, steps_per_period: int = STEPS_PER_PERIOD,
                 start_modes: int = 1):
        if isinstance(elements, bool) or not isinstance(elements, int) or not 1 <= elements <= 256:
            raise UsageError(f"elements = {elements!r}: must be an integer in [1, 256]")
        self.device, self.elements, self.steps_per_period = device, elements, steps_per_period
        self.start_modes = start_modes

    def statics(self, op: OperatingPoint) -> Statics:
        """Static state under op's biases and the common-bias static pull-in (Omega = 0)."""
        params, n = legacy_params(self.device, op), self.elements
        st = static_equilibrium(params, n_elements=n)
        pi = static_pullin(params, n_elements=n)
        details = {"pullin_voltage_v": pi.pullin_voltage_v, "pullin_bracket_v": pi.bracket_v,
                   "v_dc_v": op.v_dc_sense_v, "has_equilibrium": st.has_equilibrium,
                   "sense_deflection_m": st.sense_deflection_m if st.has_equilibrium else None,
                   "drive_deflection_m": st.drive_deflection_m if st.has_equilibrium else None,
                   "message": st.reason, "model": "fem", "elements": n, "has_pullin": pi.has_pullin,
                   "pullin_message": pi.message}
        if not op.equal_biases:
            details["v_dc_drive_v"] = op.v_dc_drive_v
        outcome = Outcome.CONVERGED if st.has_equilibrium else Outcome.NO_EQUILIBRIUM
        return Statics(outcome, st.p, st.q, st.sense_deflection_m, st.drive_deflection_m, pi.pullin_voltage_v,
                       st.reason, details)

    def frequencies(self, op: OperatingPoint) -> Frequencies:
        """Eigen solve at Omega = 0; ring-down fit of the two split modes otherwise (paired
        with sense and drive as the ROM's pair). UsageError without a static equilibrium."""
        params, n = legacy_params(self.device, op), self.elements
        if op.omega_rad_s == 0.0:
            try:
                res = modes(params, n_elements=n)
            except ValueError as exc:  # gyroval.fem.modes: V_DC between the FEM's and the ROM's pull-in
                if not str(exc).startswith("no static equilibrium"):
                    raise
                raise UsageError(f"v_dc_v = {op.v_dc_sense_v:g}: {exc}; FEM modes need V_DC below it") from None
            details = {"sense_hz": res.sense_hz, "drive_hz": res.drive_hz, "method": "eigen (Omega = 0)"}
        else:
            rd = ringdown(params, n_elements=n)
            lo, hi = (float(f) for f in rd.natural_frequencies_hz)  # undamped, integrator error removed
            sense, drive = pair_sense_drive(lo, hi, RomModel(self.device).frequencies(op))
            details = {"sense_hz": sense, "drive_hz": drive, "quality_factors": rd.quality_factors,
                       "method": "ring-down fit (two damped modes, rotating frame)", "fit_rms": rd.fit_rms,
                       "wall_s": rd.wall_s, "fit_quality": rd.fit_quality, "fit_message": rd.fit_message}
        details |= {"model": "fem", "elements": n, "omega_rad_s": op.omega_rad_s, "v_dc_v": op.v_dc_sense_v}
        if not op.equal_biases:
            details["v_dc_drive_v"] = op.v_dc_drive_v
        return Frequencies(details["sense_hz"], details["drive_hz"], details)

    def transient(self, op: OperatingPoint, freq_hz: float, start: str = "linear",
                  max_periods: int = 2000) -> Transient:
        """From rest, or (``start = 'linear'``) from the ROM's linear response mapped onto the
        beam (rest if that orbit nears the gap: rom.simulate.start_state)."""
        params = legacy_params(self.device, op)
        initial, begin = None, None
        if start == "linear":
            rom_model = RomModel(self.device, self.start_modes)
            rom = rom_model.rom(op)
            begin = start_state(rom, rom_model.par(op, freq_hz), "linear")
            x, nd = begin.x, rom.n_dof  # x = (p, q, higher modes..., p', q', ...)
            initial = RomState(x[0], x[1], x[nd] / rom.kappa_s, x[nd + 1] / rom.kappa_s)
        elif start != "rest":
            raise UsageError(f"start = {start!r}: must be 'linear' or 'rest'")
        res = simulate(params, freq_hz, op.v_ac_v, n_elements=self.elements, initial=initial,
                       max_periods=max_periods, steps_per_period=self.steps_per_period)
        message = "; ".join(m for m in ((begin.message if begin is not None else ""), res.message) if m)
        outcome = outcome_of(res.outcome)
        details = {"outcome": outcome.value, "freq_hz": freq_hz, "periods": res.periods, "p_max": res.p_max,
                   "p_min": res.p_min, "q_max": res.q_max, "q_min": res.q_min, "wall_s": res.wall_s,
                   "steps": res.steps, "steps_per_s": res.steps_per_s, "steps_per_period": res.steps_per_period,
                   "message": message, "v_ac_v": op.v_ac_v, "model": "fem", "elements": self.elements,
                   "start_replaced": begin.replaced if begin is not None else ""}
        return Transient(outcome, freq_hz, res.periods, res.p_max, res.p_min, res.q_max, res.q_min, message,
                         details)

    def periodic_orbit(self, op: OperatingPoint, freq_hz: float, start: str = "rom-upper") -> Orbit:
        params = legacy_params(self.device, op)
        res = periodic_orbit(params, freq_hz, op.v_ac_v, model="fem", n_elements=self.elements, start=start,
                             steps_per_period=self.steps_per_period, n_modes=self.start_modes)
        return orbit_from_summary(res, orbit_details(res) | {"elements": self.elements})
