"""Starting orbits for a continuation.

* ``periodic_orbit``: Newton on the shooting residual from the equilibrium of the
  period-averaged field (one step is exact for a linear system: the linear response), or
  from the end of a transient of ``n_transient`` periods.
* ``chord_orbit``: the same orbit from a nearby state by the chord method: one shooting
  Jacobian (the variational equations, or a nearby orbit's) held fixed, the residual from the
  state alone.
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

__all__ = ["periodic_orbit", "chord_orbit", "amplitude_homotopy"]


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
        if _converged(du, u, tol):
            return u[:problem.n].copy()
    raise NumericalFailure("shooting Newton did not converge for the starting orbit")


def _converged(du: np.ndarray, u: np.ndarray, tol: float) -> bool:
    return bool(np.max(np.abs(du)) <= tol * (1.0 + np.max(np.abs(u))))


#: the chord method's Jacobian integration: it only sets the contraction, not the orbit, so
#: 1e-8 is ample
JACOBIAN_SHOOTING = Shooting(rtol=1e-8, atol=1e-10)
#: the chord method's residual integration: the state alone at rtol 1e-13 (1.5x the cost of
#: 1e-11, a tenth of one variational integration at N = 3): its step-to-step noise times the
#: orbit's conditioning 1/(1 - |mu|) stays below the 1e-12 stop, which at 1e-11 and 1e-12 it
#: does not at |mu| = 0.984 (Q = 200 near resonance)
RESIDUAL_SHOOTING = Shooting(rtol=1e-13, atol=1e-14)


def chord_orbit(problem, p, x_guess, tol: float = 1e-12, maxit: int = 30, shooting: Shooting = RESIDUAL_SHOOTING,
                jacobian: np.ndarray | None = None,
                jacobian_shooting: Shooting = JACOBIAN_SHOOTING) -> tuple[np.ndarray, np.ndarray]:
    """(x(0) (n,), the shooting Jacobian used (n, n)) of the T(p)-periodic orbit near ``x_guess``
    by the chord method: u <- u - J^-1 F(u), F from the state's integration alone (``shooting``),
    J held fixed: ``jacobian`` (e.g. a nearby orbit's), else the
    variational equations at ``x_guess`` integrated by ``jacobian_shooting``; J is recomputed
    at the current point when a step does not at least halve the previous one or raises the
    residual. The orbit is the zero of F whatever J is (J sets only the contraction rho); the
    stopping rule is periodic_orbit's (|du| <= tol (1 + |u|), after a contracting step where J
    was not computed at that point): at rho <= 1/2 as accurate as Newton's. Raises
    NumericalFailure if it does not converge."""
    p = np.asarray(p, dtype=float)
    sh = shooting
    u = sh.unknowns_from_orbit(problem, np.array(x_guess, dtype=float), p)
    F = sh.evaluate(problem, u, p, [0], jac=False).F
    J, fresh, last = jacobian, False, np.inf
    for _ in range(maxit):
        if J is None:
            J, fresh, last = jacobian_shooting.evaluate(problem, u, p, [0]).Ju, True, np.inf
        du = np.linalg.solve(J, -F)
        step = float(np.max(np.abs(du)))
        if not fresh and step > 0.5 * last:   # no contraction: a fresh J at this point
            J = None
            continue
        u_new = u + du
        # a step of a J not computed here proves nothing until the next one has contracted
        if _converged(du, u_new, tol) and (fresh or last < np.inf):
            return u_new[:problem.n].copy(), J
        F_new = sh.evaluate(problem, u_new, p, [0], jac=False).F
        if not fresh and np.max(np.abs(F_new)) > np.max(np.abs(F)):   # the step made it worse
            J = None
            continue
        u, F, last, fresh = u_new, F_new, step, False
    raise NumericalFailure("chord Newton did not converge for the orbit")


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
