"""Single and multiple shooting in scaled time s in [0, 1], with monodromy matrices.

Unknowns u = (x_0, ..., x_{M-1}) (M n,), the states at s_k = k / M.  Residual
r_k = phi(s_k -> s_{k+1}; x_k, p) - x_{k+1 mod M}.  The state is integrated together with
the variational equations  Phi' = g_x Phi,  Psi' = g_x Psi + g_p  (Phi(s_k) = I, Psi(s_k) = 0),
so the Jacobian blocks are exact to integration accuracy; g_p contains the period's
parameter dependence (see problem.py).  Monodromy = Phi_{M-1} ... Phi_0; its eigenvalues
are the Floquet multipliers (forced systems: no trivial multiplier at 1).

Integrators: any ``scipy.integrate.solve_ivp`` method ("DOP853" default; "Radau"/"BDF" for
stiff problems, given the block-diagonal Jacobian), or "rk8": fixed-step explicit DOP853
tableau (dop853_tableau.py, the published coefficients), ``nsteps`` steps per segment, all
segments advanced together in one vectorised sweep (lower overhead than adaptive solve_ivp
for smooth, non-stiff problems).

A ``Shooting`` object holds its settings only: no state changes between calls, so results
never depend on the order of calls.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.integrate import solve_ivp

from . import dop853_tableau as _dop
from .discretisation import Linearisation
from .extrema import orbit_extrema
from .linalg import chain_product
from .problem import PeriodicForcedProblem

__all__ = ["Shooting"]

_A, _B, _C = _dop.A, _dop.B, _dop.C


def _aug_rhs(problem: PeriodicForcedProblem, p, ip, s, Y, n, with_var):
    """d/ds of stacked augmented states; s (k,), Y (k, n [+ n n + n len(ip)])."""
    X = Y[:, :n]
    if not with_var:
        return problem.g_many(s, X, p)
    g, A, gp = problem.g_jac_many(s, X, p, ip)
    k = len(ip)
    W = Y[:, n:].reshape(len(s), n, n + k)  # [Phi | Psi]
    dW = A @ W
    dW[:, :, n:] += gp
    return np.concatenate([g, dW.reshape(len(s), -1)], axis=1)


def _user(fun, problem, t, x, p):
    """Call a user function at one point (handles vectorized user functions)."""
    if problem.vectorized:
        r = np.asarray(fun(np.array([t]), x[:, None], p))
        return r[..., 0]
    return np.asarray(fun(t, x, p), dtype=float)


def _point_rhs(problem: PeriodicForcedProblem, p, ip, n, with_var):
    """Single-point augmented right-hand side for solve_ivp (low overhead)."""
    T = problem.period(p)
    dT = problem.dperiod(p)[ip]
    k = len(ip)
    tdep = bool(np.any(dT != 0.0))
    f, dfdx, dfdp = problem.f, problem.dfdx, problem.dfdp

    if not with_var:
        def rhs(s, y):
            return T * _user(f, problem, T * s, y, p)
        return rhs

    point = getattr(problem, "point", None)

    def rhs(s, y):
        t = T * s
        x = y[:n]
        if point is not None:   # f and its derivatives in one call (the same values)
            fx, A, fp, ft = point(t, x, p)
        else:
            fx, A, fp = (_user(fun, problem, t, x, p) for fun in (f, dfdx, dfdp))
            ft = problem.dfdt_many(np.array([t]), x[None, :], p)[0] if tdep else None
        W = y[n:].reshape(n, n + k)
        dW = T * (A @ W)
        gp = T * fp[:, ip]
        if tdep:
            gp += np.outer(fx + (T * s) * ft, dT)
        dW[:, n:] += gp
        out = np.empty_like(y)
        out[:n] = T * fx
        out[n:] = dW.ravel()
        return out
    return rhs


class Shooting:
    """Shooting discretisation (M = nseg segments).

    method: solve_ivp method name or "rk8" (fixed step); rtol/atol for solve_ivp;
    nsteps: steps per segment for "rk8" (default: 120 per period in all);
    extrema_samples: dense samples per period (solve_ivp methods).
    """

    sparse = False

    def __init__(self, nseg: int = 1, method: str = "DOP853", rtol: float = 1e-11,
                 atol: float = 1e-12, nsteps: int | None = None, extrema_samples: int = 400):
        if nseg < 1:
            raise ValueError("nseg must be >= 1")
        self.nseg, self.method, self.rtol, self.atol = int(nseg), method, rtol, atol
        self.nsteps = int(nsteps) if nsteps else int(np.ceil(120 / self.nseg))
        self.extrema_samples = int(extrema_samples)
        self.name = f"shooting(nseg={nseg}, {method})"

    # -- integration ------------------------------------------------------------------------
    def _flow(self, problem, X0, p, ip, with_var, dense=False):
        """Integrate every segment; X0 (M, n) -> end values (M, n [+ n(n+k)]) [, dense list]."""
        M, n = X0.shape
        k = len(ip)
        s0 = np.arange(M) / M
        ds = 1.0 / M
        if with_var:
            W0 = np.concatenate([np.eye(n), np.zeros((n, k))], axis=1).ravel()
            Y0 = np.concatenate([X0, np.repeat(W0[None, :], M, axis=0)], axis=1)
        else:
            Y0 = X0.copy()
        if self.method == "rk8" and not dense:
            return self._rk8(problem, p, ip, s0, Y0, ds, n, with_var), None
        out, dens = np.empty_like(Y0), []
        rhs = _point_rhs(problem, p, ip, n, with_var)
        method = "DOP853" if self.method == "rk8" else self.method
        kw = {}
        if method in ("Radau", "BDF", "LSODA"):
            T = problem.period(p)

            def jac(s, y):  # block-diagonal approximation (second derivatives dropped)
                A = T * _user(problem.dfdx, problem, T * s, y[:n], p)
                return np.kron(np.eye(len(y) // n), A) if with_var else A
            kw["jac"] = jac
        for j in range(M):
            sol = solve_ivp(rhs, (s0[j], s0[j] + ds), Y0[j], method=method, rtol=self.rtol,
                            atol=self.atol, dense_output=dense, **kw)
            if not sol.success:
                raise FloatingPointError(f"integration failed: {sol.message}")
            out[j] = sol.y[:, -1]
            if dense:
                dens.append(sol.sol)
        if not np.all(np.isfinite(out)):
            raise FloatingPointError("non-finite state in integration")
        return out, dens

    def _rk8(self, problem, p, ip, s0, Y0, ds, n, with_var, history=None):
        """Fixed-step 8th-order Dormand-Prince (DOP853 tableau), all segments at once.

        history: optional list receiving the states (M, n) at every step (s0 + i h).
        """
        h = ds / self.nsteps
        Y, s = Y0.copy(), s0.astype(float).copy()
        K = np.empty((_A.shape[0],) + Y.shape)
        if history is not None:
            history.append(Y[:, :n].copy())
        for _ in range(self.nsteps):
            for i in range(_A.shape[0]):
                Yi = Y + h * np.tensordot(_A[i, :i], K[:i], axes=(0, 0)) if i else Y
                K[i] = _aug_rhs(problem, p, ip, s + _C[i] * h, Yi, n, with_var)
            Y = Y + h * np.tensordot(_B, K, axes=(0, 0))
            s = s + h
            if history is not None:
                history.append(Y[:, :n].copy())
        if not np.all(np.isfinite(Y)):
            raise FloatingPointError("non-finite state in integration")
        return Y

    @staticmethod
    def _rk8_step(problem, p, s, X, h):
        """One DOP853-tableau step of the state only, per-point step h (k,): X (k, n)."""
        K = np.empty((_A.shape[0],) + X.shape)
        hh = h[:, None]
        for i in range(_A.shape[0]):
            Xi = X + hh * np.tensordot(_A[i, :i], K[:i], axes=(0, 0)) if i else X
            K[i] = problem.g_many(s + _C[i] * h, Xi, p)
        return X + hh * np.tensordot(_B, K, axes=(0, 0))

    def _rk8_extrema(self, problem, u, p):
        """Extrema from the fixed-step samples, refined by secant on x_i'(s) = 0, where x is
        advanced from the nearest sample by one exact-order RK8 step of variable length."""
        M, n = self.nseg, problem.n
        H = []
        self._rk8(problem, p, [], np.arange(M) / M, u.reshape(M, n).copy(), 1.0 / M, n,
                  False, history=H)
        H = np.asarray(H)[:-1]                                  # (nsteps, M, n)
        h = 1.0 / (M * self.nsteps)
        X = H.transpose(1, 0, 2).reshape(-1, n)                 # sample j at s = j h
        S = np.arange(X.shape[0]) * h
        k = X.shape[0]
        comp = np.concatenate([np.arange(n), np.arange(n)])
        idx = np.concatenate([np.argmax(X, axis=0), np.argmin(X, axis=0)])
        r = np.arange(2 * n)
        x0 = X[idx]
        s0 = S[idx]
        xm, xc, xp = X[(idx - 1) % k, comp], X[idx, comp], X[(idx + 1) % k, comp]
        den = xm - 2 * xc + xp
        d1 = np.clip(np.where(den != 0, 0.5 * h * (xm - xp) / np.where(den != 0, den, 1), 0.0),
                     -h, h)

        def deriv(dl):
            Xd = self._rk8_step(problem, p, s0, x0, dl)
            return problem.g_many(s0 + dl, Xd, p)[r, comp], Xd[r, comp]

        a = np.zeros(2 * n)
        fa = problem.g_many(s0, x0, p)[r, comp]
        b = d1
        fb, vb = deriv(b)
        for _ in range(8):  # secant on the derivative
            den = fb - fa
            ok = (den != 0) & (np.abs(b - a) > 1e-16)
            c = np.where(ok, b - fb * (b - a) / np.where(den != 0, den, 1), b)
            c = np.clip(c, -h, h)
            a, fa = b, fb
            b = c
            fb, vb = deriv(b)
            if np.all(np.abs(b - a) < 1e-15):
                break
        xmax = np.maximum(X.max(axis=0), vb[:n])
        xmin = np.minimum(X.min(axis=0), vb[n:])
        return xmax, xmin

    # -- discretisation interface ---------------------------------------------------------------
    def unknowns_from_orbit(self, problem, orbit, p) -> np.ndarray:
        """u (M n,) from an initial state x(0) (n,) or a callable s (k,) -> (k, n)."""
        n = problem.n
        if callable(orbit):
            X = np.asarray(orbit(np.arange(self.nseg) / self.nseg)).reshape(self.nseg, n)
            return X.ravel().astype(float)
        x0 = np.asarray(orbit, dtype=float).reshape(-1)
        if x0.size == n * self.nseg:
            return x0.copy()
        if x0.size != n:
            raise ValueError(f"orbit guess of size {x0.size}; expected {n} or {n * self.nseg}")
        X = [x0]
        for j in range(1, self.nseg):  # fill the other segment starts by integration
            sol = solve_ivp(lambda s, y: problem.g(s, y, p), ((j - 1) / self.nseg, j / self.nseg),
                            X[-1], method="DOP853", rtol=self.rtol, atol=self.atol)
            X.append(sol.y[:, -1])
        return np.concatenate(X)

    def evaluate(self, problem, u, p, ipars: Sequence[int], jac: bool = True) -> Linearisation:
        M, n = self.nseg, problem.n
        X0 = u.reshape(M, n)
        Y, _ = self._flow(problem, X0, p, list(ipars), jac)
        Xend = Y[:, :n]
        F = (Xend - np.roll(X0, -1, axis=0)).ravel()
        if not jac:
            return Linearisation(F)
        k = len(ipars)
        W = Y[:, n:].reshape(M, n, n + k)
        Phi, Psi = W[:, :, :n], W[:, :, n:]
        Ju = np.zeros((M * n, M * n))
        for j in range(M):
            Ju[j * n:(j + 1) * n, j * n:(j + 1) * n] += Phi[j]
            jn = (j + 1) % M
            Ju[j * n:(j + 1) * n, jn * n:(jn + 1) * n] -= np.eye(n)
        Jp = Psi.reshape(M * n, k)

        def mono(Phi=Phi):
            return chain_product(Phi)

        return Linearisation(F, Ju, Jp, mono)

    def weights(self, problem, u) -> np.ndarray:
        """Inner-product weights (N,): the mean over segment starts of |x|^2."""
        return np.full(u.size, 1.0 / self.nseg)

    def state0(self, problem, u) -> np.ndarray:
        return u[:problem.n].copy()

    def _dense(self, problem, u, p):
        M, n = self.nseg, problem.n
        _, dens = self._flow(problem, u.reshape(M, n), p, [], False, dense=True)

        def x_of_s(s):
            s = np.mod(np.asarray(s, dtype=float), 1.0)
            j = np.minimum((s * M).astype(int), M - 1)
            out = np.empty((s.size, n))
            for jj in np.unique(j):
                m = j == jj
                out[m] = dens[jj](s[m]).T
            return out
        return x_of_s

    def orbit(self, problem, u, p, s) -> np.ndarray:
        """States at scaled times s (k,) -> (k, n)."""
        return self._dense(problem, u, p)(s)

    def extrema(self, problem, u, p):
        """(max (n,), min (n,)) over one period (dense output + Brent on x_i' = 0; for "rk8"
        the step samples refined by secant)."""
        if self.method == "rk8":
            return self._rk8_extrema(problem, u, p)
        x_of_s = self._dense(problem, u, p)

        def dx_of_s(s):
            return problem.g_many(np.mod(s, 1.0), x_of_s(s), p)

        s = np.arange(self.extrema_samples) / self.extrema_samples
        return orbit_extrema(x_of_s, dx_of_s, s)
