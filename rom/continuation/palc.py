"""Keller's pseudo-arclength continuation (Keller 1977; Allgower & Georg, ch. 2 & 6).

Unknowns y = (u, lam): u the discretisation's unknowns, lam the continued parameter.
Predictor y_k + ds t_k along the unit tangent; corrector: Newton on
F(u, lam) = 0, <t_k, y - y_k>_W = ds, solved as a bordered system with the analytic
Jacobians.  The next tangent solves [[Ju, Jp], [t_k^T W]] t = (0, 1) — this keeps its
orientation, so folds are passed in both directions.  Step control: Newton iteration count,
angle between successive tangents, optional largest parameter change; failed steps are
halved down to ds_min, then the branch stops with the reason.
"""

from __future__ import annotations

import time

import numpy as np

from .branch import Branch, PointInfo, SpecialPoint
from .events import EventLocator, classify_step, test_functions
from .linalg import BorderedSolver
from .options import ContinuationOptions

__all__ = ["continuation", "NewtonFailure", "Corrector"]


class NewtonFailure(RuntimeError):
    """The corrector did not converge (message says why)."""


def _with(p, ip, lam):
    q = np.array(p, dtype=float)
    q[ip] = lam
    return q


class Corrector:
    """Newton corrector for F(u, lam) = 0 plus one linear constraint <c, y> = c0.

    Holds the problem, discretisation, parameter index ip, base parameters and the weights
    W (N+1,) of the arclength inner product.
    """

    def __init__(self, problem, disc, ip, p_base, W):
        self.problem, self.disc, self.ip = problem, disc, ip
        self.p_base = np.array(p_base, dtype=float)
        self.W = W
        self.nevals = 0
        self.nres = 0

    def params(self, lam):
        return _with(self.p_base, self.ip, lam)

    def linearise(self, y):
        self.nevals += 1
        return self.disc.evaluate(self.problem, y[:-1], self.params(y[-1]), [self.ip])

    def residual(self, y):
        self.nres += 1
        return self.disc.evaluate(self.problem, y[:-1], self.params(y[-1]), [self.ip],
                                  jac=False).F

    def solve(self, y0, c, c0, tol, maxit, chord_rate=0.25):
        """Newton-chord from y0; returns (y, iterations).  Raises NewtonFailure.

        The Jacobian is factorised at y0 and reused while the iteration contracts by at
        least chord_rate per step (residual-only evaluations are much cheaper, above all for
        shooting); otherwise it is refreshed.  Converged when the (rate-corrected) step is
        below tol, relative.
        """
        y = np.array(y0, dtype=float)
        prev, solver, prev_fresh = np.inf, None, True
        for it in range(1, maxit + 1):
            try:
                if solver is None:
                    lin = self.linearise(y)
                    F = lin.F
                    solver = BorderedSolver(lin.Ju, lin.Jp, c[None, :-1], [[c[-1]]])
                    fresh = True
                else:
                    F = self.residual(y)
                    fresh = False
                r = np.concatenate([F, [c @ y - c0]])
                z = solver.solve(-r)
            except Exception as exc:  # user code, singular matrix, overflow: a failed step
                raise NewtonFailure(f"{type(exc).__name__}: {exc}") from exc
            y = y + z
            du = np.max(np.abs(z[:-1])) / (1.0 + np.max(np.abs(y[:-1])))
            dl = abs(z[-1]) / (1.0 + abs(y[-1]))
            err = max(du, dl)
            if not np.isfinite(err):
                raise NewtonFailure("non-finite Newton step")
            # chord contraction rate, estimated only from two consecutive chord steps
            rate = err / prev if (not fresh and not prev_fresh and prev < np.inf) else 0.0
            if err <= tol or (0.0 < rate < 0.5 and err * rate / (1.0 - rate) <= 0.1 * tol):
                return y, it
            if it >= 3 and err > 2.0 * prev and fresh:
                raise NewtonFailure(f"Newton diverging (step {err:.2e} after {prev:.2e})")
            if not fresh and prev < np.inf and err > chord_rate * prev:
                solver = None  # refresh the Jacobian
            prev, prev_fresh = err, fresh
        raise NewtonFailure(f"Newton did not converge in {maxit} iterations (last step {err:.2e})")

    def tangent(self, lin, t_ref):
        """Unit tangent (W-norm) at a converged point, oriented like t_ref (N+1,)."""
        c = self.W * t_ref
        rhs = np.zeros(len(t_ref))
        rhs[-1] = 1.0
        t = BorderedSolver(lin.Ju, lin.Jp, c[None, :-1], [[c[-1]]]).solve(rhs)
        return t / np.sqrt(np.sum(self.W * t * t))


