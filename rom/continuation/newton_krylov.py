"""Periodic orbits of a black-box period map by Newton-Krylov shooting, with Floquet multipliers.

The map P: R^N -> R^N (one forcing period from state x) is all the solver knows: a callable
returning a :class:`MapValue` (next state, optional per-period extrema, an outcome). The fixed
point P(x) = x is found by Newton's method; each step solves

    (I - M) dx = P(x) - x,      M = dP/dx (the monodromy matrix),

by GMRES (Saad & Schultz 1986) with finite-difference Jacobian-vector products
M v ~ (P(x + eps v) - P(x)) / eps, eps = fd_step * ||x|| / ||v|| (Kelley, Solving Nonlinear
Equations with Newton's Method, SIAM 2003, ch. 3). GMRES is written out (rom.continuation.krylov,
modified Gram-Schmidt Arnoldi) because its Arnoldi basis V and Hessenberg matrix H are needed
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
central Arnoldi run instead (floquet_multipliers_arnoldi, 2 n_arnoldi periods; with
``refine_tol`` it stops once its leading Ritz residuals are below it).

Parallel periods (``block_size`` > 1, or None with a map whose ``batch_width`` > 1): block GMRES
(rom.continuation.block_krylov) expands ``block_size`` directions per round, their products one
batch of independent periods (rom.continuation.batch). Its start block is seeded with products
computed in the same batch as the trial's period: at the first step along x itself (a
pseudo-random direction is a poor seed: on the FEM the map amplifies one 200-fold, an
inconsistent acceleration), then along the previous step's leading Ritz vectors, and, when
Newton's contraction predicts the step converges, along the Ritz residual of the least converged
leading pair, which then serves the multipliers. Seed products use the multiplier step (1e-4,
below it the map's noise dominates a forward difference), the rest ``fd_step``. The multipliers
are the Ritz pairs of the last step's space (block_krylov.subspace_ritz), checked as below.
``block_size`` 1 is the plain GMRES above, evaluation for evaluation.

Preconditioning (``preconditioner``, a MonodromyEstimate M_est, e.g. a closed-form linear
monodromy): GMRES on (I - M)(I - M_est)^-1, M_est updated on every Krylov space, the step's
component along M_est's slow eigenvector bounded (newton_steps.PreconditionedStep;
docs/solid-model.md). ``deflate``: known fixed points to stay away from (deflated Newton).

Stopping (all outcomes are results, never exceptions):
* "converged": ||P(x) - x|| <= tol ||x||  and the per-period extrema changed by <= extrema_tol
  (relative to their spread) from the previous Newton iterate, or (``predict_extrema``) the
  change the next correction would make is: the last change scaled by ||dx_next|| / ||dx_last||,
  dx_next the correction of the new residual on the last step's Krylov space (the GMRES minimiser
  there, no period; to first order the extrema move in proportion to the state along the
  correction, which near the fixed point points the same way step after step, along the slow
  Floquet directions);
* "not-converged": the Newton steps or the period budget are used up, or a step stopped
  decreasing the residual (with ``min_decrease``: a step after the first decreased it by less
  than that fraction, a stall); the residual is reported, no multipliers (they belong to an orbit);
* any outcome the map returns (e.g. "pull-in"): passed on as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .krylov import ritz_pairs  # noqa: F401  (re-exported)
from .newton_steps import (MULTIPLIER_CHECK_TOL, ArnoldiStep, BlockStep, Counter as _Counter,  # noqa: F401
                           MapFailed as _MapFailed, MonodromyEstimate, PreconditionedStep,
                           floquet_multipliers_arnoldi,
                           leading_multiplier_confirmed as _leading_multiplier_confirmed, scale as _scale)

__all__ = ["MapValue", "OrbitResult", "newton_krylov_orbit", "floquet_multipliers_arnoldi",
           "flow_period_map", "RITZ_TOL", "MULTIPLIER_CHECK_TOL", "ritz_pairs", "MonodromyEstimate"]

#: Ritz residual ||(I - M) v - theta v|| (unit v) below which a multiplier counts as converged in
#: the Krylov space: the accuracy of one finite-difference product, ~1e-5 of its norm (noise
#: ~1e-9 / step 1e-5 .. 1e-4 and truncation; docs/fem-model.md, "Multipliers")
RITZ_TOL = 1e-5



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
    period_rounds: int = 0     # rounds of parallel periods (the wall-time unit; = periods on one worker)
    newton_rounds: int = 0     # those of the Newton iteration

    @property
    def stable(self) -> bool | None:
        """All computed multipliers inside the unit circle (None without multipliers)."""
        if len(self.multipliers) == 0:
            return None
        return bool(np.max(np.abs(self.multipliers)) < 1.0)


def _extrema_change(e0, e1) -> float:
    if e0 is None or e1 is None:
        return 0.0
    e0, e1 = np.asarray(e0, float), np.asarray(e1, float)
    spread = max(float(np.max(e1) - np.min(e1)), 1e-300)
    return float(np.max(np.abs(e1 - e0)) / spread)


def _deflation(known):
    """m(z) = prod (1 / r_i^2 + 1), r_i = ||z - z_i|| / ||z_i||, and the deflated step
    tau dx, tau = 1 / (1 - grad(log m) . dx) (Farrell et al., SIAM J. Sci. Comput. 37 (2015) A2026)."""

    def factor(z):
        return float(np.prod([1.0 / (np.linalg.norm(z - k) / np.linalg.norm(k)) ** 2 + 1.0 for k in known]))

    def step(x, dx):
        glog = sum(-2.0 * (x - kz) / (np.linalg.norm(x - kz) ** 2 * (1.0 + (np.linalg.norm(x - kz)
                                                                           / np.linalg.norm(kz)) ** 2))
                   for kz in known)
        return dx / (1.0 - float(glog @ dx))

    return factor, step


def _predicted_change(step, r: np.ndarray, last_step, e0, e1) -> float:
    """The extrema change the next Newton correction would make (module docstring, "Stopping"):
    the last change times ||dx_next|| / ||dx_last||; inf without a prediction."""
    if last_step is None or e0 is None or e1 is None:
        return math.inf
    dx = step.predict(r)
    n_last = float(np.linalg.norm(last_step))
    if dx is None or n_last == 0.0 or not np.all(np.isfinite(dx)):
        return math.inf
    return _extrema_change(e0, e1) * float(np.linalg.norm(dx)) / n_last


def _expect_converged(res0: float, hist: list, tol: float) -> bool:
    """Newton's contraction res_k = C res_{k-1}^2, C from the last step: is the next res <= tol?"""
    if not hist:
        return False
    prev = hist[-2] if len(hist) > 1 else res0
    return hist[-1] ** 3 / max(prev, 1e-300) ** 2 <= tol


