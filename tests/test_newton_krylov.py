"""Newton-Krylov shooting on black-box period maps (rom.continuation.newton_krylov), against the
engine's own shooting (orbits and monodromy eigenvalues) on a forced Duffing oscillator and on
the gyroscope ROM."""

import numpy as np
import pytest

from gyroval.rom.continuation import Shooting, examples, periodic_orbit
from gyroval.rom.continuation.newton_krylov import (MapValue, flow_period_map, floquet_multipliers_arnoldi,
                                                    newton_krylov_orbit)
from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

#: hardening Duffing, x'' + 0.1 x' + x + 0.2 x^3 = 0.3 cos(1.2 t): three orbits (bistable band)
DUFFING_P = np.array([1.2, 0.3, 0.1, 1.0, 0.2, 0.0, 0.0])


def _shooting_reference(problem, p, guess):
    x = periodic_orbit(problem, p, x_guess=guess, tol=1e-13)
    sh = Shooting()
    mono = sh.evaluate(problem, sh.unknowns_from_orbit(problem, x, p), p, [0]).monodromy()
    mu = np.linalg.eigvals(mono)
    return x, mu[np.argsort(-np.abs(mu))]


def _duffing_orbits():
    """The three Duffing orbits at DUFFING_P by shooting, started from the one-harmonic balance
    x = R cos(w t - phi): [(k - w^2 + 3/4 alpha R^2)^2 + (c w)^2] R^2 = F^2 (three roots R)."""
    w, F, c, k, alpha = DUFFING_P[:5]
    lin = [0.75 * alpha, k - w * w]                       # k - w^2 + 3/4 alpha u, u = R^2
    cubic = np.polymul(np.polymul(lin, lin), [1.0, 0.0]) + [0.0, 0.0, (c * w) ** 2, -F * F]
    u = np.roots(cubic)
    pr = examples.duffing()
    found = []
    for r2 in sorted(u[np.abs(u.imag) < 1e-12].real):
        R = np.sqrt(r2)
        phi = np.arctan2(c * w, k - w * w + 0.75 * alpha * r2)
        found.append(_shooting_reference(pr, DUFFING_P, [R * np.cos(phi), R * w * np.sin(phi)]))
    return pr, found


def test_duffing_orbits_and_multipliers_match_shooting():
    pr, found = _duffing_orbits()
    assert len(found) == 3, "the bistable band at omega = 1.2 has two stable and one unstable orbit"
    fmap = flow_period_map(pr, DUFFING_P)
    n_unstable = 0
    for x_ref, mu_ref in found:
        # start 2 % off the orbit: Newton must converge back to it
        res = newton_krylov_orbit(fmap, x_ref * 1.02, tol=1e-11)
        assert res.outcome == "converged", res
        # the map is integrated to rtol 1e-12: the fixed point agrees with shooting's to ~1e-10
        np.testing.assert_allclose(res.state, x_ref, atol=1e-9)
        # multipliers: forward differences with step 1e-5 of the state norm err by O(1e-5 x curvature)
        np.testing.assert_allclose(np.sort_complex(res.multipliers), np.sort_complex(mu_ref), atol=2e-5)
        n_unstable += not res.stable
    assert n_unstable == 1


def test_not_converged_is_an_outcome_with_its_residual():
    pr, found = _duffing_orbits()
    res = newton_krylov_orbit(flow_period_map(pr, DUFFING_P), found[0][0] + 0.5, tol=1e-12, max_periods=3)
    assert res.outcome == "not-converged"
    assert np.isfinite(res.residual) and res.residual > 1e-12
    assert res.newton_periods <= 3 + 4   # the budget, overrun by at most one backtracking line search


def test_map_failure_is_passed_on():
    calls = {"n": 0}

    def fmap(x):
        calls["n"] += 1
        if calls["n"] > 3:
            return MapValue(None, None, "pull-in")
        return MapValue(0.5 * x + 1.0)

    res = newton_krylov_orbit(fmap, np.zeros(3), tol=1e-12)
    assert res.outcome == "pull-in"


