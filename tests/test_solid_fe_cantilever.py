"""The solid discretisation against beam closed forms (fem/solid/cantilever.py; docs/solid-model.md,
"Slender limit"): a bare clamped h x h x L cantilever's first frequency and end deflection.
With nu = 0 the 3D solid converges to the Timoshenko beam with kappa = 5/6 (Cowper) and its
difference from Euler-Bernoulli falls as (h/L)^2."""

import numpy as np
import pytest

pytest.importorskip("ngsolve")

from gyroval.fem.solid.cantilever import (eb_deflection_m, eb_frequency_hz, solid_cantilever,  # noqa: E402
                                          timoshenko_deflection_m, timoshenko_frequency_hz)

E, RHO, H = 160e9, 2330.0, 5e-6


def _errors(slenderness, nu, order):
    L = slenderness * H
    r = solid_cantilever(L, H, E, nu, RHO, order=order)
    return (r.freq_hz / eb_frequency_hz(L, H, E, RHO) - 1, r.freq_hz / timoshenko_frequency_hz(L, H, E, nu, RHO) - 1,
            r.deflection_m / eb_deflection_m(L, H, E, 1e-6) - 1,
            r.deflection_m / timoshenko_deflection_m(L, H, E, nu, 1e-6) - 1)


def test_timoshenko_closed_form_limits():
    """Huang's Timoshenko frequency tends to Euler-Bernoulli as (h/L)^2: (f_T / f_EB - 1) (L/h)^2
    is the same at L/h = 1e3 and 1e4 (1e-5; -0.6584 for nu = 0), and its static deflection
    exceeds EB by E h^2 / (4 kappa G L^2) exactly."""
    c = [(timoshenko_frequency_hz(s * H, H, E, 0.0, RHO) / eb_frequency_hz(s * H, H, E, RHO) - 1) * s * s
         for s in (1e3, 1e4)]
    assert c[1] == pytest.approx(c[0], rel=1e-5)
    assert c[0] == pytest.approx(-0.6584, abs=1e-4)
    L = 20 * H
    assert timoshenko_deflection_m(L, H, E, 0.0, 1.0) / eb_deflection_m(L, H, E, 1.0) - 1 == pytest.approx(
        0.6 / 400, rel=1e-12)


def test_slender_cantilever_matches_timoshenko_nu0():
    """nu = 0, p = 4, L/h = 20 and 40: solid = Timoshenko (kappa = 5/6) to 2e-6 (frequency) and
    5e-7 (deflection); the Euler-Bernoulli error quarters when L/h doubles (rate 2 +- 0.02)."""
    e20, e40 = _errors(20, 0.0, 4), _errors(40, 0.0, 4)
    assert abs(e20[1]) < 2e-6 and abs(e40[1]) < 2e-6
    assert abs(e20[3]) < 5e-7 and abs(e40[3]) < 5e-7
    for k in (0, 2):
        assert np.log2(e20[k] / e40[k]) == pytest.approx(2.0, abs=0.02)


@pytest.mark.slow
def test_slenderness_study_rates_and_400():
    """L/h = 20 ... 400 (nu = 0, p = 4): fitted rate of the EB error 2 +- 0.02 for frequency and
    deflection; at L/h = 400 both closed forms met to <= 1e-5."""
    s = np.array([20, 40, 80, 160, 400])
    errs = np.array([_errors(x, 0.0, 4) for x in s])
    for k in (0, 2):
        rate = -np.polyfit(np.log(s), np.log(np.abs(errs[:, k])), 1)[0]
        assert rate == pytest.approx(2.0, abs=0.02)
    assert np.all(np.abs(errs[-1]) <= 1e-5)


@pytest.mark.slow
def test_poisson_clamp_term_is_first_order():
    """nu = 0.22 (p = 4): the solid exceeds Timoshenko by a clamp term of first order in h/L
    (fitted rate 1 +- 0.05 over L/h = 20 ... 400: the root section's Poisson contraction is
    held by the clamp), stiffer in frequency and in deflection."""
    s = np.array([20, 40, 80, 160, 400])
    errs = np.array([_errors(x, 0.22, 4) for x in s])
    assert np.all(errs[:, 1] > 0) and np.all(errs[:, 3] < 0)
    for k in (1, 3):
        rate = -np.polyfit(np.log(s), np.log(np.abs(errs[:, k])), 1)[0]
        assert rate == pytest.approx(1.0, abs=0.05)
