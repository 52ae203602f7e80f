"""rom.continuation.chord_orbit: the periodic orbit by the chord method (one Jacobian held fixed,
the residual from the state alone) is the orbit Newton finds (periodic_orbit) and, for a linear
oscillator, the closed-form response; a stale Jacobian is refreshed, not trusted."""

import numpy as np
import pytest

from gyroval.rom.continuation import chord_orbit, periodic_orbit
from gyroval.rom.continuation.examples import duffing
from gyroval.rom.errors import NumericalFailure

ZETA, W0, F = 0.05, 1.3, 0.2


def params(w, alpha=0.0):
    # (omega, F, c, k, alpha, beta, F0)
    return np.array([w, F, 2 * ZETA * W0, W0**2, alpha, 0.0, 0.0])


def test_linear_response_from_rest_is_the_closed_form():
    """x'' + 2 zeta w0 x' + w0^2 x = F cos(w t): x(0) = A cos(phi), x'(0) = A w sin(phi); 1e-10:
    the shooting integration (rtol 1e-11) is all that remains (one chord step is exact: linear F)."""
    w = 1.2
    x, J = chord_orbit(duffing(), params(w), np.zeros(2))
    A = F / np.hypot(W0**2 - w**2, 2 * ZETA * W0 * w)
    phi = np.arctan2(2 * ZETA * W0 * w, W0**2 - w**2)
    np.testing.assert_allclose(x, [A * np.cos(phi), A * w * np.sin(phi)], rtol=0, atol=1e-10 * A)
    assert J.shape == (2, 2)


@pytest.mark.parametrize("w", [1.0, 1.4])
def test_nonlinear_orbit_is_newtons_and_a_nearby_jacobian_serves(w):
    """Hardening Duffing (alpha = 0.5): from a start 1 % off, chord and Newton give one orbit to
    1e-9 (integration error x the orbit's conditioning); at a frequency 1e-4 away the returned
    Jacobian alone (no new variational integration) converges to Newton's orbit there too."""
    pr, p = duffing(), params(w, alpha=0.5)
    x_newton = periodic_orbit(pr, p)
    x, J = chord_orbit(pr, p, 1.01 * x_newton)
    np.testing.assert_allclose(x, x_newton, rtol=0, atol=1e-9 * np.max(np.abs(x_newton)))
    p2 = params(w * (1 + 1e-4), alpha=0.5)
    x2_newton = periodic_orbit(pr, p2, x_guess=x_newton)
    x2, J2 = chord_orbit(pr, p2, x, jacobian=J)
    assert J2 is J   # close enough: kept
    np.testing.assert_allclose(x2, x2_newton, rtol=0, atol=1e-9 * np.max(np.abs(x2_newton)))


def test_a_wrong_jacobian_is_refreshed_and_no_convergence_is_a_failure():
    """A Jacobian of the wrong sign makes the first step grow: it is recomputed at that point and
    the orbit is still Newton's; an iteration budget too small to converge raises."""
    pr, p = duffing(), params(1.0, alpha=0.5)
    x_newton = periodic_orbit(pr, p)
    x, J = chord_orbit(pr, p, 1.01 * x_newton, jacobian=-np.eye(2) * 1e-3)
    np.testing.assert_allclose(x, x_newton, rtol=0, atol=1e-9 * np.max(np.abs(x_newton)))
    with pytest.raises(NumericalFailure, match="did not converge"):
        chord_orbit(pr, p, 3.0 * x_newton, maxit=1)
