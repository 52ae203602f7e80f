"""FEM time integration: pure spin, damping calibration, ring-down frequencies, ROM agreement."""

import math

import numpy as np
import pytest
import exudyn as exu

from gyroval import fem as an
from gyroval.fem.model import build_model
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import simulate_steady

P = DeviceParams()


@pytest.mark.parametrize("omega_rad_s", [100.0, 6283.0])
def test_pure_spin_keeps_beam_straight_and_dissipates_nothing(omega_rad_s):
    # rigid spin about the clamp axis: no strain rate, so stiffness-proportional material
    # damping does no work; deflections stay at round-off (1e-12 g) and the tip body's
    # spin at Omega (1e-12 relative) over 20 periods of the first mode
    model = build_model(*P.replace(omega_rad_s=omega_rad_s).parts, n_elements=8, electrostatics=False, damping=True)
    h = 28.4 / 100  # us, 100 steps per first-mode period
    model.mbs.SolveDynamic(an.dynamic_settings(8, h, 2000))
    p, q = model.pq()
    assert abs(p) < 1e-12 and abs(q) < 1e-12
    w = model.mbs.GetNodeOutput(model.tip_node, exu.OutputVariableType.AngularVelocity)
    w_si = np.asarray(w) * 1e6  # rad/us -> rad/s
    assert w_si[0] == pytest.approx(omega_rad_s, rel=1e-12)
    assert np.all(np.abs(w_si[1:]) < 1e-12 * omega_rad_s)
    t = model.mbs.systemData.GetTime()
    assert model.base_angle() == pytest.approx(omega_rad_s * t * 1e-6, rel=1e-12)


def test_quality_factor_from_free_decay():
    # beta = 1/(Q sqrt(w_s w_d)) gives each first mode Q within 1.3e-4; generalized-alpha
    # (rho_inf 0.9) adds numerical damping O((w h)^3); required 1 %
    r = an.ringdown(*P.replace(omega_rad_s=0.0, v_dc_v=0.0).parts, 8, periods=50, steps_per_period=300)
    assert r.fit_rms < 1e-6
    assert r.quality_factors == pytest.approx([P.quality_factor] * 2, rel=1e-2)


@pytest.mark.slow
def test_ringdown_frequencies_match_eigen_with_integrator_shift():
    # Omega = 0, V_DC = 0: damped frequency = eigenfrequency sqrt(1 - zeta^2) times the
    # generalized-alpha period error; measured -1.228e-5 at 600 steps/period against
    # -(w h)^2/12 - zeta^2/2 = -1.226e-5; checked to 5e-7 of the frequency
    ev = an.modes(*P.replace(v_dc_v=0.0).parts, 8)
    r = an.ringdown(*P.replace(omega_rad_s=0.0, v_dc_v=0.0).parts, 8, periods=100, steps_per_period=600)
    shift = (2 * math.pi / 600) ** 2 / 12
    for f, z, f0 in zip(r.frequencies_hz, r.damping_ratios, (ev.sense_hz, ev.drive_hz)):
        assert f / math.sqrt(1 - z**2) * (1 + shift) == pytest.approx(f0, rel=5e-7)


@pytest.mark.slow
def test_gyroscopic_split_matches_rom():
    # Omega = 100 rad/s, V_DC = 10 V: the two coupled frequencies (split ~33 Hz) from a
    # ring-down fit, corrected for the integrator's (w h)^2/12, against the ROM's
    # gyroscopic frequencies; tolerance 5e-6 = 5x the FEM-ROM difference at Omega = 0
    rom = linear_frequencies(P)
    r = an.ringdown(*P.parts, 8, periods=150, steps_per_period=600)
    fn = r.frequencies_hz / np.sqrt(1 - r.damping_ratios**2) * (1 + (2 * math.pi / 600) ** 2 / 12)
    np.testing.assert_allclose(r.natural_frequencies_hz, fn, rtol=5e-7)  # exact ratio vs leading term, both at 600 steps per f_ref period
    assert fn[0] == pytest.approx(rom["sense_hz"], rel=5e-6)
    assert fn[1] == pytest.approx(rom["drive_hz"], rel=5e-6)


