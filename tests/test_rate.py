"""ROM rate response (rom.rate, `gyroval rate`): continuation in Omega against the closed-form
linear 2-DOF response, the fit definitions, usage errors and the CLI's JSON keys."""

import json

import numpy as np
import pytest

from gyroval.rom.errors import UsageError
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.continuation import ContinuationOptions
from gyroval.rom.rate import RateOptions, line_through_zero, nonlinearity_ppm, rate_response, sense_phase
from gyroval.rom.statics import static_equilibrium
from gyroval.validation.cli import main

ROM = GyroscopeROM(DeviceParams())


def closed_form(rom0: GyroscopeROM, freq_hz: float, v_ac: float, omega: float) -> tuple[complex, complex]:
    """Sense and drive CoM first harmonics (gap units) of (R1-R2) linearised about the statics:
    [H_p, -i w G Om; i w G Om, H_q] (P, Q) = (0, F), H = k_eff - w^2 m + i w c, F the drive
    force's first harmonic 2 nu psiZ V_DC v_ac / (1 - psiZ q0)^2."""
    rom = rom0.at_operating_point(omega_rad_s=omega)
    c, st = rom.coeffs, static_equilibrium(rom)
    p0, q0 = st.sense.coordinate, st.drive.coordinate
    kp, kq = rom.linear_stiffness(p0, q0, rom.params.v_dc_v, rom.params.v_dc_drive_v)
    w, g = float(rom.om_from_hz(freq_hz)), c.gyro * c.omega
    hp, hq = kp - w * w * c.m_p + 1j * w * c.c_p, kq - w * w * c.m_q + 1j * w * c.c_q
    f = 2 * c.nu * c.psi_com * rom.params.v_dc_v * v_ac / (1 - c.psi_com * q0) ** 2
    det = hp * hq - w * w * g * g
    return c.phi_com * 1j * w * g * f / det, c.psi_com * f * hp / det


@pytest.fixture(scope="module")
def linear_limit():
    return rate_response(ROM, RateOptions(omega_max_rad_s=1.0, v_ac_v=1e-4))


def test_linear_limit_scale_factor_matches_closed_form(linear_limit):
    # target 1e-8. At v_ac = 1e-4 V the orbit is linear to (amplitude)^2: the error
    # scales as v_ac^2 (measured -7.1e-11, -7.5e-9, -7.1e-7 at 1e-4, 1e-3, 1e-2 V), and the fit
    # through the same rates is applied to the closed form's amplitudes
    r = linear_limit
    om = r.array("omega_rad_s")
    cf = np.array([abs(closed_form(ROM, r.freq_hz, 1e-4, o)[0]) for o in om])
    assert r.scale_factor_per_rad_s == pytest.approx(line_through_zero(om[1:], cf[1:]), rel=1e-8)
    assert r.scale_factor_m_per_rad_s == pytest.approx(r.scale_factor_per_rad_s * ROM.params.gap_m, rel=1e-12)
    assert len(om) >= 20 and om[0] == 0.0 and om[-1] == pytest.approx(1.0, rel=1e-12)


def test_linear_limit_phase_and_drive_match_closed_form(linear_limit):
    # phase of sense against drive displacement: measured 1e-6 rad at the smallest rates, where
    # the sense amplitude (~1e-12 g) is 1e-9 of the static offset (round-off); 1e-5 rad
    r = linear_limit
    for pt in r.points[1:]:
        s, d = closed_form(ROM, r.freq_hz, 1e-4, pt.omega_rad_s)
        assert pt.sense_phase_rad == pytest.approx(np.angle(s / (d / abs(d))), abs=1e-5)
        assert pt.drive_amplitude_gap == pytest.approx(abs(d), rel=1e-8)   # measured 1.1e-10
    # the phase is defined where the orbit solve resolves the sense harmonic: above newton_tol
    # |z|_max (rom.rate); Omega = 0 (no sense forcing: round-off, 7e-19 here, 7e-16 g on another
    # machine's BLAS) lies below it, the first rate 1.6e-9 g (measured) far above it
    first, zero = r.points[1], r.points[0]
    floor = ContinuationOptions().newton_tol * max(abs(v) for v in (zero.p_max, zero.p_min, zero.q_max, zero.q_min))
    assert zero.omega_rad_s == 0.0 and zero.sense_amplitude_gap <= floor and np.isnan(zero.sense_phase_rad)
    assert first.sense_amplitude_gap > 100 * floor
    d = zero.drive_amplitude_gap
    assert np.isnan(sense_phase({"u_s": 7e-16 * np.exp(-1.07j), "u_d": d}, floor))   # the other machine's
    assert sense_phase({"u_s": 2 * floor * np.exp(-1.07j), "u_d": d}, floor) == pytest.approx(-1.07, abs=1e-12)


