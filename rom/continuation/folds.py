"""Two-parameter continuation of folds (limit points) of forced periodic orbits.

Minimally augmented system (Govaerts, Numerical Methods for Bifurcations of Dynamical
Equilibria, 2000, ch. 4; as in BifurcationKit.jl / MatCont): unknowns Y = (u, a, b) for the
two parameters (a, b), equations

    F(u, a, b) = 0,    g(u, a, b) = 0,    [[Ju, B], [C^T, 0]] (v, g) = (0, 1),

so g = 0 exactly where Ju is singular.  With the adjoint [[Ju^T, C], [B^T, 0]] (w, g) = (0, 1),
g_z = -w^T (dJu/dz) v; the directional derivatives of Ju are central differences of the
analytic Jacobian (they only enter Newton's matrix, the fold curve itself is exact).  The
borders B, C are refreshed with w, v after every accepted step.  Pseudo-arclength in Y.

A cusp is where the fold curve's projection on (a, b) turns back: both parameter components
of the tangent vanish.  It is located by Brent on the b-component along the step and
the curve stops there with reason "cusp reached".
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .branch import SpecialPoint
from .events import multipliers
from .linalg import BorderedSolver
from .options import ContinuationOptions
from .palc import NewtonFailure

__all__ = ["FoldCurve", "fold_continuation"]


@dataclass
class FoldCurve:
    """A curve of folds in the plane of par_names = (a, b).

    par_a, par_b (K,); params (K, npar); xmax, xmin (K, n) orbit extrema at the fold;
    multipliers (K, n); u: list of unknowns; special_points ("cusp", "endpoint");
    stop_reason.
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


class _FoldSystem:
    """Residual, Newton matrix and tangent of the minimally augmented fold system."""

    def __init__(self, problem, disc, ia, ib, p_base, W, eps=1e-6):
        self.problem, self.disc, self.ia, self.ib = problem, disc, ia, ib
        self.p_base = np.array(p_base, dtype=float)
        self.W, self.eps = W, eps
        self.B = self.C = None

    def params(self, Y):
        p = self.p_base.copy()
        p[self.ia], p[self.ib] = Y[-2], Y[-1]
        return p

    def lin(self, Y):
        return self.disc.evaluate(self.problem, Y[:-2], self.params(Y), [self.ia, self.ib])

    def _Ju(self, u, p):
        return self.disc.evaluate(self.problem, u, p, [self.ia]).Ju

    def gvw(self, Ju):
        """g, right vector v (N,), left vector w (N,) from the bordered systems."""
        bs = BorderedSolver(Ju, self.B, self.C[None, :], [[0.0]])
        e = np.zeros(Ju.shape[0] + 1)
        e[-1] = 1.0
        vv = bs.solve(e)
        ww = bs.solve(e, trans=True)
        return vv[-1], vv[:-1], ww[:-1]

    def residual_and_matrix(self, Y, lin):
        u, p = Y[:-2], self.params(Y)
        g, v, w = self.gvw(lin.Ju)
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
        return g, v, w, np.asarray(gu).ravel(), np.array(gl)

    def solve_linear(self, lin, gu, gl, c, rhs):
        """Solve [[Ju, Jp_ab], [gu, gl], [c_u, c_ab]] z = rhs."""
        Cb = np.vstack([gu, c[:-2]])
        Db = np.vstack([gl, c[-2:]])
        return BorderedSolver(lin.Ju, lin.Jp, Cb, Db).solve(rhs)


