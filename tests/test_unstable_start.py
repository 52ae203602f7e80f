"""rom.unstable_start: a start on the unstable Floquet direction of an unstable ROM orbit (the
report's departure transient starts there)."""

import math

import numpy as np
import pytest

from gyroval.rom.continuation import Shooting
from gyroval.rom.frc import FrcOptions, frequency_response, gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import default_params
from gyroval.rom.unstable_start import unstable_start
from gyroval.validation.scoring.points import select_points


@pytest.fixture(scope="module")
def unstable_point():
    rom = GyroscopeROM(default_params(), n_modes=1)
    curve = frequency_response(rom, 1.0, FrcOptions())
    cp = [c for c in select_points(curve, 10) if c.role == "unstable"][0]
    return rom, cp, curve


def _q_pp_after(rom, cp, x, periods):
    """q peak-to-peak in the period after ``periods`` periods of the ROM from x."""
    from gyroval.rom.continuation.newton_krylov import flow_period_map

    problem, par = gyroscope_problem(rom), rom.par(cp.freq_hz, 1.0)
    fmap = flow_period_map(problem, par, rtol=1e-12, atol=1e-14)
    for _ in range(periods):
        x = fmap(x).state
    sh = Shooting()
    e_max, e_min = sh.extrema(problem, sh.unknowns_from_orbit(problem, x, par), par)
    return float(e_max[1] - e_min[1])


def test_multiplier_and_amplitude_of_the_start(unstable_point):
    # the multiplier against the continuation's (collocation, a second method): measured 2e-10;
    # the q amplitude change against the one asked (first order: the second-order term of a 3e-3
    # kick measured 0.5 % of it); its sign follows the request
    rom, cp, _ = unstable_point
    for kick in (3e-3, -3e-3):
        st = unstable_start(rom, cp.freq_hz, 1.0, cp.x0, kick)
        assert st.multiplier == pytest.approx(cp.multiplier, abs=1e-8)
        assert st.q_pp_rel == pytest.approx(kick, rel=0.02)
        assert np.linalg.norm(st.direction) == pytest.approx(1.0)


def test_start_grows_at_the_multiplier(unstable_point):
    # along the eigenvector the deviation grows as mu^k from the first period (no stable part to
    # decay first): a 1e-4 kick (linear) after 40 periods against mu^40 = 1.20, within 1 %
    # (the q amplitude's first-order relation; measured well inside)
    rom, cp, _ = unstable_point
    st = unstable_start(rom, cp.freq_hz, 1.0, cp.x0, 1e-4)
    q_orbit = _q_pp_after(rom, cp, np.asarray(cp.x0, float), 0)
    grown = _q_pp_after(rom, cp, st.state, 40) / q_orbit - 1.0
    assert grown / st.q_pp_rel == pytest.approx(st.multiplier ** 40, rel=0.01)


def test_stable_orbit_and_bad_kick_are_errors(unstable_point):
    rom, cp, curve = unstable_point
    with pytest.raises(ValueError, match="q_pp_rel"):
        unstable_start(rom, cp.freq_hz, 1.0, cp.x0, math.nan)
    stable = [c for c in select_points(curve, 10) if c.role == "bistable-lower"][0]
    with pytest.raises(ValueError, match="no real multiplier > 1"):
        unstable_start(rom, stable.freq_hz, 1.0, stable.x0, 3e-3)


def test_report_transient_start_and_budget(unstable_point, tmp_path):
    # the report's unstable transient: kicked by unstable_kick_rel (3e-3) along the direction,
    # its budget ln(2e-2 / 3.016e-3) / ln mu = 409 periods at mu = 1.00464 (908 from the 3e-4 FEM-ROM
    # mismatch); --quick (kick 0) and a stable point start on the ROM orbit itself
    from gyroval.rom.errors import UsageError
    from gyroval.rom.params import DeviceParams
    from gyroval.validation.report.run import Report
    from gyroval.validation.report.settings import ReportSettings

    rom, cp, curve = unstable_point
    rep = Report(DeviceParams(), ReportSettings(), tmp_path, progress=False)
    x, rel = rep.transient_start(1.0, cp)
    assert rel == pytest.approx(3e-3, rel=0.02) and np.linalg.norm(x - np.asarray(cp.x0)) > 0
    assert rep.check_periods(cp, rel) == (300, math.ceil(math.log(2e-2 / rel) / math.log(cp.multiplier)))
    assert 400 <= rep.check_periods(cp, rel)[1] <= 420
    stable = [c for c in select_points(curve, 10) if c.role == "bistable-lower"][0]
    assert rep.transient_start(1.0, stable) == (pytest.approx(np.asarray(stable.x0)), 0.0)
    quick = Report(DeviceParams(), ReportSettings.quick_settings(), tmp_path / "q", progress=False)
    assert quick.transient_start(1.0, cp)[1] == 0.0
    with pytest.raises(UsageError, match="unstable_kick_rel"):
        ReportSettings(unstable_kick_rel=0.02)
