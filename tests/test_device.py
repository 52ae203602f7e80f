"""Device and OperatingPoint: validation, the legacy DeviceParams view, both TOML formats."""

import dataclasses
import math
import random
from dataclasses import fields

import pytest

from gyroval.rom.device import Device, OperatingPoint, physical_range_text
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.statics import static_equilibrium
from gyroval.rom.params import (DeviceParams, ParameterError, check_derived, default_params, device_toml,
                                load_device, load_params)


def test_operating_point_one_bias_or_two():
    op = OperatingPoint(12.0, v_ac_v=0.5, omega_rad_s=0.0)
    assert (op.v_dc_sense_v, op.v_dc_drive_v, op.v_dc_v) == (12.0, 12.0, 12.0)
    split = OperatingPoint(v_dc_sense_v=12.0, v_dc_drive_v=8)
    assert (split.v_dc_sense_v, split.v_dc_drive_v) == (12.0, 8.0) and not split.equal_biases
    assert isinstance(split.v_dc_drive_v, float)  # TOML integer stored as float
    with pytest.raises(ParameterError, match="no single V_DC"):
        split.v_dc_v
    assert OperatingPoint() == OperatingPoint(10.0, v_ac_v=0.1, omega_rad_s=100.0)  # gyroval's default
    assert split.replace(v_dc_v=5.0).equal_biases and split.replace(v_ac_v=1.0).v_dc_drive_v == 8.0


