"""The FEM one-period map (fem.period_map): consistent with a continuous exudyn run, smooth,
pull-in as an outcome; its Newton-Krylov orbit and multipliers (fem.orbit). 2 elements, 600 steps
per period (the map's cost does not depend on what is checked here)."""

import numpy as np
import pytest

from gyroval.fem import RomState
from gyroval.fem.orbit import rom_orbits_at, rom_state_of
from gyroval.rom.orbit import rom_periodic_orbit
from gyroval.fem.period_map import FemPeriodMap
from gyroval.rom.continuation.newton_krylov import RITZ_TOL, newton_krylov_orbit
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

F_STABLE = 34681.439     # stable orbit next to the fold at 1 V (ROM multiplier 0.9962)
F_UNSTABLE = 34669.114   # unstable middle-branch orbit at 1 V (ROM multiplier 1.00464)
TOL_MULT = 1e-4
NOISE_REL = 1e-8         # the period map's noise must be <= 1e-8 relative


@pytest.fixture(scope="module")
def fmap_and_start():
    p = DeviceParams()
    rom = GyroscopeROM(p)
    x = rom_orbits_at(rom, F_STABLE, 1.0)["rom-lower"]
    m = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F_STABLE, n_elements=2)
    return m, m.vector_from_state(rom_state_of(rom, x))


def test_iterated_map_equals_continuous_run(fmap_and_start):
    """Three restarts of the map against one continuous 3-period run from the same state: the
    carried integrator state (module docstring of fem.period_map) makes them agree to the
    Newton tolerance (measured 1e-10 of the amplitude in the extrema); a restart that recomputes
    the accelerations from (q, v), as fem.transient.simulate does from a FemState, differs by
    3.8e-8 of the amplitude per restart (measured), ~400x more."""
    m, z0 = fmap_and_start
    cont = m.continuous(z0, 3)
    it = [m(z0)]
    for _ in range(2):
        it.append(m(it[-1].state))
    amp = cont[-1].extrema[2] - cont[-1].extrema[3]
    for a, b in zip(cont, it):
        assert a.outcome == b.outcome == "ok"
        assert np.max(np.abs(a.extrema - b.extrema)) <= 2e-9 * amp
        assert np.linalg.norm(a.state - b.state) <= 5e-9 * np.linalg.norm(a.state)
    naive = m(m.vector_from_state(it[0].fem_state))
    lost = np.max(np.abs(naive.extrema - it[1].extrema)) / amp
    carried = np.max(np.abs(cont[1].extrema - it[1].extrema)) / amp
    assert lost > 20 * carried, (lost, carried)


def test_map_is_smooth_with_low_noise(fmap_and_start):
    """Finite-difference slopes along a state direction agree from steps 1e-3 to 1e-5 of the
    state norm (to 1e-5: the observation, and the basis of the Newton-Krylov products);
    a step of 1e-7 shows the noise floor: slope error x step <= 1e-8 relative of the state."""
    m, z0 = fmap_and_start
    p0 = m(z0).state
    d = m(p0).state - p0
    d /= np.linalg.norm(d)
    s = np.linalg.norm(z0)
    slope = {e: (m(z0 + e * s * d).state - p0) / (e * s) for e in (1e-3, 1e-4, 1e-5, 1e-7)}
    ref = np.linalg.norm(slope[1e-4])
    assert np.linalg.norm(slope[1e-3] - slope[1e-4]) <= 1e-4 * ref   # curvature: O(step)
    # at 1e-5 the map's noise enters: a noise of NOISE_REL x |P| (the target, 1e-8) moves the slope by
    # up to 2 NOISE_REL |P| / (1e-5 s); a bound of 1e-4 ref alone sat at the measured noise (1.1e-4 ref
    # after a 1e-13 change of the start orbit) and failed by chance
    assert np.linalg.norm(slope[1e-5] - slope[1e-4]) <= 1e-4 * ref + 2 * NOISE_REL * np.linalg.norm(p0) / (1e-5 * s)
    noise = np.linalg.norm(slope[1e-7] - slope[1e-4]) * 1e-7 * s
    assert noise <= NOISE_REL * np.linalg.norm(p0)


def test_pull_in_is_an_outcome():
    m = FemPeriodMap(*DeviceParams().replace(v_ac_v=1.0).parts, F_STABLE, n_elements=2)
    v = m(m.vector_from_state(RomState(0.0, 0.95)))   # CoM beyond 0.9 g: pulled in at once
    assert v.outcome == "pull-in" and v.state is None


