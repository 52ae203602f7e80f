"""Pseudo-arclength continuation of fixed points of a black-box period map by Newton-Picard.

The map P(x, lam) -> MapValue (newton_krylov.MapValue: next state (N,), per-period extrema,
outcome) is all this module knows. Periodic orbits are its fixed points, F(x, lam) = P(x, lam)
- x = 0, followed in lam by the one driver (driver.run) as the problem ``MapOrbitProblem``.

Newton-Picard (Lust, Roose, Spence & Champneys, SIAM J. Sci. Comput. 19 (1998) 1188): the
monodromy M = dP/dx of a dissipative system has a few dominant multipliers and the rest
|mu| << 1. With V (N, p) an orthonormal basis of the dominant (nearly invariant) subspace,
M V is computed by p finite-difference products; the bordered corrector system is solved with
dx = V a + q, q in the complement: Newton (a small dense system) on span V and one Picard step
on the complement (``NewtonPicardSolver``). V is refreshed by one subspace iteration per
accepted point (V <- orth(M V), Lust et al. sec. 3), so span V is not invariant: the solver
keeps the coupling Q M V = M V - V S (free: M V is in hand) in the complement's equation, and
the driver starts each step's chord from the previous point's linearisation
(``reuse_jacobian``); ``coupled=False`` gives the 1998 scheme with Q M V neglected (linear
convergence at the rate of the invariance defect; docs/fem-model.md, "Why p = 8").
A residual costs one period, a linearisation 2 p + 4 with central products (p + 3 forward),
a corrector solve one more (a forward product). Jp = dP/dlam by a forward difference; the
initial V is the dominant eigenspace from ARPACK (scipy.sparse.linalg.eigs) on the difference
monodromy.

Stability and events: the multipliers are the eigenvalues of S = V^T M V (the Rayleigh-Ritz
projection of M on span V: the p dominant multipliers). The driver's test functions
(events.test_functions) are evaluated on S, so the fold (t_lam), branch-point and
period-doubling tests come from the reduced Jacobian; the fold is located by the driver's
Brent search on the arclength.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.linalg import lu_factor, lu_solve
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigs

from . import driver
from .batch import evaluate_many
from .branch import PointInfo, SpecialPoint
from .events import classify_step, multipliers, test_functions
from .newton_krylov import MapValue
from .options import ContinuationOptions

__all__ = ["MapOrbitProblem", "MapBranch", "map_continuation", "dominant_subspace", "MapFailure",
           "NewtonPicardSolver"]


class MapFailure(ValueError):
    """The period map returned a non-ok outcome (pull-in, solver failure): a failed step for
    the driver (a ValueError is in driver.STEP_FAILURES)."""


def _checked(val: MapValue, lam) -> MapValue:
    if val.outcome != "ok" or val.state is None or not np.all(np.isfinite(val.state)):
        raise MapFailure(f"period map at lam = {lam:.12g}: {val.outcome}")
    return val


def _call(pmap, x, lam) -> MapValue:
    return _checked(pmap(x, lam), lam)


def _call_many(pmap, items) -> list[MapValue]:
    """The independent evaluations pmap(x, lam) for (x, lam) in items (batch.evaluate_many)."""
    return [_checked(v, it[1]) for v, it in zip(evaluate_many(pmap, items), items)]


def _scale(x, px) -> float:
    return max(float(np.linalg.norm(x)), float(np.linalg.norm(px)), 1e-300)


def _product_items(x, lam, V, eps, central) -> list[tuple]:
    """The map arguments of the difference products M V (see _products_from)."""
    items = [(x + eps * V[:, j], lam) for j in range(V.shape[1])]
    if central:
        items = [it for j in range(V.shape[1]) for it in ((x + eps * V[:, j], lam), (x - eps * V[:, j], lam))]
    return items


def _products_from(vals, px, eps, central, like: np.ndarray) -> np.ndarray:
    """M V (N, p) from the values of _product_items, in the memory layout of ``like`` (V: the
    layout sets the summation order of later products such as V^T M V, so keeping it keeps
    the results bit for bit)."""
    MV = np.empty_like(like)
    for j in range(like.shape[1]):
        if central:
            MV[:, j] = (vals[2 * j].state - vals[2 * j + 1].state) / (2 * eps)
        else:
            MV[:, j] = (vals[j].state - px) / eps
    return MV


def _products(many, x, lam, px, V, fd_step, central):
    """M V (N, p) by differences of the map at (x, lam), P(x, lam) = px; step fd_step ||x||;
    ``many`` evaluates a batch of independent (x, lam) items (e.g. MapOrbitProblem._map_many)."""
    eps = fd_step * _scale(x, px)
    return _products_from(many(_product_items(x, lam, V, eps, central)), px, eps, central, V)


def dominant_subspace(pmap, x, lam, p: int, fd_step: float = 1e-5, ncv: int | None = None,
                      tol: float = 1e-6, seed: int = 12345) -> np.ndarray:
    """Orthonormal basis (N, p) of the span of the p dominant eigenvectors of the difference
    monodromy at (x, lam) (ARPACK implicitly restarted Arnoldi, which='LM'); complex pairs
    give their real and imaginary parts. Raises MapFailure if the map fails."""
    px = _call(pmap, x, lam).state
    n = len(x)
    eps = fd_step * _scale(x, px)
    if p >= n - 1:   # ARPACK needs k < n - 1: the full difference monodromy (n independent products)
        E = np.eye(n)
        M = _products_from(_call_many(pmap, _product_items(x, lam, E, eps, False)), px, eps, False, E)
        mu, vecs = np.linalg.eig(M)
        vecs = vecs[:, np.argsort(-np.abs(mu))]
        U, sv, _ = np.linalg.svd(np.concatenate([vecs.real, vecs.imag], axis=1), full_matrices=False)
        return U[:, :p]
    op = LinearOperator((n, n), dtype=float,
                        matvec=lambda v: (_call(pmap, x + eps * np.ravel(v), lam).state - px) / eps)
    k = min(p, n - 2)
    v0 = np.random.default_rng(seed).standard_normal(n)
    try:
        _, vecs = eigs(op, k=k, which="LM", ncv=ncv or min(n, max(2 * k + 1, 20)), tol=tol, v0=v0)
    except ArpackNoConvergence as exc:
        vecs = exc.eigenvectors
    except ArpackError as exc:
        raise MapFailure(f"ARPACK on the difference monodromy: {exc}") from exc
    basis = np.concatenate([vecs.real, vecs.imag], axis=1)
    U, sv, _ = np.linalg.svd(basis, full_matrices=False)   # a conjugate pair: rank 2 of 4 columns
    Q = U[:, sv > 1e-8 * sv[0]][:, :p]
    if Q.shape[1] < p:  # fill up from a random complement (rank-deficient Ritz basis)
        extra = np.random.default_rng(seed + 1).standard_normal((n, p - Q.shape[1]))
        Q, _ = np.linalg.qr(np.concatenate([Q, extra], axis=1))
    return Q


@dataclass
class NPLinearisation:
    """Newton-Picard linearisation at (x (N,), lam): F (N,) = P(x, lam) - x, V (N, p) the
    dominant basis used, S (p, p) = V^T M V, Jp (N,) = dP/dlam, MQJp (N,) = M Q Jp, V_next
    (N, p) = orth(M V) (subspace iteration), the map's extrema, ``product`` (v, forward=False)
    -> M v at (x, lam) (the problem's differences, or forward ones: one period) and QMV (N, p) = Q M V = M V - V S, the
    invariance defect of span V (zero for an invariant subspace)."""

    F: np.ndarray
    V: np.ndarray
    S: np.ndarray
    Jp: np.ndarray
    MQJp: np.ndarray
    V_next: np.ndarray
    product: Callable = field(repr=False)
    extrema: np.ndarray | None = None
    QMV: np.ndarray | None = None

    def monodromy(self) -> np.ndarray:
        """The reduced monodromy S (p, p): its eigenvalues are the p dominant multipliers."""
        return self.S


class NewtonPicardSolver:
    """[[M - I, Jp], [c_u^T, c_lam]] (dx, dlam) = (r1, r2) by Newton-Picard (Lust et al. 1998,
    sec. 2 with zero inner Picard steps): dx = V a + q, q in the complement Q = I - V V^T,
    Q M Q neglected (the Picard step). The complement's equation
    Q M V a - q + Q Jp dlam = Q r1 gives q = E a + Q Jp dlam - Q r1 with E = Q M V (``coupled``;
    E = 0, span V taken as invariant, in the 1998 scheme), and span V's

        (S - I) a + V^T M (q - E a) + V^T Jp dlam = V^T r1,     c_u^T (V a + q) + c_lam dlam = r2

    is a dense (p + 1) system (V^T M E a, second order in the defect, is left out: it would
    cost p products). V^T M (q - E a) needs one product per solve with r1 != 0 (forward
    difference if ``coupled``: it only sets the chord's rate, not the solution). The error
    left contracts at the rate of the complement's largest multiplier (and of V^T M E)."""

    def __init__(self, lin: NPLinearisation, c: np.ndarray, coupled: bool = True):
        V = lin.V
        self.lin, self.cu, self.cl = lin, np.asarray(c[:-1], float), float(c[-1])
        self.coupled = bool(coupled) and lin.QMV is not None
        self.E = lin.QMV if self.coupled else np.zeros_like(V)
        self.q1 = lin.Jp - V @ (V.T @ lin.Jp)
        p = V.shape[1]
        A = np.zeros((p + 1, p + 1))
        A[:p, :p] = lin.S - np.eye(p)
        A[:p, p] = V.T @ lin.MQJp + V.T @ lin.Jp
        A[p, :p] = self.cu @ (V + self.E)
        A[p, p] = self.cu @ self.q1 + self.cl
        self.lu = lu_factor(A, check_finite=True)

    def solve(self, r, trans: bool = False):
        if trans:
            raise NotImplementedError("Newton-Picard: no transposed solve (no M^T of a black-box map)")
        r = np.asarray(r, dtype=float)
        if r.ndim != 1:
            raise ValueError(f"r has shape {r.shape}: Newton-Picard solves one right-hand side (N + 1,)")
        V, r1, r2 = self.lin.V, r[:-1], float(r[-1])
        q0 = -(r1 - V @ (V.T @ r1))
        Mq0 = self.lin.product(q0, forward=self.coupled) if np.any(q0) else np.zeros_like(q0)
        rhs = np.concatenate([V.T @ r1 - V.T @ Mq0, [r2 - self.cu @ q0]])
        z = lu_solve(self.lu, rhs)
        if not np.all(np.isfinite(z)):
            raise np.linalg.LinAlgError("singular reduced Newton-Picard system")
        a, dl = z[:-1], z[-1]
        return np.concatenate([V @ a + self.E @ a + q0 + self.q1 * dl, [dl]])


class MapOrbitProblem:
    """Fixed points of pmap(x, lam) in lam for driver.run (driver.ContinuationProblem).

    V0 (N, p): initial dominant subspace; w (N,) state weights of the arclength norm (default
    1/N each); theta as ContinuationOptions.theta; fd_step: products' step / ||x||; lam_step:
    the forward-difference step of lam for Jp, / max(1, |lam|); central: central products
    (2 periods each) for M V and M Q Jp; coupled: keep Q M V, forward products in the
    corrector solves and chord steps from the previous point's linearisation (False: the
    1998 scheme, kept to measure against).
    """

    kind = "periodic-orbit"
    nfree = 1
    chord = True
    terminal: dict = {}
    start_failure = "no convergence at the start point"

    def __init__(self, pmap: Callable[[np.ndarray, float], MapValue], V0: np.ndarray,
                 bounds=(-np.inf, np.inf), w: np.ndarray | None = None, theta: float = 0.5,
                 fd_step: float = 1e-5, lam_step: float = 1e-7, central: bool = False,
                 coupled: bool = True):
        self.pmap, self.V = pmap, np.array(V0, dtype=float)
        n = self.V.shape[0]
        w = np.full(n, 1.0 / n) if w is None else np.asarray(w, dtype=float)
        self.W = np.concatenate([theta * w, [1.0 - theta]])
        self.bounds = [tuple(bounds)]
        self.fd_step, self.lam_step, self.central = fd_step, lam_step, central
        self.coupled = bool(coupled)
        #: the driver starts each corrector from the last converged point's linearisation
        self.reuse_jacobian = self.coupled
        self.evaluations = 0
        self.linearisations = 0

    def _map(self, x, lam):
        self.evaluations += 1
        return _call(self.pmap, x, lam)

    def _map_many(self, items):
        self.evaluations += len(items)
        return _call_many(self.pmap, items)

    def where(self, y) -> str:
        return f"lam={y[-1]:.12g}"

    def linearise(self, y) -> NPLinearisation:
        x, lam = y[:-1], float(y[-1])
        self.linearisations += 1
        val = self._map(x, lam)
        px = val.state
        V = self.V
        eps = self.fd_step * _scale(x, px)
        dl = self.lam_step * max(1.0, abs(lam))
        # one batch of independent periods: the p products of M V and P(x, lam + dl) for Jp
        items = _product_items(x, lam, V, eps, self.central)
        vals = self._map_many(items + [(x, lam + dl)])
        MV = _products_from(vals[:-1], px, eps, self.central, V)
        Jp = (vals[-1].state - px) / dl

        def product(v, forward=False):
            nv = np.linalg.norm(v)
            return _products(self._map_many, x, lam, px, v[:, None] / nv, self.fd_step,
                             self.central and not forward)[:, 0] * nv

        QJp = Jp - V @ (V.T @ Jp)
        MQJp = product(QJp) if np.any(QJp) else np.zeros_like(QJp)
        V_next, _ = np.linalg.qr(MV)
        S = V.T @ MV
        return NPLinearisation(px - x, V, S, Jp, MQJp, V_next, product, val.extrema, MV - V @ S)

    def residual(self, y):
        return self._map(y[:-1], float(y[-1])).state - y[:-1]

    def solver(self, lin, c):
        return NewtonPicardSolver(lin, c, self.coupled)

    def accept(self, lin) -> None:
        """Subspace iteration: the next linearisations use V = orth(M V) of the accepted point."""
        self.V = lin.V_next

    def test_values(self, lin, t) -> dict:
        return test_functions(lin.S, t)

    def classify_step(self, tf0, tf1):
        return classify_step(tf0, tf1)

    def classify_event(self, kind, y, lin, t, tf, t0, t1):
        mu = multipliers(lin.S)
        if kind == "neimark-sacker":
            return kind, {}
        target = -1.0 if kind == "period-doubling" else 1.0
        return kind, {"critical_multiplier": float(np.real(mu[np.argmin(np.abs(mu - target))]))}

    @staticmethod
    def _extrema(lin):
        """(the map's per-period extrema vector as it returns it, empty): the layout is the map's."""
        e = np.zeros(0) if lin.extrema is None else np.asarray(lin.extrema, dtype=float).copy()
        return e, np.zeros(0)

    def special_point(self, typ, y, lin, t, index, info) -> SpecialPoint:
        xmax, xmin = self._extrema(lin)
        return SpecialPoint(typ, float(y[-1]), np.array([y[-1]]), y[:-1].copy(), y[:-1].copy(), xmax, xmin,
                            multipliers(lin.S), index, None if t is None else t.copy(), info)

    def record(self, y, lin, index) -> PointInfo:
        mu = multipliers(lin.S)
        xmax, xmin = self._extrema(lin)
        return PointInfo(float(y[-1]), np.array([y[-1]]), y[:-1].copy(), xmax, xmin, mu,
                         bool(np.max(np.abs(mu)) < 1.0), index)


@dataclass
class MapBranch:
    """A continued branch of map fixed points: lam (K,), states (K, N), multipliers (K, p)
    complex (largest modulus first), stable (K,), extrema (K, m): the map's per-period extrema
    vector at each point, in the map's own layout; special_points (driver SpecialPoint, fold etc.);
    stop_reason, warnings, map evaluations (the start's dominant subspace included), wall time
    (s), the driver's run and the number of
    linearisations (each 2 p + 4 map evaluations with central products)."""

    lam: np.ndarray
    states: np.ndarray
    multipliers: np.ndarray
    stable: np.ndarray
    extrema: np.ndarray
    special_points: list
    stop_reason: str
    warnings: list
    evaluations: int
    elapsed_s: float
    run: object = field(default=None, repr=False)
    linearisations: int = 0

    def folds(self) -> list:
        """Located folds (SpecialPoint; .par = lam, .xmax = the map's extrema there)."""
        return [sp for sp in self.special_points if sp.type == "fold"]


def map_continuation(pmap: Callable[[np.ndarray, float], MapValue], x0: np.ndarray, lam0: float,
                     options: ContinuationOptions, n_dominant: int = 6, V0: np.ndarray | None = None,
                     w: np.ndarray | None = None, fd_step: float = 1e-5, lam_step: float = 1e-7,
                     central: bool = False, coupled: bool = True) -> MapBranch:
    """Continue the fixed point of pmap near (x0 (N,), lam0) in lam by Newton-Picard on the
    ``n_dominant`` dominant Floquet directions (module docstring; ``coupled`` as for
    MapOrbitProblem). Options as for the driver
    (set newton_tol and event_newton_tol above the map's noise, e.g. 1e-8 for a map with
    noise ~1e-9). Always returns a MapBranch (failures end it with a stop_reason)."""
    if not (isinstance(n_dominant, int) and 1 <= n_dominant <= len(x0)):
        raise ValueError(f"n_dominant = {n_dominant!r}: must be an integer in [1, {len(x0)}]")
    t0 = time.perf_counter()
    x0 = np.asarray(x0, dtype=float)
    start_evals = [0]

    def counted(x, lam):
        start_evals[0] += 1
        return pmap(x, lam)

    if V0 is None:
        try:
            V0 = dominant_subspace(counted, x0, lam0, n_dominant, fd_step)
        except MapFailure as exc:
            return MapBranch(np.zeros(0), np.zeros((0, len(x0))), np.zeros((0, n_dominant), complex),
                             np.zeros(0, bool), np.zeros((0, 0)), [],
                             f"no dominant subspace at the start: {exc}", [], start_evals[0],
                             time.perf_counter() - t0)
    pb = MapOrbitProblem(pmap, V0, (options.par_min, options.par_max), w, options.theta, fd_step, lam_step,
                         central, coupled)
    run = driver.run(pb, np.concatenate([x0, [lam0]]), options)
    pts = run.points
    infos = [p.info for p in pts]
    m = max((len(i.xmax) for i in infos), default=0)

    def arr(rows, width, dtype=float):
        return np.array(rows, dtype=dtype) if rows else np.zeros((0, width), dtype)

    return MapBranch(np.array([p.y[-1] for p in pts]), arr([p.y[:-1] for p in pts], len(x0)),
                     arr([i.multipliers for i in infos], n_dominant, complex),
                     np.array([i.stable for i in infos], dtype=bool), arr([i.xmax for i in infos], m), list(run.special_points), run.stop_reason,
                     list(run.warnings), pb.evaluations + start_evals[0], time.perf_counter() - t0, run,
                     pb.linearisations)
