"""ROM and FEM behind the one model protocol (rom.interface): today's numbers through it."""

import numpy as np
import pytest

from gyroval.fem import RomState
from gyroval.fem import simulate as fem_simulate
from gyroval.fem.protocol_model import FemProtocolModel
from gyroval.fem.statics import static_equilibrium as fem_static
from gyroval.rom.device import OperatingPoint
from gyroval.rom.errors import UsageError
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.interface import Model, Outcome, RomModel, outcome_of
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.orbit import rom_periodic_orbit
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, simulate_steady, start_state
from gyroval.rom.statics import static_equilibrium

PARAMS = DeviceParams()
DEVICE, OP = PARAMS.device, PARAMS.operating


def test_one_outcome_vocabulary():
    # the values are the CLI's JSON strings; the FEM's own names map onto them (the one map)
    assert {o.value for o in Outcome} == {"converged", "steady", "not-converged", "pull-in", "no-equilibrium",
                                          "failed"}
    assert outcome_of("max-periods") is Outcome.NOT_CONVERGED and outcome_of("solver-failure") is Outcome.FAILED
    assert outcome_of("steady").reached and outcome_of("converged").reached and not outcome_of("pull-in").reached
    with pytest.raises(ValueError):
        outcome_of("beyond-fem-fold")  # not a model outcome


@pytest.mark.parametrize("n_modes", [1, 2])
def test_rom_through_the_protocol_is_todays_rom_exactly(n_modes):
    model = RomModel(DEVICE, n_modes)
    assert isinstance(model, Model)
    rom = GyroscopeROM(PARAMS, n_modes)
    # statics and frequencies: the same arithmetic, so equal to the last bit
    st, ref = model.statics(OP), static_equilibrium(rom)
    assert (st.p, st.q, st.sense_deflection_m, st.pullin_voltage_v) == (
        ref.sense.coordinate, ref.drive.coordinate, ref.sense.deflection_m, ref.pullin_voltage_v)
    assert st.outcome is Outcome.CONVERGED
    fr = model.frequencies(OP)
    assert fr.details == linear_frequencies(PARAMS, rom)
    # a transient: 40 periods at 30 kHz from the linear start
    tr = model.transient(OP, 30_000.0, max_periods=40)
    old = simulate_steady(rom, 30_000.0, OP.v_ac_v, options=SimulationOptions(max_periods=40))
    assert tr.details == old.to_dict() | {"v_ac_v": OP.v_ac_v, "model": "rom"}
    assert tr.outcome.value == old.outcome


def test_rom_operating_point_is_passed_at_evaluation():
    # one RomModel, two operating points: each equals a ROM built at that point (pyMOR's solve(mu))
    model = RomModel(DEVICE)
    op = OperatingPoint(20.0, v_ac_v=0.1, omega_rad_s=5e3)
    p = PARAMS.replace(v_dc_v=20.0, omega_rad_s=5e3)
    assert model.frequencies(op).details == linear_frequencies(p, GyroscopeROM(p))
    assert model.frequencies(OP).details == linear_frequencies(PARAMS, GyroscopeROM(PARAMS))
    # two biases: each plane's uncoupled frequency (gyroscopic coupling removed) follows its own
    # electrode's bias only (electrostatic softening); the planes are independent there: 1e-12
    split = model.frequencies(OperatingPoint(v_dc_sense_v=10.0, v_dc_drive_v=20.0, omega_rad_s=5e3)).details
    at10 = model.frequencies(OP.replace(omega_rad_s=5e3)).details
    assert split["sense_uncoupled_hz"] == pytest.approx(at10["sense_uncoupled_hz"], rel=1e-12)
    assert split["drive_uncoupled_hz"] == pytest.approx(model.frequencies(op).details["drive_uncoupled_hz"],
                                                        rel=1e-12)
    assert split["drive_uncoupled_hz"] < 0.97 * split["sense_uncoupled_hz"]  # 20 V softens the drive plane


def test_rom_orbit_through_the_protocol():
    res = RomModel(DEVICE).periodic_orbit(OP.replace(v_ac_v=1.0), 34_669.114, "rom-unstable")
    old = rom_periodic_orbit(*PARAMS.replace(v_ac_v=1.0).parts, 34_669.114, start="rom-unstable")
    assert res.outcome is Outcome.CONVERGED and res.stable is False  # the middle branch: unstable
    assert res.q_max == old.q_max and res.residual == old.residual
    np.testing.assert_array_equal(res.multipliers, old.multipliers)


def test_fem_through_the_protocol_on_two_elements():
    fem, rom = FemProtocolModel(DEVICE, elements=2), RomModel(DEVICE)
    assert isinstance(fem, Model)
    op0 = OP.replace(omega_rad_s=0.0)
    st = fem.statics(op0)
    ref = fem_static(*PARAMS.replace(omega_rad_s=0.0).parts, 2)
    assert st.outcome is Outcome.CONVERGED and st.sense_deflection_m == ref.sense_deflection_m
    # second model: the ROM, within the 2-element mesh error (2.3e-3 measured at 12 V)
    assert st.sense_deflection_m == pytest.approx(rom.statics(op0).sense_deflection_m, rel=5e-3)
    assert st.pullin_voltage_v == pytest.approx(rom.statics(op0).pullin_voltage_v, rel=5e-3)
    fr, fr_rom = fem.frequencies(op0), rom.frequencies(op0)
    assert fr.details["method"] == "eigen (Omega = 0)"
    assert fr.sense_hz == pytest.approx(fr_rom.sense_hz, rel=1e-3)  # 2 elements: frequency error ~1e-4
    assert fr.drive_hz == pytest.approx(fr_rom.drive_hz, rel=1e-3)
    # a 3-period transient from the ROM's linear start: the same run as the FEM function's
    tr = fem.transient(OP, 30_000.0, max_periods=3)
    rom_model = GyroscopeROM(PARAMS)
    x = start_state(rom_model, rom_model.par(30_000.0, OP.v_ac_v), "linear").x
    old = fem_simulate(*PARAMS.replace(v_ac_v=OP.v_ac_v).parts, 30_000.0, n_elements=2, max_periods=3,
                       initial=RomState(x[0], x[1], x[2] / rom_model.kappa_s, x[3] / rom_model.kappa_s))
    assert tr.outcome is outcome_of(old.outcome) is Outcome.NOT_CONVERGED  # 3 periods: not yet steady
    assert (tr.p_max, tr.q_max, tr.periods) == (old.p_max, old.q_max, 3)


def test_fem_statics_take_both_biases():
    # (the frequencies and the periodic orbit take them too: tests/test_bias_everywhere.py)
    fem = FemProtocolModel(DEVICE, elements=2)
    split = OperatingPoint(v_dc_sense_v=12.0, v_dc_drive_v=6.0, omega_rad_s=0.0)
    st = fem.statics(split)  # the statics take both biases
    assert st.details["v_dc_drive_v"] == 6.0 and st.drive_deflection_m < st.sense_deflection_m
    with pytest.raises(UsageError, match="elements = 0"):
        FemProtocolModel(DEVICE, elements=0)
