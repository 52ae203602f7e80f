"""Which ROM continuation points a FEM run checks (docs/validation.md, section 3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gyroval.validation.scoring.errors import EXTREMA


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
