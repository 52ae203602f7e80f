"""Beam-element convergence of the nonlinear response: the FEM fold
frequencies and the peak drive amplitude at a drive level against the number of elements.

Per mesh n (same steps per period for all, so the integrator's error is common to them):

* the two folds of the bistable band, each located by a short Newton-Picard continuation of
  FEM orbits (fem.frc.fem_fold, the driver's fold event), started from the stable ROM orbit
  fem.frc.FOLD_OFFSET_HZ before the ROM fold (fem.frc.rom_fold_starts) at equal detuning,
  f / ratio with ratio = f_drive,ROM / f_drive,FEM(n) (linear frequencies at Omega = 0 about
  V_DC, fem.eigen.modes);
* the peak drive amplitude (q_max - q_min) / 2 (/ g): FEM orbits (fem.orbit.periodic_orbit,
  upper branch) at the ROM's amplitude peak (:func:`rom_peak`) and PEAK_OFFSETS_HZ around it
  (equal detuning); the vertex of the parabola through them (the amplitude is flat at the
  peak: a frequency error e of the vertex changes it by ~A'' e^2 / 2).

The error of a mesh is its value minus the finest mesh's; the observed rate is the
least-squares slope of log|error| on log h over the coarser meshes (fem.convergence.observed_rate,
the approach of scikit-fem's convergence tests).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM

from .convergence import observed_rate
from .eigen import modes
from .frc import fem_fold, rom_fold_starts
from .orbit import RomOrbitFinder, periodic_orbit, rom_state_of

__all__ = ["FoldRow", "fold_study", "fold_rates", "rom_peak", "PEAK_OFFSETS_HZ"]

#: FEM orbits for the amplitude peak: at the ROM peak and this far (Hz) on both sides
PEAK_OFFSETS_HZ = (-1.0, 0.0, 1.0)


@dataclass(frozen=True)
class FoldRow:
    """One mesh: fold frequencies (FEM Hz, lower first; None if not located), the q
    peak-to-peak at each fold (/ g), the peak drive amplitude (/ g) and its frequency (Hz),
    ratio f_drive,ROM / f_drive,FEM, periods integrated and wall time (s)."""

    n_elements: int
    steps_per_period: int
    fold1_hz: float | None
    fold2_hz: float | None
    fold1_q_pp: float | None
    fold2_q_pp: float | None
    peak_drive_amplitude: float | None
    peak_freq_hz: float | None
    freq_ratio_rom_over_fem: float
    periods: int
    wall_s: float


def rom_peak(finder: RomOrbitFinder, v_ac_v: float) -> tuple[float, float]:
    """(frequency Hz, drive amplitude / g) of the ROM's drive-amplitude peak on its FRC: the
    curve's largest q peak-to-peak refined by a bounded scalar search over ROM orbits (shooting,
    upper branch) between its neighbours (to 1e-3 Hz)."""
    from scipy.optimize import minimize_scalar

    from gyroval.rom.continuation import Shooting
    from gyroval.rom.frc import gyroscope_problem

    curve = finder.curve(v_ac_v)
    f = curve.array("freq_hz")
    i = int(np.argmax(curve.array("q_max") - curve.array("q_min")))
    rom, problem, sh = finder.rom, gyroscope_problem(finder.rom), Shooting()

    def neg_amp(fr: float) -> float:
        x = finder.at(fr, v_ac_v)["rom-upper"]
        par = rom.par(fr, v_ac_v)
        mx, mn = sh.extrema(problem, sh.unknowns_from_orbit(problem, x, par), par)
        return -0.5 * float(mx[1] - mn[1])

    lo, hi = sorted((f[max(i - 1, 0)], f[min(i + 1, len(f) - 1)]))
    r = minimize_scalar(neg_amp, bounds=(lo, hi), method="bounded", options={"xatol": 1e-3})
    return float(r.x), -float(r.fun)


def _peak(device: Device, op: OperatingPoint, ratio: float, n: int, steps: int, finder: RomOrbitFinder,
          f_peak_rom: float):
    """(amplitude, frequency Hz, periods) of the FEM drive-amplitude peak on the upper branch:
    the vertex of the parabola through FEM orbits at (f_peak_rom + PEAK_OFFSETS_HZ) / ratio."""
    amps, freqs, periods = [], [], 0
    for off in PEAK_OFFSETS_HZ:
        f = (f_peak_rom + off) / ratio
        o = periodic_orbit(device, op, f, n_elements=n, start="rom-upper", steps_per_period=steps,
                           rom_orbits=finder)
        periods += o.periods_integrated
        if o.outcome == "converged":
            amps.append(0.5 * (o.q_max - o.q_min))
            freqs.append(f)
    if len(amps) < 3:
        return None, None, periods
    c2, c1, c0 = np.polyfit(np.array(freqs) - freqs[1], amps, 2)
    if c2 >= 0:
        return None, None, periods
    return float(c0 - c1**2 / (4 * c2)), float(freqs[1] - c1 / (2 * c2)), periods


def fold_study(device: Device, op: OperatingPoint, elements=(2, 4, 8, 16), steps_per_period: int = 600,
               progress=None, folds: bool = True) -> list[FoldRow]:
    """FoldRow per mesh (module docstring) at op (v_ac, biases, spin). ``progress``: optional callable(str) per mesh;
    ``folds=False``: the peak amplitude only (fold fields None; a cheap check)."""
    v_ac_v = op.v_ac_v
    rom = GyroscopeROM.of(device, op)
    finder = RomOrbitFinder(rom)
    starts = sorted(rom_fold_starts(rom, v_ac_v, rom_orbits=finder), key=lambda s: s["rom_fold_hz"])
    op0 = op.replace(omega_rad_s=0.0)
    rom0 = GyroscopeROM.of(device, op0)
    rom_drive = linear_frequencies(rom0.params, rom0)["drive_hz"]
    f_peak_rom, _ = rom_peak(finder, v_ac_v)
    rows = []
    for n in elements:
        t0 = time.perf_counter()
        ratio = rom_drive / modes(device, op0, n_elements=n).drive_hz
        found, periods = [], 0
        for st in starts if folds else []:
            r = fem_fold(device, op, st["rom_start_hz"] / ratio, rom_state_of(rom, st["x_rom"]),
                         int(st["band_side"]), n_elements=n, steps_per_period=steps_per_period)
            periods += r["periods"]
            found.append(r if r["outcome"] == "fold" else None)
        found += [None] * (2 - len(found))
        amp, f_amp, pp = _peak(device, op, ratio, n, steps_per_period, finder, f_peak_rom)
        row = FoldRow(n, steps_per_period, *[f and f["freq_hz"] for f in found[:2]],
                      *[f and f["q_pp"] for f in found[:2]], amp, f_amp, ratio, periods + pp,
                      time.perf_counter() - t0)
        rows.append(row)
        if progress is not None:
            progress(f"{n} elements: {asdict(row)}")
    return rows


def fold_rates(rows: list[FoldRow]) -> dict[str, dict]:
    """Per quantity (fold1_hz, fold2_hz, peak_drive_amplitude): the errors of the coarser meshes
    against the finest (``errors``, by n), and the observed rate (slope of log|error| on log h;
    None with fewer than two nonzero errors)."""
    rows = sorted(rows, key=lambda r: r.n_elements)
    finest = rows[-1]
    out = {}
    for key in ("fold1_hz", "fold2_hz", "peak_drive_amplitude"):
        ref = getattr(finest, key)
        pairs = [(r.n_elements, getattr(r, key)) for r in rows[:-1]]
        pairs = [(n, v - ref) for n, v in pairs if v is not None and ref is not None]
        rate = None
        if len(pairs) >= 2 and all(e != 0 for _, e in pairs):
            h = 1.0 / np.array([n for n, _ in pairs], float)
            rate = float(observed_rate(h, np.abs([e for _, e in pairs]), floor=0.0))
            rate = rate if math.isfinite(rate) else None
        out[key] = {"reference_elements": finest.n_elements, "errors": {str(n): e for n, e in pairs}, "rate": rate}
    return out
