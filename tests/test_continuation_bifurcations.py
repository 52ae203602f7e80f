"""Period doubling (twin-well Duffing) and Neimark-Sacker (forced van der Pol): detection,
location, multiplier bookkeeping, and brute-force integration on both sides."""

import functools

import numpy as np
import pytest
from scipy.integrate import odeint

from gyroval.rom.continuation import (Collocation, ContinuationOptions, Shooting, continuation,
                              periodic_orbit)
from gyroval.rom.continuation.examples import duffing, van_der_pol

from test_continuation_duffing import assert_count_changes_explained


@functools.lru_cache(maxsize=None)
def twin_well():
    """x'' + 0.3 x' - x + x^3 = F cos(1.2 t), right-well orbit, continued in F (Guckenheimer &
    Holmes' Duffing: the period-doubling route to chaos)."""
    pr = duffing()
    p0 = np.array([1.2, 0.05, 0.3, -1.0, 1.0, 0.0, 0.0])
    x0 = periodic_orbit(pr, p0, x_guess=[1.0, 0.0])
    opts = ContinuationOptions(ds=0.02, ds_max=0.05, par_max=0.3)
    return pr, continuation(pr, x0, p0, "F", Collocation(ntst=30, m=6), opts)


@functools.lru_cache(maxsize=None)
def vdp(direction):
    """x'' - 0.2 (1 - x^2) x' + x = 0.5 cos(w t), continued in w from the locked orbit at w = 1."""
    pr = van_der_pol()
    p0 = np.array([1.0, 0.5, 0.2])
    x0 = periodic_orbit(pr, p0, n_transient=100)
    opts = ContinuationOptions(ds=0.02, ds_max=0.1, par_min=0.7, par_max=1.3, direction=direction)
    return pr, continuation(pr, x0, p0, "omega", Collocation(ntst=30, m=6), opts)


def stroboscopic(pr, p, x0, periods):
    """States at t = k T, k = 0..periods (LSODA, rtol 1e-10): an integrator independent of
    the engine's."""
    T = pr.period(p)
    return odeint(lambda x, t: pr.f(t, x, p), np.asarray(x0, dtype=float),
                  np.arange(periods + 1) * T, rtol=1e-10, atol=1e-12, mxstep=100000)


def test_period_doubling_detected_and_located():
    pr, br = twin_well()
    pds = br.points_of("period-doubling")
    assert len(pds) == 1
    pd = pds[0]
    # a real multiplier at -1 (not a complex pair, not +1)
    assert abs(pd.info["critical_multiplier"] + 1.0) < 1e-8
    assert not br.points_of("fold") and not br.points_of("neimark-sacker")
    assert br.n_unstable[pd.index] == 0 and br.n_unstable[pd.index + 1] == 1
    assert_count_changes_explained(br)
    # re-location with tighter tolerances from the point before it: < 1e-10 relative
    k = pd.index
    tight = ContinuationOptions(ds=0.01, ds_max=0.02, max_steps=8, newton_tol=1e-13,
                                event_newton_tol=1e-15, event_tol=1e-15)
    br2 = continuation(pr, br.u[k], br.params[k], "F", Collocation(ntst=30, m=6), tight)
    assert abs(br2.points_of("period-doubling")[0].par - pd.par) / pd.par < 1e-10
    # the independent discretisation finds the same point (discretisation errors ~1e-11)
    br3 = continuation(pr, br.x0[k], br.params[k], "F", Shooting(nseg=10, method="rk8", nsteps=12),
                       ContinuationOptions(ds=0.02, ds_max=0.05, max_steps=6))
    assert abs(br3.points_of("period-doubling")[0].par - pd.par) / pd.par < 1e-9


def test_period_doubling_against_brute_force():
    """2 % below the PD the stroboscopic map converges to the continued orbit; 2 % above the
    motion settles on a period-2 orbit (x(kT) alternates, x(k 2T) repeats)."""
    pr, br = twin_well()
    pd = br.points_of("period-doubling")[0]
    k = pd.index
    below = br.params[k].copy()
    below[1] = 0.98 * pd.par
    x_b = periodic_orbit(pr, below, x_guess=br.x0[k])
    S = stroboscopic(pr, below, x_b + 1e-3, 600)
    assert np.max(np.abs(S[-1] - x_b)) < 1e-6  # attracted back to the period-1 orbit
    above = below.copy()
    above[1] = 1.02 * pd.par
    x_a = periodic_orbit(pr, above, x_guess=br.x0[k])
    S = stroboscopic(pr, above, x_a + 1e-3, 600)
    d1 = np.max(np.abs(S[-1] - S[-2]))
    d2 = np.max(np.abs(S[-1] - S[-3]))
    assert d1 > 1e-2 and d2 < 1e-6  # period two, clearly split (amplitude ~ sqrt(2 %))


@pytest.mark.parametrize("direction", [1, -1])
def test_neimark_sacker_detected_and_located(direction):
    pr, br = vdp(direction)
    ns = br.points_of("neimark-sacker")
    assert len(ns) == 1, [sp.type for sp in br.special_points]
    sp = ns[0]
    mod = np.abs(sp.multipliers)
    # a complex pair on the unit circle (location precision far below 1e-9)
    assert np.all(np.abs(mod - 1.0) < 1e-9)
    assert np.all(np.abs(sp.multipliers.imag) > 1e-3)
    assert 0.0 < sp.info["angle_rad"] < np.pi
    assert br.n_unstable[sp.index] == 0 and br.n_unstable[sp.index + 1] == 2
    assert_count_changes_explained(br)
    assert br.unexplained_stability_changes() == []
    if direction < 0:
        return  # brute force on one side is enough (it costs ~1000 periods of integration)
    # brute force: inside the locking region the orbit attracts; beyond the NS a torus
    # (stroboscopic points do not converge)
    k = sp.index
    inside, outside = br.params[k].copy(), br.params[k].copy()
    inside[0] = sp.par - direction * 0.01
    outside[0] = sp.par + direction * 0.01
    x_in = periodic_orbit(pr, inside, x_guess=sp.x0)
    S = stroboscopic(pr, inside, x_in + 1e-2, 200)  # |mu| ~ 0.91 here: 200 periods ~ 1e-8
    assert np.max(np.abs(S[-1] - x_in)) < 1e-6
    x_out = periodic_orbit(pr, outside, x_guess=sp.x0)
    S = stroboscopic(pr, outside, x_out + 1e-2, 300)
    spread = np.ptp(S[-100:, 0])
    assert spread > 1e-2  # quasi-periodic: the stroboscopic points fill a closed curve
