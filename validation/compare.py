"""ROM against FEM: which continuation points to check, and the error metrics (docs/validation.md).

Relative errors of an orbit extremum x (p_max, p_min, q_max or q_min) are taken against the
ROM orbit's scale for that coordinate, s = max(|x_max|, |x_min|, x_max - x_min): extrema
that sit near zero (p_min off resonance) would otherwise make a small absolute error look
huge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

EXTREMA = ("p_max", "p_min", "q_max", "q_min")


@dataclass(frozen=True)
class CheckPoint:
    """A ROM continuation point chosen for an FEM check (SI; state in ROM units at t = 0)."""

    index: int            # point index on the branch
    freq_hz: float
    stable: bool
    role: str             # "arclength", "near-fold", "bistable-lower", "bistable-upper", "unstable"
    rom: dict             # p_max, p_min, q_max, q_min
    x0: tuple             # (p, q, dp/dt_hat, dq/dt_hat) at the start of a forcing period
    multiplier: float = float("nan")   # largest Floquet multiplier modulus of the ROM orbit


def _arclength(curve) -> np.ndarray:
    f = curve.array("freq_hz")
    q = curve.array("q_max") - curve.array("q_min")
    fs = (f - f.min()) / max(np.ptp(f), 1e-300)
    qs = (q - q.min()) / max(np.ptp(q), 1e-300)
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(fs), np.diff(qs)))])


def select_points(curve, n_points: int = 10) -> list[CheckPoint]:
    """``n_points`` spread by arclength (in frequency and amplitude, both normalised), plus,
    where the curve folds: the stable points next to each fold, both stable branches at the
    middle of the bistable band, and the middle of the unstable segment."""
    if n_points < 2:
        raise ValueError(f"n_points = {n_points}: must be >= 2")
    pts = curve.points
    if not pts:  # no orbit reachable (the curve's stop_reason says why): nothing to check
        return []
    s = _arclength(curve)
    chosen: dict[int, str] = {}
    for target in np.linspace(0.0, s[-1], n_points):
        chosen.setdefault(int(np.argmin(np.abs(s - target))), "arclength")
    stable = np.array([p.stable for p in pts])
    folds = curve.folds()
    if folds:
        # stable neighbours of each stability change (= next to a fold)
        for k in np.nonzero(stable[1:] != stable[:-1])[0]:
            i = k if stable[k] else k + 1
            chosen[i] = "near-fold"
        unstable = np.nonzero(~stable)[0]
        if unstable.size:
            chosen[int(unstable[unstable.size // 2])] = "unstable"
        f_lo, f_hi = sorted(sp["freq_hz"] for sp in folds)[:2] if len(folds) >= 2 else (folds[0]["freq_hz"],) * 2
        f_mid = 0.5 * (f_lo + f_hi)
        freqs = curve.array("freq_hz")
        inside = [i for i in range(len(pts)) if stable[i] and f_lo < freqs[i] < f_hi]
        if inside:
            qmax = curve.array("q_max")
            lower = [i for i in inside if qmax[i] <= np.median(qmax[inside])] or inside
            upper = [i for i in inside if qmax[i] > np.median(qmax[inside])] or inside
            for group, role in ((lower, "bistable-lower"), (upper, "bistable-upper")):
                chosen[min(group, key=lambda i: abs(freqs[i] - f_mid))] = role
    branch = curve.branch
    out = []
    for i in sorted(chosen):
        p = pts[i]
        mu = max((float(np.hypot(*m)) for m in p.multipliers), default=float("nan"))
        out.append(CheckPoint(i, p.freq_hz, p.stable, chosen[i],
                              {k: getattr(p, k) for k in EXTREMA}, tuple(float(v) for v in branch.x0[i]), mu))
    return out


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


def departure_periods(multiplier: float, start_rel: float = 3e-4, end_rel: float = 0.3) -> float:
    """Periods for a deviation along the unstable direction to grow from ``start_rel`` (the
    FEM-ROM mismatch that seeds it) to ``end_rel`` at the ROM's multiplier (inf if <= 1)."""
    return math.log(end_rel / start_rel) / math.log(multiplier) if multiplier > 1.0 else math.inf


