"""an orbit or start state beyond the gap is never a result; a start that
cannot be used is replaced and said so; a static state is returned as such."""

import dataclasses

import numpy as np
import pytest

from gyroval.fem import RomState, simulate
from gyroval.fem.settings import STEPS_PER_MODE_PERIOD
from gyroval.fem.transient import first_mode_hz
from gyroval.rom.frc import FrcOptions, frequency_response
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import (START_GAP_FRACTION, SimulationOptions, linear_response_state, orbit_extrema,
                                  simulate_steady,
                                  start_state)
from gyroval.rom.statics import static_equilibrium

P = DeviceParams()


def test_fem_low_drive_frequency_resolves_the_first_mode_and_stays_steady():
    # 100 Hz from the ROM's linear start at 8 elements: with 600 steps per drive period
    # (1.7 per first-mode period) Newton jumped to 0.91 g in step 7, "pull-in after 0 periods".
    # Physics: 100 Hz is 350x below the first mode, the response is quasi-static.
    rom = GyroscopeROM(P)
    x = linear_response_state(rom, rom.par(100.0, rom.params.v_ac_v))
    nd = rom.n_dof
    ini = RomState(x[0], x[1], x[nd] / rom.kappa_s, x[nd + 1] / rom.kappa_s)
    r = simulate(*P.parts, 100.0, n_elements=8, initial=ini, max_periods=2, min_periods=2)
    assert r.outcome == "max-periods" and r.periods == 2
    assert r.steps_per_period >= STEPS_PER_MODE_PERIOD * first_mode_hz(*P.parts) / 100.0
    # quasi-static: the ROM's orbit over one period from its linear start (the drive's 0.1 V
    # swings q by 2 %); FEM (8 elements) and single-mode ROM statics differ by 4.4e-4
    # relative (measured), 2e-3 bounds that with room
    rom_ext = orbit_extrema(rom, x, rom.par(100.0, rom.params.v_ac_v))
    assert r.p_max == pytest.approx(rom_ext["p_max"], rel=2e-3)
    assert r.q_max == pytest.approx(rom_ext["q_max"], rel=2e-3)
    assert r.q_min == pytest.approx(rom_ext["q_min"], rel=2e-3)
    assert r.com_y_max < 1.0 / 3.0


def test_rom_linear_start_beyond_the_gap_is_replaced_by_rest():
    # Q = 2e4 at the sense resonance: the linear orbit reaches 1.9 g (beyond the electrode)
    p = dataclasses.replace(P, quality_factor=2.0e4)
    rom = GyroscopeROM(p)
    f = linear_frequencies(p)["sense_hz"]
    s = start_state(rom, rom.par(f, rom.params.v_ac_v), "linear")
    assert s.replaced == "rest" and "replaced by rest" in s.message
    rest = start_state(rom, rom.par(f, rom.params.v_ac_v), "rest")
    np.testing.assert_array_equal(s.x, rest.x)
    r = simulate_steady(rom, f, p.v_ac_v, options=SimulationOptions(max_periods=40))
    assert r.start_replaced == "rest" and r.to_dict()["start_replaced"] == "rest"
    assert r.outcome != "pull-in"
    # bounded, from rest: far inside the gap after 40 periods (0.07 g measured)
    assert max(r.p_max, r.q_max) < START_GAP_FRACTION


def test_rom_linear_start_inside_the_gap_is_kept():
    rom = GyroscopeROM(P)
    f = linear_frequencies(P)["sense_hz"]
    s = start_state(rom, rom.par(f, rom.params.v_ac_v), "linear")
    assert s.replaced == "" and s.message == ""
    np.testing.assert_array_equal(s.x, linear_response_state(rom, rom.par(f, rom.params.v_ac_v)))


def test_rom_vac_zero_is_the_static_equilibrium():
    rom = GyroscopeROM(P)
    r = simulate_steady(rom, 34000.0, v_ac_v=0.0)
    st = static_equilibrium(rom)
    assert r.outcome == "steady" and r.periods == 0
    # exactly the static solve: the autonomous system rests there
    assert r.p_max == r.p_min == st.sense.coordinate
    assert r.q_max == r.q_min == st.drive.coordinate


