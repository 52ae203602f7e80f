"""Periodic orbits of a black-box period map by Newton-Krylov shooting, with Floquet multipliers.

The map P: R^N -> R^N (one forcing period from state x) is all the solver knows: a callable
returning a :class:`MapValue` (next state, optional per-period extrema, an outcome). The fixed
point P(x) = x is found by Newton's method; each step solves

    (I - M) dx = P(x) - x,      M = dP/dx (the monodromy matrix),

by GMRES (Saad & Schultz 1986) with finite-difference Jacobian-vector products
M v ~ (P(x + eps v) - P(x)) / eps, eps = fd_step * ||x|| / ||v|| (Kelley, Solving Nonlinear
Equations with Newton's Method, SIAM 2003, ch. 3). GMRES is written out here (modified
Gram-Schmidt Arnoldi) because its Arnoldi basis V and Hessenberg matrix H are needed
afterwards: scipy's gmres does not return them. The Floquet multipliers are the Ritz values of
M on that Krylov space, mu = 1 - eig(H_m) (the Krylov spaces of I - M and M coincide). They are
taken from the last Newton step's GMRES, at no cost (Lust et al., Int. J. Bifurcation Chaos 8
(1998) 303: the dominant multipliers of a dissipative system are well separated, so a short
Arnoldi finds them); the basis was built at the iterate before the last correction dx, which
moves M by O(||dx||), far below the products' own error. A Ritz pair (theta, y) of H_k is an
exact eigenpair of A - r (V_k y)^T with ||r|| = rho = |h_{k+1,k}| |e_k^T y| (the Arnoldi
relation, ||V_k y|| = 1), so a Ritz residual rho at or below the accuracy of the difference
products (RITZ_TOL) adds no more error than the products already carry; when one of the
``n_multipliers`` leading pairs has rho > RITZ_TOL the Arnoldi run is continued at the
converged point (forward products, at most ``n_arnoldi`` more) until they all have
(``multipliers_converged`` says whether they got there). The Ritz test judges the Krylov space,
not the products: on a noisy map (the FEM at small drive, noise 2e-9..5e-8 of the state) a
forward product at step 1e-5 carries noise / step ~ 1e-4..5e-3. So the leading multiplier is
checked by central products at the multiplier step (1e-4) on its Ritz vector (2 or 4 periods);
when the check differs by more than MULTIPLIER_CHECK_TOL the multipliers are taken from a fresh
central Arnoldi run instead (floquet_multipliers_arnoldi, 2 n_arnoldi periods).

Stopping (all outcomes are results, never exceptions):
* "converged": ||P(x) - x|| <= tol ||x||  and the per-period extrema changed by <= extrema_tol
  (relative to their spread) from the previous Newton iterate;
* "not-converged": the Newton steps or the period budget are used up, or a step stopped
  decreasing the residual; the residual is reported;
* any outcome the map returns (e.g. "pull-in"): passed on as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .batch import evaluate_many

__all__ = ["MapValue", "OrbitResult", "newton_krylov_orbit", "floquet_multipliers_arnoldi",
           "flow_period_map", "RITZ_TOL", "MULTIPLIER_CHECK_TOL", "ritz_pairs"]

#: Ritz residual ||(I - M) v - theta v|| (unit v) below which a multiplier counts as converged in
#: the Krylov space: the accuracy of one finite-difference product, ~1e-5 of its norm (noise
#: ~1e-9 / step 1e-5 .. 1e-4 and truncation; docs/fem-model.md, "Multipliers")
RITZ_TOL = 1e-5

#: largest difference between the leading Krylov multiplier and its central-difference check
#: (step 10x the Newton products'): 3x the ~1e-5 accuracy of a finite-difference Arnoldi
#: multiplier; a larger one means the Newton products carried the map's noise (module docstring)
MULTIPLIER_CHECK_TOL = 3e-5


@dataclass(frozen=True)
class MapValue:
    """One evaluation of a period map: state (N,) (None when the map failed), per-period
    extrema (k,) or None, outcome "ok" or the reason it failed."""

    state: np.ndarray | None
    extrema: np.ndarray | None = None
    outcome: str = "ok"


@dataclass(frozen=True)
class OrbitResult:
    """Fixed point of a period map. ``multipliers``: complex, largest modulus first (empty if
    not computed); ``residual``: ||P(x) - x|| / max(||x||, ||P(x)||) at ``state``; ``residuals``: after each
    Newton step; ``periods_integrated``: map evaluations; ``multiplier_periods``: those spent
    on refining the multipliers (0 when the Newton steps' Krylov data sufficed);
    ``ritz_residuals``: rho of each multiplier (see the module docstring);
    ``map_value``: the map's value P(state) (its MapValue, e.g. the FEM's end state)."""

    state: np.ndarray
    residual: float
    periods_integrated: int
    outcome: str
    multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    extrema: np.ndarray | None = None
    newton_steps: int = 0
    residuals: tuple = ()
    message: str = ""
    newton_periods: int = 0    # map evaluations of the Newton iteration (the rest: multipliers)
    periods_at_step: tuple = ()   # map evaluations done when each entry of ``residuals`` was reached
    multiplier_periods: int = 0
    ritz_residuals: tuple = ()
    multipliers_converged: bool = False
    map_value: object = field(default=None, repr=False, compare=False)

    @property
    def stable(self) -> bool | None:
        """All computed multipliers inside the unit circle (None without multipliers)."""
        if len(self.multipliers) == 0:
            return None
        return bool(np.max(np.abs(self.multipliers)) < 1.0)


class _MapFailed(Exception):
    """Internal: the map returned a non-ok outcome during a product (caught in this module)."""

    def __init__(self, outcome: str):
        super().__init__(outcome)
        self.outcome = outcome


class _Counter:
    """Wraps the map: counts evaluations, raises _MapFailed on a failed evaluation."""

    def __init__(self, fmap: Callable[[np.ndarray], MapValue]):
        self.fmap, self.count = fmap, 0

    def __call__(self, x: np.ndarray) -> MapValue:
        self.count += 1
        return self._checked(self.fmap(x))

    def many(self, xs) -> list[MapValue]:
        """Independent evaluations at each x of xs (batch.evaluate_many: in parallel if the map can)."""
        self.count += len(xs)
        return [self._checked(v) for v in evaluate_many(self.fmap, [(x,) for x in xs])]

    @staticmethod
    def _checked(val: MapValue) -> MapValue:
        if val.outcome != "ok" or val.state is None:
            raise _MapFailed(val.outcome or "failed")
        if not np.all(np.isfinite(val.state)):
            raise _MapFailed("failed")
        return val


def _arnoldi(matvec, b: np.ndarray, m: int, tol: float = 0.0):
    """Modified Gram-Schmidt Arnoldi: V (N, k+1), H (k+1, k) with A V_k = V_{k+1} H, k <= m;
    stops early at a (near) breakdown or once the GMRES residual estimate is <= tol ||b||."""
    beta = float(np.linalg.norm(b))
    if beta == 0.0:
        return np.zeros((len(b), 1)), np.zeros((1, 0)), beta
    V = (np.asarray(b, dtype=float) / beta)[:, None]

    def gmres_done(V, H):
        k = H.shape[1]
        e1 = np.zeros(k + 1)
        e1[0] = beta
        y, *_ = np.linalg.lstsq(H, e1, rcond=None)
        return bool(np.linalg.norm(e1 - H @ y) <= tol * beta)

    V, H = _arnoldi_extend(matvec, V, np.zeros((1, 0)), m, gmres_done if tol > 0.0 else None)
    return V, H, beta


def _arnoldi_extend(matvec, V: np.ndarray, H: np.ndarray, m: int, done=None):
    """Continue the Arnoldi relation A V_k = V_{k+1} H (V (N, k+1), H (k+1, k)) to at most m
    columns of H; ``done(V, H)`` -> True ends it early; so does a (near) breakdown (then the last
    column of V is zero and h_{k+1,k} ~ 0: span V_k is invariant)."""
    k0 = H.shape[1]
    if k0 >= m or (k0 > 0 and not np.any(V[:, -1])):
        return V, H
    n = V.shape[0]
    Vn = np.zeros((n, m + 1))
    Hn = np.zeros((m + 1, m))
    Vn[:, :k0 + 1], Hn[:k0 + 1, :k0] = V, H
    scale = max(float(np.max(np.abs(H))) if H.size else 0.0, 1.0)
    k = k0
    for k in range(k0 + 1, m + 1):
        w = matvec(Vn[:, k - 1])
        for _ in range(2):  # modified Gram-Schmidt, one re-orthogonalisation pass
            for i in range(k):
                c = Vn[:, i] @ w
                Hn[i, k - 1] += c
                w = w - c * Vn[:, i]
        Hn[k, k - 1] = np.linalg.norm(w)
        if Hn[k, k - 1] <= 1e-14 * scale:
            break
        Vn[:, k] = w / Hn[k, k - 1]
        if done is not None and done(Vn[:, :k + 1], Hn[:k + 1, :k]):
            break
    return Vn[:, :k + 1], Hn[:k + 1, :k]


def _gmres(matvec, b: np.ndarray, m: int, tol: float):
    """GMRES(m) without restart: x minimising ||b - A x|| over the Krylov space; also V, H."""
    V, H, beta = _arnoldi(matvec, b, m, tol)
    k = H.shape[1]
    if k == 0:
        return np.zeros_like(b), V, H
    e1 = np.zeros(k + 1)
    e1[0] = beta
    y, *_ = np.linalg.lstsq(H, e1, rcond=None)
    return V[:, :k] @ y, V, H


def _scale(x: np.ndarray, px: np.ndarray) -> float:
    """State norm for relative residuals and difference steps: max(||x||, ||P(x)||) (not 0 at rest)."""
    return max(float(np.linalg.norm(x)), float(np.linalg.norm(px)), 1e-300)


def _fd_monodromy_product(P, x: np.ndarray, px: np.ndarray, fd_step: float, central: bool = False):
    """v -> M v by a forward (or central) difference of the map at x (P(x) = px given)."""
    xn = _scale(x, px)

    def mv(v: np.ndarray) -> np.ndarray:
        vn = float(np.linalg.norm(v))
        if vn == 0.0:
            return np.zeros_like(v)
        eps = fd_step * xn / vn
        if central:   # two independent periods: one batch
            plus, minus = P.many([x + eps * v, x - eps * v])
            return (plus.state - minus.state) / (2.0 * eps)
        return (P(x + eps * v).state - px) / eps

    return mv


def _ritz_multipliers(H: np.ndarray, n_mult: int) -> np.ndarray:
    """Ritz values of M from the Arnoldi relation of A = I - M: mu = 1 - eig(H_k), largest
    modulus first."""
    return ritz_pairs(H)[0][:n_mult]


def ritz_pairs(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mu, rho) of the Arnoldi relation A V_k = V_{k+1} H (H (k+1, k)) of A = I - M: the Ritz
    multipliers mu = 1 - theta (k,), largest modulus first, and their Ritz residuals
    rho = ||A V_k y - theta V_k y|| = |h_{k+1,k}| |e_k^T y| (unit y; module docstring)."""
    k = H.shape[1]
    if k == 0:
        return np.zeros(0, complex), np.zeros(0)
    theta, Y = np.linalg.eig(H[:k, :k])
    Y = Y / np.linalg.norm(Y, axis=0)
    rho = np.abs(H[k, k - 1]) * np.abs(Y[k - 1, :]) if H.shape[0] > k else np.zeros(k)
    mu = 1.0 - theta
    order = np.argsort(-np.abs(mu), kind="stable")
    return mu[order], rho[order]


