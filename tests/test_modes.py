"""Exact tip-body modes against closed forms, the classical tip-mass equation and an
independent Hermite-cubic FE model."""

import numpy as np
import pytest
from reference.hermite_fe import eigenvalues_lam, static_com_deflection
from scipy.optimize import brentq

from gyroval.rom.modes import PlaneBeam, drive_plane, first_frequencies_hz, hybrid_inner, sense_plane, static_flexibility
from gyroval.rom.params import DeviceParams

BARE = PlaneBeam(alpha=0.0, mass=0.0, ecc=0.0, inertia=0.0)


def test_bare_cantilever_roots():
    # beta_n L of the clamped-free Euler-Bernoulli beam (Blevins, Table 8-1), 9 digits given.
    lam = BARE.eigenvalues(4)
    np.testing.assert_allclose(lam, [1.87510407, 4.69409113, 7.85475744, 10.99554073], rtol=0, atol=6e-9)


def test_bare_cantilever_modal_integrals_closed_form():
    # For clamped-free modes with phi(1) = 1: int phi^2 = 1/4 and int phi''^2 = lam^4/4 (exact).
    for m in BARE.modes(3):
        assert m.integral(0) == pytest.approx(0.25, rel=1e-12)
        assert m.integral(2) == pytest.approx(m.lam**4 / 4, rel=1e-12)
        assert m.tip(0) == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("mu", [0.2, 1.0, 5.0])
def test_tip_point_mass_matches_classical_equation(mu):
    # Classical frequency equation of a cantilever with a tip point mass mu = M/(rho A L):
    # 1 + cos l cosh l + mu l (cos l sinh l - sin l cosh l) = 0 (Laura et al. 1974).
    def classical(l):
        return (1 + np.cos(l) * np.cosh(l) + mu * l * (np.cos(l) * np.sinh(l) - np.sin(l) * np.cosh(l))) / np.cosh(l)
    grid = np.linspace(0.05, 12, 4000)
    vals = classical(grid)
    ref = [brentq(classical, a, b, xtol=1e-15) for a, b, fa, fb in zip(grid, grid[1:], vals, vals[1:]) if fa * fb < 0]
    lam = PlaneBeam(0.0, mu, 0.0, 0.0).eigenvalues(3)
    np.testing.assert_allclose(lam, ref[:3], rtol=1e-12)  # both are root-solved to ~1e-15


@pytest.mark.parametrize("plane_fn", [sense_plane, drive_plane])
def test_orthogonality_under_hybrid_mass_operator(plane_fn):
    modes = plane_fn(DeviceParams()).modes(4)
    gram = np.array([[hybrid_inner(a, b) for b in modes] for a in modes])
    off = gram - np.diag(np.diag(gram))
    scale = np.sqrt(np.outer(np.diag(gram), np.diag(gram)))
    assert np.max(np.abs(off) / scale) < 1e-12  # exact eigenfunctions; rounding only
    # Rayleigh quotient of an exact mode is its eigenvalue: int phi''^2 = lam^4 <phi, phi>
    for m in modes:
        assert m.integral(2) == pytest.approx(m.lam**4 * m.modal_mass(), rel=1e-12)


@pytest.mark.parametrize("plane_fn", [sense_plane, drive_plane])
def test_table1_against_hermite_fe(plane_fn):
    pl = plane_fn(DeviceParams())
    exact = pl.eigenvalues(3)
    fe = eigenvalues_lam(64, pl.alpha, pl.mass, pl.ecc, pl.inertia, 3)
    # Hermite cubics: eigenvalue error O(h^4), 5e-8 in lam1 at 8 elements already; at 64 elements the
    # FE's own rounding (~1e-7, stiffness condition ~ n^4) dominates, still inside the 1e-6 target.
    assert abs(fe[0] / exact[0] - 1) < 1e-6
    np.testing.assert_allclose(fe, exact, rtol=1e-6)
    # Rayleigh-Ritz: consistent-mass FE frequencies are upper bounds; checked at 8 elements where the
    # discretisation error (~5e-8) dominates the FE's rounding (~1e-11).
    fe8 = eigenvalues_lam(8, pl.alpha, pl.mass, pl.ecc, pl.inertia, 3)
    assert np.all(fe8 > exact)


def test_hermite_fe_converges_at_rate_four_to_the_exact_root():
    pl = sense_plane(DeviceParams())
    exact = pl.eigenvalues(1)[0]
    ns = np.array([2, 4, 8, 16])
    err = np.array([eigenvalues_lam(n, pl.alpha, pl.mass, pl.ecc, pl.inertia, 1)[0] / exact - 1 for n in ns])
    rate = np.polyfit(np.log(1.0 / ns), np.log(err), 1)[0]  # slope of log error vs log h
    assert 3.8 < rate < 4.2  # cubic Hermite: O(h^4) in frequency; confirms "exact" is the limit


def test_modal_integrals_converged_to_1e_10():
    for pl in (sense_plane(DeviceParams()), drive_plane(DeviceParams())):
        m = pl.modes(1)[0]
        for order in range(3):
            a, b = m.integral(order), m.integral(order, nodes=192)
            assert abs(a / b - 1) < 1e-10
    phi, psi = sense_plane(DeviceParams()).modes(1)[0], drive_plane(DeviceParams()).modes(1)[0]
    pi_cross = phi.integral(0, psi)
    assert abs(pi_cross / phi.integral(0, psi, nodes=192) - 1) < 1e-10


def test_no_root_missed_against_fe_count():
    # Every FE eigenvalue below lam = 12 has an exact root next to it, and vice versa.
    pl = sense_plane(DeviceParams())
    fe = eigenvalues_lam(64, pl.alpha, pl.mass, pl.ecc, pl.inertia, 6)
    exact = pl.eigenvalues(6)
    np.testing.assert_allclose(exact, fe, rtol=1e-4)


def test_first_frequencies_hz_table1():
    f = first_frequencies_hz(DeviceParams())
    # The sense plane has the larger tip inertia J33 (a_M = 20 um along y), hence the lower frequency.
    assert 35_000 < f["sense"][0] < f["drive"][0] < 35_300
    # Bare 5x5 um silicon cantilever: f1 = 1.8751^2/(2 pi) sqrt(EI/(rho A L^4)) (textbook).
    bare = DeviceParams(tip_length_m=1e-15, eccentricity_m=0.0, rotary_inertia=False)
    ei = 160e9 * 5e-6**4 / 12
    f_ref = 1.8751040687119611**2 / (2 * np.pi) * np.sqrt(ei / (2330 * 25e-12 * 300e-6**4))
    assert first_frequencies_hz(bare)["sense"][0] == pytest.approx(f_ref, rel=1e-10)
    # (tip mass 1.3e-11 of the beam lowers f1 by ~3e-11; beta1 L to 16 digits from its equation)


@pytest.mark.parametrize("ecc", [0.0, 0.0833, 0.3])
def test_static_flexibility_closed_form_vs_fe(ecc):
    # Hermite cubics are exact for end-loaded Euler-Bernoulli statics.
    pl = PlaneBeam(0.0, 0.0, ecc, 0.0)
    assert static_flexibility(pl) == pytest.approx(static_com_deflection(4, ecc), rel=1e-12)