def test_linear_map_one_newton_step_and_exact_multipliers():
    """P(x) = A x + b: the fixed point solves (I - A) x = b; the multipliers are eig(A)."""
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.standard_normal((8, 8)))
    lam = np.array([0.95, -0.6, 0.3, 0.1, 0.05, 0.02, 0.01, 0.0])
    A = q @ np.diag(lam) @ q.T
    b = rng.standard_normal(8)
    res = newton_krylov_orbit(lambda x: MapValue(A @ x + b), np.zeros(8), tol=1e-12, n_multipliers=4,
                              n_arnoldi=8)
    assert res.outcome == "converged"
    np.testing.assert_allclose(res.state, np.linalg.solve(np.eye(8) - A, b), rtol=1e-9)
    # forward differences of a linear map are exact to round-off / fd_step ~ 1e-11
    np.testing.assert_allclose(np.sort(res.multipliers.real), np.sort(lam[:4]), atol=1e-8)


@pytest.mark.parametrize("freq_hz", [34669.114, 34681.439])
def test_rom_period_map_against_shooting(freq_hz):
    """The gyroscope ROM at 1 V, the two check points: the unstable middle orbit at
    34 669.114 Hz (ROM multiplier 1.00464) and the stable orbit next to the fold at 34 681.439 Hz
    (0.9962)."""
    rom = GyroscopeROM(DeviceParams())
    par = rom.par(freq_hz, 1.0)
    pr = gyroscope_problem(rom)
    from gyroval.fem.orbit import rom_orbits_at
    orbits = rom_orbits_at(rom, freq_hz, 1.0)
    key = "rom-unstable" if freq_hz < 34675 else "rom-lower"
    x_ref, mu_ref = _shooting_reference(pr, par, orbits[key])
    res = newton_krylov_orbit(flow_period_map(pr, par), x_ref * 1.01, tol=1e-11, n_multipliers=4)
    assert res.outcome == "converged"
    np.testing.assert_allclose(res.state, x_ref, atol=1e-9)
    # a 4-dimensional map: the 4-step Arnoldi run is the full FD monodromy, error O(fd_step)
    np.testing.assert_allclose(np.sort_complex(res.multipliers), np.sort_complex(mu_ref), atol=1e-5)
    assert res.stable == (freq_hz > 34675)


def test_arnoldi_multipliers_of_a_known_matrix():
    """Ritz values of a 40-dim linear map with 4 dominant eigenvalues from a 12-step Arnoldi run."""
    rng = np.random.default_rng(3)
    n = 40
    lam = np.r_[0.99, 0.97, -0.9, 0.8, 0.05 * rng.random(n - 4)]
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = q @ np.diag(lam) @ q.T
    mu, evals = floquet_multipliers_arnoldi(lambda x: MapValue(A @ x), np.ones(n), n_arnoldi=12, n_multipliers=4)
    np.testing.assert_allclose(np.sort(np.abs(mu))[::-1], [0.99, 0.97, 0.9, 0.8], atol=1e-6)
    assert evals == 2 * 12 + 1   # central differences, plus P(x)


def _affine_map(n=40, seed=5):
    """P(x) = A x + b, A with 6 dominant eigenvalues (two complex pairs) and 34 of modulus <= 0.01
    (the FEM's spectrum in miniature); the fixed point (I - A)^-1 b is known exactly."""
    rng = np.random.default_rng(seed)
    blocks = [np.array([[0.98, 0.05], [-0.05, 0.98]]), np.array([[0.3, 0.2], [-0.2, 0.3]]),
              np.diag([0.995, 0.9]), np.diag(0.01 * rng.random(n - 6))]
    D = np.zeros((n, n))
    k = 0
    for b in blocks:
        D[k:k + len(b), k:k + len(b)] = b
        k += len(b)
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A, b = q @ D @ q.T, rng.standard_normal(n)
    return A, b, np.linalg.solve(np.eye(n) - A, b), q


