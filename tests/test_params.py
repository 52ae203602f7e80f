"""DeviceParams: seed Table 1 defaults, TOML round trip, validation messages."""

import math

import pytest

from gyroval.rom.params import DeviceParams, ParameterError, default_params, load_params


def test_defaults_are_seed_table1_and_operating_point():
    p = default_params()
    # Table 1 of the seed, converted to SI by hand (not read from our TOML).
    table1 = dict(beam_length_m=300e-6, beam_width_m=5e-6, beam_thickness_m=5e-6, tip_length_m=50e-6,
                  tip_width_m=20e-6, tip_thickness_m=5e-6, electrode_height_m=5e-6, gap_m=2e-6,
                  eccentricity_m=25e-6, youngs_modulus_pa=160e9, density_kg_m3=2330.0,
                  permittivity_f_m=8.854e-12)
    for name, value in table1.items():
        assert getattr(p, name) == pytest.approx(value, rel=1e-15), name
    assert (p.v_dc_v, p.omega_rad_s, p.quality_factor, p.v_ac_v) == (10.0, 100.0, 200.0, 0.1)
    assert p == DeviceParams()  # shipped TOML and the dataclass defaults agree


def test_derived_quantities():
    p = DeviceParams()
    assert p.tip_mass_kg == pytest.approx(2330 * 50e-6 * 20e-6 * 5e-6, rel=1e-15)
    m = p.tip_mass_kg
    j11, j22, j33 = p.tip_inertia_kg_m2
    assert j11 == pytest.approx(m * (20e-6**2 + 5e-6**2) / 12, rel=1e-15)
    assert j22 == pytest.approx(m * (50e-6**2 + 5e-6**2) / 12, rel=1e-15)
    assert j33 == pytest.approx(m * (50e-6**2 + 20e-6**2) / 12, rel=1e-15)
    assert p.electrode_area_m2 == pytest.approx(25e-6 * 5e-6, rel=1e-15)


def test_toml_round_trip(tmp_path):
    p = DeviceParams().replace(gap_m=3e-6, v_dc_v=12.5, rotary_inertia=False)
    f = tmp_path / "dev.toml"
    f.write_text(p.to_toml())
    assert load_params(f) == p
    assert load_params(f, v_ac_v=0.7).v_ac_v == 0.7


@pytest.mark.parametrize("field,value,fragment", [
    ("gap_m", 0.0, "gap_m = 0.0: out of range, allowed (0.0, inf)"),
    ("beam_length_m", -1e-6, "beam_length_m = -1e-06: out of range"),
    ("eccentricity_m", -1e-9, "allowed [0.0, inf)"),
    ("quality_factor", math.nan, "quality_factor = nan: must be finite"),
    ("v_dc_v", math.inf, "v_dc_v = inf: must be finite"),
    ("density_kg_m3", "heavy", "must be a real number"),
    ("rotary_inertia", 1, "must be true or false"),
])
def test_bad_values_name_field_value_and_range(field, value, fragment):
    with pytest.raises(ParameterError, match=None) as err:
        DeviceParams().replace(**{field: value})
    assert fragment in str(err.value)


def test_eccentricity_zero_allowed():
    assert DeviceParams(eccentricity_m=0.0).eccentricity_m == 0.0


def test_unknown_toml_key_suggests_closest(tmp_path):
    f = tmp_path / "dev.toml"
    f.write_text("[device]\ngap = 2e-6\n")
    with pytest.raises(ParameterError, match="unknown parameter 'gap'; did you mean 'gap_m'"):
        load_params(f)


def test_bad_toml_structure(tmp_path):
    f = tmp_path / "dev.toml"
    f.write_text("gap_m = 2e-6\n")
    with pytest.raises(ParameterError, match=r"one table \[device\]"):
        load_params(f)
    f.write_text("[device\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_params(f)
