"""FEM electrostatic loads with a bias per electrode (sense: V_s; drive: V_d + v_ac cos)."""

import numpy as np
import pytest

from gyroval.fem.protocol_model import FemProtocolModel
from gyroval.fem.statics import static_equilibrium as fem_static
from gyroval.fem.transient import simulate as fem_transient
from gyroval.rom.device import OperatingPoint
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.statics import static_equilibrium as rom_static
from gyroval.rom.statics import static_equilibrium_at

DEVICE = DeviceParams(omega_rad_s=0.0)


def test_each_electrode_bias_loads_its_own_axis():
    # 2 elements. The planes are statically independent up to geometric coupling ~(w/L)^2 ~ 1e-8:
    # under (V_s, V_d) = (12, 6) V the sense deflection is the one under 12 V on both electrodes
    # and the drive deflection the one under 6 V (measured agreement 2e-8; bound 1e-6)
    split = fem_static(*DEVICE.replace(v_dc_v=12.0, v_dc_drive_v=6.0).parts, 2)
    at12 = fem_static(*DEVICE.replace(v_dc_v=12.0).parts, 2)
    at6 = fem_static(*DEVICE.replace(v_dc_v=6.0).parts, 2)
    assert split.has_equilibrium
    assert split.sense_deflection_m == pytest.approx(at12.sense_deflection_m, rel=1e-6)
    assert split.drive_deflection_m == pytest.approx(at6.drive_deflection_m, rel=1e-6)
    assert split.drive_deflection_m < 0.5 * split.sense_deflection_m  # (6/12)^2 of the load, softer
    # second model: the ROM with the same two biases, within the 2-element mesh error (2.3e-3)
    rom = rom_static(GyroscopeROM(DEVICE.replace(v_dc_v=12.0, v_dc_drive_v=6.0)))
    assert split.sense_deflection_m == pytest.approx(rom.sense.deflection_m, rel=5e-3)
    assert split.drive_deflection_m == pytest.approx(rom.drive.deflection_m, rel=5e-3)


def test_rom_statics_with_two_biases_solve_the_static_equations():
    # second method: the (R5) right-hand side at rest under par's two biases vanishes
    base = GyroscopeROM(DeviceParams(), n_modes=2)
    par = base.par_at(30_000.0, OperatingPoint(v_dc_sense_v=13.0, v_dc_drive_v=4.0, v_ac_v=0.0,
                                                 omega_rad_s=base.params.omega_rad_s))
    rom, st = static_equilibrium_at(base, par)
    x = np.concatenate([st.coordinates(), np.zeros(rom.n_dof)])
    acc = rom.rhs(0.0, x, par)[rom.n_dof:]
    scale = np.max(np.abs(rom.system.acc_disp @ st.coordinates()))
    assert np.max(np.abs(acc)) < 1e-12 * scale  # brentq to 1e-15 in u
    assert st.sense.deflection_m > 5 * st.drive.deflection_m  # (13/4)^2 ~ 10x the load


def test_undriven_fem_transient_settles_on_the_two_bias_static_state():
    # second method: v_ac = 0 at Q = 5 from rest (settles in ~30 periods) ends on the static state
    # the statics find under the same (12 V, 6 V); measured agreement 5e-10 (steady_rtol 1e-5 of
    # the 1e-3 floor on the mean: the rule of rom.steady)
    low_q = DEVICE.replace(quality_factor=5.0, v_dc_v=12.0, v_dc_drive_v=6.0, v_ac_v=0.0)
    tr = fem_transient(*low_q.parts, 30_000.0, n_elements=2, max_periods=400)
    st = fem_static(*low_q.parts, 2)
    assert tr.outcome == "steady"
    assert tr.p_max == pytest.approx(st.p, rel=1e-7) and tr.q_min == pytest.approx(st.q, rel=1e-7)
    # the same through the model protocol (an OperatingPoint with two biases)
    op = OperatingPoint(v_dc_sense_v=12.0, v_dc_drive_v=6.0, v_ac_v=0.0, omega_rad_s=0.0)
    res = FemProtocolModel(low_q.device, elements=2).transient(op, 30_000.0, start="rest", max_periods=400)
    assert (res.outcome.value, res.p_max, res.q_min) == ("steady", tr.p_max, tr.q_min)
