"""Accurate per-component extrema of a periodic orbit over one period.

Samples the orbit densely, then refines each max/min as a root of the component's
derivative by Brent's method (bracketed, so it cannot jump to another extremum).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.optimize import brentq

__all__ = ["orbit_extrema"]


def orbit_extrema(x_of_s: Callable[[np.ndarray], np.ndarray],
                  dx_of_s: Callable[[np.ndarray], np.ndarray],
                  s_samples: np.ndarray, xtol: float = 1e-15,
                  d2x_of_s: Callable[[np.ndarray], np.ndarray] | None = None):
    """Max and min over s in [0, 1) of each state component, each (n,).

    x_of_s(s (k,)) -> (k, n) and dx_of_s(s (k,)) -> (k, n) evaluate the 1-periodic orbit and
    its s-derivative at any real s (callers wrap s modulo 1); s_samples (k,) increasing in
    [0, 1), fine enough that each extremum is bracketed by its neighbours.
    """
    s = np.asarray(s_samples, dtype=float)
    X = x_of_s(s)
    k, n = X.shape
    xmax, xmin = X.max(axis=0), X.min(axis=0)
    if d2x_of_s is not None:
        return _newton_extrema(x_of_s, dx_of_s, d2x_of_s, s, X, xmax, xmin)
    for sign, out in ((1.0, xmax), (-1.0, xmin)):
        idx = np.argmax(sign * X, axis=0)
        for i in range(n):
            j = idx[i]
            a = s[j - 1] if j > 0 else s[-1] - 1.0
            b = s[j + 1] if j + 1 < k else s[0] + 1.0

            def d(si, i=i):
                return sign * dx_of_s(np.array([si]))[0, i]

            da, db = d(a), d(b)
            if da > 0.0 > db:  # derivative +/- across the sample: interior maximum
                try:
                    sr = brentq(d, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200)
                except (ValueError, RuntimeError):
                    continue
                val = x_of_s(np.array([sr]))[0, i]
                out[i] = max(sign * out[i], sign * val) * sign
    return xmax, xmin


def _newton_extrema(x_of_s, dx_of_s, d2x_of_s, s, X, xmax, xmin, maxit=12):
    k, n = X.shape
    comp = np.concatenate([np.arange(n), np.arange(n)])
    idx = np.concatenate([np.argmax(X, axis=0), np.argmin(X, axis=0)])
    lo = np.where(idx > 0, s[idx - 1], s[-1] - 1.0)
    hi = np.where(idx + 1 < k, s[np.minimum(idx + 1, k - 1)], s[0] + 1.0)
    S = s[idx].copy()
    r = np.arange(2 * n)
    for _ in range(maxit):
        d1 = dx_of_s(S)[r, comp]
        d2 = d2x_of_s(S)[r, comp]
        step = np.where(d2 != 0.0, -d1 / np.where(d2 != 0.0, d2, 1.0), 0.0)
        S = np.clip(S + step, lo, hi)
        if np.all(np.abs(step) <= 1e-15):
            break
    vals = x_of_s(S)[r, comp]
    return np.maximum(xmax, vals[:n]), np.minimum(xmin, vals[n:])
