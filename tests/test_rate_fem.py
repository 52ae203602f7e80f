"""The ROM's rate response against FEM periodic orbits at three rates per drive level."""

import pytest

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.rate import RateOptions, rate_response
from gyroval.validation.checks.rate import fem_rate_checks

P = DeviceParams()

# Tolerances (4 elements, 600 steps per period, default drive frequency 34 855.03 Hz):
# * FEM residual: the orbits stop at ||P(x) - x|| <= 1e-8 ||x|| (measured 3e-10 .. 9e-9); with
#   the leading multiplier 0.984 (Q = 200) that moves an orbit by <= 1e-8 / 0.016 ~ 6e-7 of the
#   state, below 1e-5 of the sense amplitude: not what limits the comparison.
# * sense: the 4-element mesh raises both first frequencies by 1.6e-6 (0.056 Hz), which detunes
#   the sense mode (33 Hz below the drive, half-bandwidth 87 Hz) against the fixed drive
#   frequency: d ln|H_s|/df = 3.8e-3 /Hz gives +2.1e-4 (measured +2.0e-4 .. +2.4e-4 at 0.1 V;
#   at 8 elements -0.9e-5 .. +4.6e-5, scale factor +3.8e-5); at 1 V +3.9e-4 .. +4.4e-4. Bound 1e-3.
# * drive: at resonance the amplitude is flat in frequency; measured <= 3.5e-5 (0.1 V) and
#   <= 5.9e-5 (1 V): bound 2e-4.
SENSE_TOL, DRIVE_TOL = 1e-3, 2e-4


def _check(v_ac: float) -> dict:
    rate = rate_response(GyroscopeROM(P), RateOptions(omega_max_rad_s=100.0, v_ac_v=v_ac))
    return fem_rate_checks(P, rate, n_rates=3, n_elements=4)


def _assert_agree(c: dict) -> None:
    assert len(c["rates"]) == 3
    assert max(r["omega_rad_s"] for r in c["rates"]) == pytest.approx(100.0, rel=1e-12)
    for r in c["rates"]:
        assert r["outcome"] == "converged" and r["residual"] <= 1e-8
        assert abs(r["sense_rel_diff"]) < SENSE_TOL and abs(r["drive_rel_diff"]) < DRIVE_TOL
        assert r["fem_stable"] and r["rom_stable"]
    assert abs(c["scale_factor_rel_diff"]) < SENSE_TOL


def test_rate_response_against_fem_orbits_at_0p1_v():
    _assert_agree(_check(0.1))


@pytest.mark.slow
def test_rate_response_against_fem_orbits_at_1_v():
    _assert_agree(_check(1.0))
