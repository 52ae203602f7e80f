"""The one pseudo-arclength continuation driver (Keller 1977; Allgower & Georg, ch. 2 & 6).

Every curve the engine follows is a *problem* plugged into ``run`` (as BifurcationKit.jl's
``continuation`` takes a ``MinAugFold`` problem like any other): the periodic orbits in one
parameter (``palc.OrbitProblem``) and the folds in two parameters (``folds.FoldCurveProblem``).
Unknowns y (Ny,): the problem's unknowns, its k free parameters last.  The loop works on a
typed ``DriverState`` and delegates each job to a named step:

    predict      y_k + ds t_k along the unit tangent (W-norm)
    correct      Newton(-chord) on  E(y) = 0,  <t_k, y - y_k>_W = ds     (``Corrector``;
                 a problem with ``reuse_jacobian`` starts the chord from y_k's linearisation)
    tangent      [[dE/dy], [t_k^T W]] t = (0, 1): keeps the orientation through folds
    step size    Newton iteration count, tangent angle, largest parameter change (``StepSize``)
    bounds       a step leaving a parameter box ends exactly on its face (``bound_point``)
    events       sign changes of the problem's test functions, located by Brent on the
                 arclength along the step (``events.EventLocator``); a *terminal* event
                 (the cusp of a fold curve) ends the curve at the event.

A problem implements (``ContinuationProblem``): ``kind``, ``W`` (Ny,), ``nfree``, ``chord``,
``bounds``, ``terminal``, ``start_failure``, ``where(y)``, ``linearise(y)`` (an object with the residual ``F`` (Ny-1,)), ``residual(y)``,
``solver(lin, c)`` (a factorised [[dE/dy], [c]]), ``test_values(lin, t)``,
``classify_step(tf0, tf1)``, ``classify_event(...)``, ``special_point(...)``,
``record(y, lin, index)`` -> ``PointInfo``, ``accept(lin)`` and ``terminal``.
The run is returned as a ``ContinuationRun``; each problem builds its public result from it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .branch import PointInfo, SpecialPoint
from .events import EventLocator, NewtonFailure
from .options import ContinuationOptions

__all__ = ["run", "ContinuationProblem", "Corrector", "NewtonFailure", "DriverState",
           "ContinuationRun", "CurvePoint", "StepRecord", "StepSize", "STEP_FAILURES"]

#: What a failed corrector step may raise from user code and linear algebra: a singular
#: matrix (LinAlgError is a ValueError; SuperLU raises RuntimeError), overflow or a model
#: refusing a state (ValueError, ArithmeticError).  Anything else is a programming error.
STEP_FAILURES = (ArithmeticError, ValueError, RuntimeError)


class ContinuationProblem(Protocol):
    """What ``run`` needs from a curve (see the module docstring)."""

    kind: str            # "periodic-orbit", "fold-curve"
    W: np.ndarray        # (Ny,) weights of the arclength inner product
    nfree: int           # free parameters, the last entries of y
    chord: bool          # residual(y) much cheaper than linearise(y): reuse the Jacobian
    # optional: reuse_jacobian (bool, default False): start each step's chord from the last
    # converged point's linearisation instead of linearising at the predictor
    bounds: list         # [(lo, hi)] per free parameter
    terminal: dict       # special-point type -> stop reason (the curve ends there)
    start_failure: str   # stop-reason prefix when the start point does not converge

    def where(self, y) -> str: ...

    def linearise(self, y): ...
    def residual(self, y): ...
    def solver(self, lin, c): ...
    def test_values(self, lin, t) -> dict: ...
    def classify_step(self, tf0: dict, tf1: dict): ...
    def classify_event(self, kind, y, lin, t, tf, t0, t1): ...
    def special_point(self, kind, y, lin, t, index, info) -> SpecialPoint: ...
    def record(self, y, lin, index) -> PointInfo: ...
    def accept(self, lin) -> None: ...


class Corrector:
    """Newton-chord for E(y) = 0 plus one linear constraint <c, y> = c0, and the tangent.

    With ``problem.chord`` the Jacobian factorised at the first iterate is reused while the
    iteration contracts by at least ``chord_rate`` per step (residual-only evaluations are
    much cheaper, above all for shooting); otherwise it is refreshed every iteration
    (plain Newton).  Converged when the (rate-corrected) step is below tol, relative, in the
    unknowns and in each free parameter.
    """

    def __init__(self, problem: ContinuationProblem):
        self.problem = problem
        self.W = problem.W

    def linearise(self, y):
        """The problem's linearisation at y; a failure of it is a failed step."""
        try:
            return self.problem.linearise(y)
        except STEP_FAILURES as exc:
            raise NewtonFailure(f"linearisation: {type(exc).__name__}: {exc}") from exc

    def solve(self, y0, c, c0, tol, maxit, chord_rate=0.25, lin0=None):
        """(y, iterations) from y0; raises NewtonFailure. lin0: a linearisation at a nearby
        converged point (the step's start) to begin the chord with, used if the problem
        sets ``reuse_jacobian`` (refreshed as any chord Jacobian when it contracts slowly)."""
        pb, k = self.problem, self.problem.nfree
        y = np.array(y0, dtype=float)
        prev, solver, prev_fresh, err = np.inf, None, True, np.inf
        if lin0 is not None and getattr(pb, "reuse_jacobian", False):
            try:
                solver = pb.solver(lin0, c)
            except STEP_FAILURES as exc:
                raise NewtonFailure(f"{type(exc).__name__}: {exc}") from exc
        for it in range(1, maxit + 1):
            try:
                if solver is None:
                    lin = pb.linearise(y)
                    F = lin.F
                    solver = pb.solver(lin, c)
                    fresh = True
                else:
                    F = pb.residual(y)
                    fresh = False
                z = solver.solve(-np.concatenate([F, [c @ y - c0]]))
            except STEP_FAILURES as exc:  # user model, singular matrix, overflow: a failed step
                raise NewtonFailure(f"{type(exc).__name__}: {exc}") from exc
            y = y + z
            du = np.max(np.abs(z[:-k])) / (1.0 + np.max(np.abs(y[:-k])))
            dl = np.max(np.abs(z[-k:]) / (1.0 + np.abs(y[-k:])))
            err = max(du, dl)
            if not np.isfinite(err):
                raise NewtonFailure("non-finite Newton step")
            # chord contraction rate, estimated only from two consecutive chord steps
            rate = err / prev if (not fresh and not prev_fresh and prev < np.inf) else 0.0
            if err <= tol or (0.0 < rate < 0.5 and err * rate / (1.0 - rate) <= 0.1 * tol):
                return y, it
            if it >= 3 and err > 2.0 * prev and fresh:
                raise NewtonFailure(f"Newton diverging (step {err:.2e} after {prev:.2e})")
            if not pb.chord or (not fresh and prev < np.inf and err > chord_rate * prev):
                solver = None  # refresh the Jacobian
            prev, prev_fresh = err, fresh
        raise NewtonFailure(f"Newton did not converge in {maxit} iterations (last step {err:.2e})")

    def tangent(self, lin, t_ref):
        """Unit tangent (W-norm) at a converged point, oriented like t_ref (Ny,)."""
        rhs = np.zeros(len(t_ref))
        rhs[-1] = 1.0
        try:
            t = self.problem.solver(lin, self.W * t_ref).solve(rhs)
        except STEP_FAILURES as exc:
            raise NewtonFailure(f"tangent: {type(exc).__name__}: {exc}") from exc
        return t / np.sqrt(np.sum(self.W * t * t))