def _krylov_multipliers(mv, V: np.ndarray, H: np.ndarray, n_mult: int, n_more: int, ritz_tol: float):
    """The ``n_mult`` leading Ritz multipliers of the Arnoldi relation (V, H) of I - M, the
    relation continued with ``mv`` (v -> M v) by at most ``n_more`` steps while one of them has a
    Ritz residual > ritz_tol. Returns (mu, rho, converged)."""
    n = V.shape[0]
    m = min(H.shape[1] + n_more, n)

    def done(V, H):
        return bool(np.all(ritz_pairs(H)[1][:n_mult] <= ritz_tol))

    if H.shape[1] == 0 or not done(V, H):
        V, H = _arnoldi_extend(lambda v: v - mv(v), V, H, m, done)
    mu, rho = ritz_pairs(H)
    k = H.shape[1]
    z = None
    if k:
        theta, Y = np.linalg.eig(H[:k, :k])
        j = int(np.argmin(np.abs((1.0 - theta) - mu[0])))
        z = V[:, :k] @ Y[:, j]
        z = z / np.linalg.norm(z)
    return mu[:n_mult], rho[:n_mult], bool(np.all(rho[:n_mult] <= ritz_tol)), z


def _leading_multiplier_confirmed(P, x: np.ndarray, px: np.ndarray, mu0: complex, z: np.ndarray | None,
                                  step: float) -> bool:
    """The leading Ritz multiplier mu0 checked by central-difference products at ``step`` (10x
    the Newton products' step, so the map's noise enters 10x less) on its Ritz vector z: the
    Rayleigh quotient z^H M z must lie within MULTIPLIER_CHECK_TOL of mu0. 2 periods for a real
    pair, 4 for a complex one (real and imaginary part of z)."""
    if z is None or not np.all(np.isfinite(z)):
        return False
    mv = _fd_monodromy_product(P, x, px, step, central=True)
    zr, zi = np.real(z), np.imag(z)
    mz = mv(zr) + (1j * mv(zi) if np.any(zi) else 0.0)
    mu_check = complex(np.vdot(z, mz) / np.vdot(z, z))
    return bool(abs(mu_check - mu0) <= MULTIPLIER_CHECK_TOL)