def unstable_departure(q_pp: list[float], rom_q_pp: float, multiplier: float, fem_outcome: str,
                       branch: str, curve=None, freq_hz: float | None = None) -> dict:
    """What an FEM run started on an unstable ROM orbit did (docs/validation.md).

    ``q_pp``: the FEM's q peak-to-peak amplitude per period; ``rom_q_pp``: the unstable ROM
    orbit's. Near the orbit the deviation grows as g^k along the unstable direction; the
    per-period change A_{k+1} - A_k (which cancels the constant FEM-ROM offset) is fitted by
    log |A_{k+1} - A_k| = a + k log g over the exponential phase, where the relative deviation
    d_k = |A_k / A_ROM - 1| lies between 3 x its initial value and 2e-2 (beyond, the nonlinear
    saturation slows it). g is compared with the ROM orbit's unstable multiplier (measured at
    1 V, 34 669 Hz, 8 elements: g = 1.00460 vs ROM 1.00464). Verdicts: "left to <branch>"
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
    if k.size >= 20:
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


#: frequencies (Hz, into the bistable band) at which orbits on both sides of a fold locate it:
#: the fold's multiplier mu - 1 grows as sqrt(distance), ~1e-3 at 0.2 Hz at 1 V (ROM), where
#: Newton at fixed frequency is still well conditioned (at 0.03 Hz, mu = 1.00035, the FEM
#: Newton-Krylov orbit stalled at residual 1.5e-5, measured). The fit's own error, the same fit
#: on ROM orbits at the same probes against the ROM's continuation fold, is a report metric
#: (frc.fold<i>_fit_method_error_hz).
FOLD_PROBE_OFFSETS_HZ = (0.2, 0.6)


def fold_probes(curve, offsets_hz=FOLD_PROBE_OFFSETS_HZ) -> list[dict]:
    """For each stability change along the ROM curve: its fold (special point dict) and probes
    (freq_hz, [x_guess, x_guess]) at ``offsets_hz`` into the band, each with the ROM state
    guesses on the two sides of the fold, stable side first (interpolated along the curve where
    it brackets the probe, else the side's curve point next to the fold)."""
    pts, x0 = curve.points, np.asarray(curve.branch.x0)
    f = curve.array("freq_hz")
    stable = np.array([p.stable for p in pts])
    folds = curve.folds()
    out = []
    for k in np.nonzero(stable[1:] != stable[:-1])[0]:
        if not folds:
            break
        fold = min(folds, key=lambda sp: abs(sp["freq_hz"] - 0.5 * (f[k] + f[k + 1])))
        side = 1.0 if 0.5 * (f[k] + f[k + 1]) > fold["freq_hz"] else -1.0
        probes = []
        for off in offsets_hz:
            fp = fold["freq_hz"] + side * off
            guesses = []
            for start, step in ((k, -1), (k + 1, 1)):   # the two sides of the fold, walking away
                g = x0[start]  # no bracket on this side (between the fold and its first point)
                for j in range(start, min(max(start + 4 * step, -1), len(pts) - 1), step):
                    i = j + step
                    if (f[j] - fp) * (f[i] - fp) <= 0 and f[j] != f[i]:
                        w = (fp - f[j]) / (f[i] - f[j])
                        g = (1 - w) * x0[j] + w * x0[i]
                        break
                guesses.append(g)
            if not stable[k]:
                guesses.reverse()
            probes.append((float(fp), guesses))
        out.append({"fold": fold, "probes": probes})
    return out


def fold_from_orbits(amp: Iterable[float], mu: Iterable[float], freq: Iterable[float]) -> dict:
    """A fold from orbits on both sides of it along the branch: ``amp`` q peak-to-peak / g,
    ``mu`` largest multiplier modulus, ``freq`` Hz. Near a fold mu - 1 changes sign linearly in
    the amplitude a and f(a) has a turning point: a* is where mu crosses 1 (linear
    interpolation between the orbit nearest to mu = 1 on each side), the fold frequency f(a*)
    from the least-squares parabola f(a) through all orbits; ``vertex_freq_hz`` is that
    parabola's turning point (a second estimate of the same fold). None without a crossing
    or with fewer than 3 orbits."""
    a, m, f = (np.asarray(list(v), dtype=float) for v in (amp, mu, freq))
    none = {"freq_hz": None, "q_pp": None, "vertex_freq_hz": None}
    ok = np.isfinite(a) & np.isfinite(m) & np.isfinite(f)
    a, m, f = a[ok], m[ok], f[ok]
    below, above = np.nonzero(m < 1.0)[0], np.nonzero(m > 1.0)[0]
    if a.size < 3 or not below.size or not above.size:
        return none
    i = below[np.argmax(m[below])]
    j = above[np.argmin(m[above])]
    a_star = a[i] + (1.0 - m[i]) * (a[j] - a[i]) / (m[j] - m[i])
    c2, c1, c0 = np.polyfit(a - a_star, f, 2)
    return {"freq_hz": float(c0), "q_pp": float(a_star),
            "vertex_freq_hz": float(c0 - c1**2 / (4 * c2)) if c2 != 0 else None}



def fold_vertex(amp: Iterable[float], freq: Iterable[float]) -> dict | None:
    """A fold as the turning point of the least-squares parabola f(a) through orbits on both
    branches next to it (``amp`` q peak-to-peak / g, ``freq`` Hz): {"freq_hz", "q_pp"}. Uses no
    multipliers: where the branch's leading multiplier is a complex pair (|mu| < 1, far from 1)
    until just before the fold, the crossing of fold_from_orbits rests on round-off-level
    differences of |mu|. None with fewer than 3 finite orbits, no curvature, or a vertex outside
    the orbits' amplitude span (an extrapolated fold)."""
    a, f = (np.asarray(list(v), dtype=float) for v in (amp, freq))
    ok = np.isfinite(a) & np.isfinite(f)
    a, f = a[ok], f[ok]
    if a.size < 3:
        return None
    a0 = float(a.mean())
    c2, c1, c0 = np.polyfit(a - a0, f, 2)
    if c2 == 0:
        return None
    xv = -c1 / (2 * c2)
    if not (a - a0).min() <= xv <= (a - a0).max():
        return None
    return {"freq_hz": float(c0 - c1**2 / (4 * c2)), "q_pp": float(a0 + xv)}

#: a check point this close (Hz) outside a FEM fold, on the side where its branch pair has ended,
#: has no FEM orbit there to converge to (the fold estimates' own error: <= 0.02 Hz, measured)
BEYOND_FOLD_MAX_HZ = 1.0


def beyond_fem_fold(freq_hz: float, vac_v: float, folds: list[dict]) -> float | None:
    """How far (Hz, > 0) ``freq_hz`` lies past a FEM fold of the curve at ``vac_v`` on the side
    where the fold's two branches do not exist (the fold dicts of the report's frc section:
    ``fem.freq_hz``, ``band_side`` = +1 if the band lies above the fold); None if it does not."""
    for fd in folds:
        f = (fd.get("fem") or {}).get("freq_hz")
        if fd["vac_v"] != vac_v or f is None or not fd.get("band_side"):
            continue
        past = (f - freq_hz) * fd["band_side"]
        if 0 < past <= BEYOND_FOLD_MAX_HZ:
            return float(past)
    return None


def rel_diff(a: float | None, b: float | None) -> float | None:
    """a / b - 1, or None where either is missing or not finite or b is 0 (a missing value,
    never a silent number)."""
    ok = a is not None and b is not None and math.isfinite(a) and math.isfinite(b) and b != 0
    return float(a / b - 1) if ok else None
