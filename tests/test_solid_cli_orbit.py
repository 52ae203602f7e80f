"""The solid's orbit solver (fem.solid.orbit_solver): the linear generalized-alpha monodromy in
the period map's coordinates against textbook properties and the exudyn map's own difference
monodromy, and the preconditioned Newton-Krylov against the plain engine on the same map."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ngsolve")

from gyroval.fem.period_map import generalized_alpha_coefficients  # noqa: E402
from gyroval.fem.settings import SPECTRAL_RADIUS  # noqa: E402
from gyroval.fem.solid.orbit_solver import alpha_monodromy  # noqa: E402
from gyroval.rom.device import Device, OperatingPoint  # noqa: E402


def test_one_step_of_an_undamped_oscillator_has_the_schemes_spectral_radius():
    """Chung-Hulbert / Arnold-Bruls: as omega h -> infinity the amplification matrix's spectral
    radius tends to rho_inf (0.9 here; 0.9015 at omega h = 1e4, 0.90007 at 1e6: asserted to 1e-4
    at 1e6); at omega h -> 0 the pair sits on the unit circle with phase omega h
    (second-order accurate: phase error O((omega h)^3), asserted 1e-4 relative at 0.01)."""
    m, c = np.eye(1), np.zeros((1, 1))
    big = alpha_monodromy(m, c, np.array([[1e12]]), 1.0, 1, 1.0)
    assert np.max(np.abs(np.linalg.eigvals(big))) == pytest.approx(SPECTRAL_RADIUS, abs=1e-4)
    wh = 0.01
    small = alpha_monodromy(m, c, np.array([[wh ** 2]]), 1.0, 1, 1.0)
    mu = np.linalg.eigvals(small)
    top = mu[np.argsort(-np.abs(mu))[:2]]
    assert np.allclose(np.abs(top), 1.0, atol=1e-6)
    assert np.max(np.abs(np.angle(top))) == pytest.approx(wh, rel=1e-4)
    am, af, gam, bet = generalized_alpha_coefficients()
    assert gam == pytest.approx(0.5 + af - am)


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    from gyroval.fem.solid.protocol_model import SolidProtocolModel
    from gyroval.fem.solid.settings import SolidSettings

    model = SolidProtocolModel(Device(), SolidSettings(mesh_size_m=5e-6, order=2, grading_levels=0, solid_modes=2),
                               cache_dir=tmp_path_factory.mktemp("basis"))
    model.basis  # noqa: B018
    return model


def test_linear_monodromy_equals_the_maps_difference_monodromy_at_small_drive(coarse):
    """At v_ac = 1e-4 V, 10 V, 100 rad/s about the static state the exudyn map is linear: its
    forward-difference monodromy (12 periods) and M_lin agree in every multiplier to 1e-6 and
    entrywise to 1e-6 of the matrix norm (measured 1.3e-8: the products' accuracy). With
    exudyn's own linearisation of the electrode load the resonant pairs were 10 Hz off (the
    reason linearised_matrices takes the statics' tangent), which this would catch."""
    from gyroval.fem.solid.orbit_solver import linear_monodromy

    op = OperatingPoint(10.0, v_ac_v=1e-4)
    fmap = coarse._map(op, 34800.0)
    zeta = coarse._static(op).zeta
    from gyroval.fem import units as U

    z = fmap.vector_from_state(zeta / U.LENGTH_M, np.zeros(fmap.n))
    pz = fmap(z).state
    eps = 1e-6 * np.linalg.norm(z)
    fd = np.column_stack([(fmap(z + eps * e).state - pz) / eps for e in np.eye(fmap.dim)])
    ml = linear_monodromy(fmap, coarse.device, op, coarse._static(op))
    a, b = (np.sort_complex(np.linalg.eigvals(x)) for x in (fd, ml))
    big = np.abs(a) > 1e-3
    assert big.sum() == 2 * fmap.n
    for mu in a[big]:
        assert np.min(np.abs(b - mu)) < 1e-6, mu
    assert np.linalg.norm(fd - ml) <= 1e-6 * np.linalg.norm(fd)


@pytest.mark.slow
def test_preconditioned_orbit_is_the_plain_engines_orbit_in_fewer_periods(coarse):
    """Slow (~1 min: the ROM start curve and two orbit solves): on the coarse solid at 34 700 Hz,
    1 V, from the ROM's upper orbit, the preconditioned solver and the plain engine converge to
    the same orbit (extrema to 1e-6: the residual tolerance 1e-8 amplified by 1 / (1 - |mu|) ~ 60;
    leading |multiplier| to 1e-5) and the preconditioned one needs fewer Newton periods."""
    from gyroval.fem.solid.dynamics import orbit, start_vector
    from gyroval.fem.solid.orbit_solver import linear_monodromy

    op = OperatingPoint(10.0, v_ac_v=1.0)
    state, _, _ = coarse._start(op, 34700.0, "rom-upper", None)
    runs = {}
    for name in ("pre", "plain"):
        fmap = coarse._map(op, 34700.0)
        ml = linear_monodromy(fmap, coarse.device, op, coarse._static(op)) if name == "pre" else None
        runs[name] = orbit(fmap, start_vector(fmap, state), 1e-8, 120, ml)
    pre, plain = runs["pre"], runs["plain"]
    assert pre.outcome == plain.outcome == "converged"
    assert np.max(np.abs(pre.extrema[:4] - plain.extrema[:4])) < 1e-6
    assert abs(abs(pre.multipliers[0]) - abs(plain.multipliers[0])) < 1e-5
    assert pre.newton_periods < plain.newton_periods