def _point_data(problem, disc, y, lin, p, compute_extrema):
    mu = np.linalg.eigvals(lin.monodromy())
    mu = mu[np.argsort(-np.abs(mu), kind="stable")]
    if compute_extrema:
        xmax, xmin = disc.extrema(problem, y[:-1], p)
    else:
        xmax = xmin = np.full(problem.n, np.nan)
    return mu, xmax, xmin


def continuation(problem, x0_orbit, p0, par_name, discretisation,
                 options: ContinuationOptions | None = None) -> Branch:
    """Continue periodic orbits of ``problem`` in parameter ``par_name``.

    x0_orbit: initial guess — state x(0) (n,), the discretisation's unknown vector, or a
    callable s (k,) -> (k, n) on scaled time s in [0, 1]; p0 (npar,) parameters at the start.
    Returns a ``Branch`` (always: failures end the branch with a stop_reason).
    """
    opts = options or ContinuationOptions()
    t_start = time.perf_counter()
    disc = discretisation
    ip = problem.index(par_name)
    p0 = np.asarray(p0, dtype=float)
    u0 = disc.unknowns_from_orbit(problem, x0_orbit, p0)
    w = disc.weights(problem, u0)
    W = np.concatenate([opts.theta * w, [1.0 - opts.theta]])
    cor = Corrector(problem, disc, ip, p0, W)
    N1 = u0.size + 1

    rec = {k: [] for k in ("par", "params", "x0", "xmax", "xmin", "mult", "nun", "ds", "it",
                           "u", "t")}
    special, warnings = [], []

    def empty_branch(reason):
        return Branch(par_name, problem.par_names, disc.name, np.zeros(0), np.zeros((0, problem.npar)),
                      np.zeros((0, problem.n)), np.zeros((0, problem.n)), np.zeros((0, problem.n)),
                      np.zeros((0, problem.n), complex), np.zeros(0, int), np.zeros(0, bool),
                      np.zeros(0), np.zeros(0, int), [], [], [], reason, warnings,
                      time.perf_counter() - t_start)

    if opts.check_jacobians:
        try:
            x_chk = disc.state0(problem, u0)
            errs = problem.check_jacobians(0.3 * problem.period(p0), x_chk, p0)
            bad = {k: v for k, v in errs.items() if not v <= 1e-6}
            if bad:
                warnings.append("user derivatives disagree with finite differences of f "
                                f"(scaled errors {bad}): Newton will converge slowly or not")
        except Exception as exc:
            warnings.append(f"derivative check failed: {type(exc).__name__}: {exc}")

    # -- first point: correct at fixed parameter ------------------------------------------------
    e_lam = np.zeros(N1)
    e_lam[-1] = 1.0
    y = np.concatenate([u0, [p0[ip]]])
    try:
        y, it0 = cor.solve(y, e_lam, p0[ip], opts.newton_tol, 3 * opts.newton_maxit)
        lin = cor.linearise(y)
        t = cor.tangent(lin, e_lam / W[-1])
    except Exception as exc:
        return empty_branch(f"no convergence at the start point: {exc}")
    t = t if np.sign(t[-1]) == np.sign(opts.direction) or t[-1] == 0 else -t
    locator = EventLocator(cor, opts)

    def record(y, lin, t, ds, it):
        p = cor.params(y[-1])
        mu, xmax, xmin = _point_data(problem, disc, y, lin, p, opts.compute_extrema)
        rec["par"].append(y[-1]); rec["params"].append(p); rec["x0"].append(disc.state0(problem, y[:-1]))
        rec["xmax"].append(xmax); rec["xmin"].append(xmin); rec["mult"].append(mu)
        rec["nun"].append(int(np.sum(np.abs(mu) > 1.0))); rec["ds"].append(ds); rec["it"].append(it)
        rec["u"].append(y[:-1].copy()); rec["t"].append(t.copy())
        return PointInfo(float(y[-1]), p, rec["x0"][-1], xmax, xmin, mu, rec["nun"][-1] == 0,
                         len(rec["par"]) - 1)

    try:
        info = record(y, lin, t, 0.0, it0)
    except Exception as exc:
        return empty_branch(f"post-processing of the start point failed: {exc}")
    tf = test_functions(lin.monodromy(), t)
    stop_reason = None
    if opts.stop is not None:
        r = opts.stop(info)
        if r:
            stop_reason = str(r)
    ds = opts.ds
    lo, hi = opts.par_min, opts.par_max
    if not lo <= y[-1] <= hi:
        stop_reason = stop_reason or "start point outside the parameter bounds"

    while stop_reason is None:
        if len(rec["par"]) >= opts.max_steps:
            stop_reason = "maximum number of steps reached"
            break
        if np.isfinite(opts.max_dpar) and t[-1] != 0.0:  # resolution cap, avoids rejections
            ds = min(ds, max(0.95 * opts.max_dpar / abs(t[-1]), opts.ds_min))
        c = W * t
        y_pred = y + ds * t
        try:
            y_new, it = cor.solve(y_pred, c, c @ y + ds, opts.newton_tol, opts.newton_maxit)
            lin_new = cor.linearise(y_new)
            t_new = cor.tangent(lin_new, t)
            reject = None
            cosang = float(np.sum(W * t * t_new))
            if np.arccos(np.clip(cosang, -1.0, 1.0)) > opts.max_angle:
                reject = "angle"
            elif abs(y_new[-1] - y[-1]) > opts.max_dpar:
                reject = "dpar"
        except NewtonFailure as exc:
            reject, fail_msg = "newton", str(exc)
        if reject is not None:
            if ds <= opts.ds_min * (1.0 + 1e-12):
                if reject == "newton":
                    stop_reason = f"corrector failed at the minimum step size: {fail_msg}"
                    break
                warnings.append(f"step accepted at ds_min despite {reject} criterion near "
                                f"{par_name}={y[-1]:.12g}")
            else:
                ds = max(ds * opts.shrink, opts.ds_min)
                continue
        # -- parameter bounds: replace the step's end by the point exactly at the bound -------------
        hit_bound = None
        if not lo <= y_new[-1] <= hi:
            bound = lo if y_new[-1] < lo else hi
            frac = (bound - y[-1]) / (y_new[-1] - y[-1])
            try:
                y_b, _ = cor.solve(y + frac * (y_new - y), e_lam, bound, opts.newton_tol,
                                   opts.newton_maxit)
                lin_b = cor.linearise(y_b)
                t_b = cor.tangent(lin_b, t)
            except NewtonFailure as exc:
                ds = max(ds * opts.shrink, opts.ds_min)
                if ds <= opts.ds_min:
                    stop_reason = f"corrector failed at the parameter bound: {exc}"
                    break
                continue
            y_new, lin_new, t_new, hit_bound = y_b, lin_b, t_b, bound
        tf_new = test_functions(lin_new.monodromy(), t_new)
        step = classify_step(tf, tf_new)
        if not step.consistent and ds > 4 * opts.ds_min and hit_bound is None:
            ds = max(ds * opts.shrink, opts.ds_min)  # resolve several crossings in one step
            continue
        if not step.consistent:
            warnings.append(f"multiplier count change {step.dcount} not explained by test "
                            f"functions between {par_name}={y[-1]:.12g} and {y_new[-1]:.12g}")
        sigma_end = float(np.sum(W * t * (y_new - y)))
        # -- accept ------------------------------------------------------------------------------
        k = len(rec["par"]) - 1
        try:
            if opts.detect_events and step.crossings:
                special.extend(locator.locate(y, t, tf, y_new, tf_new, sigma_end,
                                              step.crossings, k))
            info = record(y_new, lin_new, t_new, ds, it)
        except Exception as exc:  # e.g. the user model failing in the extrema integration
            stop_reason = f"post-processing of an accepted point failed: {type(exc).__name__}: {exc}"
            break
        if opts.verbose:
            print(f"[{k + 1}] {par_name}={y_new[-1]:.10g} ds={ds:.3g} it={it} "
                  f"unstable={rec['nun'][-1]}")
        y, lin, t, tf = y_new, lin_new, t_new, tf_new
        if opts.stop is not None:
            try:
                r = opts.stop(info)
            except Exception as exc:
                r = f"stop predicate raised {type(exc).__name__}: {exc}"
            if r:
                stop_reason = str(r)
                break
        if hit_bound is not None:
            stop_reason = "parameter bound reached"
            break
        if it <= opts.newton_fast and reject is None:
            ds = min(ds * opts.grow, opts.ds_max)
        elif it >= opts.newton_slow:
            ds = max(ds * opts.shrink, opts.ds_min)

    # -- endpoint --------------------------------------------------------------------------------
    if rec["par"]:
        special.append(SpecialPoint("endpoint", float(rec["par"][-1]), rec["params"][-1],
                                    rec["u"][-1], rec["x0"][-1], rec["xmax"][-1], rec["xmin"][-1],
                                    rec["mult"][-1], len(rec["par"]) - 1, rec["t"][-1],
                                    {"reason": stop_reason}))
        special.insert(0, SpecialPoint("endpoint", float(rec["par"][0]), rec["params"][0],
                                       rec["u"][0], rec["x0"][0], rec["xmax"][0], rec["xmin"][0],
                                       rec["mult"][0], 0, rec["t"][0], {"reason": "start"}))
    nun = np.array(rec["nun"], dtype=int)
    return Branch(par_name, problem.par_names, disc.name, np.array(rec["par"]),
                  np.array(rec["params"]), np.array(rec["x0"]), np.array(rec["xmax"]),
                  np.array(rec["xmin"]), np.array(rec["mult"]), nun, nun == 0,
                  np.array(rec["ds"]), np.array(rec["it"]), rec["u"], rec["t"], special,
                  stop_reason, warnings, time.perf_counter() - t_start)
