"""The gyroscope's FRC (the seed's Fig. 2) by continuation, against brute-force integration,
the second discretisation and the linear limit."""

import numpy as np
import pytest

from gyroval.rom.frc import FrcOptions, frequency_response
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, linear_response_state, simulate_steady

ROM = GyroscopeROM(DeviceParams())
BAND = FrcOptions(freq_min_hz=34_550.0, freq_max_hz=34_760.0)  # around the 1 V folds


@pytest.fixture(scope="module")
def curve_1v():
    return frequency_response(ROM, 1.0, BAND)


def test_linear_curve_has_no_folds_and_is_stable():
    c = frequency_response(ROM, 0.1)
    assert c.stop_reason == "parameter bound reached"
    assert not c.folds() and all(p.stable for p in c.points)
    f = c.array("freq_hz")
    assert f[0] == pytest.approx(0.97 * 34_855.028, rel=1e-6) and f[-1] == pytest.approx(1.03 * 34_855.028, rel=1e-6)


def test_one_volt_curve_two_folds_unstable_between(curve_1v):
    folds = curve_1v.folds()
    assert len(folds) == 2
    lo, hi = sorted(sp["freq_hz"] for sp in folds)
    # softening: folds below the linear resonance 34855 Hz; measured 34647.26 and 34683.14 Hz
    assert 34_600 < lo < hi < 34_720
    # stability changes exactly at the folds: the middle branch (between the folds on the curve) is unstable
    stable = np.array([p.stable for p in curve_1v.points])
    changes = np.count_nonzero(stable[1:] != stable[:-1])
    assert changes == 2 and stable[0] and stable[-1] and not stable.all()
    q = curve_1v.array("q_max")
    assert q[~stable].min() > min(sp["q_max"] for sp in folds) - 1e-9
    assert q[~stable].max() < max(sp["q_max"] for sp in folds) + 1e-9


def _shooting():
    from gyroval.rom.continuation import Shooting
    return Shooting(nseg=10, method="rk8", nsteps=30)  # 300 fixed RK8 steps per period: error ~1e-13


