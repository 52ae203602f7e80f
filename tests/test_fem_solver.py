"""FEM solver settings: integrator period error, Jacobian refresh, steady-state estimate."""

import math

import numpy as np
import pytest
import exudyn as exu
from exudyn.itemInterface import (MarkerNodeCoordinate, NodePoint, NodePointGround,
                                  ObjectConnectorCoordinateSpringDamper, ObjectMassPoint)

from gyroval import fem as an
from gyroval.fem.model import build_model, hermite_slope_mass
from gyroval.rom.params import DeviceParams

P = DeviceParams()


def _sdof_frequency(steps_per_period: int, rho: float, periods: int = 100) -> float:
    """Frequency (in units of the exact one) of an undamped unit oscillator integrated by
    exudyn with fem.settings.dynamic_settings, from the slope of its upward zero crossings
    (each located by a cubic through 5 samples: O(h^4) per crossing)."""
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    n = mbs.AddNode(NodePoint(referenceCoordinates=[0, 0, 0], initialCoordinates=[1.0, 0, 0]))
    mbs.AddObject(ObjectMassPoint(nodeNumber=n, mass=1.0))
    g = mbs.AddNode(NodePointGround())
    mg = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=g, coordinate=0))
    for c, k in ((0, (2 * math.pi) ** 2), (1, 1.0), (2, 1.0)):
        mc = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=n, coordinate=c))
        mbs.AddObject(ObjectConnectorCoordinateSpringDamper(markerNumbers=[mg, mc], stiffness=k))
    mbs.Assemble()
    xs = []
    mbs.SetPostStepUserFunction(lambda mbs, t: xs.append((t, mbs.systemData.GetODE2Coordinates()[0])) or True)
    mbs.SolveDynamic(an.dynamic_settings(1, 1.0 / steps_per_period, periods * steps_per_period,
                                         spectral_radius=rho))
    a = np.array(xs)
    tz = []
    for i in range(2, len(a) - 3):
        if a[i, 1] < 0 <= a[i + 1, 1]:
            c = np.polyfit(a[i - 2:i + 3, 0] - a[i, 0], a[i - 2:i + 3, 1], 3)
            r = np.roots(c)
            r = r[np.isreal(r)].real
            tz.append(a[i, 0] + r[np.argmin(np.abs(r))])
    return 1.0 / np.polyfit(np.arange(len(tz)), tz, 1)[0]


@pytest.mark.parametrize("steps_per_period, rho", [(100, 0.9), (600, 0.9), (600, 1.0)])
def test_integrator_frequency_ratio_matches_exudyn(steps_per_period, rho):
    # the amplification-matrix formula against exudyn's own generalized-alpha on a single
    # oscillator: measured agreement 1e-12 (period estimate from 100 crossings); 1e-9 is
    # 1e4 x below the 9.25e-6 shift it describes at 600 steps/period
    f = _sdof_frequency(steps_per_period, rho)
    assert f == pytest.approx(an.integrator_frequency_ratio(steps_per_period, rho), abs=1e-9)


def test_integrator_frequency_ratio_leading_term():
    # trapezoidal rule (rho = 1): 1 - (w h)^2/12 + O((w h)^4); at w h = 2 pi/600 the O(h^4)
    # remainder is ~1e-10, so the ratio of shifts is 1 to 2e-5 (measured 1 - 1.6e-5)
    wh = 2 * math.pi / 600
    assert (1 - an.integrator_frequency_ratio(600, 1.0)) / (wh * wh / 12) == pytest.approx(1.0, abs=1e-4)
    # generalized-alpha with rho = 0.9 lengthens the period slightly more (-9.25e-6 vs -9.14e-6)
    assert an.integrator_frequency_ratio(600, 0.9) < an.integrator_frequency_ratio(600, 1.0)


def test_rotary_inertia_elements_sum_to_global_matrix():
    # one 12x12 ObjectGenericODE2 per element (fem.model) must assemble to the global slope
    # mass matrix; both are sums of the same Gauss terms, equal to round-off (1e-15 relative)
    n, L, ri = 5, 300.0, 1.7
    glob = hermite_slope_mass(n, L, ri)
    asm = np.zeros_like(glob)
    me = hermite_slope_mass(1, L / n, ri)
    for i in range(n):
        asm[6 * i:6 * i + 12, 6 * i:6 * i + 12] += me
    assert np.max(np.abs(asm - glob)) <= 1e-14 * np.max(np.abs(glob))


def _free_run(refresh: bool, steps: int = 2000):
    model = build_model(*P.replace(v_ac_v=0.1).parts, n_elements=8, drive_freq_hz=34850.0)
    an.set_initial_from_rom(model, an.RomState(0.0, 0.0, 1e3, 1e3))
    ss = an.dynamic_settings(8, 1e6 / 35180.0 / an.STEPS_PER_PERIOD, steps)
    if refresh:
        an.install_jacobian_refresh(model)
    model.mbs.SolveDynamic(ss)
    it = model.mbs.sys["dynamicSolver"].it
    return model.pq(), it.newtonStepsCount / steps