def floquet_multipliers_arnoldi(fmap: Callable[[np.ndarray], MapValue], x: np.ndarray, n_arnoldi: int = 16,
                                n_multipliers: int = 6, fd_step: float = 1e-4, start: np.ndarray | None = None,
                                px: np.ndarray | None = None, central: bool = True) -> tuple[np.ndarray, int]:
    """Dominant Floquet multipliers (largest modulus first, <= n_multipliers) of the fixed point
    x of ``fmap``: Ritz values of an ``n_arnoldi``-step Arnoldi run on the finite-difference
    monodromy, started from ``start`` (default: a fixed pseudo-random vector). Returns
    (multipliers, map evaluations).

    Central differences (default; 2 evaluations per product) with step 1e-4 of the state norm:
    truncation O(step^2) and noise / step both ~1e-8 .. 1e-5 for a map with noise ~1e-9. Near a
    fold two real multipliers come from a complex pair that has just split, and such a pair is
    sensitive to errors of the operator: on the FEM at 2 elements next to the fold,
    forward differences move the larger one by 2e-3 between steps 1e-4 and 1e-6."""
    P = fmap if isinstance(fmap, _Counter) else _Counter(fmap)
    c0 = P.count
    x = np.asarray(x, dtype=float)
    if px is None:
        px = P(x).state
    mv = _fd_monodromy_product(P, x, px, fd_step, central)
    b = start if start is not None else np.random.default_rng(12345).standard_normal(len(x))
    V, H, _ = _arnoldi(lambda v: v - mv(v), np.asarray(b, dtype=float), min(n_arnoldi, len(x)))
    return _ritz_multipliers(H, n_multipliers), P.count - c0


