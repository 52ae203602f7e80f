"""Two-parameter continuation of folds (limit points) of forced periodic orbits.

Minimally augmented system (Govaerts, Numerical Methods for Bifurcations of Dynamical
Equilibria, 2000, ch. 4; as in BifurcationKit.jl / MatCont): unknowns Y = (u, a, b) for the
two parameters (a, b), equations

    F(u, a, b) = 0,    g(u, a, b) = 0,    [[Ju, B], [C^T, 0]] (v, g) = (0, 1),

so g = 0 exactly where Ju is singular.  With the adjoint [[Ju^T, C], [B^T, 0]] (w, g) = (0, 1),
g_z = -w^T (dJu/dz) v; the directional derivatives of Ju are central differences of the
analytic Jacobian (they only enter Newton's matrix, the fold curve itself is exact).  The
borders B, C are refreshed with w, v after every accepted step (``accept``).

The fold curve is a problem for the one pseudo-arclength driver (driver.py), like the
periodic orbits (palc.py): same predictor, corrector (plain Newton here: the residual
needs the Jacobian anyway), tangent, step size, bounds and event location.

A cusp is where the fold curve's projection on (a, b) turns back: both parameter components
of the tangent vanish.  It is an event: the test function is the b-component of the
tangent, t_b; a sign change is located by the driver's EventLocator (Brent on the
arclength), then named a "cusp" if t_a vanishes there too (|t_a| <= 1e-3 of its size at the
step's ends, or t_a changes sign), else an "extremum-b" (the curve goes on).  A cusp ends
the curve (reason "cusp reached (fold curve turns back)"), unless stop_at_cusp is False.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import driver
from .branch import PointInfo, SpecialPoint
from .events import StepEvents, multipliers
from .linalg import BorderedSolver
from .options import ContinuationOptions

__all__ = ["FoldCurve", "FoldCurveProblem", "fold_continuation"]


@dataclass
class FoldCurve:
    """A curve of folds in the plane of par_names = (a, b).

    par_a, par_b (K,); params (K, npar); xmax, xmin (K, n) orbit extrema at the fold;
    multipliers (K, n); u: list of unknowns; special_points ("cusp", "extremum-b",
    "endpoint"); stop_reason; run: the driver's record (``driver.ContinuationRun``, problem
    kind "fold-curve").
    """

    par_names: tuple
    all_par_names: tuple
    par_a: np.ndarray
    par_b: np.ndarray
    params: np.ndarray
    xmax: np.ndarray
    xmin: np.ndarray
    multipliers: np.ndarray
    u: list
    special_points: list
    stop_reason: str
    elapsed_s: float = 0.0
    warnings: list = field(default_factory=list)
    run: object = field(default=None, repr=False)

    def __len__(self):
        return len(self.par_a)

    def points_of(self, kind: str) -> list:
        return [sp for sp in self.special_points if sp.type == kind]

    def to_dict(self) -> dict:
        a, b = self.par_names
        return {"par_names": list(self.par_names), "stop_reason": self.stop_reason,
                "points": [{a: float(self.par_a[k]), b: float(self.par_b[k]),
                            "xmax": self.xmax[k].tolist(), "xmin": self.xmin[k].tolist()}
                           for k in range(len(self))],
                "special_points": [sp.to_dict(self.all_par_names) for sp in self.special_points]}


@dataclass
class FoldLinearisation:
    """The fold system at Y: the discretisation's linearisation ``disc``, F (N+1,) = (F_u, g),
    right and left null vectors v, w (N,), and g's derivatives gu (N,), gl (2,)."""

    disc: object
    F: np.ndarray
    v: np.ndarray
    w: np.ndarray
    gu: np.ndarray
    gl: np.ndarray


