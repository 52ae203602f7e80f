"""Mode matching by electrostatic tuning: the ROM's first sense and drive frequencies against
one electrode's DC bias with the other held (section 7's linear frequencies with a bias per
electrode, rom.frequencies.linear_frequencies), the split, and the bias that matches the modes.

The electrostatic negative stiffness 2 nu V^2 phiY^2 / (1 - u)^3 softens only the plane of its
electrode, so the plane that is stiffer at equal biases (the drive on the default device, by
8.6 Hz) needs the larger bias. At Omega = 0 the matching bias is the root of f_drive - f_sense
(Brent); spinning, the gyroscopic coupling keeps the two frequencies apart (they veer), and
the matching bias is the one of the smallest split (bounded scalar minimisation around the
crossing of the uncoupled frequencies), ``min_split_hz`` that split.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .errors import UsageError
from .frequencies import linear_frequencies
from .model import GyroscopeROM

SWEEPS = ("sense", "drive")
#: Brent tolerance of the matching bias, V (the split changes by ~70 Hz/V on the default device)
BIAS_XTOL_V = 1e-9


@dataclass
class TunePoint:
    vdc_sense_v: float
    vdc_drive_v: float
    sense_hz: float          # coupled (gyroscopic) first frequencies, each nearer its plane's
    drive_hz: float
    split_hz: float          # drive_hz - sense_hz (signed: > 0 while the drive is the stiffer)


@dataclass
class TuneResult:
    sweep: str
    held_vdc_v: float
    points: list[TunePoint]
    matching_vdc_v: float    # NaN when the modes do not cross within the sweep
    min_split_hz: float      # |split| there (0 at Omega = 0); NaN without a match
    message: str = ""

    def to_dict(self) -> dict:
        return asdict(self)     # points as dicts


def held_bias_v(rom: GyroscopeROM, sweep: str) -> float:
    """The held electrode's bias (V): the drive bias when the sense one is swept, else the sense bias."""
    return rom.params.v_dc_drive_v if sweep == "sense" else rom.params.v_dc_v


def biases(rom: GyroscopeROM, sweep: str, v: float) -> tuple[float, float]:
    """(sense, drive) biases with the swept electrode at v and the other at its own bias."""
    held = held_bias_v(rom, sweep)
    return (v, held) if sweep == "sense" else (held, v)


def frequencies_at(rom: GyroscopeROM, sweep: str, v: float) -> dict[str, float]:
    """linear_frequencies with the swept electrode at v (V)."""
    vs, vd = biases(rom, sweep, v)
    return linear_frequencies(rom.params.replace(v_dc_v=vs, v_dc_drive_v=vd), rom)


def _point(rom: GyroscopeROM, sweep: str, v: float) -> TunePoint:
    f = frequencies_at(rom, sweep, v)
    vs, vd = biases(rom, sweep, v)
    return TunePoint(vs, vd, f["sense_hz"], f["drive_hz"], f["drive_hz"] - f["sense_hz"])


def matching_bias(difference, v_lo: float, v_hi: float) -> float | None:
    """Root of ``difference(v)`` (a signed frequency difference, Hz) in [v_lo, v_hi]; None if it
    has one sign at both ends."""
    a, b = difference(v_lo), difference(v_hi)
    if a * b > 0:
        return None
    return float(brentq(difference, v_lo, v_hi, xtol=BIAS_XTOL_V, rtol=4 * np.finfo(float).eps))


def tune(rom: GyroscopeROM, sweep: str = "drive", v_from: float | None = None, v_to: float | None = None,
         n_points: int = 41) -> TuneResult:
    """Sweep one bias over [v_from, v_to] (default 0.9 .. 1.1 of the held bias) with the other
    electrode at its own bias (held_bias_v)."""
    if sweep not in SWEEPS:
        raise UsageError(f"--sweep = {sweep!r}: must be one of {', '.join(SWEEPS)}")
    v0 = held_bias_v(rom, sweep)
    lo = 0.9 * v0 if v_from is None else float(v_from)
    hi = 1.1 * v0 if v_to is None else float(v_to)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
        raise UsageError(f"--vdc-from = {lo!r}, --vdc-to = {hi!r}: need 0 <= from < to (V)")
    if not 2 <= n_points <= 2001:
        raise UsageError(f"n_points = {n_points!r}: must be in [2, 2001]")
    points, note = [], ""
    for v in np.linspace(lo, hi, n_points):
        try:
            points.append(_point(rom, sweep, float(v)))
        except UsageError as exc:   # no stable static equilibrium: the sweep ends (an outcome)
            note = f"the sweep ends at {v:g} V: {exc}"
            break
    if not points:
        return TuneResult(sweep, v0, [], float("nan"), float("nan"), note)
    hi = getattr(points[-1], f"vdc_{sweep}_v")

    def uncoupled_difference(v: float) -> float:
        f = frequencies_at(rom, sweep, v)
        return f["drive_uncoupled_hz"] - f["sense_uncoupled_hz"]

    cross = matching_bias(uncoupled_difference, lo, hi)
    if cross is None:
        return TuneResult(sweep, v0, points, float("nan"), float("nan"),
                          "; ".join(x for x in (f"the modes do not cross for a {sweep} bias in [{lo:g}, {hi:g}] V",
                                                note) if x))
    if rom.coeffs.omega == 0.0:
        return TuneResult(sweep, v0, points, cross, 0.0, note)
    width = 0.02 * (hi - lo)

    def split(v: float) -> float:
        f = frequencies_at(rom, sweep, v)
        return abs(f["drive_hz"] - f["sense_hz"])

    res = minimize_scalar(split, bounds=(max(lo, cross - width), min(hi, cross + width)), method="bounded",
                          options={"xatol": BIAS_XTOL_V})
    return TuneResult(sweep, v0, points, float(res.x), float(res.fun), note)
