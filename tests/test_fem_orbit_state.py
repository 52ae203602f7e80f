"""fem.orbit.periodic_orbit: the ROM curve reused across calls (RomOrbitFinder) and the converged
FEM state returned. 2 elements, 600 steps per period."""

import numpy as np
import pytest

from gyroval.fem import FemState
from gyroval.fem.orbit import RomOrbitFinder, periodic_orbit
from gyroval.fem.period_map import FemPeriodMap
from gyroval.rom.errors import UsageError
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.orbit import rom_periodic_orbit
from gyroval.rom.params import DeviceParams

F_STABLE = 34681.439     # stable lower-branch orbit next to the upper fold at 1 V


def test_orbit_returns_its_fem_state_and_reuses_the_rom_curve():
    """One period from the returned FemState (restarted from q, v with recomputed accelerations)
    repeats the orbit's extrema: measured restart perturbation 3.8e-8 of the amplitude
    (docs/fem-model.md), amplified by nothing in one period; tolerance 1e-6 of the amplitude.
    The finder's ROM curve is computed once for both calls (same object)."""
    p = DeviceParams()
    finder = RomOrbitFinder(GyroscopeROM(p))
    o = periodic_orbit(*p.replace(v_ac_v=1.0).parts, F_STABLE, n_elements=2, start="rom-lower", rom_orbits=finder)
    curve = finder.curve(1.0)
    o2 = periodic_orbit(*p.replace(v_ac_v=1.0).parts, F_STABLE - 0.5, n_elements=2, start="rom-lower",
                        rom_orbits=finder)
    assert finder.curve(1.0) is curve
    assert o.outcome == "converged" and o2.outcome == "converged"
    assert isinstance(o.fem_state, FemState) and o.fem_state.n_elements == 2
    m = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F_STABLE, n_elements=2)
    e = m(m.vector_from_state(o.fem_state)).extrema
    amp = o.q_max - o.q_min
    assert np.max(np.abs(np.array(e[:4]) - [o.p_max, o.p_min, o.q_max, o.q_min])) <= 1e-6 * amp
    # the closer orbit to the fold (smaller detuning from the band's end) has the larger amplitude
    assert o.q_max - o.q_min > o2.q_max - o2.q_min


def test_finder_of_another_device_is_a_usage_error():
    p = DeviceParams()
    finder = RomOrbitFinder(GyroscopeROM(p.replace(v_dc_v=p.v_dc_v + 1.0)))
    with pytest.raises(UsageError, match="rom_orbits"):
        periodic_orbit(*p.replace(v_ac_v=1.0).parts, F_STABLE, n_elements=2, rom_orbits=finder)


@pytest.mark.slow
@pytest.mark.parametrize("freq_hz, branch", [(34669.114, "rom-unstable"), (F_STABLE, "rom-lower")])
def test_eight_element_orbit_at_newton_cost_against_the_rom(freq_hz, branch):
    """The report's orbit (8 elements, 600 steps) at the two check points: residual <= 1e-8 and
    >= 4 multipliers in <= 30 one-period integrations, the multipliers from the Newton steps'
    Arnoldi data, the end state without an extra period. Leading multiplier against the ROM's
    at the same point (an independent model): measured 1.1e-5 (middle branch) and 1.0e-4 (next
    to the fold, where the multiplier moves fastest with the FEM-ROM shift of the fold, ~0.07 Hz);
    tolerance 3e-4; the same stability label (margins 4.6e-3 and 3.7e-3)."""
    p = DeviceParams()
    finder = RomOrbitFinder(GyroscopeROM(p))
    o = periodic_orbit(*p.replace(v_ac_v=1.0).parts, freq_hz, n_elements=8, start=branch, rom_orbits=finder)
    r = rom_periodic_orbit(*p.replace(v_ac_v=1.0).parts, freq_hz, start=branch, rom_orbits=finder)
    assert o.outcome == "converged" and o.residual <= 1e-8
    assert o.periods_integrated <= 30 and len(o.multipliers) >= 4 and o.multipliers_converged
    assert o.periods_integrated == o.newton_periods + o.multiplier_periods and o.other_periods == 0
    assert isinstance(o.fem_state, FemState)
    assert abs(o.multipliers[0]) == pytest.approx(abs(r.multipliers[0]), abs=3e-4)
    assert o.stable is r.stable is (branch == "rom-lower")