class FoldCurveProblem:
    """Folds of ``problem`` discretised by ``disc`` in the parameters with indices (ia, ib),
    from the base parameters p_base; W (N+2,) arclength weights; bounds [(lo, hi)] for a, b.

    Explicit state: the borders B, C (N,) of the bordered system that defines g, set from
    the start vector and refreshed by ``accept`` after every accepted point.
    """

    kind = "fold-curve"
    nfree = 2
    chord = False  # the residual g needs the Jacobian: plain Newton
    start_failure = "fold system did not converge at the start"

    def __init__(self, problem, disc, ia, ib, p_base, W, bounds, v0, stop_at_cusp=True,
                 compute_extrema=True, eps=1e-6):
        self.problem, self.disc, self.ia, self.ib = problem, disc, ia, ib
        self.p_base = np.array(p_base, dtype=float)
        self.W, self.eps = W, eps
        self.bounds = [tuple(b) for b in bounds]
        self.B, self.C = v0.copy(), v0.copy()
        self.terminal = {"cusp": "cusp reached (fold curve turns back)"} if stop_at_cusp else {}
        self.compute_extrema = compute_extrema
        self.names = (problem.par_names[ia], problem.par_names[ib])

    def params(self, Y):
        p = self.p_base.copy()
        p[self.ia], p[self.ib] = Y[-2], Y[-1]
        return p

    def where(self, Y) -> str:
        return f"{self.names[0]}={Y[-2]:.12g}, {self.names[1]}={Y[-1]:.12g}"

    # -- equations -----------------------------------------------------------------------------
    def _Ju(self, u, p):
        return self.disc.evaluate(self.problem, u, p, [self.ia]).Ju

    def _gvw(self, Ju, pattern=None):
        """g, right vector v (N,), left vector w (N,) from the bordered systems."""
        bs = BorderedSolver(Ju, self.B, self.C[None, :], [[0.0]], pattern=pattern)
        e = np.zeros(Ju.shape[0] + 1)
        e[-1] = 1.0
        vv = bs.solve(e)
        ww = bs.solve(e, trans=True)
        return vv[-1], vv[:-1], ww[:-1]

    def linearise(self, Y) -> FoldLinearisation:
        u, p = Y[:-2], self.params(Y)
        lin = self.disc.evaluate(self.problem, u, p, [self.ia, self.ib])
        g, v, w = self._gvw(lin.Ju, lin.bordered)
        hu = self.eps * (1.0 + np.max(np.abs(u))) / max(np.max(np.abs(v)), 1e-300)
        dJ = (self._Ju(u + hu * v, p) - self._Ju(u - hu * v, p)) / (2.0 * hu)
        gu = -(dJ.T @ w)
        gl = []
        for i in (self.ia, self.ib):
            h = self.eps * (1.0 + abs(p[i]))
            pp, pm = p.copy(), p.copy()
            pp[i] += h
            pm[i] -= h
            dJl = (self._Ju(u, pp) - self._Ju(u, pm)) / (2.0 * h)
            gl.append(-(w @ (dJl @ v)))
        return FoldLinearisation(lin, np.concatenate([lin.F, [g]]), v, w,
                                 np.asarray(gu).ravel(), np.array(gl))

    def residual(self, Y):
        return self.linearise(Y).F

    def solver(self, lin: FoldLinearisation, c):
        """Factorised [[Ju, Jp_ab], [gu, gl], [c_u, c_ab]]."""
        Cb = np.vstack([lin.gu, c[:-2]])
        Db = np.vstack([lin.gl, c[-2:]])
        return BorderedSolver(lin.disc.Ju, lin.disc.Jp, Cb, Db, pattern=lin.disc.bordered)

    def accept(self, lin: FoldLinearisation) -> None:
        """Borders for the next step: the left and right null vectors at the accepted point."""
        self.B, self.C = lin.w / np.linalg.norm(lin.w), lin.v / np.linalg.norm(lin.v)

    # -- events: the cusp ----------------------------------------------------------------------
    def test_values(self, lin, t) -> dict:
        return {"cusp": float(t[-1])}

    def classify_step(self, tf0, tf1) -> StepEvents:
        turned = np.sign(tf0["cusp"]) != np.sign(tf1["cusp"])
        return StepEvents(["cusp"] if turned else [], 0, True)

    def classify_event(self, kind, Y, lin, t, tf, t0, t1):
        """A turn of b is a cusp where t_a vanishes too (or changes sign), else an extremum."""
        info = {"par_b": float(Y[-1]), "tangent_a": float(t[-2]), "tangent_b": float(t[-1])}
        ta_scale = max(abs(t0[-2]), abs(t1[-2]))
        if abs(t[-2]) <= 1e-3 * max(ta_scale, 1e-300) or np.sign(t1[-2]) != np.sign(t0[-2]):
            return "cusp", info
        return "extremum-b", info

    def special_point(self, typ, Y, lin, t, index, info) -> SpecialPoint:
        p = self.params(Y)
        xmax, xmin = self.disc.extrema(self.problem, Y[:-2], p)
        return SpecialPoint(typ, float(Y[-2]), p, Y[:-2].copy(), self.disc.state0(self.problem, Y[:-2]),
                            xmax, xmin, multipliers(lin.disc.monodromy()), index,
                            None if t is None else t.copy(), info)

    # -- results ---------------------------------------------------------------------------------
    def record(self, Y, lin, index) -> PointInfo:
        p = self.params(Y)
        if self.compute_extrema:
            xmax, xmin = self.disc.extrema(self.problem, Y[:-2], p)
        else:
            xmax = xmin = np.full(self.problem.n, np.nan)
        mu = multipliers(lin.disc.monodromy())
        return PointInfo(float(Y[-2]), p, self.disc.state0(self.problem, Y[:-2]), xmax, xmin, mu,
                         bool(np.all(np.abs(mu) < 1.0)), index)

    def curve(self, run: driver.ContinuationRun, elapsed_s: float) -> FoldCurve:
        """The public ``FoldCurve`` of a run (end point added as a special point)."""
        pr, pts = self.problem, run.points
        if not pts:
            return FoldCurve(self.names, pr.par_names, *(np.zeros(0),) * 2,
                             np.zeros((0, pr.npar)), *(np.zeros((0, pr.n)),) * 2,
                             np.zeros((0, pr.n), complex), [], [], run.stop_reason, elapsed_s,
                             run.warnings, run)
        infos = [p.info for p in pts]
        u = [p.y[:-2].copy() for p in pts]
        last = infos[-1]
        end = SpecialPoint("endpoint", float(last.par), last.params, u[-1], last.x0, last.xmax,
                           last.xmin, last.multipliers, len(pts) - 1, None,
                           {"reason": run.stop_reason, "par_b": float(pts[-1].y[-1])})
        return FoldCurve(self.names, pr.par_names, np.array([p.y[-2] for p in pts]),
                         np.array([p.y[-1] for p in pts]), np.array([i.params for i in infos]),
                         np.array([i.xmax for i in infos]), np.array([i.xmin for i in infos]),
                         np.array([i.multipliers for i in infos]), u,
                         list(run.special_points) + [end], run.stop_reason, elapsed_s,
                         run.warnings, run)