@dataclass
class StepSize:
    """Step-size rules of ``ContinuationOptions``: shrink on failure, grow on fast Newton."""

    opts: ContinuationOptions

    def capped(self, ds, t, nfree):
        """ds limited so that no free parameter moves more than max_dpar (avoids rejections)."""
        tp = float(np.max(np.abs(t[-nfree:])))
        if np.isfinite(self.opts.max_dpar) and tp != 0.0:
            ds = min(ds, max(0.95 * self.opts.max_dpar / tp, self.opts.ds_min))
        return ds

    def shrunk(self, ds):
        return max(ds * self.opts.shrink, self.opts.ds_min)

    def at_minimum(self, ds):
        return ds <= self.opts.ds_min * (1.0 + 1e-12)

    def after_accept(self, ds, iterations, rejected):
        if iterations <= self.opts.newton_fast and not rejected:
            return min(ds * self.opts.grow, self.opts.ds_max)
        if iterations >= self.opts.newton_slow:
            return self.shrunk(ds)
        return ds


@dataclass
class CurvePoint:
    """One accepted point: y (Ny,), unit tangent t (Ny,), the step ds that produced it,
    Newton iterations and the problem's record (``PointInfo``)."""

    y: np.ndarray
    t: np.ndarray
    ds: float
    newton_iters: int
    info: PointInfo


@dataclass(frozen=True)
class StepRecord:
    """One attempted step: ds, outcome ("accepted", "rejected: <why>", "stop: <reason>")."""

    ds: float
    outcome: str


@dataclass
class DriverState:
    """The typed state the loop works on: the current point (y, lin, t, test values tf),
    the next step ds, the points and special points so far, warnings and the stop reason."""

    y: np.ndarray
    lin: object
    t: np.ndarray
    tf: dict
    ds: float
    points: list = field(default_factory=list)
    special: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    stop_reason: str | None = None


