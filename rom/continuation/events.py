"""Events of the continuation driver: detection and location of special points.

``EventLocator`` is generic: it locates the sign change of any test function a problem
defines (``test_values``) along an accepted step, and the problem names what it found
(``classify_event``).  The periodic-orbit problem's test functions are defined here
(the fold-curve problem's cusp test is in folds.py).

Test functions of forced periodic orbits (Kuznetsov, Elements of Applied Bifurcation
Theory, sec. 10.2; Govaerts 2000), evaluated at every point from the monodromy matrix M (multipliers mu) and the tangent t:

    fold             t_lam                     (parameter component of the tangent; robust)
    branch point     det(M - I) = prod(mu - 1) (real multiplier through +1 without a turn)
    period doubling  det(M + I) = prod(mu + 1) (real multiplier through -1)
    Neimark-Sacker   prod_{i<j} (mu_i mu_j - 1) (bialternate product; a complex pair through
                     |mu| = 1; real reciprocal pairs, "neutral saddles", are discarded)

Forced (non-autonomous) orbits have no trivial multiplier at +1, so these are used as is.
A step is consistent when the change of the number of multipliers outside the unit circle
is explained by the sign changes (each real crossing +-1, each complex pair +-2); otherwise
the driver shortens the step.  A sign change is located by Brent's method on the arclength
sigma along the step, each evaluation a converged corrector solve on the hyperplane
<t_k, y - y_k>_W = sigma.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..errors import NumericalFailure
from .branch import SpecialPoint

__all__ = ["test_functions", "classify_step", "EventLocator", "LocatedEvent", "StepEvents",
           "multipliers", "NewtonFailure"]


class NewtonFailure(NumericalFailure):
    """The corrector did not converge (message says why)."""


KINDS = ("fold", "branch-point", "period-doubling", "neimark-sacker")


def multipliers(M: np.ndarray) -> np.ndarray:
    """Floquet multipliers (n,) sorted by decreasing modulus."""
    mu = np.linalg.eigvals(M)
    return mu[np.argsort(-np.abs(mu), kind="stable")]


def test_functions(M: np.ndarray, t: np.ndarray) -> dict:
    """Test-function values and the unstable-multiplier count at one point."""
    mu = np.linalg.eigvals(M)
    n = len(mu)
    iu = np.triu_indices(n, 1)
    prod_pairs = np.prod(np.outer(mu, mu)[iu] - 1.0) if n > 1 else 1.0
    return {"fold": float(t[-1]),
            "branch-point": float(np.real(np.prod(mu - 1.0))),
            "period-doubling": float(np.real(np.prod(mu + 1.0))),
            "neimark-sacker": float(np.real(prod_pairs)),
            "count": int(np.sum(np.abs(mu) > 1.0))}


@dataclass
class StepEvents:
    crossings: list = field(default_factory=list)
    dcount: int = 0
    consistent: bool = True


def classify_step(tf0: dict, tf1: dict) -> StepEvents:
    """Sign changes between two consecutive points and the multiplier-count bookkeeping."""
    ch = {k: np.sign(tf0[k]) != np.sign(tf1[k]) for k in KINDS}
    crossings = []
    if ch["fold"]:
        crossings.append("fold")
    elif ch["branch-point"]:
        crossings.append("branch-point")
    if ch["period-doubling"]:
        crossings.append("period-doubling")
    if ch["neimark-sacker"]:
        crossings.append("neimark-sacker")
    dcount = tf1["count"] - tf0["count"]
    odd = int(ch["branch-point"]) + int(ch["period-doubling"])
    ok = abs(dcount) <= odd + 2 * int(ch["neimark-sacker"]) and (dcount - odd) % 2 == 0
    if ch["fold"] and not ch["branch-point"]:
        ok = False  # a turn without a real multiplier through +1: more than one event
    return StepEvents(crossings, dcount, ok)


@dataclass
class LocatedEvent:
    """A located special point and the converged point there: y (Ny,), its linearisation
    and unit tangent t (Ny,)."""

    point: SpecialPoint
    y: np.ndarray
    lin: object
    t: np.ndarray


class EventLocator:
    """Locates sign changes of a problem's test functions along an accepted step (Brent on
    the arclength sigma; every evaluation a converged corrector solve on the hyperplane
    <t_0, y - y_0>_W = sigma).  The problem names and classifies what it found
    (``classify_event``) and builds the ``SpecialPoint`` (``special_point``)."""

    def __init__(self, corrector, opts):
        self.cor, self.opts = corrector, opts

    def _point(self, y0, t0, y1, s1, sigma, cache, lins=(None, None)):
        if sigma in cache:
            return cache[sigma]
        cor = self.cor
        c = cor.W * t0
        guess = y0 + (sigma / s1) * (y1 - y0) if s1 != 0 else y0
        lin0 = lins[0] if s1 == 0 or sigma / s1 < 0.5 else lins[1]   # the nearer end's
        y, _ = cor.solve(guess, c, c @ y0 + sigma, self.opts.event_newton_tol,
                         2 * self.opts.newton_maxit, lin0=lin0)
        lin = cor.linearise(y)
        t = cor.tangent(lin, t0)
        out = (y, lin, t, cor.problem.test_values(lin, t))
        cache[sigma] = out
        return out

    def locate(self, y0, t0, tf0, y1, t1, tf1, s1, crossings, index, lins=(None, None)) -> list:
        """``LocatedEvent``s for the crossing kinds between y0 (sigma = 0, tangent t0) and
        y1 (sigma = s1, tangent t1), sorted by sigma; index: the step's start point; lins: the
        linearisations at y0 and y1, to start the corrector's chord from (if the problem
        reuses Jacobians, Corrector.solve)."""
        found = []
        cache = {}
        problem = self.cor.problem
        lin1 = None
        for kind in crossings:
            def psi(sig, kind=kind):
                if sig == 0.0:
                    return tf0[kind]
                if sig == s1:
                    return tf1[kind]
                return self._point(y0, t0, y1, s1, sig, cache, lins)[3][kind]
            try:
                sig = brentq(psi, 0.0, s1, xtol=self.opts.event_tol * abs(s1),
                             rtol=4 * np.finfo(float).eps, maxiter=100)
                y, lin, t, tf = self._point(y0, t0, y1, s1, sig, cache, lins)
            except (NewtonFailure, ValueError, RuntimeError) as exc:
                # location failed: report at the step's end, flagged
                lin1 = self.cor.linearise(y1) if lin1 is None else lin1
                y, lin, t = y1, lin1, t1
                sig, tf = s1, tf1
                note = f"location failed: {exc}"
            else:
                note = None
            info = {"sigma": float(sig), "test_value": float(tf[kind])}
            if note:
                info["note"] = note
            named = problem.classify_event(kind, y, lin, t, tf, t0, t1)
            if named is None:
                continue  # not a bifurcation (e.g. a neutral saddle)
            typ, extra = named
            info.update(extra)
            found.append(LocatedEvent(problem.special_point(typ, y, lin, t, index, info),
                                      y.copy(), lin, t.copy()))
        found.sort(key=lambda ev: ev.point.info["sigma"])
        return found
