"""Convergence rates and extrapolated limits of a sequence of discretisations (docs/solid-model.md,
"The convergence study"): two three-parameter models of the value x_k of setting k,

* algebraic  x_k = L + C h_k^r      (h_k: a length scale of setting k, here DOFs^(-1/3));
* geometric  x_k = L + C q^(s_k)    (s_k: the order p for p-refinement, DOFs^(1/3) for h),

each fitted by weighted least squares (for a fixed shape parameter r or q the model is linear in
L, C; the shape parameter by a bounded scalar search). Weights: the residual of setting k is
divided by sigma_k = |x_(k+1) - x_k| (the last setting: the last step times the last ratio of
steps), a scale of that setting's own error, so every setting counts alike and the reported
``residual`` (RMS of the weighted residuals) is the fit's misfit as a fraction of each setting's
error. The better fit (smaller residual; with three settings both fits are exact and the one
with the larger error estimate of the last setting is kept) gives the limit and the error of
every setting against it; ``spread`` is the two fits' limits' difference, a second estimate of
the limit's uncertainty. ``contracting``: every step smaller than the one before (otherwise the
sequence is pre-asymptotic and neither limit is to be trusted).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

#: shape-parameter search intervals: algebraic rate r in h, geometric contraction q per unit s
RATE_BOUNDS = (0.05, 30.0)
Q_BOUNDS = (1e-6, 0.999)


def _linear_fit(x: np.ndarray, g: np.ndarray, w: np.ndarray) -> tuple[float, float, float]:
    """(L, C, weighted RMS residual) of x ~ L + C g with weights w."""
    a = np.column_stack([np.ones_like(g), g]) * w[:, None]
    sol, *_ = np.linalg.lstsq(a, x * w, rcond=None)
    res = (x - sol[0] - sol[1] * g) * w
    return float(sol[0]), float(sol[1]), float(math.sqrt(np.mean(res**2)))


def _weights(x: np.ndarray) -> np.ndarray:
    d = np.abs(np.diff(x))
    if len(d) == 0 or not np.all(d > 0):
        return np.ones_like(x)
    last = d[-1] * (d[-1] / d[-2]) if len(d) >= 2 else d[-1]
    return 1.0 / np.append(d, max(last, d[-1] * 1e-3))


def _fit(x, shape, bounds, w) -> dict:
    def obj(par):
        return _linear_fit(x, shape(par), w)[2]

    grid = np.geomspace(*bounds, 200)
    k = int(np.argmin([obj(p) for p in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    r = minimize_scalar(obj, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * hi})
    par = float(r.x) if r.fun <= obj(grid[k]) else float(grid[k])
    limit, c, res = _linear_fit(x, shape(par), w)
    return {"limit": limit, "coefficient": c, "residual": res, "shape": par}


def fit_rates(values, h, s) -> dict:
    """Both fits of ``values`` (one per setting, finest last) against the length scales ``h``
    and the geometric variable ``s``: {"algebraic": {limit, rate, residual}, "geometric":
    {limit, contraction, residual}, "best", "limit", "errors" (relative, per setting, against
    the best limit), "spread" (relative difference of the two limits)}. Fewer than three finite
    values, or a sequence that does not move: ``best`` None (no rate) and a ``reason``."""
    x = np.asarray(values, dtype=float)
    h, s = np.asarray(h, float), np.asarray(s, float)
    if len(x) < 3 or not np.all(np.isfinite(x)):
        return {"best": None, "reason": "fewer than three settings with a value"}
    if np.all(x == x[0]):
        return {"best": None, "reason": "the value does not change between settings", "limit": float(x[0]),
                "errors": [0.0] * len(x)}
    w = _weights(x)
    alg = _fit(x, lambda r: h**r, RATE_BOUNDS, w)
    geo = _fit(x, lambda q: q**s, Q_BOUNDS, w)
    out = {"algebraic": {"limit": alg["limit"], "rate": alg["shape"], "residual": alg["residual"]},
           "geometric": {"limit": geo["limit"], "contraction": geo["shape"], "residual": geo["residual"]}}
    if len(x) == 3:   # both exact: keep the one with the larger error estimate of the finest setting
        best = "algebraic" if abs(x[-1] - alg["limit"]) >= abs(x[-1] - geo["limit"]) else "geometric"
    else:
        best = "algebraic" if alg["residual"] < geo["residual"] else "geometric"
    limit = out[best]["limit"]
    scale = abs(limit) if limit != 0 else 1.0
    out.update(best=best, limit=limit, errors=[float((v - limit) / scale) for v in x],
               spread=float(abs(alg["limit"] - geo["limit"]) / scale), monotone=bool(_monotone(x)),
               contracting=bool(np.all(np.abs(np.diff(x))[1:] < np.abs(np.diff(x))[:-1])))
    return out


def _monotone(x: np.ndarray) -> bool:
    d = np.diff(x)
    return bool(np.all(d > 0) or np.all(d < 0))
