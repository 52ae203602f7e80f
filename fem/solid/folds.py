"""Folds of the reduced solid's frequency response, located on its one-period map (docs/solid-model.md,
"Folds").

The branch of periodic orbits through a fold is parametrised by s = l . x (l the branch's
direction at the start, |l| = 1; x = z / z_scale, lam = f / f_ref as fem.solid.frc): the
bordered system

    G(x, lam; s) = (P(x, lam) - x,  l . x - s) = 0                                    (F1)

is regular at the fold (its Jacobian [[M - I, P_lam], [l, 0]] is singular only where l is
orthogonal to the fold's null vector), and lam(s) has its extremum there. (F1) is solved at
three values of s around the start, the parabola through lam(s) gives the vertex, (F1) is solved
at the vertex, and the three points nearest to it give the next vertex, until it moves less than
``freq_tol_hz``. Every lam is an exact solution of (F1) (residual <= ``tol``): only the
interpolation error of the vertex enters the fold frequency, c (s - s*)^2 at the last solve.

Newton on (F1) with the Jacobian [M - I, P_lam] by forward differences once at the start (n + 1
periods; n = the map's dimension, 12 at 2 + 2 modes), then Broyden updates from every step; a
trial that pulls in or fails is halved. The leading multiplier at the fold (-> 1) is checked on
a forward-difference monodromy there (``check_multiplier``: n more periods; further than MU_TOL
from 1, the vertex is no fold).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

#: forward-difference steps of the start Jacobian: state (relative to |x|) and lam
FD_STEP, LAM_STEP = 1e-6, 1e-8

#: a located vertex whose leading real multiplier is further than this from 1 is no fold (the
#: difference monodromy is good to ~1e-5; measured |mu - 1| <= 6e-7 at the solid's folds)
MU_TOL = 1e-3


class _Failed(Exception):
    """Internal: the map did not complete a period (pull-in or solver failure)."""


@dataclass
class SolidFold:
    """A located fold: ``outcome`` "fold" or "no-fold" (``message`` says why); ``freq_hz`` the
    fold frequency (the parabola's vertex, Hz), ``extrema`` (p_max, p_min, q_max, q_min) / g of
    the orbit solved nearest to it, ``q_pp`` / g, ``mu`` the leading real multiplier there
    (forward-difference monodromy; None unchecked), ``vertex_change_hz`` the last vertex
    update, ``points`` (freq_hz, s, residual) of every solve of (F1), ``periods`` one-period
    integrations, ``wall_s``; ``x``, ``lam`` the orbit's scaled state and frequency."""

    outcome: str
    freq_hz: float | None = None
    extrema: tuple | None = None
    q_pp: float | None = None
    mu: float | None = None
    vertex_change_hz: float | None = None
    points: list = field(default_factory=list)
    periods: int = 0
    wall_s: float = 0.0
    message: str = ""
    x: np.ndarray | None = field(default=None, repr=False)
    lam: float | None = None

    def to_dict(self) -> dict:
        return {"outcome": self.outcome, "freq_hz": self.freq_hz,
                "extrema": None if self.extrema is None else [float(v) for v in self.extrema],
                "q_pp": self.q_pp, "mu_max": self.mu, "vertex_change_hz": self.vertex_change_hz,
                "points": [[float(a) for a in p] for p in self.points], "periods": int(self.periods),
                "wall_s": float(self.wall_s), "message": self.message}


class _Map:
    """P(x, lam) of a fem.solid.frc.SolidMapInFrequency; counts periods, raises _Failed."""

    def __init__(self, pmap):
        self.pmap, self.count = pmap, 0

    def __call__(self, x: np.ndarray, lam: float):
        self.count += 1
        v = self.pmap(x, lam)
        if v.state is None:
            raise _Failed(v.outcome)
        return v


def _jacobian(P: _Map, x: np.ndarray, lam: float, px: np.ndarray) -> np.ndarray:
    """[dP/dx, dP/dlam] (n, n + 1) by forward differences (n + 1 periods)."""
    eps = FD_STEP * max(float(np.linalg.norm(x)), 1e-300)
    cols = [(P(x + eps * e, lam).state - px) / eps for e in np.eye(len(x))]
    cols.append((P(x, lam + LAM_STEP).state - px) / LAM_STEP)
    return np.column_stack(cols)


def _bordered(J: np.ndarray, l: np.ndarray) -> np.ndarray:
    n = len(l)
    A = np.zeros((n + 1, n + 1))
    A[:n] = J
    A[:n, :n] -= np.eye(n)
    A[n, :n] = l
    return A


class _Solver:
    """Newton-Broyden on (F1); the Jacobian J = [dP/dx, dP/dlam] is carried between solves."""

    def __init__(self, P: _Map, J: np.ndarray, l: np.ndarray, tol: float, max_newton: int):
        self.P, self.J, self.l, self.tol, self.max_newton = P, J, l, tol, max_newton

    def tangent(self) -> np.ndarray:
        """(dx/ds, dlam/ds) of the branch from the current Jacobian."""
        n = len(self.l)
        rhs = np.zeros(n + 1)
        rhs[-1] = 1.0
        return np.linalg.solve(_bordered(self.J, self.l), rhs)

    def solve(self, s: float, x: np.ndarray, lam: float, val=None):
        """(x, lam, map value, residual) of (F1) at s from (x, lam) (``val``: P there if known)."""
        n = len(x)
        val = val or self.P(x, lam)
        res = float(np.linalg.norm(val.state - x) / max(np.linalg.norm(x), 1e-300))
        for _ in range(self.max_newton):
            g = float(self.l @ x - s)
            if res <= self.tol and abs(g) <= self.tol * max(abs(s), 1e-300):
                return x, lam, val, res
            du = np.linalg.solve(_bordered(self.J, self.l), -np.concatenate([val.state - x, [g]]))
            alpha = 1.0
            for _ in range(4):
                xt, lt = x + alpha * du[:n], lam + alpha * du[n]
                try:
                    vt = self.P(xt, lt)
                except _Failed:
                    alpha *= 0.5
                    continue
                rt = float(np.linalg.norm(vt.state - xt) / max(np.linalg.norm(xt), 1e-300))
                step = np.concatenate([xt - x, [lt - lam]])
                # Broyden: J exact on the step taken
                self.J += np.outer(vt.state - val.state - self.J @ step, step) / float(step @ step)
                if rt < res or rt <= self.tol:
                    break
                alpha *= 0.5
            else:
                raise _Failed(f"Newton on (F1) at s = {s:.6g} did not decrease the residual ({res:.3g})")
            x, lam, val, res = xt, lt, vt, rt
        if res <= self.tol:
            return x, lam, val, res
        raise _Failed(f"Newton on (F1) at s = {s:.6g}: residual {res:.3g} after {self.max_newton} steps")


def _vertex(pts: list, near: float) -> tuple[float, float]:
    """(s, lam) of the vertex of the parabola lam(s) through the three points nearest ``near``."""
    p3 = sorted(pts, key=lambda p: abs(p[0] - near))[:3]
    s = np.array([p[0] for p in p3])
    lam = np.array([p[1] for p in p3])
    s0 = s.mean()
    c2, c1, c0 = np.polyfit(s - s0, lam, 2)
    if c2 == 0.0:
        raise _Failed("lam(s) has no curvature: no fold near the start")
    sv = -c1 / (2.0 * c2)
    return float(s0 + sv), float(c0 - c1 ** 2 / (4.0 * c2))


def locate_fold(pmap, x0: np.ndarray, lam0: float, *, tol: float = 1e-10, freq_tol_hz: float = 1e-4,
                delta: float = 1e-2, max_vertices: int = 8, max_newton: int = 10, max_step: float = 4.0,
                check_multiplier: bool = True) -> SolidFold:
    """The fold of the solid's branch nearest to the start (x0, lam0) (module docstring): ``pmap``
    a fem.solid.frc.SolidMapInFrequency (x = z / z_scale, f = lam f_ref); x0 need not be an
    orbit (a ROM fold orbit mapped onto the solid: (F1) takes it onto the solid's branch at
    s = l . x0). ``delta``: the spacing of the first three s (relative to |x0|); a vertex step
    is at most ``max_step`` x delta. A failure is the outcome "no-fold" with its message."""
    t0 = time.perf_counter()
    P = _Map(pmap)
    x0 = np.asarray(x0, dtype=float)
    f_ref = pmap.f_ref_hz
    pts: list = []     # (s, lam, x, val, res)
    out = SolidFold("no-fold")
    try:
        v0 = P(x0, lam0)
        J = _jacobian(P, x0, lam0, v0.state)
        _, _, vt = np.linalg.svd(np.hstack([J[:, :-1] - np.eye(len(x0)), J[:, -1:]]))
        t = vt[-1]
        l = t[:-1] / np.linalg.norm(t[:-1])
        solver = _Solver(P, J, l, tol, max_newton)
        d = delta * float(np.linalg.norm(x0))
        s0 = float(l @ x0)
        x, lam, val, res = solver.solve(s0, x0, lam0, v0)
        pts.append((s0, lam, x, val, res))     # (s, lam, x, map value, residual)
        for s in (s0 - d, s0 + d):
            base = min(pts, key=lambda p: abs(p[0] - s))
            pts.append((s, *_solved(solver, s, base, solver.tangent())))
        near, prev = s0, math.nan
        for _ in range(max_vertices):
            sv, lv = _vertex([(p[0], p[1]) for p in pts], near)
            sv = near + float(np.clip(sv - near, -max_step * d, max_step * d))
            base = min(pts, key=lambda p: abs(p[0] - sv))
            pts.append((sv, *_solved(solver, sv, base, solver.tangent())))
            s_new, l_new = _vertex([(p[0], p[1]) for p in pts], sv)
            change = abs(l_new - lv) * f_ref
            near = sv
            if change <= freq_tol_hz and abs(s_new - sv) <= d:
                out = SolidFold("fold", l_new * f_ref, vertex_change_hz=change)
                break
            prev = change
        else:
            out.message = f"vertex not settled after {max_vertices} solves (last change {prev:.3g} Hz)"
        best = min(pts, key=lambda p: abs(p[0] - near))
        e = best[3].extrema[:4]
        out.extrema, out.q_pp, out.x, out.lam = tuple(float(v) for v in e), float(e[2] - e[3]), best[2], best[1]
        if out.outcome == "fold" and check_multiplier:
            mu = np.linalg.eigvals(_jacobian(P, best[2], best[1], best[3].state)[:, :-1])
            real = mu[np.abs(mu.imag) < 1e-9].real
            out.mu = float(real[np.argmin(np.abs(real - 1.0))]) if real.size else None
            if out.mu is None or abs(out.mu - 1.0) > MU_TOL:
                out.outcome = "no-fold"
                out.message = f"the vertex's leading real multiplier is {out.mu} (not 1 to {MU_TOL:g}): no fold"
    except (_Failed, np.linalg.LinAlgError) as exc:
        out.message = str(exc)
    out.points = [(p[1] * f_ref, p[0], p[4]) for p in pts]
    out.periods, out.wall_s = P.count, time.perf_counter() - t0
    return out


def _solved(solver: _Solver, s: float, base: tuple, tg: np.ndarray) -> tuple:
    """(lam, x, val, res) of (F1) at s from the tangent predictor at the point ``base``."""
    ds = s - base[0]
    x, lam, val, res = solver.solve(s, base[2] + ds * tg[:-1], base[1] + ds * tg[-1])
    return lam, x, val, res