@dataclass
class ContinuationRun:
    """What ``run`` returns: the problem kind ("periodic-orbit", "fold-curve"), the accepted
    points (``CurvePoint``), located special points (no endpoints: the problem adds those),
    the step log, warnings, stop reason and wall time (s)."""

    problem_kind: str
    points: list
    special_points: list
    steps: list
    warnings: list
    stop_reason: str
    elapsed_s: float


def _oriented(t, direction):
    return t if np.sign(t[-1]) == np.sign(direction) or t[-1] == 0 else -t


def bound_point(cor, problem, opts, y, y_new, t):
    """(j, bound, y_b, lin_b, t_b) for the first free parameter j that y_new puts outside its
    bounds: the point exactly on the bound (corrected from the linear interpolation), or
    None if y_new is inside.  Raises NewtonFailure."""
    k = problem.nfree
    out = [j for j, (lo, hi) in enumerate(problem.bounds) if not lo <= y_new[-k + j] <= hi]
    if not out:
        return None
    j = out[0]
    lo, hi = problem.bounds[j]
    bound = lo if y_new[-k + j] < lo else hi
    frac = (bound - y[-k + j]) / (y_new[-k + j] - y[-k + j])
    e = np.zeros(y.size)
    e[-k + j] = 1.0
    y_b, _ = cor.solve(y + frac * (y_new - y), e, bound, opts.newton_tol, opts.newton_maxit)
    lin_b = cor.linearise(y_b)
    return j, bound, y_b, lin_b, cor.tangent(lin_b, t)


def _start(problem, cor, y0, opts, warnings):
    """Correct at the fixed last parameter, tangent oriented by opts.direction."""
    e_last = np.zeros(y0.size)
    e_last[-1] = 1.0
    y, it0 = cor.solve(y0, e_last, y0[-1], opts.newton_tol, 3 * opts.newton_maxit)
    lin = cor.linearise(y)
    t = _oriented(cor.tangent(lin, e_last / problem.W[-1]), opts.direction)
    problem.accept(lin)
    state = DriverState(y, lin, t, problem.test_values(lin, t), opts.ds, warnings=warnings)
    return state, it0


def _accept(problem, state, y, lin, t, ds, it):
    info = problem.record(y, lin, len(state.points))
    state.points.append(CurvePoint(y.copy(), t.copy(), ds, it, info))
    return info


def _ask_stop(opts, info):
    if opts.stop is None:
        return None
    try:
        r = opts.stop(info)
    except STEP_FAILURES as exc:
        r = f"stop predicate raised {type(exc).__name__}: {exc}"
    return str(r) if r else None


def _finish(problem, state, t_start):
    return ContinuationRun(problem.kind, state.points, state.special, state.steps,
                           state.warnings, state.stop_reason, time.perf_counter() - t_start)


def run(problem: ContinuationProblem, y0, options: ContinuationOptions | None = None,
        warnings: list | None = None) -> ContinuationRun:
    """Follow the curve of ``problem`` from the guess y0 (Ny,); always returns (failures
    end the run with a stop_reason)."""
    opts = options or ContinuationOptions()
    t_start = time.perf_counter()
    cor, steps = Corrector(problem), StepSize(opts)
    warnings = list(warnings or [])
    try:
        state, it0 = _start(problem, cor, np.asarray(y0, dtype=float), opts, warnings)
    except STEP_FAILURES as exc:  # NewtonFailure, or the test functions at the start
        empty = DriverState(np.asarray(y0), None, np.zeros(0), {}, opts.ds, warnings=warnings,
                            stop_reason=f"{problem.start_failure}: {exc}")
        return _finish(problem, empty, t_start)
    try:
        info = _accept(problem, state, state.y, state.lin, state.t, 0.0, it0)
    except STEP_FAILURES as exc:
        state.points.clear()
        state.stop_reason = f"post-processing of the start point failed: {exc}"
        return _finish(problem, state, t_start)
    state.stop_reason = _ask_stop(opts, info)
    k = problem.nfree
    if any(not lo <= state.y[-k + j] <= hi for j, (lo, hi) in enumerate(problem.bounds)):
        state.stop_reason = state.stop_reason or "start point outside the parameter bounds"
    locator = EventLocator(cor, opts)
    while state.stop_reason is None:
        _step(problem, cor, steps, locator, opts, state)
    return _finish(problem, state, t_start)


