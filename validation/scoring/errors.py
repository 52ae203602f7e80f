"""ROM against FEM: the error of an orbit's extrema, relative differences, which branch a FEM
run settled on and how it left an unstable orbit (docs/validation.md).

Relative errors of an orbit extremum x (p_max, p_min, q_max or q_min) are taken against the
ROM orbit's scale for that coordinate, s = max(|x_max|, |x_min|, x_max - x_min): extrema
that sit near zero (p_min off resonance) would otherwise make a small absolute error look
huge.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from gyroval.validation.models import EXTREMA




def orbit_scale(ext: dict, coord: str) -> float:
    hi, lo = ext[f"{coord}_max"], ext[f"{coord}_min"]
    return max(abs(hi), abs(lo), hi - lo, 1e-300)


def max_abs(values: Iterable[float | None]) -> float | None:
    """Largest |v| of ``values``; None (a missing metric) if there are none or if any is missing
    or not finite: a maximum never silently drops a point."""
    vals = list(values)
    if not vals or any(v is None or not math.isfinite(v) for v in vals):
        return None
    return max(abs(v) for v in vals)


def extrema_errors(fem: dict, rom: dict) -> dict:
    """Absolute and relative (to the ROM orbit's scale) errors FEM - ROM of the four extrema;
    ``max_rel`` is None unless all four are defined (:func:`max_abs`)."""
    out = {}
    for key in EXTREMA:
        f, r = fem.get(key), rom.get(key)
        if f is None or r is None or not (math.isfinite(f) and math.isfinite(r)):
            out[key] = {"abs": None, "rel": None}
            continue
        d = f - r
        out[key] = {"abs": d, "rel": d / orbit_scale(rom, key[0])}
    out["max_rel"] = max_abs(out[k]["rel"] for k in EXTREMA)
    return out


def rel_diff(a: float | None, b: float | None) -> float | None:
    """a / b - 1, or None where either is missing or not finite or b is 0 (a missing value,
    never a silent number)."""
    ok = a is not None and b is not None and math.isfinite(a) and math.isfinite(b) and b != 0
    return float(a / b - 1) if ok else None


def stable_orbits_at(curve, freq_hz: float) -> list[dict]:
    """ROM stable orbits at ``freq_hz`` (linear interpolation between neighbouring stable points)."""
    pts = curve.points
    out = []
    for a, b in zip(pts, pts[1:]):
        if a.stable and b.stable and (a.freq_hz - freq_hz) * (b.freq_hz - freq_hz) <= 0 and a.freq_hz != b.freq_hz:
            w = (freq_hz - a.freq_hz) / (b.freq_hz - a.freq_hz)
            cand = {k: (1 - w) * getattr(a, k) + w * getattr(b, k) for k in EXTREMA}
            # a point exactly at freq_hz ends one segment and starts the next: count it once
            if not any(abs(c["q_max"] - cand["q_max"]) <= 1e-9 * (abs(c["q_max"]) + 1e-12) for c in out):
                out.append(cand)
    return out


def settled_branch(curve, freq_hz: float, fem: dict) -> str:
    """Which ROM stable branch the FEM orbit is on at ``freq_hz``: "lower"/"upper" where two
    coexist (by q amplitude), "single" where one exists, "none" without a final orbit (pull-in,
    failure). A run that hit its period limit (a periodic-orbit solve that did not converge) is
    classified by its last orbit."""
    if fem.get("outcome") not in ("steady", "converged", "not-converged") or fem.get("q_max") is None:
        return "none"
    cands = sorted(stable_orbits_at(curve, freq_hz), key=lambda d: d["q_max"] - d["q_min"])
    if len(cands) <= 1:
        return "single" if cands else "none"
    amp = fem["q_max"] - fem["q_min"]
    k = int(np.argmin([abs(amp - (c["q_max"] - c["q_min"])) for c in cands]))
    return "lower" if k == 0 else "upper" if k == len(cands) - 1 else f"middle-{k}"


#: an unstable start has left its orbit once the FEM's q amplitude differs from the ROM
#: orbit's by this much (relative): the stable orbits at the same frequency differ from it by
#: ~0.1-0.2, the FEM-ROM model difference on stable orbits is <= 1e-3
LEFT_REL = 1e-2


#: the departure fit carries its saturation term only where the deviation in its window reaches
#: this (1 V, 34 669 Hz: with the term +0.2 % against the FEM multiplier over a window reaching
#: 2e-2, without -1.8 %; over one reaching 1.1e-3, the quick run's, without -0.3 %, with +10 %)
SATURATION_FIT_REL = 5e-3


def departure_periods(multiplier: float, start_rel: float = 3e-4, end_rel: float = 0.3) -> float:
    """Periods for a deviation along the unstable direction to grow from ``start_rel`` (the
    FEM-ROM mismatch that seeds it) to ``end_rel`` at the ROM's multiplier (inf if <= 1)."""
    return math.log(end_rel / start_rel) / math.log(multiplier) if multiplier > 1.0 else math.inf


def unstable_departure(q_pp: list[float], rom_q_pp: float, multiplier: float, fem_outcome: str,
                       branch: str, curve=None, freq_hz: float | None = None,
                       stable_decay: float | None = None, orbit_q_pp: float | None = None) -> dict:
    """What an FEM run started on an unstable ROM orbit did (docs/validation.md).

    ``q_pp``: the FEM's q peak-to-peak amplitude per period; ``rom_q_pp``: the unstable ROM
    orbit's. Near the orbit the deviation grows as g^k along the unstable direction; the
    per-period change A_{k+1} - A_k (which cancels the constant FEM-ROM offset) is fitted over
    the exponential phase, where the relative deviation d_k = |A_k / A_ROM - 1| lies between 3 x
    its initial value and 2e-2. With ``stable_decay`` (the largest modulus r_s < 1 of the orbit's
    other multipliers, the ROM's) the phase starts only once the stable components of the start
    error have decayed by 10 (k >= ln 0.1 / ln r_s), and the fit carries the first nonlinear term
    of the departure: log |A_{k+1} - A_k| = a + k log g + b S_k, S_k = sum_{j<=k} (A_j - A*) / A_ROM
    (a quadratic term in the map along the unstable direction makes the per-period growth
    g + c (A_k - A*), A* the amplitude of the orbit it leaves: ``orbit_q_pp`` when given, else
    the run's first period A_0; a reference off by dA biases log g by c dA, so a start
    deliberately away from the orbit needs the orbit's) where the window's deviation reaches SATURATION_FIT_REL (below, S_k is
    nearly proportional to k and the term only adds noise); without ``stable_decay``, the plain
    fit a + k log g over the whole window. Verdicts: "left to <branch>"
    (steady on a stable branch at least LEFT_REL away), "leaving toward <branch>" (d beyond
    LEFT_REL and still moving: the branch on the side it moves to), "not left" otherwise."""
    a = np.asarray(q_pp, dtype=float)
    out = {"rom_multiplier": multiplier, "growth_per_period": None, "verdict": "not left", "toward": None,
           "final_deviation": None}
    if a.size == 0 or not np.all(np.isfinite(a)) or rom_q_pp <= 0:
        return out
    d = np.abs(a / rom_q_pp - 1.0)
    out["final_deviation"] = float(d[-1])
    d0 = max(float(np.median(d[:10])), 1e-12)
    da = np.abs(np.diff(a))
    k = np.nonzero((d[1:] > 3 * d0) & (d[1:] < 2e-2) & (da > 0))[0]
    decayed = stable_decay is not None and 0.0 < stable_decay < 1.0
    if decayed:
        k = k[k >= math.log(0.1) / math.log(stable_decay)]
    if k.size >= 20 and decayed and d[k[-1] + 1] > SATURATION_FIT_REL:
        ref = orbit_q_pp if orbit_q_pp is not None and math.isfinite(orbit_q_pp) and orbit_q_pp > 0 else a[0]
        s_k = np.cumsum(a - ref) / rom_q_pp
        coef = np.linalg.lstsq(np.c_[np.ones(k.size), k, s_k[k]], np.log(da[k]), rcond=None)[0]
        out["growth_per_period"] = float(math.exp(coef[1]))
    elif k.size >= 20:
        out["growth_per_period"] = float(math.exp(np.polyfit(k, np.log(da[k]), 1)[0]))
    if d[-1] < LEFT_REL:
        return out
    if fem_outcome == "steady":
        out["toward"] = branch
        out["verdict"] = f"left to {branch}"
        return out
    # still moving: the stable orbit on the side it moves to (the unstable orbit of a fold pair
    # lies between the lower and the upper branch in amplitude)
    bigger = a[-1] > rom_q_pp
    n_stable = len(stable_orbits_at(curve, freq_hz)) if curve is not None and freq_hz is not None else 0
    out["toward"] = ("upper" if bigger else "lower") if n_stable >= 2 else (
        "larger amplitude" if bigger else "smaller amplitude")
    out["verdict"] = f"leaving toward {out['toward']}"
    return out


#: outcomes of a FEM (or ROM) run that ended on its orbit: a settled transient, a converged orbit
SETTLED = ("steady", "converged")
