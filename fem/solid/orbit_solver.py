"""Periodic orbits of the reduced solid: Newton-Krylov on the one-period map, right-preconditioned
by the map's linear monodromy, with a trust bound on the slow (near-fold) direction
(docs/solid-model.md, "Periodic orbits: the preconditioned Newton-Krylov solver").

Why: every reduced mode keeps the device's Q (modal damping), so the monodromy M of the map has
2 n multipliers spread over |mu| = 0.2 ... 1 (the higher clamped modes lose only
exp(-pi f_k / (Q f_e)) per period: 0.88 for the second bending pair) and plain GMRES on I - M
needs ~2 n + 1 products per Newton step. Those modes respond linearly, so

* M_lin, the one-period transition of exudyn's generalized-alpha scheme (Arnold & Bruls 2007,
  the update of fem.period_map's module docstring) applied to the body linearised about its
  static state (M, C = modal damping + gyroscopic, K = K_r - K_el), in the map's coordinates
  z = (q', v'/w_e, h^2 w), costs no period and matches the non-resonant multipliers of the
  difference monodromy to 5 digits;
* GMRES on (I - M)(I - M_est)^-1 (right preconditioning: the Newton step is unchanged) then
  only resolves the low-rank difference M - M_est (the resonant sense and drive modes), and
  M_est is made exact on each step's Krylov space W = (I - M_est)^-1 V:
  M W = W - V_{k+1} H (free: the products are in hand), so later steps need 1-3 products;
* near a fold the leading multiplier of M -> 1 and the Newton step along its eigenvector
  grows like 1 / (1 - mu): a start a few 1e-3 from the orbit gets a step larger than the
  orbit. The step's component along that eigenvector (from M_est's eigen-decomposition) is
  bounded to ``trust`` times the state's norm; the rest of the step (well conditioned) is taken
  whole.
* A trial that pulls in or fails is a rejected trial (halved), not the end of the solve.

Multipliers: Rayleigh-Ritz of M (forward products) on the span of M_est's ``n_multipliers``
leading eigenvectors at the converged point, the leading one checked by central products on its
Ritz vector (rom.continuation.newton_krylov's check, 2 or 4 periods).
"""

from __future__ import annotations

import numpy as np

from gyroval.fem.period_map import generalized_alpha_coefficients
from gyroval.rom.continuation.newton_krylov import MonodromyEstimate, OrbitResult, newton_krylov_orbit

#: largest slow-direction component of a Newton step, relative to the state's norm
TRUST = 0.15


def alpha_monodromy(mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, h: float, steps: int,
                    w_e: float) -> np.ndarray:
    """(3 n, 3 n) transition over ``steps`` generalized-alpha steps of M x'' + C x' + K x = 0 in the
    period map's vector z = (q', v'/w_e, h^2 w) (fem.period_map.AlphaStateVector): start
    (q', v', x'' = a = w), end state (q, v, x'', a) restarted by AlphaStateVector.restart_vector."""
    am, af, gam, bet = generalized_alpha_coefficients()
    n = mass.shape[0]
    eye, zero = np.eye(n), np.zeros((n, n))
    c = (1 - af) / (1 - am)                       # a1 = c x''1 + b, b = (af x''0 - am a0) / (1 - am)
    bx, ba = af / (1 - am) * eye, -am / (1 - am) * eye
    lhs_inv = np.linalg.inv(mass + h * gam * c * damping + h * h * bet * c * stiffness)
    x1 = -lhs_inv @ np.hstack([stiffness, damping + h * stiffness,
                               damping @ (h * gam * bx) + stiffness @ (h * h * bet * bx),
                               damping @ (h * (1 - gam) * eye + h * gam * ba)
                               + stiffness @ (h * h * (0.5 - bet) * eye + h * h * bet * ba)])
    a1 = c * x1 + np.hstack([zero, zero, bx, ba])
    q1 = np.hstack([eye, h * eye, zero, h * h * (0.5 - bet) * eye]) + h * h * bet * a1
    v1 = np.hstack([zero, eye, zero, h * (1 - gam) * eye]) + h * gam * a1
    step = np.vstack([q1, v1, x1, a1])            # (q, v, x'', a)_{k+1} = step (q, v, x'', a)_k
    start = np.zeros((4 * n, 3 * n))
    start[:n, :n], start[n:2 * n, n:2 * n] = eye, w_e * eye
    start[2 * n:3 * n, 2 * n:] = start[3 * n:, 2 * n:] = eye / h ** 2
    w = np.hstack([zero, zero, af / (af - am) * eye, -am / (af - am) * eye])
    d = np.hstack([zero, zero, zero, eye]) - w
    restart = np.vstack([np.hstack([eye, zero, zero, zero]) + h * h * (gam - bet - 0.5) * d,
                         (np.hstack([zero, eye, zero, zero]) + h * (1 - gam) * d) / w_e, h * h * w])
    return restart @ np.linalg.matrix_power(step, int(steps)) @ start


