"""A periodically forced ODE x' = f(t, x, p) with forcing period T(p).

The engine works in the scaled time s = t / T(p) in [0, 1] (AUTO's trick for periodic
orbits, Doedel et al. 1991): dx/ds = g(s, x, p) = T(p) f(T(p) s, x, p).  The period's
dependence on the parameters then enters the parameter derivative exactly,

    dg/dp_j = T_j f + T (df/dp_j + s T_j df/dt),      T_j = dT/dp_j.

Shapes: x (n,), p (npar,), f -> (n,), dfdx -> (n, n), dfdp -> (n, npar), dfdt -> (n,).
With ``vectorized=True`` the user functions accept t (k,), x (n, k) and return (n, k),
(n, n, k), (n, npar, k), (n, k) — the collocation then evaluates all points in one call.
``vectorized=None`` (default) probes each function once: stacked calls are used where they
return the right shape and agree with point-by-point calls, loops elsewhere.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

__all__ = ["PeriodicForcedProblem"]


class PeriodicForcedProblem:
    """Periodically forced ODE with analytic Jacobians and named parameters.

    Parameters
    ----------
    f, dfdx, dfdp : callables (t, x, p) -> (n,), (n, n), (n, npar); time in the user's units.
    n : state dimension.
    par_names : names of the entries of p (npar,).
    period : either the name of an angular-frequency parameter w (then T = 2 pi / w), or a
        pair (T(p) -> float, dT/dp(p) -> (npar,)).
    dfdt : optional (t, x, p) -> (n,), explicit time derivative of f.  If omitted, a
        fourth-order central difference with step 1e-3 T is used (truncation ~1e-11 relative
        for harmonic forcing); it only affects Jacobians, never the converged solutions.
    vectorized : True: user functions accept stacked points (see module docstring); False:
        one point per call; None: detect per function.
    point : optional (t, x, p) -> (f, dfdx, dfdp, dfdt) at one point, all four together (equal
        to the separate functions'): the shooting integrator's variational right-hand side
        then calls it once per stage instead of four functions.
    """

    def __init__(self, f: Callable, dfdx: Callable, dfdp: Callable, n: int,
                 par_names: Sequence[str], period, dfdt: Callable | None = None,
                 vectorized: bool | None = None, name: str = "problem", point: Callable | None = None):
        self.f, self.dfdx, self.dfdp, self._dfdt = f, dfdx, dfdp, dfdt
        self.point = point
        self.n = int(n)
        self.par_names = tuple(par_names)
        self.npar = len(self.par_names)
        self.vectorized = vectorized is True
        self._vec_mode = vectorized
        self._vec: dict = {}
        self.name = name
        if isinstance(period, str):
            iw = self.index(period)

            def _T(p, iw=iw):
                return 2.0 * np.pi / p[iw]

            def _dT(p, iw=iw):
                d = np.zeros(self.npar)
                d[iw] = -2.0 * np.pi / p[iw] ** 2
                return d

            self._period, self._dperiod = _T, _dT
        else:
            self._period, self._dperiod = period
        if len(set(self.par_names)) != self.npar:
            raise ValueError(f"duplicate parameter names in {self.par_names}")

    # -- parameters ---------------------------------------------------------------------
    def index(self, name: str | int) -> int:
        """Index of a parameter given by name (or index)."""
        if isinstance(name, (int, np.integer)):
            if not 0 <= name < self.npar:
                raise IndexError(f"parameter index {name} out of range for {self.par_names}")
            return int(name)
        try:
            return self.par_names.index(name)
        except ValueError:
            raise KeyError(f"unknown parameter {name!r}; known: {self.par_names}") from None

    def period(self, p: np.ndarray) -> float:
        """Forcing period T(p), user time units."""
        return float(self._period(p))

    def dperiod(self, p: np.ndarray) -> np.ndarray:
        """dT/dp, shape (npar,)."""
        return np.asarray(self._dperiod(p), dtype=float)

    # -- user functions at many points: t (k,), X (k, n) --------------------------------------
    def _many(self, key, fun, t, X, p, tail):
        """fun at k points, t (k,), X (k, n) -> (k, *tail); stacked call or loop."""
        t = np.asarray(t, dtype=float)
        mode = self._vec_mode if self._vec_mode is not None else self._vec.get(key)
        if mode is None:
            if len(t) < 2:
                mode = False  # nothing to gain; probe on a later multi-point call
            else:
                mode = self._vec[key] = self._probe(fun, t, X, p, tail)
        if mode:
            return np.moveaxis(np.asarray(fun(t, X.T, p), dtype=float), -1, 0)
        return np.array([fun(ti, xi, p) for ti, xi in zip(t, X)], dtype=float).reshape((len(t),) + tail)

    @staticmethod
    def _probe(fun, t, X, p, tail):
        """True if a stacked call gives the shape (*tail, k) and the point-by-point values."""
        k = min(len(t), 3)
        if k < 2:
            return False
        try:
            r = np.asarray(fun(t[:k], X[:k].T, p), dtype=float)
            if r.shape != tail + (k,):
                return False
            ref = np.array([fun(ti, xi, p) for ti, xi in zip(t[:k], X[:k])], dtype=float)
            return bool(np.allclose(np.moveaxis(r, -1, 0), ref.reshape((k,) + tail),
                                    rtol=1e-13, atol=1e-300))
        except (TypeError, ValueError, IndexError, ArithmeticError):
            # what a one-point function does with stacked arrays (math.cos of an array, the
            # truth value of an array, a ragged result): not vectorised
            return False

    def f_many(self, t: np.ndarray, X: np.ndarray, p: np.ndarray) -> np.ndarray:
        """f at k points; t (k,), X (k, n) -> (k, n)."""
        return self._many("f", self.f, t, X, p, (self.n,))

    def dfdx_many(self, t, X, p) -> np.ndarray:
        """(k, n, n)."""
        return self._many("dfdx", self.dfdx, t, X, p, (self.n, self.n))

    def dfdp_many(self, t, X, p) -> np.ndarray:
        """(k, n, npar)."""
        return self._many("dfdp", self.dfdp, t, X, p, (self.n, self.npar))

    def dfdt_many(self, t, X, p) -> np.ndarray:
        """(k, n); analytic if given, else 4th-order central difference."""
        if self._dfdt is not None:
            return self._many("dfdt", self._dfdt, t, X, p, (self.n,))
        h = 1e-3 * self.period(p)
        fm2, fm1 = self.f_many(t - 2 * h, X, p), self.f_many(t - h, X, p)
        fp1, fp2 = self.f_many(t + h, X, p), self.f_many(t + 2 * h, X, p)
        return (fm2 - 8.0 * fm1 + 8.0 * fp1 - fp2) / (12.0 * h)

    # -- scaled-time vector field g(s, x, p) = T f(T s, x, p) ---------------------------------
    def g_many(self, s: np.ndarray, X: np.ndarray, p: np.ndarray) -> np.ndarray:
        """g at k points; s (k,), X (k, n) -> (k, n)."""
        T = self.period(p)
        return T * self.f_many(T * s, X, p)

    def g_jac_many(self, s, X, p, ipars: Sequence[int]):
        """(g (k, n), dg/dx (k, n, n), dg/dp[:, :, ipars] (k, n, len(ipars)))."""
        T = self.period(p)
        t = T * s
        ip = list(ipars)
        fx = self.f_many(t, X, p)
        A = T * self.dfdx_many(t, X, p)
        dT = self.dperiod(p)[ip]
        gp = T * self.dfdp_many(t, X, p)[:, :, ip]
        if np.any(dT != 0.0):
            ft = self.dfdt_many(t, X, p)
            gp = gp + (fx[:, :, None] * dT[None, None, :]
                       + T * ft[:, :, None] * (s[:, None, None] * dT[None, None, :]))
        return T * fx, A, gp

    # -- single-point versions used by the shooting integrator ---------------------------------
    def g(self, s: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        T = self.period(p)
        if self.vectorized:
            return T * np.asarray(self.f(np.array([T * s]), x[:, None], p))[:, 0]
        return T * np.asarray(self.f(T * s, x, p), dtype=float)

    def check_jacobians(self, t: float, x: np.ndarray, p: np.ndarray, h: float = 1e-6) -> dict:
        """Largest differences of dfdx, dfdp, dfdt from central differences of f (relative
        step h), each scaled by 1 + max|derivative|; a quick check of user derivatives
        (expect ~1e-9 or less when they are right)."""
        x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
        t1, X = np.array([float(t)]), x[None, :]
        f = lambda tt, xx, pp: self.f_many(np.array([tt]), xx[None, :], pp)[0]
        out = {}
        J = np.empty((self.n, self.n))
        for j in range(self.n):
            e = np.zeros(self.n)
            e[j] = h * (1.0 + abs(x[j]))
            J[:, j] = (f(t, x + e, p) - f(t, x - e, p)) / (2 * e[j])
        out["dfdx"] = float(np.max(np.abs(J - self.dfdx_many(t1, X, p)[0])) / (1 + np.max(np.abs(J))))
        P = np.empty((self.n, self.npar))
        for j in range(self.npar):
            e = np.zeros(self.npar)
            e[j] = h * (1.0 + abs(p[j]))
            P[:, j] = (f(t, x, p + e) - f(t, x, p - e)) / (2 * e[j])
        out["dfdp"] = float(np.max(np.abs(P - self.dfdp_many(t1, X, p)[0])) / (1 + np.max(np.abs(P))))
        ht = h * (1.0 + abs(t))
        ft = (f(t + ht, x, p) - f(t - ht, x, p)) / (2 * ht)
        out["dfdt"] = float(np.max(np.abs(ft - self.dfdt_many(t1, X, p)[0])) / (1 + np.max(np.abs(ft))))
        return out

    def linear_equilibrium(self, p: np.ndarray, x_guess: np.ndarray | None = None,
                           tol: float = 1e-13, maxit: int = 50) -> np.ndarray:
        """Equilibrium of the period-averaged field (Newton, averaged Jacobian), shape (n,).

        Used to seed orbits of weakly forced systems: for f = f0(x) + forcing(t) it is the
        static equilibrium of f0.
        """
        x = np.zeros(self.n) if x_guess is None else np.array(x_guess, dtype=float)
        s = (np.arange(32) + 0.5) / 32
        for _ in range(maxit):
            X = np.repeat(x[None, :], len(s), axis=0)
            g, A, _ = self.g_jac_many(s, X, p, [])
            r, J = g.mean(axis=0), A.mean(axis=0)
            dx = np.linalg.solve(J, -r)
            x = x + dx
            if np.linalg.norm(dx) <= tol * (1.0 + np.linalg.norm(x)):
                break
        return x
