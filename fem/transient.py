"""Forced transient of the exudyn gyroscope model (generalized-alpha) from rest, from a ROM
state or from a FEM state: per-drive-period extrema, steady-state detection (per-period
change, or an Aitken estimate of the distance left), dynamic pull-in as an outcome;
correction of the integrator's period error (fem.settings.integrator_frequency_ratio, on by
default)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import exudyn as exu

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.simulate import free_decay_per_period
from gyroval.rom.steady import orbit_scale, remaining_estimate  # the one steady-state rule

from . import units as U
from .interrupt import Interruptible
from .model import FemOptions, build_model
from .observe import BaseFrameMonitor, PeriodExtrema
from gyroval.rom.errors import UsageError

from .settings import (DYNAMIC_PULLIN_FRACTION, MAX_TRANSIENT_STEPS, PULLIN_REGION_FRACTION, STEPS_PER_PERIOD,
                       JacobianRefresh, Quiet, dynamic_settings, integrator_frequency_ratio,
                       resolving_steps_per_period)
from .states import FemState, RomState, rotated_about_spin_axis, set_initial_from_fem, set_initial_from_rom


@dataclass
class TransientResult:
    """Outcome and per-period extrema of a forced transient (p, q: beam end / g; com: CoM / g)."""

    outcome: str                       # 'steady', 'pull-in', 'max-periods', 'solver-failure'
    periods: int                       # completed drive periods
    p_max: float
    p_min: float
    q_max: float
    q_min: float
    com_y_max: float                   # CoM deflection toward the sense electrode / g (last period)
    com_y_min: float
    com_z_max: float
    com_z_min: float
    history: np.ndarray                # (periods, 8): p_max, p_min, q_max, q_min, comy max/min, comz max/min
    wall_s: float
    steps: int
    n_elements: int
    steps_per_period: int
    message: str = ""
    excitation_hz: float = math.nan    # drive frequency applied to the beam (see period_correction)
    jacobian_refreshes: int = 0        # requested by JacobianRefresh
    final_state: "FemState | None" = None  # state after the last period (base angle 0, drive phase 0)

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_s if self.wall_s > 0 else math.nan


def simulate(device: Device, op: OperatingPoint, freq_hz: float, n_elements: int = 8,
             initial: RomState | FemState | None = None, max_periods: int = 2000, min_periods: int = 20,
             steps_per_period: int = STEPS_PER_PERIOD, steady_rtol: float = 1e-5,
             steady_periods: int = 5, steady_estimate: str = "change",
             period_correction: bool = True, steady_r_max: float = 1.0) -> TransientResult:
    """Forced transient at drive frequency ``freq_hz`` (Hz) and op's drive amplitude v_ac (V),
    spin and biases (v_dc_sense_v sense, v_dc_drive_v drive) from rest (straight, co-rotating beam,
    voltages switched on at t = 0), from a ROM state mapped onto the beam (RomState), or from
    the final state of an earlier run (FemState, e.g. the previous step of a sweep); stops at
    steady state, at dynamic pull-in, or after ``max_periods``. A run that ends on a period
    boundary (steady or max-periods) returns its state as ``final_state``.

    Per-period extrema: the largest/smallest time-step sample, refined by the vertex of the
    parabola through it and its two neighbours (sampling alone reads a peak up to
    (pi/N)^2/2 low at N steps per period: 1.4e-5 at 600; the vertex leaves O((2 pi/N)^4)).

    Steady state (checked after every drive period, once ``min_periods`` are done), with
    D_k the largest change of the eight per-period extrema (p, q, CoM y, z; max and min)
    from period k-1 to k and A the larger of the p and q peak-to-peak amplitudes:

    * ``steady_estimate="change"`` (default): D_k <= steady_rtol * A for each of the last
      ``steady_periods`` periods. The extrema approach their limit geometrically,
      D_k ~ r^k with r ~ exp(-pi / Q) per period for the first modes (0.984 at Q = 200), so
      the distance left is D r/(1-r) ~ 64 D: this criterion leaves ~64 x steady_rtol.
    * ``steady_estimate="aitken"``: the distance left, estimated as D_k r/(1-r) with r the
      largest of the last two ratios D_k/D_{k-1} (the estimate of rom.simulate) and of the
      first modes' free decay per drive period (:func:`slowest_decay_per_period`; see
      :func:`remaining_estimate`), is <= steady_rtol * A in each of the last
      ``steady_periods`` periods; r >= 1 (not yet contracting) never counts as steady.
      ``steady_r_max`` < 1 caps r (the largest multiplier modulus of the stable orbit the run
      approaches, when known): changes at the noise floor then do not read as r >= 1.

    ``period_correction`` (default True): generalized-alpha lets the discrete system
    oscillate at omega_bar = omega * :func:`integrator_frequency_ratio` (1 - 9.25e-6 at 600
    steps per period, -0.32 Hz at 34.8 kHz). With True, the beam is driven at
    freq_hz * ratio(steps_per_period), the frequency at which the discrete model sees the
    detuning that the continuous model has at freq_hz (to O(detuning x 9e-6)); the result
    is then the continuous FEM's response at freq_hz (on the default device FEM - ROM
    extrema 0.9e-4 of the amplitude at 1 V, 34.70 kHz, against 3.1e-4 uncorrected;
    docs/fem-model.md, "Integrator period error"). False runs uncorrected. ``TransientResult.excitation_hz`` is the frequency actually applied.

    Work bound: ``steps_per_period`` is raised to resolve the stiffer first mode with
    STEPS_PER_MODE_PERIOD steps (:func:`first_mode_hz`; it matters below ~1.2 kHz on the
    default device) and the run stops at MAX_TRANSIENT_STEPS steps ('max-periods', the
    message names the cap). ``TransientResult.steps_per_period`` is the count used.
    Outcome 'pull-in': the CoM reached DYNAMIC_PULLIN_FRACTION of the gap, or the solver
    failed with the last accepted CoM deflection beyond PULLIN_REGION_FRACTION; any other
    solver failure is 'solver-failure' (docs/fem-model.md, "Outcomes").
    """
    if not math.isfinite(freq_hz) or freq_hz <= 0:
        raise UsageError(f"freq_hz = {freq_hz!r}: must be a finite frequency > 0 Hz")
    if steady_estimate not in ("change", "aitken"):
        raise UsageError(f"steady_estimate = {steady_estimate!r}: must be 'change' or 'aitken'")
    if not (math.isfinite(steady_r_max) and 0.0 < steady_r_max <= 1.0):
        raise UsageError(f"steady_r_max = {steady_r_max!r}: must be in (0, 1]")
    steps_per_period = resolving_steps_per_period(first_mode_hz(device, op), freq_hz, steps_per_period)
    periods_cap = max(1, MAX_TRANSIENT_STEPS // steps_per_period)
    capped = max_periods > periods_cap
    run_periods = min(max_periods, periods_cap)
    f_exc = freq_hz * integrator_frequency_ratio(steps_per_period) if period_correction else float(freq_hz)
    model = build_model(device, op, FemOptions(n_elements=n_elements, drive_freq_hz=f_exc))
    if isinstance(initial, FemState):
        set_initial_from_fem(model, initial)
    elif initial is not None:
        set_initial_from_rom(model, initial)
    period = U.to_model(1.0 / f_exc, "time")
    h = period / steps_per_period
    mon = BaseFrameMonitor(model)
    refresh = JacobianRefresh()
    hist: list[list[float]] = []
    state = {"step": 0, "calls": 0, "t": 0.0, "com": 0.0}
    if steady_estimate == "change":
        steady = _is_steady
    else:
        r_min = slowest_decay_per_period(device, op, freq_hz)

        def steady(hist, rtol, n):
            return _is_steady_aitken(hist, rtol, n, r_min, steady_r_max)

    ext = PeriodExtrema(4)

    def post_step(mbs, t):
        # exudyn calls this once for the initial state (t = 0), then after every step. Steps
        # are h long unless Newton fails and the adaptive step cuts one (then extra calls come
        # between grid times): the grid step done is k = round(t / h), and period j ends at the
        # call on the grid point k = j * steps_per_period. exudyn's accumulated time drifts
        # from k h by round-off (1e-6 h after 2e5 steps), a cut step by >= h/2
        k = round(t / h)
        on_grid = abs(t - k * h) <= 0.1 * h
        state["t"] = t
        first = k == 0
        if not first:
            refresh(mbs)
            state["calls"] += 1
            if on_grid:
                state["step"] = k
        vals = mon.observe(t)
        state["com"] = max(vals[2], vals[3])
        ext.add(vals)
        if max(vals[2], vals[3]) >= DYNAMIC_PULLIN_FRACTION:
            mon.stop_reason = "pull-in"
            return False
        if not first and on_grid and k == (len(hist) + 1) * steps_per_period:
            hist.append(ext.close())
            if len(hist) >= max(min_periods, steady_periods + 1) and steady(hist, steady_rtol, steady_periods):
                mon.stop_reason = "steady"
                return False
        return True

    model.mbs.SetPostStepUserFunction(post_step)
    ss = dynamic_settings(n_elements, h, run_periods * steps_per_period)
    t0 = time.perf_counter()
    message = ""
    try:
        with Quiet(), Interruptible():
            model.mbs.SolveDynamic(ss)
    except exu.ExudynError as exc:
        if not mon.stop_reason:
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            # the last accepted step, not the period's maximum: a failure is a pull-in only
            # where the CoM already is in the electrode region
            mon.stop_reason = "pull-in" if state["com"] > PULLIN_REGION_FRACTION else "solver-failure"
            if mon.stop_reason == "pull-in":
                message = f"solver stopped with the CoM at {state['com']:.3g} g: {message}"
    wall = time.perf_counter() - t0
    outcome = mon.stop_reason or "max-periods"
    if outcome == "max-periods" and capped:
        message = (f"stopped at the cap of {MAX_TRANSIENT_STEPS} time steps ({run_periods} periods of "
                   f"{steps_per_period} steps; max_periods = {max_periods} asked)")
    arr = np.array(hist) if hist else np.full((0, 8), np.nan)
    last = arr[-1] if len(arr) else np.full(8, np.nan)
    final = None
    if outcome in ("steady", "max-periods") and state["step"] == len(hist) * steps_per_period:
        sd = model.mbs.systemData
        qf, vf = rotated_about_spin_axis(model, np.array(sd.GetODE2Coordinates()), np.array(sd.GetODE2Coordinates_t()),
                                         U.to_model(model.omega_rad_s, "rate") * state["t"])
        final = FemState(n_elements, tuple(float(x) for x in qf), tuple(float(x) for x in vf))
    return TransientResult(outcome, len(hist), *[float(x) for x in last], arr, wall, state["calls"],
                           n_elements, steps_per_period, message, f_exc, refresh.refreshes, final)


def first_mode_hz(device: Device, op: OperatingPoint) -> float:
    """The stiffer plane's first mechanical frequency (Omega = 0, V = 0) of the ROM, Hz: the
    first modes a time step must resolve (the FEM's agree to < 1e-3, docs/fem-model.md)."""
    rom = GyroscopeROM.of(device, op)
    c = rom.coeffs
    return float(rom.hz_from_om(max(math.sqrt(c.k_p / c.m_p), math.sqrt(c.k_q / c.m_q))))


def _is_steady(hist: list[list[float]], rtol: float, n: int) -> bool:
    a = np.array(hist[-(n + 1):])
    return bool(np.max(np.abs(np.diff(a, axis=0))) <= rtol * orbit_scale(a[-1])[0])


def slowest_decay_per_period(device: Device, op: OperatingPoint, freq_hz: float) -> float:
    """exp(-pi (f_1 / f_e) / Q): free decay of the first modes (the least damped:
    stiffness-proportional damping grows with frequency) over one drive period. The decay
    rate of the damping beta K_beam is sigma = beta w_1^2 / 2 = pi f_1 / Q, the ROM's
    omega_mech / 2Q (beta from fem.model.damping_beta_s), so this is the ROM's
    rom.simulate.free_decay_per_period; the undamped electrostatic softening does not change it."""
    return free_decay_per_period(GyroscopeROM.of(device, op), freq_hz)


def _is_steady_aitken(hist: list[list[float]], rtol: float, n: int, r_min: float = 0.0, r_max: float = 1.0) -> bool:
    # the estimate must hold for n periods in a row: a beating transient (free vibration at
    # the natural frequency seen once per drive period) can make one D_k small by chance
    est = remaining_estimate(np.array(hist[-(n + 3):]), r_min, r_max)[3:]
    return bool(len(est) >= n and np.all(est <= rtol))
