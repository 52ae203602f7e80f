"""N = 1 of the N-mode ROM against the single-mode ROM's numbers recorded before the change
(tests/data/single_mode_reference.json, written by tests/data/record_single_mode_reference.py
with the code of commit b1b8f65): coefficients, right-hand side and Jacobians, frequencies,
statics, a transient and the 1 V FRC folds, on the default and a second device."""

import json
from pathlib import Path

import numpy as np
import pytest

from gyroval.rom.frc import FrcOptions, frequency_response
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, simulate_steady
from gyroval.rom.statics import static_equilibrium

REF = json.loads((Path(__file__).parent / "data" / "single_mode_reference.json").read_text())
DEVICES = {"default": DeviceParams(),
           "second": DeviceParams(tip_length_m=80e-6, tip_width_m=30e-6, eccentricity_m=40e-6, omega_rad_s=300.0)}
X = np.array([0.05, -0.03, 0.2, -0.1])
# The same formulas in a different arrangement (matrices, M^-1 products): rounding only, ~1e-16
# relative; the bound for "identical" is 1e-12.
RTOL = 1e-12


@pytest.mark.parametrize("name", DEVICES)
def test_coefficients_and_operators_identical(name):
    ref, rom = REF[name], GyroscopeROM(DEVICES[name], n_modes=1)
    for key, value in ref["coeffs"].items():
        assert getattr(rom.coeffs, key) == pytest.approx(value, rel=RTOL, abs=0), key
    par = rom.par(34_700.0, 1.0)
    for key in ("rhs", "jac_x", "jac_par", "jac_t"):
        want = np.array(ref[key])
        got = getattr(rom, key)(1.3, X, par)
        if key == "jac_par":  # recorded with par = (om_e, v_ac, v_dc); Om and the bias offsets came later
            got = got[:, :want.shape[1]]
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * np.max(np.abs(want)), err_msg=key)


@pytest.mark.parametrize("name", DEVICES)
def test_frequencies_and_statics_identical(name):
    ref, rom = REF[name], GyroscopeROM(DEVICES[name], n_modes=1)
    for key, value in linear_frequencies(DEVICES[name], rom).items():
        assert value == pytest.approx(ref["frequencies"][key], rel=RTOL), key
    for v, want in ref["static"].items():
        st = static_equilibrium(rom.at_operating_point(v_dc_v=float(v)))
        assert st.has_equilibrium == want["has_equilibrium"]
        assert st.pullin_voltage_v == pytest.approx(want["pullin_voltage_v"], rel=RTOL)
        got = {"sense_deflection_m": st.sense.deflection_m, "drive_deflection_m": st.drive.deflection_m,
               "sense_coordinate": st.sense.coordinate, "drive_coordinate": st.drive.coordinate}
        for key, value in got.items():
            if want[key] is None or np.isnan(want[key]):
                assert np.isnan(value), key
            else:
                assert value == pytest.approx(want[key], rel=RTOL, abs=0), (v, key)


def test_transient_identical():
    # 969 periods of DOP853 at rtol 1e-10: rounding-level differences in the right-hand side
    # are amplified by the integrator's step control only to ~1e-12 of the extrema (measured)
    ref = REF["default"]["simulate"]
    res = simulate_steady(GyroscopeROM(DEVICES["default"]), 34_600.0, 1.0, options=SimulationOptions(max_periods=3000))
    assert res.outcome == ref["outcome"] and res.periods == ref["periods"]
    for key in ("p_max", "p_min", "q_max", "q_min"):
        assert getattr(res, key) == pytest.approx(ref[key], rel=1e-10), key


def test_frc_folds_identical():
    # FRC folds to 1e-10 (the same engine on the same equations; Newton-converged folds)
    curve = frequency_response(GyroscopeROM(DEVICES["default"]), 1.0,
                               FrcOptions(freq_min_hz=34_550.0, freq_max_hz=34_760.0))
    want = REF["default"]["frc_1v_folds"]
    assert len(curve.folds()) == len(want) == 2
    assert len(curve.points) == REF["default"]["frc_1v_points"]
    for sp, w in zip(curve.folds(), want):
        assert sp["freq_hz"] == pytest.approx(w["freq_hz"], rel=1e-10)
        for key in ("p_max", "q_max", "q_min"):
            assert sp[key] == pytest.approx(w[key], rel=1e-10), key