@pytest.mark.parametrize("block_size", [2, 3])
def test_block_gmres_orbit_of_an_affine_map(block_size):
    """Block GMRES (block_size products per round): on an affine map the Newton step is exact up
    to the GMRES tolerance and the difference products' rounding, so the orbit is the exact fixed
    point to 1e-8 relative; the 6 leading multipliers are A's eigenvalues to 1e-6 (forward
    products are exact on a linear map: only rounding / fd_step ~ 1e-11 remains, and the Ritz
    residuals <= RITZ_TOL); fewer rounds than the plain GMRES solve's periods, which give the
    same point."""
    from gyroval.rom.continuation.newton_krylov import RITZ_TOL

    A, b, x_ref, _ = _affine_map()
    fmap = lambda x: MapValue(A @ x + b)   # noqa: E731
    x0 = x_ref + 0.05 * np.linalg.norm(x_ref) * np.random.default_rng(7).standard_normal(len(b)) / np.sqrt(len(b))
    plain = newton_krylov_orbit(fmap, x0, tol=1e-10, n_multipliers=6)
    block = newton_krylov_orbit(fmap, x0, tol=1e-10, n_multipliers=6, block_size=block_size)
    assert plain.outcome == block.outcome == "converged"
    for res in (plain, block):
        assert np.linalg.norm(res.state - x_ref) <= 1e-8 * np.linalg.norm(x_ref)
    ev = np.linalg.eigvals(A)
    ev = ev[np.argsort(-np.abs(ev))][:6]
    np.testing.assert_allclose(np.sort_complex(block.multipliers), np.sort_complex(ev), atol=1e-6)
    assert block.multipliers_converged and max(block.ritz_residuals) <= RITZ_TOL
    assert plain.period_rounds == plain.periods_integrated
    assert block.period_rounds < plain.periods_integrated


def test_preconditioned_engine_on_an_affine_map():
    """preconditioner=MonodromyEstimate(M_est): with M_est = A without its 0.98 +- 0.05i pair
    (the resonant part a closed-form linear monodromy misses), GMRES on (I - A)(I - M_est)^-1 resolves only
    that low-rank difference, and the rank updates make M_est exact on each Krylov space: the same
    fixed point (1e-8 relative) in fewer Newton periods than plain GMRES, and the 6 multipliers
    by Rayleigh-Ritz on M_est's leading eigenvectors equal A's to 1e-6 (exact products)."""
    from gyroval.rom.continuation.newton_krylov import MonodromyEstimate

    A, b, x_ref, q = _affine_map()
    fmap = lambda x: MapValue(A @ x + b)   # noqa: E731
    x0 = x_ref + 0.05 * np.linalg.norm(x_ref) * np.random.default_rng(7).standard_normal(len(b)) / np.sqrt(len(b))
    m_est = A - q[:, :2] @ np.array([[0.98, 0.05], [-0.05, 0.98]]) @ q[:, :2].T   # without the 0.98 pair
    plain = newton_krylov_orbit(fmap, x0, tol=1e-10, n_multipliers=6)
    pre = newton_krylov_orbit(fmap, x0, tol=1e-10, n_multipliers=6, preconditioner=MonodromyEstimate(m_est),
                              krylov_dim=len(b), failed_trial="reject")
    assert pre.outcome == "converged" and pre.multipliers_converged
    assert np.linalg.norm(pre.state - x_ref) <= 1e-8 * np.linalg.norm(x_ref)
    assert pre.newton_periods < plain.newton_periods
    ev = np.linalg.eigvals(A)
    np.testing.assert_allclose(np.sort_complex(pre.multipliers), np.sort_complex(ev[np.argsort(-np.abs(ev))][:6]),
                               atol=1e-6)


