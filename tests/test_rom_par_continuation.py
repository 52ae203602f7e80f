"""Spin and electrode biases as continuation parameters of the ROM (rom.model.PAR_NAMES)."""

import numpy as np
import pytest

from gyroval.rom.continuation import Collocation, ContinuationOptions, continuation, periodic_orbit
from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.model import PAR_INDEX, GyroscopeROM
from gyroval.rom.params import DeviceParams

ROM = GyroscopeROM(DeviceParams())
FREQ_HZ = 34_700.0   # near the drive resonance; v_ac = 0.1 V: one orbit, no folds


@pytest.mark.parametrize("name, end", [("om", ROM.kappa_s * 3000.0), ("dv_sense", 4.0)])
def test_continuation_in_spin_or_sense_bias_ends_on_the_orbit_there(name, end):
    problem = gyroscope_problem(ROM)
    par0 = ROM.par(FREQ_HZ, 0.1)
    x0 = periodic_orbit(problem, par0)
    opts = ContinuationOptions(par_min=-1.0, par_max=end, ds=1e-2, max_steps=200, detect_events=False)
    br = continuation(problem, x0, par0, name, Collocation(ntst=20, m=4), opts)
    assert br.stop_reason == "parameter bound reached", br.stop_reason
    par_end = br.params[-1]
    assert par_end[PAR_INDEX[name]] == pytest.approx(end, rel=1e-12)
    # second method: shooting Newton at the end point, and for the spin a ROM built at that spin
    x_end = periodic_orbit(problem, par_end, x_guess=br.x0[-1])
    # collocation (ntst = 20, m = 4) against shooting: measured 1.3e-10 (om), 5.5e-10 (dv_sense)
    np.testing.assert_allclose(br.x0[-1], x_end, rtol=0, atol=1e-8 * np.max(np.abs(x_end)))
    if name == "om":
        other = ROM.at_operating_point(omega_rad_s=3000.0)
        x_other = periodic_orbit(gyroscope_problem(other), other.par(FREQ_HZ, 0.1), x_guess=x_end)
        np.testing.assert_allclose(x_other, x_end, rtol=0, atol=1e-9 * np.max(np.abs(x_end)))
    # the orbit moved: the parameter acts (spin: Coriolis coupling; sense bias: sense softening)
    assert np.max(np.abs(x_end - x0)) > 1e-4 * np.max(np.abs(x0))