@pytest.mark.slow
def test_low_drive_far_from_resonance_matches_rom():
    # v_ac = 0.1 V at 0.8 x resonance: quasi-static response where the single-mode ROM
    # is accurate; started on the ROM's steady orbit, the FEM's drive amplitude agrees
    # with the ROM's to TOL_AMP (see docs/fem-model.md for the measured value)
    rom = GyroscopeROM(P)
    f = 0.8 * 35180.0
    ref = simulate_steady(rom, f, P.v_ac_v)
    x, k = ref.state, rom.kappa_s
    fem = an.simulate(*P.parts, f, n_elements=8, initial=an.RomState(x[0], x[1], x[2] / k, x[3] / k),
                      max_periods=60, min_periods=10, steps_per_period=300, steady_rtol=1e-4)
    assert fem.outcome in ("steady", "max-periods")
    amp_fem, amp_rom = fem.q_max - fem.q_min, ref.q_max - ref.q_min
    assert amp_fem == pytest.approx(amp_rom, rel=TOL_AMP)
    mean_fem, mean_rom = fem.q_max + fem.q_min, ref.q_max + ref.q_min
    assert mean_fem == pytest.approx(mean_rom, rel=TOL_AMP)


TOL_AMP = 1e-3


@pytest.mark.parametrize("omega_rad_s", [100.0, 5000.0])
def test_restart_from_final_state_continues_the_run(omega_rad_s):
    # the hand-off of a frequency sweep: 15 + 15 periods from FemState equal 30 periods in one
    # run. The state is rotated back to base angle 0 (at 5000 rad/s the base has turned 2.2 rad
    # by period 15), the drive restarts at phase 0; generalized-alpha restarts its algorithmic
    # acceleration from the exact one, a perturbation of O(h^2): measured 3.7e-6 of the
    # amplitude at 100 steps per period, 5.5e-8 at 300. Required: 1e-5 (the steady-state
    # tolerance), and at 100 rad/s (base turned 0.04 rad) 1e-6.
    p = P.replace(v_ac_v=1.0, omega_rad_s=omega_rad_s)
    kw = dict(n_elements=2, steps_per_period=100, min_periods=10**6, initial=an.RomState(0.05, 0.2, 0.0, 0.0))
    whole = an.simulate(*p.parts, 34700.0, max_periods=30, **kw)
    first = an.simulate(*p.parts, 34700.0, max_periods=15, **kw)
    assert first.steps == 15 * 100 and first.final_state is not None
    kw["initial"] = first.final_state
    second = an.simulate(*p.parts, 34700.0, max_periods=15, **kw)
    amp = whole.history[-1, 2] - whole.history[-1, 3]
    err = np.max(np.abs(whole.history[15:] - second.history)) / amp
    assert err < (1e-6 if omega_rad_s == 100.0 else 1e-5)
    # the state really is the motion's: a run restarted from rest would differ at O(1)
    assert np.max(np.abs(first.history[:, 2] - second.history[0, 2])) > 1e-3


@pytest.mark.parametrize("n", [20, 100, 600])
def test_period_extrema_are_refined_between_samples(n):
    # a sampled cosine's peak reads up to (pi/n)^2/2 low (1.2 % at 20 samples); the parabola
    # vertex through the three samples around it is within (2 pi/n)^4/24 (measured about half
    # of that at every phase: 1.9e-4 at 20, 3.1e-7 at 100, 1.5e-10 at 600)
    bound = (2 * math.pi / n) ** 4 / 24
    for phase in np.linspace(0.0, 2 * math.pi, 37):
        ext = an.PeriodExtrema(2)
        t = np.arange(3 * n + 1) * 2 * math.pi / n
        for k, x in enumerate(np.cos(t + phase)):
            ext.add([x, 0.3 * x + 0.1])
            if k and k % n == 0:
                last = ext.close()
        assert abs(last[0] - 1.0) < bound and abs(last[1] + 1.0) < bound
        assert abs(last[2] - 0.4) < 0.3 * bound and abs(last[3] + 0.2) < 0.3 * bound