# --- matrix-free bordered solver (rom.continuation.linalg) -----------------------------------
def test_bordered_solver_matrix_free_matches_dense():
    """GMRES on [[Ju, B], [C, D]] with Ju a LinearOperator against the dense LU, including a
    singular Ju (rank N - 1, as at a fold) made regular by the borders."""
    from scipy.sparse.linalg import aslinearoperator

    from gyroval.rom.continuation.linalg import BorderedSolver

    rng = np.random.default_rng(7)
    n = 30
    for singular in (False, True):
        Ju = np.eye(n) - 0.5 * rng.standard_normal((n, n)) / np.sqrt(n)
        if singular:
            u, s, vt = np.linalg.svd(Ju)
            s[-1] = 0.0
            Ju = (u * s) @ vt
        B, C, D = rng.standard_normal((n, 1)), rng.standard_normal((1, n)), np.array([[0.3]])
        r = rng.standard_normal((n + 1, 2))
        dense = BorderedSolver(Ju, B, C, D).solve(r)
        free = BorderedSolver(aslinearoperator(Ju), B, C, D, rtol=1e-12).solve(r)
        # GMRES to relative residual 1e-12; the bordered matrix's condition number is < 1e3 here
        np.testing.assert_allclose(free, dense, rtol=0, atol=1e-8 * np.max(np.abs(dense)))
    with pytest.raises(NotImplementedError):
        BorderedSolver(aslinearoperator(Ju), B, C, D).solve(r[:, 0], trans=True)


def test_refine_tol_stops_the_central_arnoldi_run_once_its_ritz_residuals_are_converged():
    """``ritz_tol`` of floquet_multipliers_arnoldi (the fallback run of newton_krylov's
    ``refine_tol``): on an affine 30-dimensional map with multipliers 0.95 +- 0.1i, 0.8 and
    the rest <= 1e-3 (a dissipative spectrum like the FEM's), the central Arnoldi run stops once
    the 3 leading Ritz residuals are <= 1e-5, in fewer periods than the full 16 steps, with
    the exact multipliers to 1e-5 (the tolerance; differences of an affine map are exact)."""
    rng = np.random.default_rng(7)
    n = 30
    T = rng.standard_normal((n, n))
    D = np.zeros((n, n))
    D[0, 0] = D[1, 1] = 0.95
    D[0, 1], D[1, 0] = 0.1, -0.1
    D[2, 2] = 0.8
    D[3:, 3:] = np.diag(rng.uniform(-1e-3, 1e-3, n - 3))
    A = T @ D @ np.linalg.inv(T)
    c = rng.standard_normal(n)
    xstar = np.linalg.solve(np.eye(n) - A, c)

    def fmap(x):
        return MapValue(A @ x + c)

    exact = np.array([0.95 + 0.1j, 0.95 - 0.1j, 0.8])
    full, n_full = floquet_multipliers_arnoldi(fmap, xstar, n_arnoldi=16, n_multipliers=3)
    early, n_early = floquet_multipliers_arnoldi(fmap, xstar, n_arnoldi=16, n_multipliers=3, ritz_tol=1e-5)
    assert n_early < n_full == 1 + 2 * 16
    np.testing.assert_allclose(np.sort_complex(early), np.sort_complex(exact), atol=1e-5)
    np.testing.assert_allclose(np.sort_complex(full), np.sort_complex(exact), atol=1e-5)


def test_predicted_extrema_change_stops_one_newton_step_earlier_on_the_same_orbit():
    """``predict_extrema``: the extrema test also passes when the change the next correction
    would make (the last change x ||dx_next|| / ||dx_last||, dx_next on the last step's Krylov
    space, no period) is <= extrema_tol. On the Duffing orbits from 2 % off, extrema_tol 1e-6:
    never more Newton periods than the plain test, at least one orbit with fewer, and every
    orbit the shooting reference's to 1e-9 with extrema within 1e-6 of their spread (the
    tolerance the prediction stands for) of the plain run's."""
    pr, found = _duffing_orbits()
    fmap = flow_period_map(pr, DUFFING_P)
    fewer = 0
    for x_ref, _ in found:
        plain = newton_krylov_orbit(fmap, x_ref * 1.02, tol=1e-9, extrema_tol=1e-6, multipliers=False)
        pred = newton_krylov_orbit(fmap, x_ref * 1.02, tol=1e-9, extrema_tol=1e-6, multipliers=False,
                                   predict_extrema=True)
        assert plain.outcome == pred.outcome == "converged"
        assert pred.newton_periods <= plain.newton_periods
        fewer += pred.newton_periods < plain.newton_periods
        np.testing.assert_allclose(pred.state, x_ref, atol=1e-9)
        spread = np.max(plain.extrema) - np.min(plain.extrema)
        assert np.max(np.abs(pred.extrema - plain.extrema)) <= 1e-6 * spread
    assert fewer >= 1


