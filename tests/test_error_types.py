"""rom/ and fem/ raise NumericalFailure for solver failures and UsageError for bad
input (the console maps the types, no guessing from file paths); "no fold" is NoFoldError."""


import numpy as np
import pytest

from gyroval.rom.continuation.events import NewtonFailure
from gyroval.rom.errors import NumericalFailure, UsageError
from gyroval.rom.frc import FrcOptions, NoFoldError, fold_map, frequency_response
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, simulate_steady
from gyroval.validation.cli import console

P = DeviceParams()


def test_solver_failures_are_numerical_failures_and_still_runtime_errors():
    assert issubclass(NewtonFailure, NumericalFailure) and issubclass(NumericalFailure, RuntimeError)
    assert RuntimeError not in console.NUMERICAL  # a plain RuntimeError is a bug (traceback)


@pytest.mark.parametrize("make", [
    lambda: GyroscopeROM(P, n_modes=0),
    lambda: SimulationOptions(start="sideways"),
    lambda: simulate_steady(GyroscopeROM(P), -1.0, 0.1),
    lambda: FrcOptions(span=0.7),
])
def test_bad_input_is_a_usage_error(make):
    with pytest.raises(UsageError):
        make()


def test_no_fold_is_its_own_error():
    # v_ac = 0.1 V: the FRC is single-valued (folds start above ~0.91 V), no fold to continue
    with pytest.raises(NoFoldError) as info:
        fold_map(GyroscopeROM(P), "v_ac", start_v=0.1, bounds_v=(0.0, 2.0))
    assert info.value.second == "v_ac" and info.value.start_v == 0.1
    assert isinstance(info.value, UsageError)


def test_frc_near_static_pullin_is_a_curve_not_a_traceback():
    # V_DC = 38 V, 1.5 V below the static pull-in 39.55 V: Newton from the linear response
    # fails in the variational integration (FloatingPointError); the homotopy from v_ac = 0
    # reaches the orbit, the FRC is a result (its points stay inside the gap limit)
    rom = GyroscopeROM(P.replace(v_dc_v=38.0))
    c = frequency_response(rom, 0.1)
    assert len(c.points) > 10 and not c.stop_reason.startswith("no orbit")
    reach = [max(rom.com_max_bound(c.branch.xmax[k, :2], c.branch.xmin[k, :2])) for k in range(len(c.points))]
    assert max(reach) < FrcOptions().gap_limit
    assert np.all(np.isfinite([p.q_max for p in c.points]))
