"""Starting orbits for a continuation.

* ``periodic_orbit``: Newton on the shooting residual from the equilibrium of the
  period-averaged field (one step is exact for a linear system: the linear response), or
  from the end of a transient of ``n_transient`` periods.
* ``amplitude_homotopy``: at zero forcing amplitude the orbit is the static equilibrium;
  continue in the amplitude from 0 up to the target (follows folds in the amplitude too).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import NumericalFailure
from .options import ContinuationOptions
from .palc import continuation
from .shooting import Shooting

__all__ = ["periodic_orbit", "amplitude_homotopy"]


def periodic_orbit(problem, p, x_guess=None, n_transient: int = 0, tol: float = 1e-12,
                   maxit: int = 30, shooting: Shooting | None = None) -> np.ndarray:
    """State x(0) (n,) on the T(p)-periodic orbit; raises RuntimeError if Newton fails.

    x_guess: start (default: equilibrium of the averaged field); n_transient: periods
    integrated before Newton (the seed's approach for a stable orbit).
    """
    p = np.asarray(p, dtype=float)
    sh = shooting or Shooting()
    x = problem.linear_equilibrium(p) if x_guess is None else np.array(x_guess, dtype=float)
    if n_transient > 0:
        sol = solve_ivp(lambda s, y: problem.g(s, y, p), (0.0, float(n_transient)), x,
                        method="DOP853", rtol=1e-10, atol=1e-12)
        if not sol.success:
            raise NumericalFailure(f"transient integration failed: {sol.message}")
        x = sol.y[:, -1]
    u = sh.unknowns_from_orbit(problem, x, p)
    for _ in range(maxit):
        lin = sh.evaluate(problem, u, p, [0])
        du = np.linalg.solve(lin.Ju, -lin.F)
        u = u + du
        if np.max(np.abs(du)) <= tol * (1.0 + np.max(np.abs(u))):
            return u[:problem.n].copy()
    raise NumericalFailure("shooting Newton did not converge for the starting orbit")


def amplitude_homotopy(problem, p, amp_name: str, discretisation, x_guess=None,
                       options: ContinuationOptions | None = None):
    """Unknowns u of the orbit at p (target amplitude p[amp]) by continuation from amplitude 0.

    Returns (u, branch): u for ``discretisation`` at exactly the target amplitude (the
    branch's end point), and the homotopy branch (stop_reason "parameter bound reached" on
    success).  Raises RuntimeError if the target amplitude is not reached.
    """
    p = np.asarray(p, dtype=float)
    ia = problem.index(amp_name)
    target = p[ia]
    p_zero = p.copy()
    p_zero[ia] = 0.0
    x_eq = problem.linear_equilibrium(p_zero, x_guess)
    base = options or ContinuationOptions()
    lo, hi = (-abs(target), target) if target >= 0 else (target, abs(target))
    opts = ContinuationOptions(**{**base.__dict__, "par_min": lo, "par_max": hi,
                                  "direction": 1 if target >= 0 else -1,
                                  "detect_events": False, "compute_extrema": False})
    br = continuation(problem, x_eq, p_zero, amp_name, discretisation, opts)
    if br.stop_reason != "parameter bound reached" or not np.isclose(br.par[-1], target, rtol=0,
                                                                     atol=1e-12 * (1 + abs(target))):
        raise NumericalFailure(f"amplitude homotopy did not reach {amp_name}={target}: {br.stop_reason}")
    return br.u[-1], br