@pytest.mark.parametrize("block_size", [1, 2])
def test_fd_step_rule_sets_every_product_step_from_the_start_period(block_size):
    """A step rule is called once, on the start's period, and its step then serves every product
    (Newton's, the seeds', the multipliers' check): the solve equals, bit for bit, one given that
    step as fd_step and multiplier_fd_step (the first round's seeds keep the seed step, so block
    solves are compared with a seed step of 1e-4 on both sides); a rule outside (0, 1) is a ValueError."""
    pr, found = _duffing_orbits()
    fmap = flow_period_map(pr, DUFFING_P)
    x0 = found[0][0] * 1.02
    seen = []

    def rule(value):
        seen.append(value.state.copy())
        return 3e-4

    a = newton_krylov_orbit(fmap, x0, tol=1e-11, n_multipliers=2, block_size=block_size, fd_step_rule=rule)
    b = newton_krylov_orbit(fmap, x0, tol=1e-11, n_multipliers=2, block_size=block_size, fd_step=3e-4,
                            multiplier_fd_step=3e-4)
    assert len(seen) == 1 and np.array_equal(seen[0], fmap(x0).state)
    assert a.outcome == "converged"
    if block_size == 1:
        assert np.array_equal(a.state, b.state) and np.array_equal(a.multipliers, b.multipliers)
        assert a.periods_integrated == b.periods_integrated
    else:   # the trial seeds after the first round use the rule's step, b's the default seed step
        assert np.linalg.norm(a.state - b.state) <= 1e-9 * np.linalg.norm(b.state)
    with pytest.raises(ValueError, match="fd_step_rule"):
        newton_krylov_orbit(fmap, x0, fd_step_rule=lambda v: 2.0)
    with pytest.raises(ValueError, match="fd_step_rule"):
        newton_krylov_orbit(fmap, x0, fd_step_rule=lambda v: float("nan"))


def test_min_decrease_ends_a_solve_stalled_at_the_maps_noise_without_multipliers():
    """An affine map with noise 1e-9 of the state cannot reach tol 1e-13: with min_decrease 0.2 the
    solve stops at the first step after the first that lowers the residual by < 20 % (a stall),
    not-converged with its residual near the noise and in fewer periods than without the rule;
    a not-converged solve has no multipliers; min_decrease outside [0, 1) is a ValueError."""
    A, b, x_ref, _ = _affine_map()
    rng = np.random.default_rng(11)
    scale = np.linalg.norm(x_ref)

    def fmap(x):
        return MapValue(A @ x + b + 1e-9 * scale * rng.standard_normal(len(b)) / np.sqrt(len(b)))

    x0 = x_ref * 1.01
    stall = newton_krylov_orbit(fmap, x0, tol=1e-13, max_periods=400, min_decrease=0.2)
    plain = newton_krylov_orbit(fmap, x0, tol=1e-13, max_periods=400)
    assert stall.outcome == plain.outcome == "not-converged"
    assert "stalled" in stall.message and stall.residual <= 1e-7
    assert stall.residuals[-1] > 0.8 * stall.residuals[-2] and len(stall.residuals) >= 2
    assert stall.periods_integrated < plain.periods_integrated
    assert stall.multipliers.size == 0 and plain.multipliers.size == 0
    with pytest.raises(ValueError, match="min_decrease"):
        newton_krylov_orbit(fmap, x0, min_decrease=1.0)