def _extrema_change(e0, e1) -> float:
    if e0 is None or e1 is None:
        return 0.0
    e0, e1 = np.asarray(e0, float), np.asarray(e1, float)
    spread = max(float(np.max(e1) - np.min(e1)), 1e-300)
    return float(np.max(np.abs(e1 - e0)) / spread)


def newton_krylov_orbit(fmap: Callable[[np.ndarray], MapValue], x0: np.ndarray, tol: float = 1e-8,
                        extrema_tol: float = 1e-6, max_newton: int = 12, max_periods: int = 200,
                        krylov_dim: int = 20, fd_step: float = 1e-5, n_multipliers: int = 6,
                        n_arnoldi: int = 16, multipliers: bool = True,
                        multiplier_fd_step: float = 1e-4, multiplier_method: str = "krylov",
                        ritz_tol: float = RITZ_TOL) -> OrbitResult:
    """Fixed point x of the period map ``fmap`` (x -> MapValue) near x0 (N,): see the module
    docstring for the method and the outcomes. ``tol``: relative residual
    ||P(x) - x|| / max(||x||, ||P(x)||);
    ``extrema_tol``: change of the per-period extrema (relative to their spread) between the
    last two Newton iterates; ``max_periods``: budget of map evaluations for the Newton
    iteration (a refinement of the multipliers comes on top). ``multiplier_method``: "krylov"
    (the last Newton step's Arnoldi data, continued by at most ``n_arnoldi`` forward products
    while a leading Ritz residual exceeds ``ritz_tol``; module docstring) or "arnoldi" (a fresh
    ``n_arnoldi``-step run of central products, step ``multiplier_fd_step``, 2 n_arnoldi periods:
    floquet_multipliers_arnoldi)."""
    if multiplier_method not in ("krylov", "arnoldi"):
        raise ValueError(f"multiplier_method = {multiplier_method!r}: must be 'krylov' or 'arnoldi'")
    if not (tol > 0 and math.isfinite(tol)):
        raise ValueError(f"tol = {tol!r}: must be finite and > 0")
    if not (0 < fd_step < 1):
        raise ValueError(f"fd_step = {fd_step!r}: must be in (0, 1)")
    P = _Counter(fmap)
    x = np.array(x0, dtype=float)
    res_hist: list[float] = []
    count_hist: list[int] = []
    try:
        val = P(x)
    except _MapFailed as exc:
        return OrbitResult(x, math.nan, P.count, exc.outcome, message="map failed at the start")
    px, ext = val.state, val.extrema
    res = float(np.linalg.norm(px - x) / _scale(x, px))
    outcome, message, dx, steps = "not-converged", "", None, 0
    ext_prev, krylov = None, None
    try:
        while True:
            if res <= tol and steps > 0 and _extrema_change(ext_prev, ext) <= extrema_tol:
                outcome = "converged"
                break
            if steps >= max_newton or P.count >= max_periods:
                message = f"budget used up ({steps} Newton steps, {P.count} periods)"
                break
            mv = _fd_monodromy_product(P, x, px, fd_step)
            r = px - x
            # inexact Newton: relative GMRES tolerance well below the contraction wanted
            eta = min(1e-2, max(1e-6, 0.1 * tol / max(res, 1e-300)))
            dx, Vk, Hk = _gmres(lambda v: v - mv(v), r, min(krylov_dim, len(x), max(1, max_periods - P.count - 1)),
                                eta)
            lam, accepted = 1.0, False
            for _ in range(4):  # backtracking on the residual norm
                xt = x + lam * dx
                vt = P(xt)
                rt = float(np.linalg.norm(vt.state - xt) / _scale(xt, vt.state))
                if rt < res or rt <= tol:
                    accepted = True
                    break
                lam *= 0.5
            steps += 1
            if not accepted:
                message = f"Newton step did not decrease the residual ({rt:.3g} >= {res:.3g})"
                break
            ext_prev, x, px, ext, res, val = ext, xt, vt.state, vt.extrema, rt, vt
            krylov = (Vk, Hk)
            res_hist.append(res)
            count_hist.append(P.count)
    except _MapFailed as exc:
        return OrbitResult(x, res, P.count, exc.outcome, newton_steps=steps, residuals=tuple(res_hist),
                           extrema=ext, message="the map failed during the Newton iteration",
                           newton_periods=P.count, periods_at_step=tuple(count_hist))
    newton_periods = P.count
    mu, rho, mconv = np.zeros(0, complex), np.zeros(0), False
    if multipliers:
        try:
            if multiplier_method == "krylov" and krylov is not None:
                mu, rho, mconv, z = _krylov_multipliers(_fd_monodromy_product(P, x, px, fd_step), *krylov,
                                                        n_multipliers, n_arnoldi, ritz_tol)
                if mu.size and not _leading_multiplier_confirmed(P, x, px, mu[0], z, multiplier_fd_step):
                    # the forward products at fd_step carried the map's noise: fall back to the
                    # central Arnoldi at multiplier_fd_step (module docstring)
                    mu, _ = floquet_multipliers_arnoldi(P, x, n_arnoldi, n_multipliers, multiplier_fd_step,
                                                        start=dx if dx is not None and np.any(dx) else None,
                                                        px=px)
                    rho, mconv = np.zeros(0), False
            else:
                mu, _ = floquet_multipliers_arnoldi(P, x, n_arnoldi, n_multipliers, multiplier_fd_step,
                                                    start=dx if dx is not None and np.any(dx) else None, px=px)
        except _MapFailed as exc:
            message = (message + "; " if message else "") + f"multipliers not computed: map {exc.outcome}"
    return OrbitResult(x, res, P.count, outcome, mu, ext, steps, tuple(res_hist), message, newton_periods,
                       tuple(count_hist), P.count - newton_periods, tuple(float(v) for v in rho), mconv, val)


def flow_period_map(problem, p, rtol: float = 1e-12, atol: float = 1e-14, method: str = "DOP853"):
    """The period map of a ``PeriodicForcedProblem`` at parameters p, by scipy's solve_ivp over
    one forcing period (scaled time s in [0, 1]): a black-box map for tests and for the ROM.
    Extrema: per-state max and min over 64 dense-output samples (concatenated, (2 n,))."""
    from scipy.integrate import solve_ivp

    p = np.asarray(p, dtype=float)
    s = np.linspace(0.0, 1.0, 65)

    def fmap(x: np.ndarray) -> MapValue:
        sol = solve_ivp(lambda t, y: problem.g(t, y, p), (0.0, 1.0), np.asarray(x, float), method=method,
                        rtol=rtol, atol=atol, t_eval=s)
        if not sol.success:
            return MapValue(None, None, "failed")
        return MapValue(sol.y[:, -1].copy(), np.concatenate([sol.y.max(axis=1), sol.y.min(axis=1)]))

    return fmap
