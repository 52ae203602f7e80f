"""Folds located from orbits next to them: the probes into the bistable band, the fits of the
fold on orbits on both sides, and whether a check point lies past a FEM fold (docs/validation.md,
"FEM folds")."""

from __future__ import annotations

from typing import Iterable

import numpy as np


#: frequencies (Hz, into the bistable band) at which orbits on both sides of a fold locate it:
#: the fold's multiplier mu - 1 grows as sqrt(distance), ~1e-3 at 0.2 Hz at 1 V (ROM), where
#: Newton at fixed frequency is still well conditioned (closer to the fold it stalls:
#: docs/validation.md, "FEM folds"). The fit's own error, the same fit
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
#: has no FEM orbit there to converge to (well above the fold estimates' own error)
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
