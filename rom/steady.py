"""The one steady-state rule of the ROM and FEM transients (rom.simulate, fem.transient).

Per drive period k the extrema e_k = (p_max, p_min, q_max, q_min, ...) are recorded. Their
change relative to the orbit's scale,

    D_k = max |e_k - e_{k-1}| / A_k,   A_k = max(p_pp, q_pp, STATIC_SCALE_FRACTION * mean),

converges geometrically, D_k ~ r^k, so the distance of e_k from its limit is estimated by
Aitken as D_k r / (1 - r) with r = max(D_{k-1}/D_{k-2}, D_k/D_{k-1}, r_min); r_min is the
slowest contraction the system has (the first modes' free decay per period,
rom.simulate.free_decay_per_period). The floor of A: without a drive (v_ac = 0) the orbit's
amplitude is zero and "relative to the amplitude" has no meaning; 1e-3 of the mean
deflection is far below every forced amplitude the report checks (the 0.1 V curve's
peak-to-peak drive amplitude is >= 0.66 of its mean at the ends of the +-3 % range on
the default device), so forced orbits keep their amplitude-relative test.
"""

from __future__ import annotations

import math

import numpy as np

#: Floor of the orbit scale A, as a fraction of the larger mean (static) deflection.
STATIC_SCALE_FRACTION = 1e-3
#: Last guard of A against division by zero (an orbit at rest on the undeflected beam).
_TINY = 1e-300


def orbit_scale(extrema: np.ndarray) -> np.ndarray:
    """Per-period orbit scale A (periods,) from extrema rows [p_max, p_min, q_max, q_min, ...]:
    the larger peak-to-peak amplitude, floored at STATIC_SCALE_FRACTION of the larger mean."""
    a = np.atleast_2d(np.asarray(extrema, dtype=float))
    pp = np.maximum(a[:, 0] - a[:, 1], a[:, 2] - a[:, 3])
    mean = np.maximum(np.abs(a[:, 0] + a[:, 1]), np.abs(a[:, 2] + a[:, 3])) / 2
    return np.maximum(np.maximum(pp, STATIC_SCALE_FRACTION * mean), _TINY)


def period_change(previous, current) -> float:
    """D_k: the largest change of the extrema over one period relative to the scale of ``current``."""
    return float(np.max(np.abs(np.subtract(current, previous))) / orbit_scale(current)[0])


def aitken_remaining(d0: float, d1: float, d2: float, r_min: float = 0.0, r_max: float = 1.0) -> float:
    """The estimated distance to the limit from the last three changes D (inf while r >= 1).
    ``r_max`` < 1: the slowest contraction the run can have (near a stable orbit, its largest
    multiplier modulus): r is capped there, so changes at the integrator's noise floor (ratios
    around 1) do not keep the estimate infinite."""
    if d2 == 0.0:
        return 0.0
    r = min(max(d1 / d0 if d0 > 0 else 1.0, d2 / d1 if d1 > 0 else 1.0, r_min), r_max)
    return math.inf if r >= 1.0 else d2 * r / (1.0 - r)


def remaining_estimate(history: np.ndarray, r_min: float = 0.0, r_max: float = 1.0) -> np.ndarray:
    """The Aitken estimate after each period k >= 3 of a whole extrema history (periods, >= 4
    columns); shape (periods,), NaN for the first three periods.

    ``r_min`` matters: without it, fast-decaying components at the start of a run (higher
    modes, the mapping error of a warm start) make the ratios small and the estimate far too
    optimistic (a FEM warm start at 0.1 V at resonance: below 1e-5 after 9 periods
    with the extrema still 2.9e-4 from their limit).
    """
    a = np.asarray(history, dtype=float)
    out = np.full(len(a), np.nan)
    if len(a) < 2:
        return out
    d = np.r_[np.nan, np.max(np.abs(np.diff(a, axis=0)), axis=1) / orbit_scale(a)[1:]]
    for k in range(3, len(a)):
        out[k] = aitken_remaining(d[k - 2], d[k - 1], d[k], r_min, r_max)
    return out
