"""The FEM period map's noise where the absolute Newton tolerance ends the steps (0.1 V, off
resonance), and the orbit solve that gets below it (fem.period_map.FemPeriodMap.full_newton,
validation.fem_tasks.fem_orbit). 2 elements, 300 steps per period: ~10 s."""

import numpy as np
import pytest

from gyroval.fem.orbit import rom_orbits_at, rom_state_of
from gyroval.fem.period_map import FemPeriodMap
from gyroval.rom.continuation.newton_krylov import newton_krylov_orbit
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.validation.tasks.fem import fem_orbit

#: a 0.1 V check point of the default report (arclength point below resonance) where the
#: modified-Newton map stalled at 1.2e-8 (8 elements, 600 steps; measured)
F_HZ, VAC = 34338.849, 0.1
NOISE_REL = 1e-8   # the map's noise must be <= 1e-8 relative


def _second_differences(m: FemPeriodMap, z: np.ndarray, n: int = 4) -> np.ndarray:
    """||P(z + 2d) - 2 P(z + d) + P(z)|| / ||z|| along n random d, ||d|| = 1e-8 ||z||: the map's
    curvature contributes ~1e-16 at this step, so what is left is its noise (x sqrt(6))."""
    rng = np.random.default_rng(3)
    nz = float(np.linalg.norm(z))
    pz = m(z).state
    out = []
    for _ in range(n):
        d = rng.standard_normal(len(z))
        d *= 1e-8 * nz / np.linalg.norm(d)
        out.append(np.linalg.norm(m(z + 2 * d).state - 2 * m(z + d).state + pz) / nz)
    return np.array(out)


@pytest.fixture(scope="module")
def start():
    p = DeviceParams().replace(v_ac_v=VAC)
    rom = GyroscopeROM(p)
    return p, rom, rom_orbits_at(rom, F_HZ, VAC)["rom-upper"]


def test_full_newton_map_noise_below_target_and_orbit_converges(start):
    """Measured: modified Newton 1.4e-8 .. 2e-7 (the orbit stalls at 1.4e-8), full Newton
    1.1e-9 .. 4.6e-9 (converges in 22 periods). Asserted: full-Newton noise <= 1e-8 (the
    target) at every direction, orbit residual <= 1e-8, and the modified map's median noise at
    least 3x larger (measured ~20x: why fem_orbit switches)."""
    p, rom, x = start
    noise = {}
    for full in (False, True):
        m = FemPeriodMap(*p.replace(v_ac_v=VAC).parts, F_HZ, n_elements=2, steps_per_period=300, full_newton=full)
        assert m.full_newton is full
        r = newton_krylov_orbit(m, m.vector_from_state(rom_state_of(rom, x)), tol=1e-8, max_periods=60,
                                multipliers=False)
        noise[full] = _second_differences(m, r.state)
        if full:
            assert r.outcome == "converged" and r.residual <= 1e-8, (r.outcome, r.residuals)
    assert np.all(noise[True] <= NOISE_REL), noise
    assert np.median(noise[False]) >= 3.0 * np.median(noise[True]), noise


def test_fem_orbit_task_restarts_on_the_full_newton_map(start):
    """The report's orbit task at the same point: converged (residual <= 1e-8), on the
    full-Newton map if the first solve stalled; the extrema are the ROM's to the 2-element
    FEM-ROM difference (measured < 1e-3 of the amplitude at 8 elements; tolerance 1e-2)."""
    p, rom, x = start
    k = rom.kappa_s
    r = fem_orbit(p.to_dict(), F_HZ, VAC, 2, [x[0], x[1], x[2] / k, x[3] / k], 300, 1e-8, 60)
    assert r["outcome"] == "converged" and r["residual"] <= 1e-8, r
    # the periods spent, by purpose: the Newton iterations plus the multipliers make up the total
    assert r["periods"] == r["newton_periods"] + r["multiplier_periods"] and r["other_periods"] == 0, r
    from gyroval.rom.continuation import Shooting
    from gyroval.rom.frc import gyroscope_problem
    problem, par = gyroscope_problem(rom), rom.par(F_HZ, VAC)
    sh = Shooting()
    mx, mn = sh.extrema(problem, sh.unknowns_from_orbit(problem, x, par), par)
    amp = mx[1] - mn[1]
    assert abs(r["q_max"] - mx[1]) <= 1e-2 * amp and abs(r["q_min"] - mn[1]) <= 1e-2 * amp


def test_fd_step_rule_by_the_start_periods_amplitude():
    """fem.orbit.newton_fd_step: the larger step below SMALL_ORBIT_Q_PP (q peak-to-peak / g of the
    start's period), the multiplier step above it and when the period has no extrema."""
    from types import SimpleNamespace

    from gyroval.fem.orbit import NEWTON_FD_STEP, SMALL_ORBIT_FD_STEP, SMALL_ORBIT_Q_PP, newton_fd_step

    def value(q_pp):
        return SimpleNamespace(extrema=np.array([0.01, -0.01, 0.5 * q_pp, -0.5 * q_pp, 0, 0, 0, 0]))

    assert newton_fd_step(value(0.01)) == SMALL_ORBIT_FD_STEP > NEWTON_FD_STEP
    assert newton_fd_step(value(0.99 * SMALL_ORBIT_Q_PP)) == SMALL_ORBIT_FD_STEP
    assert newton_fd_step(value(SMALL_ORBIT_Q_PP)) == NEWTON_FD_STEP
    assert newton_fd_step(SimpleNamespace(extrema=None)) == NEWTON_FD_STEP
    # a period whose extrema are not finite gets the multiplier step, never the larger one
    assert newton_fd_step(SimpleNamespace(extrema=np.full(8, np.nan))) == NEWTON_FD_STEP


def test_small_orbit_multipliers_from_the_newton_krylov_space():
    """8 elements, 600 steps, 0.1 V at 35 900.679 Hz (the default report's last 0.1 V point, q_pp
    0.006 g): with the small-orbit step the Krylov multipliers pass the central check, so at most
    8 periods go to the multipliers (measured 5; at step 1e-4 the check failed by ~5e-5 and a
    central Arnoldi run took 25); the leading |mu| agrees with a 16-step central Arnoldi run at
    the same step on the converged orbit to 3e-5 (the check's tolerance, MULTIPLIER_CHECK_TOL)."""
    from gyroval.fem.orbit import SMALL_ORBIT_FD_STEP
    from gyroval.rom.continuation.newton_krylov import floquet_multipliers_arnoldi

    f_hz = 35900.679
    p = DeviceParams().replace(v_ac_v=VAC)
    rom = GyroscopeROM(p)
    x = next(iter(rom_orbits_at(rom, f_hz, VAC).values()))
    k = rom.kappa_s
    r = fem_orbit(p.to_dict(), f_hz, VAC, 8, [x[0], x[1], x[2] / k, x[3] / k], 600, 1e-8, 60)
    assert r["outcome"] == "converged" and r["multiplier_periods"] <= 8, r
    m = FemPeriodMap(*p.parts, f_hz, n_elements=8)
    res = newton_krylov_orbit(m, m.vector_from_state(rom_state_of(rom, x)), tol=1e-8, max_periods=60,
                              multipliers=False)
    mu_ref, _ = floquet_multipliers_arnoldi(m, res.state, 16, 6, SMALL_ORBIT_FD_STEP)
    assert abs(r["mu_max"] - float(np.max(np.abs(mu_ref)))) <= 3e-5, (r["mu_max"], mu_ref)