def _step_solver(fmap, n: int, fd_step: float, block_size, preconditioner, n_mult: int):
    """The Newton step's linear solver (rom.continuation.newton_steps) and the batch width."""
    width = getattr(fmap, "batch_width", 1) if block_size is None else block_size
    if isinstance(width, bool) or int(width) != width or width < 1:
        raise ValueError(f"block_size = {block_size!r}: must be None or an integer >= 1")
    width = int(width)
    if preconditioner is not None:
        return PreconditionedStep(fd_step, preconditioner), width
    return (BlockStep(fd_step, width, n, n_mult) if width > 1 else ArnoldiStep(fd_step)), width


def newton_krylov_orbit(fmap: Callable[[np.ndarray], MapValue], x0: np.ndarray, tol: float = 1e-8,
                        extrema_tol: float = 1e-6, max_newton: int = 12, max_periods: int = 200,
                        krylov_dim: int = 20, fd_step: float = 1e-5, n_multipliers: int = 6,
                        n_arnoldi: int = 16, multipliers: bool = True,
                        multiplier_fd_step: float = 1e-4, multiplier_method: str = "krylov",
                        ritz_tol: float = RITZ_TOL, block_size: int | None = 1,
                        preconditioner: MonodromyEstimate | None = None, deflate: tuple = (),
                        failed_trial: str = "stop", predict_extrema: bool = False,
                        refine_tol: float | None = None,
                        fd_step_rule: Callable[[MapValue], float] | None = None,
                        min_decrease: float = 0.0) -> OrbitResult:
    """Fixed point x of the period map ``fmap`` (x -> MapValue) near x0 (N,): see the module
    docstring for the method and the outcomes. ``tol``: relative residual
    ||P(x) - x|| / max(||x||, ||P(x)||);
    ``extrema_tol``: change of the per-period extrema (relative to their spread) between the
    last two Newton iterates; ``max_periods``: budget of map evaluations for the Newton
    iteration (a refinement of the multipliers comes on top). ``multiplier_method``: "krylov"
    (the last Newton step's Arnoldi data, continued by at most ``n_arnoldi`` forward products
    while a leading Ritz residual exceeds ``ritz_tol``; module docstring) or "arnoldi" (a fresh
    ``n_arnoldi``-step run of central products, step ``multiplier_fd_step``, 2 n_arnoldi periods:
    floquet_multipliers_arnoldi).
    ``block_size``: products per round (block GMRES, rom.continuation.block_krylov; 1: GMRES;
    None: the map's ``batch_width``, its parallel periods). ``preconditioner``: a
    MonodromyEstimate M_est: GMRES on (I - M)(I - M_est)^-1, M_est updated on every Krylov
    space and its trust bound applied to the step; the multipliers then by Rayleigh-Ritz on
    M_est's leading eigenvectors, at a converged point only (newton_steps.PreconditionedStep).
    ``deflate``: known fixed points (N,) to stay away from (deflated Newton).
    ``failed_trial``: "stop" (a trial the map fails ends the solve with the map's outcome) or
    "reject" (halve the step). ``predict_extrema``: the extrema test also passes when the change the next
    Newton correction would make, predicted without a period, is <= extrema_tol (module
    docstring, "Stopping"). ``refine_tol``: the central Arnoldi run that replaces an unconfirmed
    Krylov multiplier stops once its ``n_multipliers`` leading Ritz residuals are <= refine_tol
    (None: all ``n_arnoldi`` steps). ``fd_step_rule``: the step of every product after the start's
    period (Newton's, the seeds', the multipliers' check and refinement) as a function of that
    period's MapValue, e.g. of the orbit's amplitude (None: ``fd_step`` and ``multiplier_fd_step``).
    ``min_decrease``: a Newton step after the first that lowers the residual by less than this
    fraction of it (and leaves it above ``tol``) ends the solve, "not-converged" (stalled: the map's noise, or no orbit
    there); 0: only a step that does not lower it. The multipliers are computed at a converged
    orbit only (a point that is not one has none)."""
    if multiplier_method not in ("krylov", "arnoldi"):
        raise ValueError(f"multiplier_method = {multiplier_method!r}: must be 'krylov' or 'arnoldi'")
    if failed_trial not in ("stop", "reject"):
        raise ValueError(f"failed_trial = {failed_trial!r}: must be 'stop' or 'reject'")
    if not (tol > 0 and math.isfinite(tol)):
        raise ValueError(f"tol = {tol!r}: must be finite and > 0")
    if not (0 < fd_step < 1):
        raise ValueError(f"fd_step = {fd_step!r}: must be in (0, 1)")
    if not (0 <= min_decrease < 1):
        raise ValueError(f"min_decrease = {min_decrease!r}: must be in [0, 1)")
    x = np.array(x0, dtype=float)
    step, width = _step_solver(fmap, len(x), fd_step, block_size, preconditioner, n_multipliers)
    P = _Counter(fmap, width)
    known = [np.asarray(k, dtype=float) for k in deflate]
    deflation, deflated = _deflation(known)
    res_hist: list[float] = []
    count_hist: list[int] = []

    def evaluate(xt, px_near):
        """The period at xt and the step solver's seed products (one batch)."""
        extra = step.trial_points(xt, px_near)
        if not extra:
            return P(xt), []
        vals = P.many([xt] + extra)
        return vals[0], vals[1:]

    try:
        val, seeds = evaluate(x, x)
    except _MapFailed as exc:
        return OrbitResult(x, math.nan, P.count, exc.outcome, message="map failed at the start",
                           period_rounds=P.rounds)
    px, ext = val.state, val.extrema
    if fd_step_rule is not None:
        fd_step = multiplier_fd_step = float(fd_step_rule(val))
        if not (0 < fd_step < 1):
            raise ValueError(f"fd_step_rule gave {fd_step!r}: must be in (0, 1)")
        step.fd_step = fd_step
        if hasattr(step, "seed_step"):
            step.seed_step = fd_step
    step.accepted(x, px, seeds)
    step.krylov = None
    res = res0 = float(np.linalg.norm(px - x) / _scale(x, px))
    outcome, message, dx, steps = "not-converged", "", None, 0
    ext_prev, last_step = None, None
    try:
        while True:
            if res <= tol and steps > 0 and (_extrema_change(ext_prev, ext) <= extrema_tol or (
                    predict_extrema and _predicted_change(step, px - x, last_step, ext_prev, ext) <= extrema_tol)):
                outcome = "converged"
                break
            if steps >= max_newton or P.count >= max_periods:
                message = f"budget used up ({steps} Newton steps, {P.count} periods)"
                break
            r = px - x
            # inexact Newton: relative GMRES tolerance well below the contraction wanted
            eta = min(1e-2, max(1e-6, 0.1 * tol / max(res, 1e-300)))
            # Newton's contraction res_k ~ C res_{k-1}^2: is this step expected to converge?
            final = _expect_converged(res0, res_hist, tol)
            dx = step.solve(P, x, px, r, eta, min(krylov_dim, len(x), max(1, max_periods - P.count - 1)), final)
            if known:
                dx = deflated(x, dx)
            dx = step.limit(x, dx)
            lam, accepted, rt = 1.0, False, math.inf
            for _ in range(4):  # backtracking on the residual norm
                xt = x + lam * dx
                try:
                    vt, seeds = evaluate(xt, px)
                    rt = float(np.linalg.norm(vt.state - xt) / _scale(xt, vt.state))
                except _MapFailed:
                    if failed_trial == "stop":
                        raise
                    rt = math.inf
                if (rt * deflation(xt) < res * deflation(x) if known else rt < res) or rt <= tol:
                    accepted = True
                    break
                lam *= 0.5
            steps += 1
            if not accepted:
                message = f"Newton step did not decrease the residual ({rt:.3g} >= {res:.3g})"
                break
            stalled = steps >= 2 and rt > tol and rt > (1.0 - min_decrease) * res
            if stalled:
                message = f"Newton stalled: a step lowered the residual only from {res:.3g} to {rt:.3g}"
            ext_prev, last_step, x, px, ext, res, val = ext, xt - x, xt, vt.state, vt.extrema, rt, vt
            step.accepted(x, px, seeds)
            res_hist.append(res)
            count_hist.append(P.count)
            if stalled:
                break
    except _MapFailed as exc:
        return OrbitResult(x, res, P.count, exc.outcome, newton_steps=steps, residuals=tuple(res_hist),
                           extrema=ext, message="the map failed during the Newton iteration",
                           newton_periods=P.count, periods_at_step=tuple(count_hist), period_rounds=P.rounds,
                           newton_rounds=P.rounds)
    newton_periods, newton_rounds = P.count, P.rounds
    mu, rho, mconv = np.zeros(0, complex), np.zeros(0), False
    start = dx if dx is not None and np.any(dx) else None
    if multipliers and outcome == "converged":
        try:
            if preconditioner is not None:
                mu, rho, _, z = step.ritz(P, x, px, n_multipliers, 0, ritz_tol)
                mconv = _leading_multiplier_confirmed(P, x, px, mu[0], z, multiplier_fd_step)
                if not mconv and not message:
                    message = "leading multiplier not confirmed by central products"
            elif multiplier_method == "krylov" and step.krylov is not None:
                mu, rho, mconv, z = step.ritz(P, x, px, n_multipliers, n_arnoldi, ritz_tol)
                if mu.size and not _leading_multiplier_confirmed(P, x, px, mu[0], z, multiplier_fd_step):
                    # the forward products at fd_step carried the map's noise: fall back to the
                    # central Arnoldi at multiplier_fd_step (module docstring)
                    mu, _ = floquet_multipliers_arnoldi(P, x, n_arnoldi, n_multipliers, multiplier_fd_step,
                                                        start=start, px=px, ritz_tol=refine_tol)
                    rho, mconv = np.zeros(0), False
            else:
                mu, _ = floquet_multipliers_arnoldi(P, x, n_arnoldi, n_multipliers, multiplier_fd_step,
                                                    start=start, px=px)
        except _MapFailed as exc:
            message = (message + "; " if message else "") + f"multipliers not computed: map {exc.outcome}"
    return OrbitResult(x, res, P.count, outcome, mu, ext, steps, tuple(res_hist), message, newton_periods,
                       tuple(count_hist), P.count - newton_periods, tuple(float(v) for v in rho), mconv, val,
                       P.rounds, newton_rounds)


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