def test_default_drive_and_nonlinearity_at_operating_levels():
    # default frequency: the ROM's gyroscopic drive resonance at the operating point (V_DC 10 V,
    # Omega 100 rad/s); the gyroscopic coupling (split 8.6 -> 33 Hz over 0..100 rad/s) bends the
    # response: measured 1.06e4 ppm at 0.1 V over 0..100 rad/s, 1458 ppm at 1 V over 0..50 rad/s
    from gyroval.rom.frequencies import linear_frequencies
    r = rate_response(ROM, RateOptions(ROM.params.v_ac_v, omega_max_rad_s=100.0))
    assert r.freq_hz == pytest.approx(linear_frequencies(ROM.params, ROM)["drive_hz"], rel=1e-15)
    assert r.stop_reason == "parameter bound reached" and all(p.stable for p in r.points)
    assert 5e3 < r.nonlinearity_ppm < 2e4
    # the rate and quadrature parts are the CoM amplitude's components: their squares add up
    for p in r.points[1:]:
        assert np.hypot(p.sense_rate_part_m, p.sense_quadrature_part_m) == pytest.approx(p.sense_amplitude_m,
                                                                                        rel=1e-12)


def test_fit_definitions_by_hand():
    # slope (1 + 4.4) / 5 = 1.08; largest deviation 0.08 at Omega = 1, full scale 1.08 * 2
    om, amp = np.array([1.0, 2.0]), np.array([1.0, 2.2])
    k = line_through_zero(om, amp)
    assert k == pytest.approx(1.08, rel=1e-14)
    assert nonlinearity_ppm(om, amp, k) == pytest.approx(0.08 / 2.16 * 1e6, rel=1e-12)


@pytest.mark.parametrize("kw, needle", [({"omega_max_rad_s": -1.0}, "--omega-max"),
                                        ({"omega_max_rad_s": 10.0, "fit_max_rad_s": 20.0}, "--fit-max"),
                                        ({"freq_hz": 0.0}, "--freq-hz"), ({"v_ac_v": float("nan")}, "--vac")])
def test_bad_options_name_the_field(kw, needle):
    with pytest.raises(UsageError, match=needle):
        RateOptions(**({"v_ac_v": 0.1} | kw))


def test_cli_rate_json_keys_and_files(tmp_path, capsys):
    rc = main(["rate", "--omega-max", "20", "--out", str(tmp_path), "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("scale_factor_m_per_rad_s", "scale_factor_per_rad_s", "nonlinearity_ppm", "points"):
        assert key in d
    for key in ("omega_rad_s", "sense_amplitude_m", "sense_phase_rad", "drive_amplitude_m", "stable"):
        assert key in d["points"][1]
    # the same scale factor as the library call (the CLI adds nothing to the physics)
    r = rate_response(ROM, RateOptions(ROM.params.v_ac_v, omega_max_rad_s=20.0))
    assert d["scale_factor_m_per_rad_s"] == pytest.approx(r.scale_factor_m_per_rad_s, rel=1e-12)
    assert (tmp_path / "rate.png").stat().st_size > 0 and (tmp_path / "rate.csv").read_text().count("\n") > 20


def test_cli_rate_usage_errors(tmp_path, capsys):
    assert main(["rate", "--omega-max", "10", "--fit-max", "20", "--out", str(tmp_path)]) == 2
    assert "--fit-max" in capsys.readouterr().err
    assert main(["rate", "--modes", "9", "--out", str(tmp_path)]) == 2
    assert "--modes" in capsys.readouterr().err
