"""The ROM's parameter vector: spin Om and the two electrode biases as parameters (R5)."""

import numpy as np
import pytest

from gyroval.rom.device import OperatingPoint
from gyroval.rom.errors import UsageError
from gyroval.rom.model import PAR_INDEX, PAR_NAMES, GyroscopeROM
from gyroval.rom.params import DeviceParams

ROM1 = GyroscopeROM(DeviceParams())
ROM3 = GyroscopeROM(DeviceParams(), n_modes=3)


def _fd(fun, x, h):
    cols = []
    for i in range(len(x)):
        dx = np.zeros_like(x)
        dx[i] = h
        cols.append((fun(x + dx) - fun(x - dx)) / (2 * h))
    return np.array(cols).T


def test_par_names_and_indices_are_public():
    # other modules continue in these by name; the order is the documented one
    assert PAR_NAMES == ("om_e", "v_ac", "v_dc", "om", "dv_sense", "dv_drive")
    assert [PAR_INDEX[n] for n in PAR_NAMES] == list(range(6))


@pytest.mark.parametrize("rom", [ROM1, ROM3], ids=["N1", "N3"])
@pytest.mark.parametrize("t", [0.0, 0.37, 5.1])
def test_jacobians_at_unequal_biases_and_other_spin(rom, t):
    # Om 300x the device's (centrifugal and gyroscopic terms visible), sense 12 V, drive 8.5 V
    rng = np.random.default_rng(3)
    x = 0.1 * rng.standard_normal(rom.state_size)
    par = rom.par_at(35_000.0, OperatingPoint(v_dc_sense_v=12.0, v_dc_drive_v=8.5, v_ac_v=0.8, omega_rad_s=3e4))
    # central differences at h = 1e-6: truncation ~h^2 |f'''|, rounding ~1e-16 |f| / h, both
    # < 1e-8 of each Jacobian's largest entry, plus the rounding floor 1e-9 max|f| (> eps |f| / h)
    floor = 1e-9 * np.max(np.abs(rom.rhs(t, x, par)))
    def check(analytic, fd):
        np.testing.assert_allclose(analytic, fd, rtol=0, atol=1e-8 * np.max(np.abs(fd)) + floor)
    check(rom.jac_x(t, x, par), _fd(lambda y: rom.rhs(t, y, par), x, 1e-6))
    jp = rom.jac_par(t, x, par)
    check(jp, _fd(lambda pp: rom.rhs(t, x, pp), par, 1e-6))
    check(rom.jac_t(t, x, par), (rom.rhs(t + 1e-6, x, par) - rom.rhs(t - 1e-6, x, par)) / 2e-6)
    # each new column is exercised: spin (Om terms) and both biases act
    for j in (3, 4, 5):
        assert np.max(np.abs(jp[:, j])) > 1e-6 * np.max(np.abs(jp))
    # stacked evaluation (collocation) gives the same columns
    ts = np.array([t, t + 0.1])
    xs = np.stack([x, 1.1 * x], axis=1)
    np.testing.assert_allclose(rom.jac_par(ts, xs, par)[:, :, 0], rom.jac_par(t, x, par), rtol=1e-14, atol=1e-18)


def test_a_parameter_vector_of_another_length_is_refused():
    x = np.array([0.12, -0.31, 0.05, -0.2])
    for par in (ROM1.par(35_000.0, 0.8)[:3], np.zeros(7)):
        with pytest.raises(UsageError, match="par has"):
            ROM1.rhs(0.0, x, par)


@pytest.mark.parametrize("rom", [ROM1, ROM3], ids=["N1", "N3"])
def test_spin_in_par_matches_a_rom_built_at_that_spin(rom):
    # second method: at_operating_point rebuilds the system matrices at Om (K - Om^2 S, C - Om Gy)
    x = 0.1 * np.random.default_rng(5).standard_normal(rom.state_size)
    other = rom.at_operating_point(omega_rad_s=2e4)
    par = rom.par_at(35_000.0, OperatingPoint(10.0, v_ac_v=0.8, omega_rad_s=2e4))
    ref = other.rhs(0.3, x, other.par(35_000.0, 0.8))
    np.testing.assert_allclose(rom.rhs(0.3, x, par), ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))


def test_each_bias_loads_its_own_electrode():
    # N = 1 (diagonal mass): the sense force sits in the p row only, the drive force in the q row,
    # so (V_s, V_d) gives the p row of a common bias V_s and the q row of a common bias V_d
    x = np.array([0.05, 0.08, 0.0, 0.0])
    par = ROM1.par_at(35_000.0, OperatingPoint(v_dc_sense_v=14.0, v_dc_drive_v=6.0, v_ac_v=0.3,
                                               omega_rad_s=ROM1.params.omega_rad_s))
    f = ROM1.rhs(0.2, x, par)
    assert f[2] == pytest.approx(ROM1.rhs(0.2, x, ROM1.at_operating_point(v_dc_v=14.0).par(35_000.0, 0.3))[2], rel=1e-14)
    assert f[3] == pytest.approx(ROM1.rhs(0.2, x, ROM1.at_operating_point(v_dc_v=6.0).par(35_000.0, 0.3))[3], rel=1e-14)
    assert f[2] != pytest.approx(ROM1.rhs(0.2, x, ROM1.par(35_000.0, 0.3))[2], rel=1e-6)
