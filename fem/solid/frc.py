"""Frequency response of the reduced solid: its periodic orbits continued in the drive
frequency by the engine's Newton-Picard pseudo-arclength continuation
(rom.continuation.newton_picard.map_continuation), on the solid's one-period map, as
gyroval.fem.frc does for the beam (docs/solid-model.md, "Frequency response").

lam = freq_hz / f_lo, x = z / z_scale (z the SolidPeriodMap vector, one exudyn system per
frequency, the last few kept); started from the ROM's lower orbit at equal detuning (or, where
that frequency lies below the ROM FRC's range, the ROM's linear response), converged by
Newton-Krylov. The result is a rom.frc.FrcCurve (the ROM's schema).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from gyroval.fem.frc import FD_STEP, MIN_POINTS, NEWTON_TOL, N_DOMINANT
from gyroval.rom.continuation import ContinuationOptions
from gyroval.rom.continuation.newton_picard import map_continuation
from gyroval.rom.errors import UsageError
from gyroval.rom.frc import FrcCurve, FrcPoint, default_range_hz
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.orbit import ORBIT_MAX_PERIODS, ORBIT_TOL

from .dynamics import orbit, start_vector
from .orbit_solver import linear_monodromy
from .period_map import SolidMapValue


class SolidMapInFrequency:
    """P(x, lam) of the solid for the engine (fem.frc.FemMapInFrequency's scaling)."""

    def __init__(self, model, op, f_ref_hz: float, z_scale: float, keep: int = 4):
        self.model, self.op, self.f_ref_hz, self.z_scale, self.keep = model, op, float(f_ref_hz), float(z_scale), keep
        self._maps: OrderedDict = OrderedDict()
        self.evaluations = 0

    def period_map(self, freq_hz: float):
        key = float(freq_hz)
        if key not in self._maps:
            self._maps[key] = self.model._map(self.op, key)
            while len(self._maps) > self.keep:
                self._maps.popitem(last=False)
        self._maps.move_to_end(key)
        return self._maps[key]

    def __call__(self, x: np.ndarray, lam: float) -> SolidMapValue:
        self.evaluations += 1
        v = self.period_map(lam * self.f_ref_hz)(np.asarray(x, dtype=float) * self.z_scale)
        if v.state is None:
            return v
        return SolidMapValue(v.state / self.z_scale, v.extrema, v.outcome, v.modal, v.message, v.wall_s)


def _start_state(model, op, freq_hz: float):
    """The solid's start at freq_hz: the ROM's lower orbit at equal detuning, or, where the
    detuned frequency lies outside the ROM's FRC (the solid's resonance above the ROM's, at the
    low end of the range), the ROM's linear response at freq_hz (off resonance the two agree to
    the ROM's nonlinearity)."""
    try:
        return model._start(op, freq_hz, "rom-lower", None)[0]
    except UsageError:
        return model._start(op, freq_hz, "linear", None)[0]


def solid_frequency_response(model, op, freq_min_hz: float | None = None, freq_max_hz: float | None = None,
                             max_points: int = 2000) -> FrcCurve:
    """The solid's FRC of p, q (beam end / g) at op (v_ac, biases, spin) from freq_min_hz to
    freq_max_hz (default the ROM's +-3 % range), continued upwards from _start_state; a failed
    start ends the curve with its stop reason (never an exception)."""
    rom = GyroscopeROM.of(model.device, op)
    lo_def, hi_def = default_range_hz(rom)
    f_lo, f_hi = freq_min_hz or lo_def, freq_max_hz or hi_def
    if not (0 < f_lo < f_hi):
        raise ValueError(f"frequency range [{f_lo}, {f_hi}] Hz is empty")
    fmap0 = model._map(op, f_lo)
    state = _start_state(model, op, f_lo)
    static = model._static(op)
    m_lin = linear_monodromy(fmap0, model.device, op, static) if static.stable else None
    start = orbit(fmap0, start_vector(fmap0, state), ORBIT_TOL, ORBIT_MAX_PERIODS, m_lin)
    if start.outcome != "converged":
        return FrcCurve(op.v_ac_v, [], [], f"no solid orbit at the start {f_lo} Hz: {start.outcome} "
                        f"(residual {start.residual:.3g}) {start.message}", "newton-picard", 0.0)
    z_scale = float(np.max(np.abs(start.state)))
    pmap = SolidMapInFrequency(model, op, f_lo, z_scale)
    step = (f_hi - f_lo) / MIN_POINTS / f_lo
    opts = ContinuationOptions(ds=step, ds_max=0.05, ds_min=1e-9, direction=1, par_min=1.0 - 1e-12,
                               par_max=f_hi / f_lo, max_dpar=step, max_steps=max_points, newton_tol=NEWTON_TOL,
                               event_newton_tol=NEWTON_TOL, event_tol=1e-6, newton_maxit=12,
                               newton_fast=6, newton_slow=10)
    br = map_continuation(pmap, start.state / z_scale, 1.0, opts, n_dominant=min(N_DOMINANT, fmap0.dim),
                          fd_step=FD_STEP, lam_step=1e-8, central=True)
    points = [FrcPoint(float(lam * f_lo), *[float(v) for v in e[:4]], bool(s),
                       [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(mu)])
              for lam, e, s, mu in zip(br.lam, br.extrema, br.stable, br.multipliers)]
    specials = [{"type": sp.type, "freq_hz": float(sp.par * f_lo), "vac_v": op.v_ac_v, "vdc_v": op.v_dc_sense_v,
                 "p_max": float(sp.xmax[0]), "p_min": float(sp.xmax[1]), "q_max": float(sp.xmax[2]),
                 "q_min": float(sp.xmax[3]),
                 "multipliers": [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(sp.multipliers)]}
                for sp in br.special_points]
    s = model.solid_settings
    return FrcCurve(op.v_ac_v, points, specials, br.stop_reason,
                    f"solid newton-picard (mesh {s.mesh_size_m:g} m, order {s.order}, {s.solid_modes} modes, "
                    f"{model.steps_per_period} steps/period)", br.elapsed_s, br)
