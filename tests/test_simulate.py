"""ROM transients: linear limit, periodicity of the detected steady state, pull-in outcomes."""

import numpy as np
import pytest

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, linear_response_state, simulate_steady
from gyroval.rom.statics import static_equilibrium

# Q = 50 keeps the ring-up short (periods to steady state scale with Q); physics is Q-independent here.
ROM = GyroscopeROM(DeviceParams(quality_factor=50.0))


def test_linear_limit_from_rest_matches_harmonic_response():
    f = 34_000.0
    res = simulate_steady(ROM, f, v_ac_v=1e-4, options=SimulationOptions(start="rest"))
    assert res.outcome == "steady"
    x_lin = linear_response_state(ROM, ROM.par(f, 1e-4))
    st = static_equilibrium(ROM)
    amp_q = np.hypot(x_lin[1] - st.drive.coordinate, x_lin[3] / ROM.om_from_hz(f))
    amp_p = np.hypot(x_lin[0] - st.sense.coordinate, x_lin[2] / ROM.om_from_hz(f))
    # nonlinear (quadratic electrostatic) corrections scale with the amplitude, here ~1e-5 of g:
    # measured relative difference ~3e-6; tolerance 3e-5.
    assert (res.q_max - res.q_min) / 2 == pytest.approx(amp_q, rel=3e-5)
    assert (res.p_max - res.p_min) / 2 == pytest.approx(amp_p, rel=3e-5)
    assert (res.q_max + res.q_min) / 2 == pytest.approx(st.drive.coordinate, rel=1e-4)


def test_detected_steady_state_is_periodic():
    f = 34_800.0
    res = simulate_steady(ROM, f, v_ac_v=1.0)
    assert res.outcome == "steady"
    nxt = simulate_steady(ROM, f, v_ac_v=1.0, x0=res.state,
                          options=SimulationOptions(min_periods=3, tol=1e-9))
    # an orbit declared steady at tol 1e-8 reproduces its extrema within a few tol
    for key in ("p_max", "p_min", "q_max", "q_min"):
        assert getattr(nxt, key) == pytest.approx(getattr(res, key), abs=5e-8 * (res.q_max - res.q_min))


def test_dynamic_pullin_below_static_pullin():
    v_pi = static_equilibrium(ROM).pullin_voltage_v
    # 30 V DC (0.76 V_PI) + 10 V AC: the static state exists, the driven orbit ring-up from rest collapses
    assert static_equilibrium(ROM.at_operating_point(v_dc_v=30.0)).has_equilibrium and 30.0 < v_pi
    res = simulate_steady(ROM.at_operating_point(v_dc_v=30.0), 33_000.0, v_ac_v=10.0, options=SimulationOptions(start="rest"))
    assert res.outcome == "pull-in"
    assert "gap closed" in res.message


def test_above_static_pullin_collapses():
    res = simulate_steady(ROM.at_operating_point(v_dc_v=45.0), 34_000.0, v_ac_v=0.1)
    assert res.outcome == "pull-in"


@pytest.mark.parametrize("kw,msg", [(dict(start="warm"), "start"), (dict(tol=2.0), "tol"),
                                    (dict(min_periods=1), "min_periods")])
def test_bad_options(kw, msg):
    with pytest.raises(ValueError, match=msg):
        SimulationOptions(**kw)


def test_bad_frequency():
    with pytest.raises(ValueError, match="freq_hz"):
        simulate_steady(ROM, -5.0, 0.1)


def test_steady_estimate_has_the_free_decay_as_its_ratio_floor():
    # warm start 10 Hz away (v_ac 0.1 V, 35.5 kHz): fast components die first and make the
    # consecutive-change ratio small, so the plain Aitken estimate stops early, 2.3x its
    # tolerance from the limit (measured); with the ratio floored at the first modes' free
    # decay per period (0.984) it stops within 0.53x (measured). Reference: the periodic orbit
    # by Newton. Bounds: plain > 1.5 tol, floored < 1.0 tol.
    from gyroval.rom.continuation import periodic_orbit
    from gyroval.rom.frc import gyroscope_problem
    from gyroval.rom.simulate import free_decay_per_period, linear_response_state, orbit_extrema

    rom = GyroscopeROM(DeviceParams(v_ac_v=0.1))
    pr = gyroscope_problem(rom)
    par0, par1 = rom.par(35500.0, 0.1), rom.par(35510.0, 0.1)
    x0 = periodic_orbit(pr, par0, x_guess=linear_response_state(rom, par0))
    ref = orbit_extrema(rom, periodic_orbit(pr, par1, x_guess=x0), par1)
    scale = max(ref["q_max"] - ref["q_min"], ref["p_max"] - ref["p_min"])
    # exp(-pi f_1 / (Q f)) with f_1 = 35 179.036 Hz, the exact first (sense) frequency
    assert free_decay_per_period(rom, 35510.0) == pytest.approx(np.exp(-np.pi * 35179.036 / (200 * 35510.0)),
                                                                rel=1e-8)
    errs = {}
    for floor in (0.0, None):
        r = simulate_steady(rom, 35510.0, 0.1, x0=x0, options=SimulationOptions(tol=1e-5, min_ratio=floor))
        assert r.outcome == "steady"
        errs[floor] = max(abs(getattr(r, k) - ref[k]) for k in ref) / scale
    assert errs[0.0] > 1.5e-5 and errs[None] < 1.0e-5
