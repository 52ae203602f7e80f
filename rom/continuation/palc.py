"""Periodic orbits in one parameter: the problem the driver follows, and ``continuation``.

Unknowns y = (u, lam): u the discretisation's unknowns (discretisation.py), lam the
continued parameter; equations F(u, lam) = 0 with the analytic Jacobians [Ju, Jp].  The
pseudo-arclength loop (predictor, Newton-chord corrector, tangent, step size, bounds,
events) is the one of driver.py; this module says what the curve is: its residual and
bordered Newton matrix [[Ju, Jp], [c^T]] (linalg.BorderedSolver), the arclength weights
||(u, lam)||^2 = theta <u, u>_w + (1 - theta) lam^2, the test functions of events.py (fold,
branch point, period doubling, Neimark-Sacker) and the ``Branch`` built from the run.
"""

from __future__ import annotations

import time

import numpy as np

from . import driver
from .branch import Branch, PointInfo, SpecialPoint
from .driver import STEP_FAILURES, NewtonFailure
from .events import classify_step, multipliers, test_functions
from .linalg import BorderedSolver
from .options import ContinuationOptions

__all__ = ["continuation", "OrbitProblem", "NewtonFailure"]


def _with(p, ip, lam):
    q = np.array(p, dtype=float)
    q[ip] = lam
    return q


