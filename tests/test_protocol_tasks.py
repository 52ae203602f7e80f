"""The report's and the envelope's cached tasks reach the models through the protocol
(validation.models, docs/layout.md) and compute today's numbers: each task against the model
function it used to call directly (the second path), and the protocol's start states
(``initial``, ``final_state``, ``state``) against the physics they stand for."""

import math

import pytest

from gyroval.fem import FemState, RomState
from gyroval.fem import simulate as fem_simulate
from gyroval.fem.statics import static_equilibrium as fem_static, static_pullin
from gyroval.rom.errors import UsageError
from gyroval.rom.interface import Outcome
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, simulate_steady
from gyroval.validation.tasks import fem as fem_tasks, rom as rom_tasks
from gyroval.validation.models import model_for, task_model

PARAMS = DeviceParams()
DEVICE, OP = PARAMS.device, PARAMS.operating


def test_model_for_names_what_it_builds():
    assert model_for("rom", DEVICE, n_modes=2).settings == {"modes": 2}
    assert model_for("fem", DEVICE, elements=3).settings == {"elements": 3}
    with pytest.raises(UsageError, match="model = 'auto'"):
        model_for("auto", DEVICE)
    with pytest.raises(UsageError, match=r"\['elements'\]"):
        model_for("rom", DEVICE, elements=4)


def test_rom_transient_task_is_the_direct_rom_run():
    # the task through the protocol against rom.simulate.simulate_steady as it called it: the
    # same numbers to the last bit (the ROM's coefficients depend on the operating point only
    # through Omega, so the protocol's ROM at op is the ROM built at op)
    dev = PARAMS.replace(v_ac_v=0.5).to_dict()
    got = rom_tasks.rom_transient(dev, 34_000.0, 0.5, None, max_periods=1500, steady_rtol=1e-6)
    ref = simulate_steady(GyroscopeROM(PARAMS.replace(v_ac_v=0.5)), 34_000.0, 0.5,
                          options=SimulationOptions(tol=1e-6, min_periods=20, max_periods=1500))
    assert got["outcome"] == ref.outcome == "steady"
    assert (got["periods"], got["q_max"], got["p_min"]) == (ref.periods, ref.q_max, ref.p_min)
    assert got["final_state"] == [float(v) for v in ref.state]
    # restarted from its own period-start state the run is on its orbit: steady after
    # min_periods, extrema equal to the steady tolerance (1e-6 of the amplitude; 1.4e-7 measured)
    again = rom_tasks.rom_transient(dev, 34_000.0, 0.5, got["final_state"], max_periods=1500, steady_rtol=1e-6)
    amp = got["q_max"] - got["q_min"]
    assert again["outcome"] == "steady" and again["periods"] == 20
    assert abs(again["q_max"] - got["q_max"]) < 1e-6 * amp


def test_rom_orbit_from_a_given_state():
    # a converged orbit's state is a fixed point of the period map (to the tolerance 1e-8):
    # Newton from it lands on the same orbit at once (extrema to 1e-9 relative); from that
    # state perturbed by 1e-3 it needs more map evaluations and finds the same orbit again
    # (to 1e-7: the orbit tolerance 1e-8 on the state, amplified in the extrema)
    rom = model_for("rom", DEVICE)
    o = rom.periodic_orbit(OP, 34_700.0)
    assert o.outcome is Outcome.CONVERGED and o.state is not None and o.newton_periods > 0
    again = rom.periodic_orbit(OP, 34_700.0, initial=o.state)
    assert again.outcome is Outcome.CONVERGED and again.newton_steps <= 1
    assert again.details["start"] == "initial"
    assert again.q_max == pytest.approx(o.q_max, rel=1e-9) and again.p_min == pytest.approx(o.p_min, rel=1e-9)
    off = rom.periodic_orbit(OP, 34_700.0, initial=o.state * (1 + 1e-3))
    assert off.outcome is Outcome.CONVERGED and off.newton_periods > again.newton_periods
    assert off.q_max == pytest.approx(o.q_max, rel=1e-7) and off.p_min == pytest.approx(o.p_min, rel=1e-7)


