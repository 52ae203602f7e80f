"""Options of the pseudo-arclength continuation (units: ds in the weighted arclength norm)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

__all__ = ["ContinuationOptions"]


@dataclass
class ContinuationOptions:
    """Step control, Newton, bounds, events and stopping of the driver (driver.run), for
    ``continuation`` and ``fold_continuation`` alike (the latter takes its bounds and
    direction as arguments instead of par_min/par_max/direction).

    The arclength norm is ||(u, lam)||^2 = theta <u, u>_w + (1 - theta) lam^2, where <.,.>_w is
    the discretisation's inner product (collocation: int |x|^2 ds over the orbit; shooting:
    |x(0)|^2).  Scale the problem so states and the continued parameter are O(1), or tune
    theta.
    """

    ds: float = 1e-2               # initial step
    ds_min: float = 1e-7           # below this a failed step stops the branch
    ds_max: float = 5e-2           # largest step
    direction: int = 1             # initial sign of d(par)/d(arclength)
    max_steps: int = 400           # accepted points (the start point included)
    par_min: float = -float("inf")  # bound: stop "parameter bound reached"
    par_max: float = float("inf")
    max_dpar: float = float("inf")  # largest |change of par| per step (resolution of the curve)
    theta: float = 0.5             # state weight in the arclength norm
    newton_tol: float = 1e-10      # relative Newton step tolerance
    newton_maxit: int = 15         # Newton-chord iterations (Jacobian refreshed when slow)
    newton_fast: int = 4           # <= this many iterations: grow the step
    newton_slow: int = 8           # >= this many: shrink it
    grow: float = 1.5
    shrink: float = 0.5
    max_angle: float = 0.25        # rad, largest turn of the tangent per step
    detect_events: bool = True     # fold / period doubling / Neimark-Sacker / branch points
    event_tol: float = 1e-13       # location: arclength bracket width relative to the step
    event_newton_tol: float = 1e-13
    compute_extrema: bool = True
    check_jacobians: bool = True   # compare user Jacobians with differences at the start
    stop: Optional[Callable] = None  # user predicate: stop(point: PointInfo) -> str | None
    verbose: bool = False
