"""Mode matching by electrostatic tuning (rom.tune, `gyroval tune`) against the exact identities
of the 2-DOF ROM and the FEM's eigen solve."""

import json
import math

import pytest

from gyroval.rom.errors import UsageError
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.tune import frequencies_at, tune
from gyroval.validation.cli import main
from gyroval.validation.checks.tune import fem_matching_check

ROM0 = GyroscopeROM(DeviceParams(omega_rad_s=0.0))


@pytest.mark.parametrize("sweep", ["drive", "sense"])
def test_matched_at_rest_and_the_stiffer_drive_needs_the_larger_bias(sweep):
    # at the root both first frequencies are equal (Brent to 1e-9 V: ~7e-8 Hz at 70 Hz/V); the
    # drive is 8.6 Hz stiffer at equal biases, so it needs more than V_DC = 10 V (measured
    # 10.1194 V) or the sense less (9.8790 V)
    r = tune(ROM0, sweep)
    f = frequencies_at(ROM0, sweep, r.matching_vdc_v)
    assert f["drive_hz"] == pytest.approx(f["sense_hz"], abs=1e-6)
    assert (r.matching_vdc_v > 10.0) == (sweep == "drive") and r.min_split_hz == 0.0
    assert r.points[0].split_hz * r.points[-1].split_hz < 0   # the sweep crosses the match


def test_min_split_when_spinning_is_the_gyroscopic_closed_form():
    # (w_hi - w_lo)^2 = (w_s - w_d)^2 + (G Om)^2 / (m_p m_q) for the 2-DOF ROM (F1): the smallest
    # split is G Om / sqrt(m_p m_q), at the crossing of the uncoupled frequencies (measured
    # 31.8213 Hz at 100 rad/s); bound 1e-8 (the bounded minimiser's x-tolerance enters squared)
    rom = GyroscopeROM(DeviceParams())
    r = tune(rom, "drive")
    c = rom.coeffs
    exact = c.gyro * c.omega / math.sqrt(c.m_p * c.m_q) / (2 * math.pi * rom.kappa_s)
    assert r.min_split_hz == pytest.approx(exact, rel=1e-8)
    # spin softening moves the match by -5e-7 V against rest (centrifugal, ~Omega^2)
    assert r.matching_vdc_v == pytest.approx(tune(ROM0, "drive").matching_vdc_v, abs=1e-5)


def test_matching_bias_rom_against_fem():
    # within 0.1 %. FEM (8 elements) eigen at Omega = 0 with a bias per
    # electrode: measured -1.6e-6 (sense sweep +1.6e-6): the ROM's and FEM's first frequencies
    # differ by ~1e-6 in each plane, nearly alike; bound 2e-5 (a 0.7 mHz split change)
    c = fem_matching_check(DeviceParams(), "drive", 8)
    assert c["rel_diff"] == pytest.approx(0.0, abs=2e-5)
    assert c["fem_matching_vdc_v"] > 10.0


def test_sweep_into_pull_in_is_an_outcome():
    r = tune(ROM0, "drive", 30.0, 45.0)
    assert math.isnan(r.matching_vdc_v) and "pull-in" in r.message and "do not cross" in r.message
    assert r.points and max(p.vdc_drive_v for p in r.points) < 39.6   # drive pull-in 39.547 V


def test_bad_input_names_the_field():
    with pytest.raises(UsageError, match="--sweep"):
        tune(ROM0, "both")
    with pytest.raises(UsageError, match="--vdc-from"):
        tune(ROM0, "drive", 12.0, 11.0)


def test_cli_tune_json_keys(tmp_path, capsys):
    assert main(["tune", "--omega", "0", "--out", str(tmp_path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["matching_vdc_v"] == pytest.approx(tune(ROM0, "drive").matching_vdc_v, rel=1e-12)
    assert d["min_split_hz"] == 0.0
    for key in ("vdc_sense_v", "vdc_drive_v", "sense_hz", "drive_hz", "split_hz"):
        assert key in d["points"][0]
    assert (tmp_path / "tune.png").stat().st_size > 0


@pytest.mark.slow
def test_smallest_split_when_spinning_rom_against_fem_ringdown():
    # 100 rad/s, the ROM's matching biases: FEM ring-down (4 elements, 150 periods) natural
    # frequencies; measured split -1.4e-4 (-4.3 mHz: 1.2e-7 of the frequencies, the ring-down
    # fit's level; each frequency -1.3e-6 as at equal biases); bound 1e-3 of the 31.8 Hz split
    from gyroval.fem.settings import Quiet
    from gyroval.validation.checks.tune import fem_split_check

    with Quiet():
        c = fem_split_check(DeviceParams(), "drive", 4)
    assert c["fit_quality"] == "ok"
    assert c["split_rel_diff"] == pytest.approx(0.0, abs=1e-3)
    for f, g in zip(c["fem_hz"], c["rom_hz"]):
        assert f == pytest.approx(g, rel=5e-6)