def test_fem_static_and_pullin_tasks_are_the_direct_fem_runs():
    # 2 elements: the tasks through the protocol against fem.statics as they called it
    dev = PARAMS.replace(omega_rad_s=0.0, v_ac_v=0.0).to_dict()
    st = fem_tasks.fem_static(dev, 2)
    ref = fem_static(*DeviceParams.from_dict(dev).parts, n_elements=2)
    assert st["outcome"] == "ok" and st["sense_deflection_m"] == ref.sense_deflection_m
    pi = fem_tasks.fem_pullin(dev, 2)
    ref_pi = static_pullin(DeviceParams.from_dict(dev).device, n_elements=2)
    assert pi == {"outcome": "ok", "pullin_voltage_v": ref_pi.pullin_voltage_v, "bracket_v": list(ref_pi.bracket_v)}
    # statics without the pull-in search: the same state, no voltage
    fem, op = task_model("fem", dev, elements=2)
    quick = fem.statics(op, pullin=False)
    assert quick.sense_deflection_m == ref.sense_deflection_m and math.isnan(quick.pullin_voltage_v)
    assert not quick.has_pullin and quick.pullin_bracket_v is None
    # second model: the ROM's closed-form pull-in, within the 2-element mesh error (5e-3)
    assert pi["pullin_voltage_v"] == pytest.approx(model_for("rom", DEVICE).statics(OP).pullin_voltage_v, rel=5e-3)


def test_fem_transient_task_and_its_state_for_the_next_step():
    # a 3-period FEM transient (2 elements) from a ROM state, then 2 periods from its final
    # FemState (a sweep's step): both the direct fem.transient runs they replace
    dev = PARAMS.to_dict()
    x = [0.01, 0.02, 0.0, 0.0]
    args = dict(v_ac_v=PARAMS.v_ac_v, n_elements=2, max_periods=3, steps_per_period=300, steady_rtol=1e-5,
                min_periods=2)
    first = fem_tasks.fem_transient(dev, 30_000.0, initial=x, return_state=True, **args)
    ref = fem_simulate(*PARAMS.parts, 30_000.0, n_elements=2, initial=RomState(*x), max_periods=3,
                       min_periods=2, steps_per_period=300, steady_rtol=1e-5, steady_estimate="aitken")
    assert first["outcome"] == "not-converged" and first["periods"] == 3   # 3 periods: not yet steady
    assert (first["q_max"], first["p_min"], first["steps"]) == (ref.q_max, ref.p_min, ref.steps)
    assert first["history_q_pp"] == [h[2] - h[3] for h in ref.history]
    assert first["excitation_hz"] == ref.excitation_hz < 30_000.0   # the period correction (ratio < 1)
    args["max_periods"] = 2
    second = fem_tasks.fem_transient(dev, 30_000.0, initial=None, initial_state=first["final_state"], **args)
    ref2 = fem_simulate(*PARAMS.parts, 30_000.0, n_elements=2, initial=FemState.from_dict(first["final_state"]),
                        max_periods=2, min_periods=2, steps_per_period=300, steady_estimate="aitken")
    assert (second["q_max"], second["q_min"]) == (ref2.q_max, ref2.q_min)


def test_rom_orbit_multipliers_from_the_variational_equations_and_the_fold_task():
    """validation.tasks.rom.orbit_multipliers at a 1 V orbit next to the upper ROM fold (|mu| near
    1): the monodromy of the variational equations against a 4-step central-difference Arnoldi
    run on the flow (its error ~1e-9 here: tolerance 1e-7), largest modulus first; the rom_orbit
    task's mu_max is it; the rom_fold task is the in-process locator on the same ROM."""
    import numpy as np

    from gyroval.rom.continuation.newton_krylov import floquet_multipliers_arnoldi, flow_period_map
    from gyroval.rom.frc import gyroscope_problem
    from gyroval.rom.orbit import RomOrbitFinder, start_state

    params = PARAMS.replace(v_ac_v=1.0)
    rom = GyroscopeROM(params)
    f = 34_682.9
    x = start_state(RomOrbitFinder(rom), f, 1.0, "rom-lower")
    problem, par = gyroscope_problem(rom), rom.par(f, 1.0)
    mu = rom_tasks.orbit_multipliers(problem, x, par)
    ref, _ = floquet_multipliers_arnoldi(flow_period_map(problem, par), x, 4, 4)
    assert np.all(np.diff(np.abs(mu)) <= 0) and 0.99 < abs(mu[0]) < 1.0
    np.testing.assert_allclose(np.sort(np.abs(mu)), np.sort(np.abs(ref)), atol=1e-7)
    r = rom_tasks.rom_orbit(params.to_dict(), 1, f, 1.0, list(x), multipliers=True)
    assert r["outcome"] == "converged" and r["mu_max"] == pytest.approx(abs(mu[0]), abs=1e-9)
    fold = rom_tasks.rom_fold_task_fn(params.to_dict(), 1, f, 1.0, list(x))
    assert fold == rom_tasks.rom_fold(rom, 1.0, f, x) and fold["outcome"] == "fold"