@pytest.mark.slow
def test_fem_vac_zero_settles_as_a_static_state():
    """Slow (~1200 periods of ring-down from rest at 2 elements: 35 s of CPU). Without a drive the
    orbit's amplitude is zero: the steady test's scale is floored at 1e-3 of the mean deflection
    (fem.transient's steady test uses rom.steady.orbit_scale), so the static state is steady (not
    a step-cap outcome) and sits at the ROM's static deflection to the single-mode ROM's static
    error (2.3e-3 low at 10 V, docs/validation.md: allowed 3e-3). The default run proves the same
    claim at Q = 5 (~30 periods): tests/test_fem_bias.py's undriven FEM transient from rest ends
    steady on the FEM's static state (to 1e-7) by the same floored rule, whose floor
    tests/test_steady_and_caches.py checks; the FEM-vs-ROM static deflection at 10 V is the
    report's static metric (tests/test_report.py's miniature)."""
    r = simulate(*P.replace(v_ac_v=0.0).parts, 34700.0, n_elements=2, max_periods=1500)  # the CLI's steady test
    assert r.outcome == "steady", r.message
    st = static_equilibrium(GyroscopeROM(P))
    assert abs(r.q_max - r.q_min) <= 1e-6 * r.q_max          # a static state: no orbit left
    assert r.q_max == pytest.approx(st.drive.coordinate, rel=3e-3)


def test_frc_point_beyond_the_gap_limit_is_not_stored():
    # 1.1 V with a gap limit of 0.6 g: the engine stores the point its stop predicate rejects
    # (0.604 g); the FRC ends the branch before it, every stored point stays inside
    rom = GyroscopeROM(P)
    c = frequency_response(rom, 1.1, FrcOptions(freq_min_hz=33_500.0, gap_limit=0.6))
    assert c.stop_reason.startswith("pull-in") and "0.6 g" in c.stop_reason
    assert len(c.points) == len(c.branch) - 1
    reach = [max(rom.com_max_bound(c.branch.xmax[k, :2], c.branch.xmin[k, :2])) for k in range(len(c.branch))]
    assert max(reach[:-1]) < 0.6 <= reach[-1]


def test_frc_without_an_orbit_inside_the_gap_has_no_points():
    # v_ac = 100 V (~9 s): Newton from the linear guess (an orbit at 2.7 g, past the electrode)
    # stored that orbit as a stable point; now the guess is rest (start_state) and neither Newton
    # nor the homotopy from v_ac = 0 reaches an orbit: no points, the reason says so
    c = frequency_response(GyroscopeROM(P), 100.0)
    assert c.points == [] and c.branch is None
    assert c.stop_reason.startswith("no orbit reachable")


def test_fem_no_pullin_below_the_search_bound_is_a_result():
    # the default device pulls in at 39.50 V: searched only up to 20 V it has none there, an
    # outcome with the state at 20 V, not a RuntimeError
    from gyroval.fem import static_equilibrium as fem_static, static_pullin

    r = static_pullin(P.device, n_elements=2, max_v=20.0)
    assert not r.has_pullin and np.isnan(r.pullin_voltage_v)
    assert r.bracket_v == (20.0, np.inf) and r.message == "no pull-in below 20 V"
    # the state reported is the static equilibrium at 20 V (same solver, same march: 1e-9)
    st = fem_static(*P.replace(v_dc_v=20.0).parts, n_elements=2)
    assert r.sense_deflection_m == pytest.approx(st.sense_deflection_m, rel=1e-6)
    full = static_pullin(P.device, n_elements=2)
    # 8 elements: 39.50309 V (docs/fem-model.md); 2 elements 39.50344 V, mesh error 9e-6
    assert full.has_pullin and full.pullin_voltage_v == pytest.approx(39.50309, rel=2e-5)