def _step(problem, cor, steps, locator, opts, state):
    """One attempted step on ``state`` (accepted, rejected with a smaller ds, or a stop)."""
    k = problem.nfree
    if len(state.points) >= opts.max_steps:
        state.stop_reason = "maximum number of steps reached"
        return
    y, t = state.y, state.t
    ds = state.ds = steps.capped(state.ds, t, k)
    c = cor.W * t
    reject = None
    try:
        y_new, it = cor.solve(y + ds * t, c, c @ y + ds, opts.newton_tol, opts.newton_maxit,
                              lin0=state.lin)
        lin_new = cor.linearise(y_new)
        t_new = cor.tangent(lin_new, t)
        cosang = float(np.sum(cor.W * t * t_new))
        if np.arccos(np.clip(cosang, -1.0, 1.0)) > opts.max_angle:
            reject = "angle"
        elif np.max(np.abs(y_new[-k:] - y[-k:])) > opts.max_dpar:
            reject = "dpar"
    except NewtonFailure as exc:
        reject, fail_msg = "newton", str(exc)
    if reject is not None:
        if steps.at_minimum(ds):
            if reject == "newton":
                state.stop_reason = f"corrector failed at the minimum step size: {fail_msg}"
                state.steps.append(StepRecord(ds, f"stop: {reject}"))
                return
            state.warnings.append(f"step accepted at ds_min despite {reject} criterion near "
                                  f"{problem.where(y)}")
        else:
            state.steps.append(StepRecord(ds, f"rejected: {reject}"))
            state.ds = steps.shrunk(ds)
            return
    # -- parameter bounds: replace the step's end by the point exactly at the bound ------------
    try:
        hit = bound_point(cor, problem, opts, y, y_new, t)
    except NewtonFailure as exc:
        state.ds = steps.shrunk(ds)
        state.steps.append(StepRecord(ds, "rejected: bound"))
        if state.ds <= opts.ds_min:
            state.stop_reason = f"corrector failed at the parameter bound: {exc}"
        return
    if hit is not None:
        _, _, y_new, lin_new, t_new = hit
    tf_new = problem.test_values(lin_new, t_new)
    step = problem.classify_step(state.tf, tf_new)
    if not step.consistent and ds > 4 * opts.ds_min and hit is None:
        state.steps.append(StepRecord(ds, "rejected: several events"))
        state.ds = steps.shrunk(ds)  # resolve several crossings in one step
        return
    if not step.consistent:
        state.warnings.append(f"multiplier count change {step.dcount} not explained by test "
                              f"functions between {problem.where(y)} and {problem.where(y_new)}")
    _accept_step(problem, locator, steps, opts, state, step, (y_new, lin_new, t_new, tf_new), ds,
                 it, reject, hit)


def _accept_step(problem, locator, steps, opts, state, step, new, ds, it, reject, hit):
    """Locate the step's events, record its end (or the terminal event), stop or go on."""
    y_new, lin_new, t_new, tf_new = new
    y, t = state.y, state.t
    sigma_end = float(np.sum(problem.W * t * (y_new - y)))
    k_index = len(state.points) - 1
    terminal = None
    try:
        if opts.detect_events and step.crossings:
            found = locator.locate(y, t, state.tf, y_new, t_new, tf_new, sigma_end,
                                   step.crossings, k_index, (state.lin, lin_new))
            for ev in found:
                if ev.point.type in problem.terminal:
                    terminal = ev
                    break
                state.special.append(ev.point)
        if terminal is not None:  # the curve ends at the event
            y_new, lin_new, t_new = terminal.y, terminal.lin, terminal.t
            tf_new = problem.test_values(lin_new, t_new)
        info = _accept(problem, state, y_new, lin_new, t_new, ds, it)
    except STEP_FAILURES as exc:  # e.g. the user model failing in the extrema integration
        state.stop_reason = ("post-processing of an accepted point failed: "
                             f"{type(exc).__name__}: {exc}")
        return
    if terminal is not None:
        terminal.point.index = len(state.points) - 1
        state.special.append(terminal.point)
    state.steps.append(StepRecord(ds, "accepted"))
    if opts.verbose:
        print(f"[{problem.kind} {len(state.points) - 1}] {problem.where(y_new)} ds={ds:.3g} "
              f"it={it} unstable={int(np.sum(np.abs(info.multipliers) > 1.0))}")
    problem.accept(lin_new)
    state.y, state.lin, state.t, state.tf = y_new, lin_new, t_new, tf_new
    if terminal is not None:
        state.stop_reason = problem.terminal[terminal.point.type]
        return
    state.stop_reason = _ask_stop(opts, info)
    if state.stop_reason:
        return
    if hit is not None:
        state.stop_reason = "parameter bound reached"
        return
    state.ds = steps.after_accept(ds, it, reject is not None)