@pytest.mark.parametrize("kwargs, match", [
    ({"v_dc_v": 10.0, "v_dc_sense_v": 12.0}, "give one bias for both electrodes or the two"),
    ({"v_dc_sense_v": 12.0}, "give both electrode biases"),
    ({"v_ac_v": float("nan")}, r"v_ac_v = nan: must be finite"),
    ({"omega_rad_s": "100"}, "omega_rad_s = '100': must be a real number"),
])
def test_operating_point_errors_name_field_and_value(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        OperatingPoint(**kwargs)


def test_device_is_frozen_and_validated():
    d = Device()
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.gap_m = 1e-6
    with pytest.raises(ParameterError, match=r"gap_m = -1e-06: out of range, allowed \(0.0, inf\)"):
        Device(gap_m=-1e-6)
    with pytest.raises(ParameterError, match="eccentricity_m"):
        Device(eccentricity_m=60e-6)  # beyond the 50 um tip body
    with pytest.raises(ParameterError, match="unknown parameter 'v_dc_v'"):
        d.replace(v_dc_v=3.0)  # an operating-point key is not a device field


def test_legacy_view_splits_and_joins():
    p = DeviceParams(gap_m=3e-6, v_dc_v=7.0, v_ac_v=0.2, omega_rad_s=50.0, quality_factor=300.0)
    assert p.device == Device(gap_m=3e-6, quality_factor=300.0)
    assert p.operating == OperatingPoint(7.0, v_ac_v=0.2, omega_rad_s=50.0)
    assert DeviceParams.from_parts(p.device, p.operating) == p
    assert p.tip_mass_kg == p.device.tip_mass_kg  # derived quantities shared
    assert list(p.to_dict())[12:15] == ["v_dc_v", "v_ac_v", "omega_rad_s"]  # the historical key order
    # two biases: the combined view holds both (v_dc_v the sense one; tests/test_bias_everywhere.py)
    two = DeviceParams.from_parts(p.device, OperatingPoint(v_dc_sense_v=1.0, v_dc_drive_v=2.0))
    assert (two.v_dc_v, two.v_dc_drive_v) == (1.0, 2.0) and two.operating.v_dc_drive_v == 2.0


def test_two_table_file_and_todays_single_table_file_load_the_same(tmp_path):
    old = tmp_path / "old.toml"
    old.write_text(default_params().to_toml())  # today's format: one [device] table
    new = tmp_path / "new.toml"
    dev, op = default_params().device, default_params().operating
    new.write_text(device_toml(dev, op))
    assert "[operating]" in new.read_text()
    assert load_device(old) == load_device(new) == (dev, op)
    assert load_params(new) == load_params(old) == default_params()
    # overrides reach the right part; v_dc_v replaces both electrode biases
    split = tmp_path / "split.toml"
    split.write_text(device_toml(dev, OperatingPoint(v_dc_sense_v=12.0, v_dc_drive_v=8.0)))
    d2, op2 = load_device(split, quality_factor=100.0, v_ac_v=0.3)
    assert d2.quality_factor == 100.0 and (op2.v_dc_sense_v, op2.v_dc_drive_v, op2.v_ac_v) == (12.0, 8.0, 0.3)
    assert load_device(split, v_dc_v=5.0)[1] == OperatingPoint(5.0, v_ac_v=0.1, omega_rad_s=100.0)
    assert (load_params(split).v_dc_v, load_params(split).v_dc_drive_v) == (12.0, 8.0)


def test_operating_key_in_both_tables_is_a_clear_error(tmp_path):
    f = tmp_path / "both.toml"
    f.write_text("[device]\ngap_m = 2e-6\nv_dc_v = 10.0\n[operating]\nv_dc_v = 12.0\n")
    with pytest.raises(ParameterError, match=r"'v_dc_v' given in both \[device\] and \[operating\]"):
        load_device(f)
    f.write_text("[device]\nomega_rad_s = 5.0\n[operating]\nv_dc_v = 12.0\n")
    with pytest.raises(ParameterError, match=r"operating-point key 'omega_rad_s' in \[device\]"):
        load_params(f)
    f.write_text("[device]\n[operating]\nv_dc = 12.0\n")
    with pytest.raises(ParameterError, match="unknown parameter 'v_dc'; did you mean 'v_dc_v'"):
        load_device(f)


PHYSICAL = {f.name: f.metadata for f in fields(Device) if f.metadata.get("physical")}


@pytest.mark.parametrize("line, key, value", [
    ("beam_length_m = 1e300", "beam_length_m", "1e+300"),       # OverflowError in the modes before
    ("youngs_modulus_pa = 1e-300", "youngs_modulus_pa", "1e-300"),  # ZeroDivisionError before
    ("density_kg_m3 = 1e-300", "density_kg_m3", "1e-300"),      # null frequencies, exit 0 before
    ("eccentricity_m = 0.0", "eccentricity_m", "0.0"),           # no electrode area: null pull-in
])
def test_a_file_describes_a_physical_device(tmp_path, line, key, value):
    f = tmp_path / "dev.toml"
    f.write_text(f"[device]\n{line}\n")
    with pytest.raises(ParameterError) as err:
        load_device(f)
    # one line naming the key, the value and the range with its reason (the field's metadata)
    assert str(err.value) == (f"{key} = {value} in '{f}': out of range, allowed "
                              f"{physical_range_text(PHYSICAL[key])}")
    assert "\n" not in str(err.value)


def test_every_physical_range_holds_the_default_device_and_code_may_build_limits():
    d = Device()
    for name, meta in PHYSICAL.items():
        lo, hi, why = meta["physical"]
        assert lo <= getattr(d, name) <= hi and why, name
    # the bare-beam limit (tests/test_modes.py) is outside the physical ranges but buildable
    assert Device(tip_length_m=1e-15, eccentricity_m=0.0, rotary_inertia=False).tip_length_m == 1e-15


def test_devices_in_range_are_refused_or_give_finite_models():
    """Corners of the physical box (each field at an end of its range, 30 % at a log-uniform
    value between), 25 seeded: a combination check_derived lets through gives a ROM whose
    frequencies, pull-in voltage, kappa and nu are finite and positive; measured: 63 of 400
    corners refused (a tip body up to 1e18 times the beam's mass: no mode with a moving end)."""
    rng = random.Random(2)
    refused = 0
    for _ in range(25):
        kw = {k: (m["physical"][rng.random() < 0.5] if rng.random() < 0.7
                  else math.exp(rng.uniform(math.log(m["physical"][0]), math.log(m["physical"][1]))))
              for k, m in PHYSICAL.items()}
        kw["eccentricity_m"] = min(kw["eccentricity_m"], kw["tip_length_m"])
        try:
            check_derived(Device(**kw))
        except ParameterError as exc:
            assert "not a physical device" in str(exc)
            refused += 1
            continue
        p = DeviceParams(**kw, v_dc_v=0.0, omega_rad_s=0.0)
        rom = GyroscopeROM(p)
        f = linear_frequencies(p, rom)
        vals = [f["sense_hz"], f["drive_hz"], static_equilibrium(rom).pullin_voltage_v, rom.kappa_s, rom.coeffs.nu]
        assert all(math.isfinite(v) and v > 0 for v in vals), kw
    assert 0 < refused < 25