def test_ringdown_at_q_1_says_its_fit_is_not_reliable():
    # Q = 1 (zeta = 0.5): the envelope falls to 1e-6 of the kick in 3.8 cycles, the fit's
    # frequencies are not to be trusted (0.7 % off the ROM's); Q = 200: 880 cycles, the record
    # (30 periods) limits, 30 >= 10 cycles: ok
    from gyroval.fem import ringdown

    low = ringdown(*dataclasses.replace(P, quality_factor=1.0).parts, 2, periods=30, steps_per_period=300)
    assert low.fit_quality == "too-damped" and "not reliable" in low.fit_message
    assert low.damping_ratios == pytest.approx([0.5, 0.5], rel=0.1)  # the damping it found (zeta = 1/2Q)
    ok = ringdown(*P.parts, 2, periods=30, steps_per_period=300)
    assert ok.fit_quality == "ok" and ok.fit_message == ""
    short = ringdown(*P.parts, 2, periods=5, steps_per_period=300)
    assert short.fit_quality == "too-short"


def test_ringdown_rings_about_the_static_state_up_to_the_fem_pullin():
    """38 V (0.96 of the FEM's static pull-in): V_DC switched on at rest is a step load whose
    dynamic pull-in is ~0.92 of the static one, so the ring-down starts at the static
    equilibrium. Its frequencies at Omega = 0 are the eigen solve's about the same state (second
    method, same 2-element mesh): measured 6e-5 apart for two modes 8 Hz apart (matrix-pencil
    fit over 60 periods), bound 2e-4. Past the FEM's pull-in (2 elements: 39.50344 V) the FEM's
    frequencies are a one-line UsageError naming the missing equilibrium, at any spin."""
    from gyroval.fem import modes, ringdown
    from gyroval.fem.protocol_model import FemProtocolModel
    from gyroval.rom.errors import UsageError

    p = P.replace(omega_rad_s=0.0, v_dc_v=38.0)
    rd = ringdown(*p.parts, 2, periods=60, steps_per_period=300)
    eig = modes(*p.parts, n_elements=2)
    assert rd.fit_quality == "ok"
    np.testing.assert_allclose(rd.natural_frequencies_hz, [eig.sense_hz, eig.drive_hz], rtol=2e-4)
    fem = FemProtocolModel(P.device, elements=2)
    for omega in (0.0, 100.0):
        with pytest.raises(UsageError, match="v_dc_v = 39.51: no static equilibrium"):
            fem.frequencies(P.operating.replace(v_dc_v=39.51, omega_rad_s=omega))


def test_fem_frc_without_a_rom_orbit_to_start_from_is_an_outcome():
    """The FEM curve starts from the ROM's orbit at freq_min_hz mapped onto the beam: 36 kHz lies
    outside the ROM FRC at 0.1 V (+-3 % about 34.8 kHz), so there is none: an empty curve whose
    stop_reason says so (a ValueError traceback in `gyroval frc --model fem` before); an empty
    range is a UsageError naming it. No FEM step is taken."""
    from gyroval.fem.frc import fem_frequency_response
    from gyroval.rom.errors import UsageError

    c = fem_frequency_response(*P.replace(v_ac_v=0.1).parts, n_elements=2, freq_min_hz=36_000.0, freq_max_hz=36_100.0)
    assert c.points == [] and c.stop_reason.startswith("no ROM orbit at the start 36000 Hz")
    with pytest.raises(UsageError, match="frequency range"):
        fem_frequency_response(*P.replace(v_ac_v=0.1).parts, n_elements=2, freq_min_hz=36_100.0, freq_max_hz=36_000.0)


def test_cli_simulate_vac_zero_is_steady_at_once():
    # was 'not-converged' after 5000 periods: the static equilibrium is the steady result
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "simulate", "--freq-hz", "34000", "--vac", "0",
                        "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    st = static_equilibrium(GyroscopeROM(P))
    assert d["outcome"] == "steady" and d["periods"] == 0 and d["start_replaced"] == ""
    assert d["p_max"] == d["p_min"] == pytest.approx(st.sense.coordinate, rel=1e-12)  # the same solve