@pytest.mark.parametrize("freq_hz, branch", [(F_STABLE, "rom-lower"), (F_UNSTABLE, "rom-unstable")])
def test_fem_orbit_converges_and_multipliers_match_full_fd_monodromy(freq_hz, branch):
    """Newton-Krylov from the ROM orbit: residual <= 1e-8; the multipliers, taken from the
    Newton steps' Arnoldi data (refined only while a Ritz residual exceeds RITZ_TOL), against
    the eigenvalues of the full (72 x 72) central-difference monodromy at the orbit (an
    independent computation: every coordinate direction, no Krylov space); the stability label
    the same; the orbit against the ROM's on the same branch."""
    p = DeviceParams()
    rom = GyroscopeROM(p)
    m = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, freq_hz, n_elements=2)
    z0 = m.vector_from_state(rom_state_of(rom, rom_orbits_at(rom, freq_hz, 1.0)[branch]))
    nk = newton_krylov_orbit(m, z0, tol=1e-8, extrema_tol=1e-5)
    assert nk.outcome == "converged" and nk.residual <= 1e-8
    assert nk.multipliers_converged and max(nk.ritz_residuals) <= RITZ_TOL
    # the multipliers cost at most the refinement budget on top of Newton (measured 0 and 1)
    assert nk.multiplier_periods <= 16 and nk.periods_integrated == nk.newton_periods + nk.multiplier_periods
    rom_o = rom_periodic_orbit(*p.replace(v_ac_v=1.0).parts, freq_hz, start=branch)
    # 2-element FEM vs ROM: same branch, q amplitude within 3 % (2 elements: docs/fem-model.md)
    assert nk.extrema[2] == pytest.approx(rom_o.q_max, rel=0.03)
    assert nk.stable is rom_o.stable is (branch == "rom-lower")
    zs = nk.state
    h = 1e-4 * np.linalg.norm(zs)
    cols = []
    for i in range(m.dim):
        e = np.zeros(m.dim)
        e[i] = h
        cols.append((m(zs + e).state - m(zs - e).state) / (2 * h))
    mu = np.linalg.eigvals(np.array(cols).T)
    mu = mu[np.argsort(-np.abs(mu))]
    assert bool(np.max(np.abs(mu)) < 1.0) is nk.stable
    # the six leading multipliers: forward products (step 1e-5) in the Krylov space, central ones
    # (step 1e-4) in the full monodromy, each good to ~1e-5 (noise / step; measured differences
    # 1e-6 .. 3.4e-5, largest for the real multiplier 0.964 next to a just-split pair): x 3
    assert len(nk.multipliers) >= 4
    for m_kr in nk.multipliers:
        assert np.min(np.abs(mu[:8] - m_kr)) <= TOL_MULT
    # the FEM's own settings (fem.orbit.solve_fem_orbit: Newton's products at the multiplier step
    # 1e-4, the predicted extrema test, an early-stopped refinement): the same multipliers against
    # the same monodromy, within 3 Newton steps of <= 13 periods and a check (<= 30 at 8
    # elements: test_fem_orbit_state)
    from gyroval.fem.orbit import solve_fem_orbit

    fem, periods, _, _, _ = solve_fem_orbit(FemPeriodMap(*p.replace(v_ac_v=1.0).parts, freq_hz, n_elements=2), z0)
    assert fem.outcome == "converged" and fem.residual <= 1e-8 and periods <= 43
    assert len(fem.multipliers) >= 4 and fem.stable is nk.stable
    for m_kr in fem.multipliers:
        assert np.min(np.abs(mu[:8] - m_kr)) <= TOL_MULT


@pytest.mark.parametrize("frac", [0.98, 0.995])
def test_linear_limit_against_linearised_harmonic_response(frac):
    """v_ac = 1e-4 V, Omega = 0: the orbit's drive amplitude (q_max - q_min) / 2 against
    |(K - w^2 M + i w D)^-1 F| from exudyn's linearisation (fem.harmonic), to 1e-6.
    Measured 1e-8 and 3e-8: the remainder is the integrator (period error corrected to
    O(detuning x 9e-6), algorithmic damping) and the v_ac / (4 V_DC) = 2.5e-6 static and second
    harmonic parts, which move the extrema by less off resonance."""
    from gyroval.fem.harmonic import drive_amplitude_linear
    from gyroval.rom.frequencies import linear_frequencies

    p = DeviceParams(omega_rad_s=0.0)
    f = frac * linear_frequencies(p)["drive_hz"]
    rom = GyroscopeROM(p)
    m = FemPeriodMap(*p.replace(v_ac_v=1e-4).parts, f, n_elements=2)
    z0 = m.vector_from_state(rom_state_of(rom, rom_orbits_at(rom, f, 1e-4)["rom-upper"]))
    res = newton_krylov_orbit(m, z0, tol=1e-9, multipliers=False)
    assert res.outcome == "converged"
    amp = 0.5 * (res.extrema[2] - res.extrema[3])
    assert amp == pytest.approx(drive_amplitude_linear(*p.replace(v_ac_v=1e-4).parts, f, n_elements=2), rel=1e-6)