def fold_continuation(problem, fold: SpecialPoint, par_names, discretisation,
                      options: ContinuationOptions | None = None, bounds: dict | None = None,
                      direction: int = -1, stop_at_cusp: bool = True) -> FoldCurve:
    """Continue a located fold in the two parameters par_names = (a, b).

    fold: a SpecialPoint of type "fold" from ``continuation`` with the same discretisation;
    a is the branch's continued parameter.  direction: initial sign of db/ds.
    bounds: {name: (lo, hi)} for a and/or b (stop "parameter bound reached").
    options: step control as for ``continuation`` (par_min/par_max ignored; use bounds).
    Returns a FoldCurve, stopping at a cusp (stop_at_cusp), a bound, max_steps or a failure.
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
    fs = _FoldSystem(problem, disc, ia, ib, p0, W)
    if fold.tangent is not None:
        v0 = np.array(fold.tangent[:-1])
    else:
        v0 = np.ones(u0.size)
    v0 /= np.linalg.norm(v0)
    fs.B, fs.C = v0.copy(), v0.copy()
    Y = np.concatenate([u0, [p0[ia], p0[ib]]])
    rec = {k: [] for k in ("a", "b", "params", "xmax", "xmin", "mult", "u")}
    special, warnings = [], []
    nY = Y.size

    def newton(Yg, c, c0, tol, maxit):
        Yk = Yg.copy()
        prev = np.inf
        for it in range(1, maxit + 1):
            try:
                lin = fs.lin(Yk)
                g, v, w, gu, gl = fs.residual_and_matrix(Yk, lin)
                r = np.concatenate([lin.F, [g, c @ Yk - c0]])
                z = fs.solve_linear(lin, gu, gl, c, -r)
            except Exception as exc:
                raise NewtonFailure(f"{type(exc).__name__}: {exc}") from exc
            Yk = Yk + z
            err = max(np.max(np.abs(z[:-2])) / (1 + np.max(np.abs(Yk[:-2]))),
                      np.max(np.abs(z[-2:]) / (1 + np.abs(Yk[-2:]))))
            if not np.isfinite(err):
                raise NewtonFailure("non-finite Newton step")
            if err <= tol:
                return Yk, it
            if it >= 3 and err > 2 * prev:
                raise NewtonFailure("Newton diverging")
            prev = err
        raise NewtonFailure(f"no convergence in {maxit} iterations")

    def tangent(Y, t_ref):
        lin = fs.lin(Y)
        g, v, w, gu, gl = fs.residual_and_matrix(Y, lin)
        rhs = np.zeros(nY)
        rhs[-1] = 1.0
        t = fs.solve_linear(lin, gu, gl, W * t_ref, rhs)
        return t / np.sqrt(np.sum(W * t * t)), lin, v, w

    def record(Y, lin):
        p = fs.params(Y)
        xmax, xmin = disc.extrema(problem, Y[:-2], p) if opts.compute_extrema else (
            np.full(problem.n, np.nan),) * 2
        rec["a"].append(Y[-2]); rec["b"].append(Y[-1]); rec["params"].append(p)
        rec["xmax"].append(xmax); rec["xmin"].append(xmin)
        rec["mult"].append(multipliers(lin.monodromy())); rec["u"].append(Y[:-2].copy())

    def point(Y, lin, kind, index, info):
        p = fs.params(Y)
        xmax, xmin = disc.extrema(problem, Y[:-2], p)
        return SpecialPoint(kind, float(Y[-2]), p, Y[:-2].copy(), disc.state0(problem, Y[:-2]),
                            xmax, xmin, multipliers(lin.monodromy()), index, None, info)

    # -- start: correct at fixed b, then tangent oriented by `direction` in b -------------------
    e_b = np.zeros(nY)
    e_b[-1] = 1.0
    try:
        Y, _ = newton(Y, e_b, Y[-1], opts.newton_tol, 3 * opts.newton_maxit)
        t, lin, v, w = tangent(Y, e_b / W[-1])
    except NewtonFailure as exc:
        return FoldCurve(tuple(par_names), problem.par_names, *(np.zeros(0),) * 2,
                         np.zeros((0, problem.npar)), *(np.zeros((0, problem.n)),) * 2,
                         np.zeros((0, problem.n), complex), [], [],
                         f"fold system did not converge at the start: {exc}")
    if np.sign(t[-1]) != np.sign(direction):
        t = -t
    fs.B, fs.C = w / np.linalg.norm(w), v / np.linalg.norm(v)
    record(Y, lin)
    ds = opts.ds
    stop_reason = None
    while stop_reason is None:
        if len(rec["a"]) >= opts.max_steps:
            stop_reason = "maximum number of steps reached"
            break
        c = W * t
        try:
            Yn, it = newton(Y + ds * t, c, c @ Y + ds, opts.newton_tol, opts.newton_maxit)
            tn, linn, v, w = tangent(Yn, t)
            bad = np.arccos(np.clip(np.sum(W * t * tn), -1, 1)) > opts.max_angle
        except NewtonFailure as exc:
            bad, msg = "newton", str(exc)
        if bad:
            if ds <= opts.ds_min * (1 + 1e-12):
                if bad == "newton":
                    stop_reason = f"corrector failed at the minimum step size: {msg}"
                    break
            else:
                ds = max(ds * opts.shrink, opts.ds_min)
                continue
        out = [j for j, (lo, hi) in enumerate(lims) if not lo <= Yn[-2 + j] <= hi]
        if out:  # point exactly at the first bound crossed
            j = out[0]
            lo, hi = lims[j]
            bnd = lo if Yn[-2 + j] < lo else hi
            e = np.zeros(nY)
            e[-2 + j] = 1.0
            frac = (bnd - Y[-2 + j]) / (Yn[-2 + j] - Y[-2 + j])
            try:
                Yb, _ = newton(Y + frac * (Yn - Y), e, bnd, opts.newton_tol, opts.newton_maxit)
                record(Yb, fs.lin(Yb))
                stop_reason = "parameter bound reached"
            except NewtonFailure as exc:
                stop_reason = f"corrector failed at the parameter bound: {exc}"
            break
        if stop_at_cusp and np.sign(tn[-1]) != np.sign(t[-1]):
            s1 = float(np.sum(W * t * (Yn - Y)))
            cache = {}

            def at(sig):
                if sig not in cache:
                    Ys, _ = newton(Y + (sig / s1) * (Yn - Y), c, c @ Y + sig,
                                   opts.event_newton_tol, 2 * opts.newton_maxit)
                    ts, ls, _, _ = tangent(Ys, t)
                    cache[sig] = (Ys, ts, ls)
                return cache[sig]
            ta_scale = max(abs(t[-2]), abs(tn[-2]))
            try:
                sig = brentq(lambda s: t[-1] if s == 0 else (tn[-1] if s == s1 else at(s)[1][-1]),
                             0.0, s1, xtol=opts.event_tol * abs(s1), rtol=4 * np.finfo(float).eps)
                Ys, ts, ls = at(sig)
            except Exception as exc:
                warnings.append(f"cusp location failed: {exc}")
                Ys, ts, ls = Yn, tn, linn
            info = {"par_b": float(Ys[-1]), "tangent_a": float(ts[-2]),
                    "tangent_b": float(ts[-1])}
            # both parameter components vanish at a cusp; a turn in b alone is not one
            if abs(ts[-2]) <= 1e-3 * max(ta_scale, 1e-300) or np.sign(tn[-2]) != np.sign(t[-2]):
                record(Ys, ls)
                special.append(point(Ys, ls, "cusp", len(rec["a"]) - 1, info))
                stop_reason = "cusp reached (fold curve turns back)"
                break
            special.append(point(Ys, ls, "extremum-b", len(rec["a"]) - 1, info))
        record(Yn, linn)
        Y, t = Yn, tn
        fs.B, fs.C = w / np.linalg.norm(w), v / np.linalg.norm(v)
        if it <= opts.newton_fast and not bad:
            ds = min(ds * opts.grow, opts.ds_max)
        elif it >= opts.newton_slow:
            ds = max(ds * opts.shrink, opts.ds_min)
    k = len(rec["a"]) - 1
    special.append(SpecialPoint("endpoint", float(rec["a"][-1]), rec["params"][-1], rec["u"][-1],
                                disc.state0(problem, rec["u"][-1]), rec["xmax"][-1],
                                rec["xmin"][-1], rec["mult"][-1], k, None,
                                {"reason": stop_reason, "par_b": float(rec["b"][-1])}))
    return FoldCurve(tuple(par_names), problem.par_names, np.array(rec["a"]), np.array(rec["b"]),
                     np.array(rec["params"]), np.array(rec["xmax"]), np.array(rec["xmin"]),
                     np.array(rec["mult"]), rec["u"], special, stop_reason,
                     time.perf_counter() - t0, warnings)
