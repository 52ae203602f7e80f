"""Forced linear oscillator x'' + 2 zeta w0 x' + w0^2 x = F cos(w t): exact FRC and phase."""

import numpy as np
import pytest

from gyroval.rom.continuation import Collocation, ContinuationOptions, Shooting, continuation, periodic_orbit
from gyroval.rom.continuation.examples import duffing

ZETA, W0, F = 0.05, 1.3, 0.2


def exact(w):
    """Amplitude A, phase phi (x = A cos(w t - phi)), multipliers of the linear system."""
    A = F / np.sqrt((W0**2 - w**2) ** 2 + (2 * ZETA * W0 * w) ** 2)
    phi = np.arctan2(2 * ZETA * W0 * w, W0**2 - w**2)
    lam = -ZETA * W0 + 1j * W0 * np.sqrt(1 - ZETA**2)
    T = 2 * np.pi / w
    return A, phi, np.exp(lam * T)


def params(w):
    # (omega, F, c, k, alpha, beta, F0)
    return np.array([w, F, 2 * ZETA * W0, W0**2, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("disc,max_angle", [(Collocation(ntst=30, m=6), 0.25),
                                            (Shooting(nseg=10, method="rk8", nsteps=10), 0.5)])
def test_linear_frc_exact(disc, max_angle):
    pr = duffing()
    p0 = params(0.6)
    x0 = periodic_orbit(pr, p0)  # one Newton step on a linear problem: the exact linear response
    opts = ContinuationOptions(ds=0.05, ds_max=0.3, par_min=0.6, par_max=2.0, max_steps=300,
                               max_angle=max_angle)
    br = continuation(pr, x0, p0, "omega", disc, opts)
    assert br.stop_reason == "parameter bound reached"
    assert br.par[0] == pytest.approx(0.6, abs=1e-14) and br.par[-1] == pytest.approx(2.0, abs=1e-14)
    assert np.all(np.diff(br.par) > 0)  # a linear FRC is single-valued: no turning back
    A, phi, mu = exact(br.par)
    # 1e-9: discretisation errors are ~1e-11 (collocation m=6, ntst=30; RK8 with 100 steps)
    scale = A.max()
    np.testing.assert_allclose(br.xmax[:, 0], A, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(br.xmin[:, 0], -A, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(br.xmax[:, 1], A * br.par, rtol=0, atol=1e-9 * scale)
    # phase from the state at t = 0: x(0) = A cos(phi), x'(0) = A w sin(phi)
    phase = np.arctan2(br.x0[:, 1] / br.par, br.x0[:, 0])
    np.testing.assert_allclose(phase, phi, rtol=0, atol=1e-9)
    # multipliers exp(lambda T): both of modulus exp(-zeta w0 T) < 1, all stable
    np.testing.assert_allclose(np.abs(br.multipliers), np.abs(mu)[:, None] * np.ones((1, 2)),
                               rtol=1e-8)
    assert br.stable.all()
    kinds = {sp.type for sp in br.special_points}
    assert kinds == {"endpoint"}  # no folds, no other bifurcations on a linear FRC


def test_linear_start_is_exact_in_one_newton_step():
    pr = duffing()
    p0 = params(1.2)
    x0 = periodic_orbit(pr, p0)
    A, phi, _ = exact(1.2)
    # 1e-11: only the shooting integration error (rtol 1e-11) remains
    np.testing.assert_allclose(x0, [A * np.cos(phi), A * 1.2 * np.sin(phi)], atol=1e-11 * A)