def test_jacobian_refresh_saves_iterations_not_accuracy():
    # spinning under V_DC the stale Jacobian needs 3.1-3.2 iterations per step (measured
    # 3.12 without the rule, 2.07 with it); the rule changes only the Newton path, so the
    # states after 2000 steps differ by the Newton tolerance only: a residual below
    # absTol = 1.5e-7 uN on the step matrix (~ k / (beta (w h)^2) = 2.4e4 uN/um) leaves
    # <= 6e-12 um per step, <= 6e-9 g over 2000 steps if all of it added up; measured 5e-10 g
    (p0, q0), it0 = _free_run(False)
    (p1, q1), it1 = _free_run(True)
    assert it0 > 2.9 and it1 < 2.2
    assert abs(p1 - p0) < 6e-9 and abs(q1 - q0) < 6e-9


def test_remaining_estimate_floor_on_contraction():
    # a sequence that contracts fast at first (ratio 0.3) and then slowly (0.98): without a
    # floor the estimate after the fast phase is ~D_k, with r_min = 0.98 it is 49 D_k
    d = np.r_[1e-3 * 0.3 ** np.arange(6)]
    hist = np.zeros((len(d) + 1, 8))
    hist[:, 0], hist[:, 2], hist[:, 3] = 1.0, 10.0, 0.0  # amplitude 10 (q) throughout
    hist[1:, 0] += np.cumsum(d)
    est0 = an.remaining_estimate(hist)[-1]
    est1 = an.remaining_estimate(hist, r_min=0.98)[-1]
    assert est1 / est0 == pytest.approx((0.98 / 0.02) / (0.3 / 0.7), rel=1e-6)


def test_remaining_estimate_cap_on_contraction_ends_noise_floor_runs():
    # extrema converging at r = 0.984 with a noise floor of 1e-8 of the amplitude (the FEM's
    # per-period changes at the end of a stable transient, the 1 V lower bistable point):
    # uncapped, a ratio >= 1 in some period of every 5-period window keeps the estimate
    # infinite; capped at r_max = 0.992 it is finite, and where the converging part still
    # dominates the change (10 x the noise) it is the Aitken estimate, within the noise of the
    # true distance left (measured >= 0.81 of it)
    rng = np.random.default_rng(4)
    r, c, k = 0.984, 3e-4, np.arange(600)
    hist = np.zeros((len(k), 8))
    hist[:, 0], hist[:, 2], hist[:, 3] = 0.5, 0.5, -0.5           # amplitude 1 (q)
    hist[:, 0] += c * r ** k + 1e-8 * rng.standard_normal(len(k))
    est0 = an.remaining_estimate(hist, r_min=r)[3:]
    est1 = an.remaining_estimate(hist, r_min=r, r_max=0.992)[3:]
    windows = np.lib.stride_tricks.sliding_window_view(est0[400:], 5)
    assert not np.any(np.all(windows <= 1e-5, axis=1))             # never 5 finite in a row
    assert np.all(np.isfinite(est1)) and np.all(est1[400:] <= 1e-5)
    left = c * r ** k[3:]
    dominant = left * (1 - r) > 10 * 1e-8
    assert np.all(est1[dominant] >= 0.7 * left[dominant])


def test_remaining_estimate_is_exact_for_geometric_convergence():
    # extrema E_k = E_inf + c r^k: D_k = c r^(k-1) (1 - r) and the Aitken estimate
    # D_k r/(1-r) = c r^k is the distance left exactly (round-off: 1e-12 relative)
    r, c, k = 0.9844, 3e-3, np.arange(40)
    lim = np.array([0.5, -0.4, 0.6, -0.3, 0.55, -0.45, 0.65, -0.35])
    hist = lim + c * np.outer(r ** k, np.ones(8))
    est = an.remaining_estimate(hist)
    amp = hist[:, 2] - hist[:, 3]
    assert np.all(np.isnan(est[:3]))
    assert est[3:] == pytest.approx(c * r ** k[3:] / amp[3:], rel=1e-9)


def test_simulate_period_correction_sets_excitation_frequency():
    # period_correction (default on) drives the beam at f * integrator_frequency_ratio
    # (exactly that product); off, at f. Two periods only: checks the wiring, not the physics
    f = 0.8 * 35180.0
    r0 = an.simulate(*P.replace(v_ac_v=0.1).parts, f, n_elements=2, max_periods=2, min_periods=2,
                     period_correction=False)
    r1 = an.simulate(*P.replace(v_ac_v=0.1).parts, f, n_elements=2, max_periods=2, min_periods=2)  # default: on
    assert r0.excitation_hz == f
    assert r1.excitation_hz == f * an.integrator_frequency_ratio(an.STEPS_PER_PERIOD)
    assert r1.periods == 2


@pytest.mark.parametrize("r_max", [0.0, 1.5, float("nan")])
def test_simulate_refuses_a_contraction_cap_outside_0_1(r_max):
    # bad input: one error naming the option and its range, before any model is built
    from gyroval.rom.errors import UsageError

    with pytest.raises(UsageError, match=r"steady_r_max .* must be in \(0, 1\]"):
        an.simulate(*P.replace(v_ac_v=0.1).parts, 34700.0, n_elements=2, max_periods=2, steady_r_max=r_max)