def fold_continuation(problem, fold: SpecialPoint, par_names, discretisation,
                      options: ContinuationOptions | None = None, bounds: dict | None = None,
                      direction: int = -1, stop_at_cusp: bool = True) -> FoldCurve:
    """Continue a located fold in the two parameters par_names = (a, b).

    fold: a SpecialPoint of type "fold" from ``continuation`` with the same discretisation;
    a is the branch's continued parameter.  direction: initial sign of db/ds.
    bounds: {name: (lo, hi)} for a and/or b (stop "parameter bound reached").
    options: step control as for ``continuation`` (par_min/par_max and direction ignored:
    use bounds and direction; max_dpar applies to both parameters).
    Returns a FoldCurve, stopping at a cusp (stop_at_cusp; otherwise the cusp is reported
    and the curve goes on), a bound, max_steps or a failure.
    """
    opts = options or ContinuationOptions()
    t0 = time.perf_counter()
    disc = discretisation
    ia, ib = problem.index(par_names[0]), problem.index(par_names[1])
    bounds = dict(bounds or {})
    lims = [bounds.get(problem.par_names[i], (-np.inf, np.inf)) for i in (ia, ib)]
    p0 = np.array(fold.params, dtype=float)
    u0 = np.array(fold.u, dtype=float)
    w_u = disc.weights(problem, u0)
    W = np.concatenate([opts.theta * w_u, [(1 - opts.theta) / 2] * 2])
    v0 = np.array(fold.tangent[:-1]) if fold.tangent is not None else np.ones(u0.size)
    folds = FoldCurveProblem(problem, disc, ia, ib, p0, W, lims, v0 / np.linalg.norm(v0),
                             stop_at_cusp, opts.compute_extrema)
    run_opts = ContinuationOptions(**{**opts.__dict__, "direction": direction})
    run = driver.run(folds, np.concatenate([u0, [p0[ia], p0[ib]]]), run_opts)
    return folds.curve(run, time.perf_counter() - t0)