def test_two_discretisations_agree_on_orbits(curve_1v):
    """Shooting Newton at five branch frequencies (stable and unstable) reproduces the collocation
    orbits' extrema to <= 1e-8."""
    from gyroval.rom.continuation import periodic_orbit
    from gyroval.rom.frc import gyroscope_problem
    from gyroval.rom.simulate import orbit_extrema
    problem = gyroscope_problem(ROM)
    br = curve_1v.branch
    unstable = np.nonzero(~br.stable)[0]
    for k in (5, int(unstable[len(unstable) // 2]), len(br) // 3, len(br) - 6, int(unstable[0]) - 1):
        x = periodic_orbit(problem, br.params[k], x_guess=br.x0[k], shooting=_shooting())
        ext = orbit_extrema(ROM, x, br.params[k])
        for i, key in enumerate(("p", "q")):
            assert ext[f"{key}_max"] == pytest.approx(br.xmax[k, i], abs=1e-8)
            assert ext[f"{key}_min"] == pytest.approx(br.xmin[k, i], abs=1e-8)


def test_two_discretisations_agree_on_folds(curve_1v):
    """Each fold re-located by shooting continuation in a 6 Hz window around it."""
    from gyroval.rom.continuation import ContinuationOptions, continuation
    from gyroval.rom.frc import gyroscope_problem
    problem = gyroscope_problem(ROM)
    br = curve_1v.branch
    for sp in curve_1v.branch.points_of("fold"):
        f_fold = float(ROM.hz_from_om(sp.par))
        # start 3 Hz on the side of the fold where the branch (before it) lies
        k = sp.index
        side = np.sign(br.par[k] - sp.par)
        start = int(np.argmin(np.abs(br.par[:k + 1] - (sp.par + side * ROM.om_from_hz(3.0)))))
        lo, hi = sorted([float(br.par[start]), float(sp.par - side * ROM.om_from_hz(3.0))])
        step = float(ROM.om_from_hz(0.5))
        b = continuation(problem, br.x0[start], br.params[start], "om_e", _shooting(),
                         ContinuationOptions(ds=step, ds_max=0.05, max_dpar=step, direction=int(-side),
                                             par_min=lo * (1 - 1e-12), par_max=hi * (1 + 1e-12), max_steps=200))
        folds = b.points_of("fold")
        assert len(folds) == 1
        # both locate the fold to 1e-10 in the parameter (measured agreement ~1e-13)
        assert float(ROM.hz_from_om(folds[0].par)) == pytest.approx(f_fold, rel=1e-9)
        np.testing.assert_allclose(folds[0].xmax[:2], sp.xmax[:2], atol=1e-8)
        np.testing.assert_allclose(folds[0].xmin[:2], sp.xmin[:2], atol=1e-8)


@pytest.mark.slow
def test_both_stable_branches_against_brute_force_integration(curve_1v):
    """Slow (long ROM integrations; the continuation itself is checked against shooting in the
    default tests of this file). Inside the bistable band, long ROM integrations reproduce both stable orbits of the branch
    (<= 1e-6): the lower one from the linear response, the upper one by stepping down
    from 34700 Hz, just above the band where only the upper orbit exists."""
    br = curve_1v.branch
    lo, hi = sorted(sp["freq_hz"] for sp in curve_1v.folds())
    f = ROM.hz_from_om(br.par)
    inside = [k for k in range(len(br)) if br.stable[k] and lo < f[k] < hi]
    k_low = min(inside, key=lambda k: br.xmax[k, 1])
    k_up = max(inside, key=lambda k: br.xmax[k, 1])
    opts = SimulationOptions(tol=1e-10)
    low = simulate_steady(ROM, float(f[k_low]), v_ac_v=1.0, options=opts)
    pre = simulate_steady(ROM, hi + 15.0, v_ac_v=1.0, options=opts)
    up = simulate_steady(ROM, float(f[k_up]), v_ac_v=1.0, x0=pre.state, options=opts)
    assert low.outcome == up.outcome == "steady"
    assert up.q_max - low.q_max > 0.05  # genuinely the two different orbits
    for sim, k in ((low, k_low), (up, k_up)):
        for i, key in enumerate(("p", "q")):
            # steady-state tolerance 1e-10 of the amplitude; extrema by root-finding on dense output
            assert getattr(sim, f"{key}_max") == pytest.approx(br.xmax[k, i], abs=1e-6)
            assert getattr(sim, f"{key}_min") == pytest.approx(br.xmin[k, i], abs=1e-6)


def test_small_drive_matches_linear_response():
    # v_ac = 1 mV: the FRC is the linear response about the static state to ~1e-5 relative
    c = frequency_response(ROM, 1e-3, FrcOptions(freq_min_hz=34_700.0, freq_max_hz=35_000.0))
    for pt in c.points[:: max(1, len(c.points) // 8)]:
        x = linear_response_state(ROM, ROM.par(pt.freq_hz, 1e-3))
        st_q = 0.5 * (pt.q_max + pt.q_min)
        amp = np.hypot(x[1] - st_q, x[3] / ROM.om_from_hz(pt.freq_hz))
        assert 0.5 * (pt.q_max - pt.q_min) == pytest.approx(amp, rel=2e-4)  # O(amplitude) nonlinearity


def test_pullin_stops_the_branch_with_a_reason():
    # 1.1 V: beyond fold 1 the unstable branch runs off toward the gap (no upper fold); a tight
    # gap limit stops it with the reason instead of a silent end
    c = frequency_response(ROM, 1.1, FrcOptions(freq_min_hz=33_500.0, gap_limit=0.6))
    assert c.stop_reason.startswith("pull-in")
    assert "0.6 g" in c.stop_reason
