"""The AUTO-07p system generated from the ROM's matrices equals the ROM's own right-hand side
(no hand-typed second copy of the model)."""

import numpy as np
import pytest

pytest.importorskip("sympy")

from gyroval.rom.model import GyroscopeROM  # noqa: E402
from gyroval.rom.params import DeviceParams  # noqa: E402
from gyroval.validation.adapters.gyroscope_auto import auto_system, coordinate_names  # noqa: E402


@pytest.mark.parametrize("n_modes", [1, 2, 3])
def test_generated_equations_equal_the_rom(n_modes):
    # same constants, different association of the sums: rounding, 1e-13 of the largest term
    rom = GyroscopeROM(DeviceParams(), n_modes=n_modes)
    system = auto_system(rom, 1.0)
    assert system.state_names == tuple(coordinate_names(n_modes)) and system.n == rom.state_size
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = np.concatenate([[0.1, 0.2], rng.uniform(-0.004, 0.004, 2 * n_modes - 2),
                            rng.uniform(-0.5, 0.5, 2 * n_modes)])
        t = rng.uniform(0, 5)
        par = rom.par(34_700.0, 1.0)
        p = system.params(om_e=par[0], v_ac=par[1], v_dc=par[2])
        want = rom.rhs(t, x, par)
        scale = np.max(np.abs(rom.system.acc_disp)) * np.max(np.abs(x))
        np.testing.assert_allclose(system.f(t, x, p), want, rtol=0, atol=1e-13 * scale)
