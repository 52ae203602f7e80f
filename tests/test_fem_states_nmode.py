"""The ROM -> beam map for an N-mode ROM state (fem.states): all N sense and drive
modal coordinates and rates go onto the beam, so the FEM warm start is the N-mode orbit."""

import numpy as np
import pytest
import exudyn as exu

from gyroval.fem import RomState, set_initial_from_rom
from gyroval.fem.model import build_model
from gyroval.fem.orbit import rom_orbits_at, rom_state_of
from gyroval.fem.period_map import FemPeriodMap
from gyroval.rom.continuation import periodic_orbit
from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import default_params

P = default_params()
VAC = 0.1


def _orbit(n_modes: int, freq_hz: float) -> tuple[GyroscopeROM, np.ndarray]:
    """The n_modes ROM's orbit at freq_hz, Newton from the single-mode orbit (higher modes 0)."""
    x1 = rom_orbits_at(GyroscopeROM(P), freq_hz, VAC)["rom-upper"]
    rom = GyroscopeROM(P, n_modes=n_modes)
    nd = rom.n_dof
    guess = np.zeros(rom.state_size)
    guess[:2], guess[nd:nd + 2] = x1[:2], x1[2:4]
    return rom, periodic_orbit(gyroscope_problem(rom), rom.par(freq_hz, VAC), x_guess=guess)


@pytest.fixture(scope="module")
def freq_hz():
    return 0.99 * linear_frequencies(P)["drive_hz"]   # linear regime, 1 % below resonance


def test_rom_state_round_trip_and_modal_sums():
    x = np.arange(1.0, 13.0)          # N = 3: z = (p, q, a2, a3, b2, b3), then dz
    s = RomState.from_rom(x, kappa_s=2.0)
    a, b, da, db = s.modal()
    assert s.n_modes == 3
    # modes normalised to phi_i(1) = 1: the amplitudes sum to p, q and their rates (exact arithmetic)
    assert (a.sum(), b.sum(), da.sum(), db.sum()) == (1.0, 2.0, 3.5, 4.0)
    assert list(a[1:]) == [3.0, 4.0] and list(db[1:]) == [11.0 / 2, 12.0 / 2]
    with pytest.raises(ValueError, match="higher"):
        RomState(0.0, 0.0, higher=(1.0,))


@pytest.mark.parametrize("n_elements", [2, 4])
def test_mapped_beam_end_and_com_equal_the_rom(freq_hz, n_elements):
    rom, x = _orbit(3, freq_hz)
    model = build_model(*P.parts, n_elements=n_elements)
    set_initial_from_rom(model, rom_state_of(rom, x))
    sd = model.mbs.systemData
    sd.SetODE2Coordinates(sd.GetODE2Coordinates(exu.ConfigurationType.Initial), exu.ConfigurationType.Current)
    g = P.gap_m
    end, com = model.beam_end_displacement_m(), model.com_displacement_m()
    u_s, u_d = rom.com_gap_fraction(x)
    # beam end: a node, so exact (the Hermite element interpolates nodal values): 1e-12
    assert end[1] / g == pytest.approx(x[0], rel=1e-12) and end[2] / g == pytest.approx(x[1], rel=1e-12)
    # CoM = end + e t(slope): the FEM's rigid rotation differs from the ROM's linear e v'(L) by
    # O(slope^2) ~ (g p / L)^2 (measured 2.2e-9 relative); the N-mode CoM (sum phiY_i a_i) to 1e-6
    assert com[1] / g == pytest.approx(u_s, rel=1e-6) and com[2] / g == pytest.approx(u_d, rel=1e-6)
    # the map can fail: the single-mode shape with the same p, q misses the CoM by the
    # higher modes' share (measured 2.6e-3 sense, 1.4e-3 drive), far above the 1e-6 tolerance
    model1 = build_model(*P.parts, n_elements=n_elements)
    nd = rom.n_dof
    set_initial_from_rom(model1, RomState(x[0], x[1], x[nd] / rom.kappa_s, x[nd + 1] / rom.kappa_s))
    sd1 = model1.mbs.systemData
    sd1.SetODE2Coordinates(sd1.GetODE2Coordinates(exu.ConfigurationType.Initial), exu.ConfigurationType.Current)
    assert abs(model1.com_displacement_m()[1] / g / u_s - 1) > 1e-4


def test_warm_start_residual_smaller_with_three_modes(freq_hz):
    """One FEM period from the mapped ROM orbit: ||P(z0) - z0|| / ||z0|| at 4 elements, 300 steps
    per period. Measured: N = 1 6.2e-3, N = 3 2.0e-3 (2 elements: 5.1e-3, 1.8e-3)."""
    res = {}
    for n in (1, 3):
        rom, x = _orbit(n, freq_hz)
        fmap = FemPeriodMap(*P.replace(v_ac_v=VAC).parts, freq_hz, n_elements=4, steps_per_period=300)
        z0 = fmap.vector_from_state(rom_state_of(rom, x))
        res[n] = np.linalg.norm(fmap(z0).state - z0) / np.linalg.norm(z0)
    # the N = 3 orbit's shape is the FEM's closer: at least 2x smaller residual (measured 3.1x)
    assert res[3] < 0.5 * res[1]