class OrbitProblem:
    """Periodic orbits of ``problem`` (a PeriodicForcedProblem) discretised by ``disc``, in
    parameter index ip from the base parameters p_base (npar,); W (N+1,) arclength weights;
    bounds (lo, hi) of the parameter; compute_extrema: orbit extrema at every point."""

    kind = "periodic-orbit"
    nfree = 1
    chord = True  # a residual costs much less than a Jacobian (shooting: no variational eqs)
    terminal: dict = {}
    start_failure = "no convergence at the start point"

    def __init__(self, problem, disc, ip, p_base, W, bounds=(-np.inf, np.inf),
                 compute_extrema=True):
        self.problem, self.disc, self.ip = problem, disc, ip
        self.p_base = np.array(p_base, dtype=float)
        self.W = W
        self.bounds = [tuple(bounds)]
        self.compute_extrema = compute_extrema
        self.par_name = problem.par_names[ip]

    def params(self, lam):
        return _with(self.p_base, self.ip, lam)

    def where(self, y) -> str:
        return f"{self.par_name}={y[-1]:.12g}"

    # -- equations -----------------------------------------------------------------------------
    def linearise(self, y):
        return self.disc.evaluate(self.problem, y[:-1], self.params(y[-1]), [self.ip])

    def residual(self, y):
        return self.disc.evaluate(self.problem, y[:-1], self.params(y[-1]), [self.ip],
                                  jac=False).F

    def solver(self, lin, c):
        """Factorised [[Ju, Jp], [c_u^T, c_lam]]."""
        return BorderedSolver(lin.Ju, lin.Jp, c[None, :-1], [[c[-1]]], pattern=lin.bordered)

    def accept(self, lin) -> None:
        """Nothing to refresh after an accepted step."""

    # -- events ----------------------------------------------------------------------------------
    def test_values(self, lin, t) -> dict:
        return test_functions(lin.monodromy(), t)

    def classify_step(self, tf0, tf1):
        return classify_step(tf0, tf1)

    def classify_event(self, kind, y, lin, t, tf, t0, t1):
        """(type, info) of a located sign change, or None for a neutral saddle."""
        mu = multipliers(lin.monodromy())
        if kind == "neimark-sacker":
            iu = np.triu_indices(len(mu), 1)
            prods = np.outer(mu, mu)[iu]
            j = int(np.argmin(np.abs(prods - 1.0)))
            a, b = iu[0][j], iu[1][j]
            if abs(mu[a].imag) < 1e-8 * max(1.0, abs(mu[a])) or abs(mu[a] - np.conj(mu[b])) > 1e-6:
                return None  # neutral saddle (real pair with product 1): no bifurcation
            return kind, {"angle_rad": float(abs(np.angle(mu[a])))}
        target = -1.0 if kind == "period-doubling" else 1.0
        return kind, {"critical_multiplier": float(np.real(mu[np.argmin(np.abs(mu - target))]))}

    def _extrema(self, u, p):
        if self.compute_extrema:
            return self.disc.extrema(self.problem, u, p)
        return (np.full(self.problem.n, np.nan),) * 2

    def special_point(self, typ, y, lin, t, index, info) -> SpecialPoint:
        p = self.params(y[-1])
        xmax, xmin = self._extrema(y[:-1], p)
        return SpecialPoint(typ, float(y[-1]), p, y[:-1].copy(), self.disc.state0(self.problem, y[:-1]),
                            xmax, xmin, multipliers(lin.monodromy()), index,
                            None if t is None else t.copy(), info)

    # -- results ---------------------------------------------------------------------------------
    def record(self, y, lin, index) -> PointInfo:
        p = self.params(y[-1])
        mu = multipliers(lin.monodromy())
        xmax, xmin = self._extrema(y[:-1], p)
        return PointInfo(float(y[-1]), p, self.disc.state0(self.problem, y[:-1]), xmax, xmin, mu,
                         int(np.sum(np.abs(mu) > 1.0)) == 0, index)

    def branch(self, run: driver.ContinuationRun, elapsed_s: float) -> Branch:
        """The public ``Branch`` of a run (endpoints added as special points)."""
        pr, pts = self.problem, run.points
        if not pts:
            return Branch(self.par_name, pr.par_names, self.disc.name, np.zeros(0),
                          np.zeros((0, pr.npar)), np.zeros((0, pr.n)), np.zeros((0, pr.n)),
                          np.zeros((0, pr.n)), np.zeros((0, pr.n), complex), np.zeros(0, int),
                          np.zeros(0, bool), np.zeros(0), np.zeros(0, int), [], [], [],
                          run.stop_reason, run.warnings, elapsed_s, run)
        infos = [p.info for p in pts]
        u = [p.y[:-1].copy() for p in pts]
        tangents = [p.t.copy() for p in pts]
        nun = np.array([int(np.sum(np.abs(i.multipliers) > 1.0)) for i in infos], dtype=int)

        def endpoint(k, reason):
            i = infos[k]
            return SpecialPoint("endpoint", float(i.par), i.params, u[k], i.x0, i.xmax, i.xmin,
                                i.multipliers, k, tangents[k], {"reason": reason})

        special = ([endpoint(0, "start")] + list(run.special_points)
                   + [endpoint(len(pts) - 1, run.stop_reason)])
        return Branch(self.par_name, pr.par_names, self.disc.name,
                      np.array([p.y[-1] for p in pts]), np.array([i.params for i in infos]),
                      np.array([i.x0 for i in infos]), np.array([i.xmax for i in infos]),
                      np.array([i.xmin for i in infos]), np.array([i.multipliers for i in infos]),
                      nun, nun == 0, np.array([p.ds for p in pts]),
                      np.array([p.newton_iters for p in pts]), u, tangents, special,
                      run.stop_reason, run.warnings, elapsed_s, run)


def _jacobian_warnings(problem, disc, u0, p0) -> list:
    """Warnings if the user's derivatives disagree with differences of f at the start."""
    try:
        x_chk = disc.state0(problem, u0)
        errs = problem.check_jacobians(0.3 * problem.period(p0), x_chk, p0)
    except STEP_FAILURES as exc:
        return [f"derivative check failed: {type(exc).__name__}: {exc}"]
    bad = {k: v for k, v in errs.items() if not v <= 1e-6}
    if bad:
        return ["user derivatives disagree with finite differences of f "
                f"(scaled errors {bad}): Newton will converge slowly or not"]
    return []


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
    warnings = _jacobian_warnings(problem, disc, u0, p0) if opts.check_jacobians else []
    orbits = OrbitProblem(problem, disc, ip, p0, W, (opts.par_min, opts.par_max),
                          opts.compute_extrema)
    run = driver.run(orbits, np.concatenate([u0, [p0[ip]]]), opts, warnings)
    return orbits.branch(run, time.perf_counter() - t_start)
