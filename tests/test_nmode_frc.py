"""Continuation of the N = 2 ROM (state size 8) against brute-force integration of the same ROM."""

import pytest

from gyroval.rom.frc import FrcOptions, frequency_response
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, simulate_steady

ROM2 = GyroscopeROM(DeviceParams(), n_modes=2)


@pytest.fixture(scope="module")
def curve_2modes():
    return frequency_response(ROM2, 1.0, FrcOptions(freq_min_hz=34_550.0, freq_max_hz=34_760.0))


def test_two_mode_curve_has_two_folds_near_the_single_mode_ones(curve_2modes):
    # the second mode softens the drive axis statically (CoM flexibility +4.8e-5 against N = 1):
    # the folds move by < 1 Hz (measured -0.10 Hz and -0.37 Hz from 34683.14 / 34647.26 Hz)
    lo, hi = sorted(sp["freq_hz"] for sp in curve_2modes.folds())
    assert len(curve_2modes.folds()) == 2
    assert -1.0 < lo - 34_647.259 < 0 and -1.0 < hi - 34_683.139 < 0


@pytest.mark.slow  # 320 s on one core: five transients of ~1000 periods of the 8-state ROM
def test_both_stable_branches_against_brute_force_integration(curve_2modes):
    """Two frequencies inside the bistable band on each stable branch: long integrations of the
    8-state ROM reproduce the continuation's extrema to 1e-6 of the gap (steady-state tolerance
    1e-9 of the amplitude, extrema by root-finding on the dense output). The lower orbits start
    from the linear response; the upper ones by stepping down from 34700 Hz, above the band."""
    br = curve_2modes.branch
    lo, hi = sorted(sp["freq_hz"] for sp in curve_2modes.folds())
    f = ROM2.hz_from_om(br.par)
    opts = SimulationOptions(tol=1e-9)
    targets = (lo + 0.3 * (hi - lo), lo + 0.7 * (hi - lo))
    stable = [k for k in range(len(br)) if br.stable[k] and lo < f[k] < hi]
    lower = {k for k in stable if br.xmax[k, 1] < 0.3}
    upper = set(stable) - lower
    x = simulate_steady(ROM2, hi + 15.0, v_ac_v=1.0, options=opts).state
    checks = []
    for ft in sorted(targets, reverse=True):              # step down along the upper branch
        k = min(upper, key=lambda k: abs(f[k] - ft))
        res = simulate_steady(ROM2, float(f[k]), v_ac_v=1.0, x0=x, options=opts)
        x = res.state
        checks.append((res, k))
    for ft in targets:
        k = min(lower, key=lambda k: abs(f[k] - ft))
        checks.append((simulate_steady(ROM2, float(f[k]), v_ac_v=1.0, options=opts), k))
    assert checks[0][0].q_max - checks[-1][0].q_max > 0.05   # genuinely two different orbits
    for res, k in checks:
        assert res.outcome == "steady"
        for i, key in enumerate(("p", "q")):
            assert getattr(res, f"{key}_max") == pytest.approx(br.xmax[k, i], abs=1e-6)
            assert getattr(res, f"{key}_min") == pytest.approx(br.xmin[k, i], abs=1e-6)
