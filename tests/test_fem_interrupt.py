"""Ctrl-C inside an exudyn solve reaches the caller as KeyboardInterrupt (fem.interrupt), never
as a result: each FEM analysis is interrupted in process by SIGINT (sent from inside an exudyn
user function halfway through a clean run's calls) while it runs, the KeyboardInterrupt must arrive within
2 s of the signal, and the same call afterwards gives the clean result (exudyn turns an exception raised in a Python user function into its own
ModelError, which the analyses would otherwise report as pull-in or solver failure).
2 elements, 300 steps per period (4 for the statics, 16 for the eigen solve): ~20 s in all."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from gyroval.fem import model as fem_model
from gyroval.fem.eigen import modes
from gyroval.fem.frc import fem_frequency_response
from gyroval.fem.interrupt import Interruptible
from gyroval.fem.orbit import periodic_orbit
from gyroval.fem.period_map import FemPeriodMap
from gyroval.fem.states import RomState
from gyroval.fem.statics import static_pullin
from gyroval.fem.transient import simulate
from gyroval.rom.params import DeviceParams

P = DeviceParams()
F_HZ, VAC = 34338.849, 0.1      # below resonance: the FEM orbit converges from the ROM's
LATE_S = 2.0                    # the interrupt must reach the caller within this after the signal


class Trigger:
    """SIGINT to this process from the first exudyn user-function call (the tip body's
    orientation constraint and its Jacobian, fem.model, run in every Newton residual) after
    ``arm`` was called by a timer: the interrupt lands inside exudyn's solver, where exudyn
    catches the KeyboardInterrupt (a plain timer may land in numpy or in Python between solves)."""

    def __init__(self):
        self.armed = False
        self.sent_at = None
        self.signum = signal.SIGINT
        self.calls = 0
        self.fire_at_call = None

    def arm(self) -> None:
        self.armed = True

    def wrap(self, func):
        def user_function(*args):
            self.calls += 1
            if self.fire_at_call is not None and self.calls >= self.fire_at_call:
                self.armed = True
            if self.armed and self.sent_at is None:
                self.sent_at = time.perf_counter()
                os.kill(os.getpid(), self.signum)
            return func(*args)
        return user_function


@pytest.fixture(autouse=True)
def python_sigint_handler():
    """Python's own SIGINT handler (KeyboardInterrupt) during each test, whatever the process had
    (a pytest-xdist worker, or a test before, may leave SIG_IGN), restored afterwards."""
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, saved)


@pytest.fixture
def trigger(monkeypatch):
    t = Trigger()
    monkeypatch.setattr(fem_model, "_orientation_constraint", t.wrap(fem_model._orientation_constraint))
    monkeypatch.setattr(fem_model, "_orientation_jacobian", t.wrap(fem_model._orientation_jacobian))
    return t


def interrupted_halfway(trigger: Trigger, call):
    """Run ``call`` clean, counting its exudyn user-function calls, then again with SIGINT sent
    from the call halfway through (deterministic: a timer can miss a fast solve on a fast
    machine); assert KeyboardInterrupt; return (signal-to-exception time in s, the clean result)."""
    trigger.calls = 0
    clean = call()
    n = trigger.calls
    assert n >= 2, f"only {n} user-function calls: the interrupt could not land inside exudyn"
    trigger.calls, trigger.fire_at_call = 0, n // 2
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            call()
        caught = time.perf_counter()
    finally:
        trigger.fire_at_call = None
        signal.signal(signal.SIGINT, saved)
    assert trigger.sent_at is not None, "KeyboardInterrupt without the interrupt"
    return caught - trigger.sent_at, clean


def test_statics_pullin(trigger):
    clean = static_pullin(P.device, n_elements=4)
    assert interrupted_halfway(trigger, lambda: static_pullin(P.device, n_elements=4))[0] < LATE_S
    again = static_pullin(P.device, n_elements=4)
    assert again.pullin_voltage_v == clean.pullin_voltage_v and again.bracket_v == clean.bracket_v


def test_eigen_modes(trigger):
    p0 = P.replace(omega_rad_s=0.0)
    late_s, clean = interrupted_halfway(trigger, lambda: modes(*p0.parts, n_elements=16))
    assert late_s < LATE_S
    again = modes(*p0.parts, n_elements=16)
    np.testing.assert_array_equal(again.frequencies_hz, clean.frequencies_hz)


def test_transient(trigger):
    def run():
        return simulate(*P.replace(v_ac_v=VAC).parts, F_HZ, n_elements=2, steps_per_period=300, max_periods=10,
                        min_periods=10)
    clean = run()
    assert interrupted_halfway(trigger, run)[0] < LATE_S
    again = run()
    assert (again.outcome, again.periods) == (clean.outcome, clean.periods)
    np.testing.assert_array_equal(again.history, clean.history)


def test_period_map_reused_after_an_interrupt(trigger):
    m = FemPeriodMap(*P.replace(v_ac_v=VAC).parts, F_HZ, n_elements=2, steps_per_period=300)
    z = m.vector_from_state(RomState(0.01, 0.01))
    clean = m(z)
    assert clean.outcome == "ok"
    assert interrupted_halfway(trigger, lambda: m.continuous(z, 60))[0] < LATE_S
    again = m(z)          # the same map object (its exudyn solver) after the interrupt
    assert again.outcome == "ok"
    np.testing.assert_array_equal(again.state, clean.state)


def test_orbit(trigger):
    """Interrupted in its Newton-Krylov iterations (the clean solve takes ~10 s: the clean
    result after an interrupt is the period map's test above, the orbit builds a new map)."""
    run = lambda: periodic_orbit(*P.replace(v_ac_v=VAC).parts, F_HZ, n_elements=2, steps_per_period=300)  # noqa: E731
    assert interrupted_halfway(trigger, run)[0] < LATE_S


def test_frc_continuation(trigger):
    """Interrupted halfway through the FRC's exudyn calls. At 0.1 V on 2 elements and 300 steps
    the FEM start orbit stalls at a residual of 4e-8 (the modified-Newton map's noise), so the
    clean run is an empty curve with its stop reason and the interrupt lands in the start solve."""
    run = lambda: fem_frequency_response(*P.replace(v_ac_v=VAC).parts, n_elements=2, steps_per_period=300)  # noqa: E731
    late_s, clean = interrupted_halfway(trigger, run)
    assert late_s < LATE_S and not clean.points and "no FEM orbit at the start" in clean.stop_reason


def test_sigterm_handler_that_raises_reaches_the_caller(trigger):
    """A SIGTERM handler raising KeyboardInterrupt (as a CLI installs to end with exit 130) is
    recorded the same way: the period map's exudyn run ends in that exception, not an outcome."""
    def terminate(signum, frame):
        raise KeyboardInterrupt("SIGTERM")
    m = FemPeriodMap(*P.replace(v_ac_v=VAC).parts, F_HZ, n_elements=2, steps_per_period=300)
    z = m.vector_from_state(RomState(0.01, 0.01))
    saved = signal.signal(signal.SIGTERM, terminate)
    trigger.signum = signal.SIGTERM
    try:
        assert interrupted_halfway(trigger, lambda: m.continuous(z, 60))[0] < LATE_S
    finally:
        signal.signal(signal.SIGTERM, saved)


def test_guard_restores_the_handlers_and_passes_other_errors():
    saved = signal.getsignal(signal.SIGINT)
    with pytest.raises(ZeroDivisionError):
        with Interruptible():
            assert signal.getsignal(signal.SIGINT) is not saved
            1 / 0
    assert signal.getsignal(signal.SIGINT) is saved
