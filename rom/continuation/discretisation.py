"""The interface every discretisation implements, and its linearisation record.

A discretisation (``Shooting``, ``Collocation``) turns periodic orbits of a
``PeriodicForcedProblem`` into a finite vector of unknowns u (N,) with N equations:

    unknowns_from_orbit(problem, orbit, p) -> u        orbit: x(0) (n,), u, or s -> x(s)
    evaluate(problem, u, p, ipars, jac=True) -> Linearisation
    weights(problem, u) -> (N,)                         inner product for the arclength
    state0(problem, u) -> x(0) (n,)
    orbit(problem, u, p, s (k,)) -> (k, n)              s = t / T in [0, 1]
    extrema(problem, u, p) -> (max (n,), min (n,))
    sparse: bool, name: str

``continuation`` and ``fold_continuation`` use nothing else, so a further discretisation
(e.g. harmonic balance) plugs in unchanged.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

__all__ = ["Linearisation"]


@dataclass(frozen=True)
class Linearisation:
    """Residual and Jacobian of a discretisation at (u, p), immutable.

    F (N,), Ju (N, N) dense or sparse, Jp (N, k) for the k requested parameters;
    ``monodromy()`` -> (n, n) monodromy matrix of the orbit, computed on first use from the
    discretisation's ``mono`` (a pure function of this point: the same on every call);
    ``bordered``: the discretisation's linalg.BorderedPattern for a sparse Ju (or None).
    """

    F: np.ndarray
    Ju: object = None
    Jp: np.ndarray | None = None
    mono: Callable | None = field(default=None, repr=False)
    bordered: Any = field(default=None, repr=False)

    def monodromy(self) -> np.ndarray:
        return self._monodromy

    @functools.cached_property
    def _monodromy(self) -> np.ndarray:
        return self.mono()