def preconditioned_orbit(fmap, z0: np.ndarray, m_lin: np.ndarray, tol: float = 1e-8, max_periods: int = 200,
                         max_newton: int = 12, extrema_tol: float = 1e-5, fd_step: float = 1e-5,
                         n_multipliers: int = 6, trust: float = TRUST, multiplier_fd_step: float = 1e-4,
                         deflate: tuple = ()) -> OrbitResult:
    """Fixed point of ``fmap`` near z0 by the module docstring's method: the generic engine
    (rom.continuation.newton_krylov_orbit) with the preconditioner M_est = ``m_lin``
    (a MonodromyEstimate with the ``trust`` bound), every GMRES space the whole state, a trial
    the map fails rejected; outcomes and fields as there (``multiplier_periods``: the
    multipliers' products and check). ``deflate``: known fixed points (z vectors) to stay
    away from (deflated Newton)."""
    return newton_krylov_orbit(fmap, z0, tol=tol, extrema_tol=extrema_tol, max_newton=max_newton,
                               max_periods=max_periods, krylov_dim=len(z0), fd_step=fd_step,
                               n_multipliers=max(n_multipliers, 1), multipliers=n_multipliers > 0,
                               multiplier_fd_step=multiplier_fd_step,
                               preconditioner=MonodromyEstimate(m_lin, trust=trust), deflate=deflate,
                               failed_trial="reject")


def linearised_matrices(basis, electrodes, device, op, static, damping: bool = True):
    """(M, C, K) of the reduced solid about its static state (model units, n x n): M, C (modal
    damping if ``damping``, plus the frame's gyroscopic terms) and K's spin part from exudyn's
    linearisation of the body without electrostatics (ComputeLinearizedSystem, frame spinning
    at Omega); the electrostatic stiffness from the reduced statics' analytic tangent,
    K = K_exudyn - (K_r - J) (``static``: fem.solid.statics' equilibrium, J its tangent).
    exudyn's linearisation of the electrode load itself is not used: ComputeLinearizedSystem
    evaluates the load about the initial configuration (the undeformed body), which leaves out
    the electrostatic softening of the biased state (~10 Hz, 3e-4, at 10 V). The body's
    coordinates are set to the static state in both the initial and the current configuration."""
    import exudyn as exu

    from gyroval.fem import units as U

    from .body import SolidBody

    body = SolidBody(basis, electrodes, device.gap_m, device.permittivity_f_m, device.quality_factor,
                     op.omega_rad_s, op.v_dc_sense_v, op.v_dc_drive_v, 0.0, 0.0, damping=damping, electrostatics=False)
    sd = body.mbs.systemData
    q = np.zeros(len(sd.GetODE2Coordinates()))
    v = np.zeros_like(q)
    n, mi = body.n, body.modal_index
    q[mi:mi + n] = np.asarray(static.zeta) / U.LENGTH_M
    v[body.rigid_index + 3] = body.omega_model
    for config in (exu.ConfigurationType.Initial, exu.ConfigurationType.Current):
        sd.SetODE2Coordinates(list(q), config)
        sd.SetODE2Coordinates_t(list(v), config)
    mx, kx, dx = (np.asarray(a) for a in body.mbs.ComputeLinearizedSystem(exu.SimulationSettings()))
    s = slice(mi, mi + n)
    k_el = (basis.stiffness - static.tangent) / U.STIFFNESS_N_M
    return mx[s, s], dx[s, s], kx[s, s] - k_el


def linear_monodromy(fmap, device, op, static) -> np.ndarray:
    """M_lin of ``fmap`` (a fem.solid.period_map.SolidPeriodMap): the body linearised about the
    static state (linearised_matrices; ``static`` the reduced statics' equilibrium) integrated
    as alpha_monodromy over one period."""
    b = fmap.body
    m, c, k = linearised_matrices(b.basis, b.electrodes, device, op, static)
    return alpha_monodromy(m, c, k, fmap.h, fmap.steps_per_period, fmap.w_e)
