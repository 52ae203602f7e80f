"""FEM frequency-response curve: periodic orbits of the exudyn model continued in the drive
frequency (docs/fem-model.md, "FEM frequency continuation").

The continuation is the engine's: rom.continuation.newton_picard.map_continuation (the one
pseudo-arclength driver, Newton-Picard on the dominant Floquet directions). This module only
supplies the black-box map P(x, lam): lam = freq_hz / f_ref, x = z / z_scale with z the
FEM period map's vector (fem.period_map.FemPeriodMap, one exudyn system per frequency, the
last few kept), started from the ROM orbit at the lower end mapped onto the beam and
converged by Newton-Krylov (fem.orbit). The result is a rom.frc.FrcCurve (the ROM's schema).
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict

import numpy as np

from gyroval.rom.continuation import ContinuationOptions
from gyroval.rom.continuation.newton_krylov import newton_krylov_orbit
from gyroval.rom.continuation.newton_picard import map_continuation
from gyroval.rom.continuation import periodic_orbit as rom_shooting_orbit
from gyroval.rom.errors import UsageError
from gyroval.rom.frc import FrcCurve, FrcPoint, default_range_hz, gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.device import Device, OperatingPoint

from .orbit import ORBIT_MAX_PERIODS, ORBIT_TOL, RomOrbitFinder, rom_orbits_at, rom_state_of
from .period_map import MAP_NEWTON_RTOL, FemPeriodMap, PeriodMapValue
from .states import RomState

__all__ = ["fem_frequency_response", "fem_fold", "rom_fold_starts", "FemMapInFrequency", "N_DOMINANT"]

#: Dominant Floquet directions carried by Newton: the four first-mode multipliers near the
#: unit circle and the four at |mu| ~ 0.33 (two pairs, one per plane); the rest are ~0 (higher
#: modes, algorithmic modes of generalized alpha), handled by Picard. With 6 (one of the two
#: 0.33 pairs left to Picard) the corrector converges only linearly (docs/fem-model.md,
#: "Why p = 8").
N_DOMINANT = 8
#: Monodromy products: central differences with step 1e-4 of the state norm (forward ones moved
#: the multiplier next to the fold by 2e-3, docs/fem-model.md "Perturbations and constraints").
FD_STEP = 1e-4
#: Default resolution: at most (f_max - f_min) / MIN_POINTS per step (the ROM takes 150; a FEM
#: point costs ~15-25 periods, so the FEM curve is coarser away from folds, where the
#: arclength step control refines it anyway).
MIN_POINTS = 30
#: Corrector tolerance (relative step): the map's noise is 0.5-1.6e-9 of the state norm.
NEWTON_TOL = 3e-8


class FemMapInFrequency:
    """P(x, lam) of the FEM for the engine: lam = freq_hz / f_ref_hz, x = z / z_scale (O(1)).

    One FemPeriodMap per frequency (built on first use; the ``keep`` most recent are kept:
    the corrector and the d/dlam difference alternate between two or three frequencies)."""

    def __init__(self, device: Device, op: OperatingPoint, f_ref_hz: float, n_elements: int,
                 steps_per_period: int, z_scale: float = 1.0, keep: int = 4, full_newton: bool = False,
                 runner=None):
        self.runner = runner   # a fem.parallel.PeriodPool for map_many, or None (serial)
        self.device, self.op, self.f_ref_hz = device, op, float(f_ref_hz)
        self.n_elements, self.steps_per_period = int(n_elements), int(steps_per_period)
        self.z_scale, self.keep = float(z_scale), int(keep)
        self.full_newton = bool(full_newton)
        self._maps: OrderedDict = OrderedDict()
        self.evaluations = 0

    def period_map(self, freq_hz: float) -> FemPeriodMap:
        key = float(freq_hz)
        m = self._maps.get(key)
        if m is None:
            m = FemPeriodMap(self.device, self.op, key, n_elements=self.n_elements,
                             steps_per_period=self.steps_per_period, full_newton=self.full_newton)
            self._maps[key] = m
            while len(self._maps) > self.keep:
                self._maps.popitem(last=False)
        else:
            self._maps.move_to_end(key)
        return m

    def __call__(self, x: np.ndarray, lam: float) -> PeriodMapValue:
        self.evaluations += 1
        return self._scaled(self.period_map(lam * self.f_ref_hz)(np.asarray(x, dtype=float) * self.z_scale))

    def _scaled(self, v: PeriodMapValue) -> PeriodMapValue:
        if v.state is None:
            return v
        return PeriodMapValue(v.state / self.z_scale, v.extrema, v.outcome, v.fem_state, v.message, v.wall_s)

    def map_many(self, items) -> list[PeriodMapValue]:
        """[self(x, lam) for (x, lam) in items] (rom.continuation.batch), on ``runner`` if set."""
        if self.runner is None:
            return [self(x, lam) for x, lam in items]
        self.evaluations += len(items)
        from .parallel import MapSpec

        tasks = [(MapSpec(self.device, self.op, float(lam * self.f_ref_hz), self.n_elements, self.steps_per_period,
                          True, MAP_NEWTON_RTOL, self.full_newton), np.asarray(x, dtype=float) * self.z_scale)
                 for x, lam in items]
        return [self._scaled(v) for v in self.runner.run(tasks)]


def _mults(mu) -> list:
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(mu)]


def fem_frequency_response(device: Device, op: OperatingPoint, n_elements: int = 4,
                           steps_per_period: int = 300, freq_min_hz: float | None = None,
                           freq_max_hz: float | None = None, max_step_hz: float | None = None,
                           max_points: int = 2000, n_dominant: int = N_DOMINANT,
                           fd_step: float = FD_STEP, coupled: bool = True, runner=None) -> FrcCurve:
    """FEM FRC of p and q (beam end / g) at op (fixed v_ac (V), both biases, spin), from
    freq_min_hz to freq_max_hz (default the ROM's +-3 % range), continued upwards from the ROM
    orbit at freq_min_hz mapped onto the beam. Points: stability and the n_dominant dominant
    multipliers; special points: folds etc. (SI, as rom.frc.frequency_response). A failed start
    or step ends the curve with its stop_reason (never an exception). ``coupled``: the
    corrector of newton_picard.MapOrbitProblem (False: the 1998 scheme, to measure against).
    ``runner``: a fem.parallel.PeriodPool for the independent periods (same curve as serial)."""
    v_ac = float(op.v_ac_v)
    if int(n_elements) != n_elements or n_elements < 1:
        raise UsageError(f"n_elements = {n_elements!r}: must be an integer >= 1")
    rom = GyroscopeROM.of(device, op)
    lo_def, hi_def = default_range_hz(rom)
    f_lo, f_hi = freq_min_hz or lo_def, freq_max_hz or hi_def
    if not (0 < f_lo < f_hi):
        raise UsageError(f"frequency range [{f_lo}, {f_hi}] Hz is empty")
    orbits = rom_orbits_at(rom, f_lo, v_ac)
    if "rom-lower" not in orbits:   # an outcome: the FEM curve starts from the ROM's orbit
        return FrcCurve(v_ac, [], [], f"no ROM orbit at the start {f_lo:g} Hz to map onto the beam (the ROM FRC "
                        f"at v_ac = {v_ac:g} V does not cross it)", "newton-picard", 0.0)
    fmap0 = FemPeriodMap(device, op, f_lo, n_elements=n_elements, steps_per_period=steps_per_period, runner=runner)
    z0 = fmap0.vector_from_state(rom_state_of(rom, orbits["rom-lower"]))
    start = newton_krylov_orbit(fmap0, z0, tol=ORBIT_TOL, max_periods=ORBIT_MAX_PERIODS, multipliers=False)
    if start.outcome != "converged":
        return FrcCurve(v_ac, [], [], f"no FEM orbit at the start {f_lo} Hz: {start.outcome} "
                        f"(residual {start.residual:.3g}) {start.message}", "newton-picard", 0.0)
    z_scale = float(np.max(np.abs(start.state)))
    pmap = FemMapInFrequency(device, op, f_lo, n_elements, steps_per_period, z_scale, runner=runner)
    step = (max_step_hz or (f_hi - f_lo) / MIN_POINTS) / f_lo
    opts = ContinuationOptions(ds=step, ds_max=0.05, ds_min=1e-9, direction=1, par_min=1.0 - 1e-12,
                               par_max=f_hi / f_lo, max_dpar=step, max_steps=max_points, newton_tol=NEWTON_TOL,
                               event_newton_tol=NEWTON_TOL, event_tol=1e-6, newton_maxit=12,
                               newton_fast=6, newton_slow=10)
    br = map_continuation(pmap, start.state / z_scale, 1.0, opts, n_dominant=n_dominant, fd_step=fd_step,
                          lam_step=1e-8, central=True, coupled=coupled)
    points = [FrcPoint(float(lam * f_lo), *[float(v) for v in e[:4]], bool(s), _mults(mu))
              for lam, e, s, mu in zip(br.lam, br.extrema, br.stable, br.multipliers)]
    specials = [{"type": sp.type, "freq_hz": float(sp.par * f_lo), "vac_v": v_ac, "vdc_v": op.v_dc_sense_v,
                 "p_max": float(sp.xmax[0]), "p_min": float(sp.xmax[1]), "q_max": float(sp.xmax[2]),
                 "q_min": float(sp.xmax[3]), "multipliers": _mults(sp.multipliers)} for sp in br.special_points]
    return FrcCurve(v_ac, points, specials, br.stop_reason,
                    f"fem newton-picard ({n_elements} elements, {steps_per_period} steps/period)",
                    br.elapsed_s, br)


#: fem_fold: start this far (Hz, ROM frequency) from the ROM fold on the stable branch that ends
#: there, steps of at most FOLD_STEP_HZ (Hz)
FOLD_OFFSET_HZ = 0.5
FOLD_STEP_HZ = 0.1
#: fem_fold's event tolerance, relative to the step's arclength (see _fem_fold_run)
FOLD_EVENT_TOL = 1e-2


def rom_fold_starts(rom: GyroscopeROM, v_ac_v: float, offset_hz: float = FOLD_OFFSET_HZ,
                    rom_orbits: RomOrbitFinder | None = None) -> list[dict]:
    """Per fold of the ROM FRC at v_ac (V): ``rom_fold_hz``, ``band_side`` (+1 if the bistable
    band lies above the fold), and the ROM orbit ``x_rom`` (4,) on the stable branch that ends
    there at ``rom_start_hz`` = fold + band_side * offset_hz (shooting Newton from the curve's
    stable point next to the fold), with ``rom_mu`` its largest multiplier modulus (< 1: checked;
    a fold whose start lands elsewhere is left out)."""
    from gyroval.rom.continuation.newton_krylov import floquet_multipliers_arnoldi, flow_period_map

    finder = rom_orbits or RomOrbitFinder(rom)
    curve = finder.curve(v_ac_v)
    folds = curve.folds()
    f = curve.array("freq_hz")
    stable = np.array([pt.stable for pt in curve.points])
    problem = gyroscope_problem(rom)
    out = []
    for k in np.nonzero(stable[1:] != stable[:-1])[0]:
        if not folds:
            break
        ks = k if stable[k] else k + 1
        fold = min(folds, key=lambda sp: abs(sp["freq_hz"] - 0.5 * (f[k] + f[k + 1])))
        side = 1.0 if f[ks] > fold["freq_hz"] else -1.0
        f0 = fold["freq_hz"] + side * offset_hz
        par = rom.par(f0, v_ac_v)
        try:
            x = rom_shooting_orbit(problem, par, x_guess=np.asarray(curve.branch.x0[ks]))
        except RuntimeError:
            continue
        mu, _ = floquet_multipliers_arnoldi(flow_period_map(problem, par), x, 4, 4)
        if float(np.max(np.abs(mu))) < 1.0:
            out.append({"rom_fold_hz": float(fold["freq_hz"]), "band_side": side, "rom_start_hz": float(f0),
                        "x_rom": x, "rom_mu": float(np.max(np.abs(mu))),
                        "rom_fold_q_pp": float(fold["q_max"] - fold["q_min"])})
    return out


def fem_fold(device: Device, op: OperatingPoint, start_freq_hz: float, start: RomState, band_side: float,
             n_elements: int = 8, steps_per_period: int = 600, max_step_hz: float = FOLD_STEP_HZ,
             span_hz: float = 4 * FOLD_OFFSET_HZ, full_newton: bool = False, options: dict | None = None,
             runner=None) -> dict:
    """The FEM fold next to a stable FEM orbit at op (v_ac, biases, spin) by a short
    Newton-Picard continuation (the engine's driver, its fold event): from ``start`` (a ROM
    orbit mapped onto the beam, e.g. from :func:`rom_fold_starts`) at the FEM frequency ``start_freq_hz``, on the stable branch
    that ends at the fold (``band_side`` = +1: the bistable band lies above the fold, so the run
    goes down in frequency; -1: up), until the first unstable point past the fold or ``span_hz``.
    ``full_newton``: the maps' steps by full Newton (noise 2-7e-9 instead of up to 5e-8 where
    the absolute Newton tolerance ends them, fem.period_map; at 1 V the modified-Newton map's
    noise, 0.5-1.6e-9 at 8 elements, is below the corrector tolerance NEWTON_TOL: the
    same 2-element fold to 5e-5 Hz with either). A run on the modified-Newton map that ends
    without a fold is repeated once on the full-Newton map (``full_newton`` in the result says
    which one located it). ``options``: ContinuationOptions fields to override. ``runner``: a
    fem.parallel.PeriodPool for the independent periods (the same fold as serial).

    Returns a dict: ``outcome`` "fold" or "no-fold" (with ``message``); ``freq_hz`` (FEM Hz),
    ``q_pp``, ``p_pp`` (/ g), ``mu_max`` at the fold, ``points``, ``periods`` (one-period integrations),
    ``wall_s``, ``n_elements``, ``steps_per_period``."""
    if band_side not in (1, -1):
        raise UsageError(f"band_side = {band_side!r}: must be +1 or -1")
    out = _fem_fold_run(device, op, start_freq_hz, start, band_side, n_elements, steps_per_period, max_step_hz,
                        span_hz, full_newton, options, runner)
    if out["outcome"] != "fold" and not full_newton:
        # at 2 elements, 600 steps (upper fold) the corrector diverges at the start on the
        # modified-Newton map's noise; the full-Newton map (noise 2-7e-9) is the remedy, as for orbits
        again = _fem_fold_run(device, op, start_freq_hz, start, band_side, n_elements, steps_per_period,
                              max_step_hz, span_hz, True, options, runner)
        again.update(periods=again["periods"] + out["periods"], wall_s=again["wall_s"] + out["wall_s"],
                     message=f"{again['message']} (full Newton; modified Newton: {out['message']})")
        out = again
    return out


def _fem_fold_run(device, op, start_freq_hz, start, band_side, n_elements, steps_per_period, max_step_hz,
                  span_hz, full_newton, options, runner=None) -> dict:
    """One fem_fold attempt on the modified- or full-Newton map (arguments as fem_fold)."""
    t0 = time.perf_counter()
    out = {"outcome": "no-fold", "freq_hz": None, "q_pp": None, "p_pp": None, "mu_max": None, "points": 0, "periods": 0,
           "n_elements": int(n_elements), "steps_per_period": int(steps_per_period),
           "start_freq_hz": float(start_freq_hz), "message": "", "full_newton": bool(full_newton)}
    fmap0 = FemPeriodMap(device, op, start_freq_hz, n_elements=n_elements,
                         steps_per_period=steps_per_period, full_newton=full_newton, runner=runner)
    res = newton_krylov_orbit(fmap0, fmap0.vector_from_state(start), tol=ORBIT_TOL, max_periods=ORBIT_MAX_PERIODS,
                              multipliers=False)
    out["periods"] = res.periods_integrated
    if res.outcome != "converged":
        out.update(message=f"start orbit {res.outcome} (residual {res.residual:.3g})", wall_s=time.perf_counter() - t0)
        return out
    z_scale = float(np.max(np.abs(res.state)))
    pmap = FemMapInFrequency(device, op, start_freq_hz, n_elements, steps_per_period, z_scale,
                             full_newton=full_newton, runner=runner)
    step, span = max_step_hz / start_freq_hz, span_hz / start_freq_hz
    lo, hi = (1.0 - span, 1.0 + 1e-12) if band_side > 0 else (1.0 - 1e-12, 1.0 + span)
    # ds starts at ds_max, capped by max_dpar through the tangent (driver.StepSize.capped). Event
    # tolerance 1e-2 of the step (of its arclength): at a fold lam(sigma) is quadratic in sigma, so
    # the frequency error is ~1e-4 of the step's 0.1 Hz at most (docs/fem-model.md, "FEM folds by
    # a short continuation")
    opts = ContinuationOptions(**{**dict(ds=0.05, ds_max=0.05, ds_min=1e-9, direction=-int(band_side), par_min=lo,
                                         par_max=hi, max_dpar=step, max_steps=60, newton_tol=NEWTON_TOL,
                                         event_newton_tol=NEWTON_TOL, event_tol=FOLD_EVENT_TOL, newton_maxit=12,
                                         newton_fast=6, newton_slow=10,
                                         stop=lambda info: None if info.stable else "first unstable point past "
                                                                                    "the fold"),
                                  **(options or {})})
    br = map_continuation(pmap, res.state / z_scale, 1.0, opts, n_dominant=N_DOMINANT, fd_step=FD_STEP,
                          lam_step=1e-8, central=True)
    out.update(points=len(br.lam), periods=out["periods"] + br.evaluations, message=br.stop_reason)
    folds = br.folds()
    if folds:
        sp = folds[0]
        out.update(outcome="fold", freq_hz=float(sp.par * start_freq_hz), q_pp=float(sp.xmax[2] - sp.xmax[3]),
                   p_pp=float(sp.xmax[0] - sp.xmax[1]),
                   mu_max=float(np.max(np.abs(sp.multipliers))))
    out["wall_s"] = time.perf_counter() - t0
    return out
