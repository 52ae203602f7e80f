"""fem.units: scaled (um, us, ng) units and SI conversions."""

import math

import pytest

from gyroval.fem import units as U


def test_derived_units_follow_from_base_units():
    # force = mass length / time^2, etc.; exact powers of ten, compared to 1e-15 relative
    assert math.isclose(U.FORCE_N, U.MASS_KG * U.LENGTH_M / U.TIME_S**2, rel_tol=1e-15)
    assert math.isclose(U.PRESSURE_PA, U.FORCE_N / U.LENGTH_M**2, rel_tol=1e-15)
    assert math.isclose(U.DENSITY_KG_M3, U.MASS_KG / U.LENGTH_M**3, rel_tol=1e-15)
    assert math.isclose(U.FORCE_N, 1e-6, rel_tol=1e-15)


def test_round_trip_and_device_magnitudes():
    # the device's values become O(1e-3 .. 1e5) numbers in model units
    assert U.to_model(300e-6, "length") == pytest.approx(300.0, rel=1e-15)
    assert U.to_model(160e9, "pressure") == pytest.approx(1.6e5, rel=1e-15)
    assert U.to_model(2330.0, "density") == pytest.approx(2.33e-3, rel=1e-15)
    assert U.to_si(U.to_model(1.234e-8, "force"), "force") == pytest.approx(1.234e-8, rel=1e-15)
    # eps0 V^2 is a force: 8.854e-12 F/m -> 8.854e-6 uN/V^2
    assert U.to_model(8.854e-12, "permittivity") == pytest.approx(8.854e-6, rel=1e-15)


def test_unknown_dimension_is_named():
    with pytest.raises(ValueError, match="unknown dimension 'lenght'"):
        U.to_model(1.0, "lenght")
