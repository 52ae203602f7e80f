"""AUTO-07p bridge (validation.adapters.auto07p) against independent references.

Needs the optional extra 'auto' (bifpy, which vendors AUTO-07p) and gfortran; the tests
that run AUTO skip cleanly without them.  References are independent of AUTO: exact
formulas (forced linear oscillator), brute-force up/down sweeps by long integration and a
shooting solution of the fold conditions (forced softening Duffing oscillator).

What the tests measured (bifpy 0.3.0, bridge defaults NTST=60, NCOL=4, EPSL=EPSU=1e-10,
EPSS=1e-8; 2-core machine):
- linear oscillator, 0.5 <= omega <= 1.5 (164 points): max |x_max - |X|| / |X|max = 4e-10
  (the Newton tolerance EPSU = 1e-10), orbit vs exact phase 9e-10, L2 norm 6e-9, period
  to 1e-11, |multipliers| = exp(-zeta T) to 1e-6, no special point; same from a
  non-aligned simulated time series, both directions joined.
- softening Duffing (zeta = 0.01, x - 0.1 x^3, F = 0.02, homotopy in F from 0): LP at
  omega = 0.97295319836 and 0.95781980882; shooting gives 0.9729531983578 and
  0.9578198088212: relative 2.3e-12 and 1.3e-12 (AUTO prints 11 significant digits);
  x_max at the LPs to 5e-12 and 6e-11.  Brute-force sweeps (step 2e-4) jump in
  (0.97284, 0.97304] going up and [0.95774, 0.95794) going down.  Even AUTO's default
  constants (NTST=20, EPSS=1e-5, EPSL=EPSU=1e-7) give the LP frequencies to 2e-11, but
  the extrema at the LP only to ~1e-7 (they are linear in the location error along the
  branch, the frequency is quadratic).
- AUTO misses period-doubling labels when another non-trivial multiplier lies closer to
  the unit circle than the PD multiplier at the steps on either side of the crossing (its
  PD/TR test function follows only that closest multiplier): a lightly damped second mode
  (|mu| = 0.98) masks the PD of the escape oscillator at omega = 0.812036 with any step
  size tried; the bridge reports it in ``branch.unlabelled``.
"""

from __future__ import annotations

import math
import shutil
import sys

import numpy as np
import pytest
from scipy.integrate import odeint, solve_ivp
from scipy.optimize import fsolve, minimize_scalar

from gyroval.validation.adapters.auto07p import (
    AUTO_MISSING_MESSAGE,
    AutoOptions,
    ForcedODE,
    auto_available,
    continue_orbits,
    frequency_response,
    start_from_equilibrium,
    start_from_time_series,
)


@pytest.fixture(scope="module")
def auto_ok():
    pytest.importorskip("bifpy", reason=AUTO_MISSING_MESSAGE, exc_type=ImportError)
    if shutil.which("gfortran") is None:
        pytest.skip(AUTO_MISSING_MESSAGE)
    assert auto_available()
    return True


# ---------------------------------------------------------------------------------------
# Without AUTO
# ---------------------------------------------------------------------------------------


def test_missing_bifpy_raises_clear_import_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "bifpy", None)
    monkeypatch.setitem(sys.modules, "bifpy.auto", None)
    system = ForcedODE(("x", "y"), lambda x, p, c, s: [x[1], -x[0] + p["F"] * c],
                       {"omega": 0.5, "F": 0.1})
    start = start_from_equilibrium(system, {"F": 0.0})
    with pytest.raises(ImportError, match=r"optional extra 'auto'.*gfortran"):
        continue_orbits(system, "F", (0.0, 1.0), start)
    assert not auto_available()


def test_from_expressions_forcing_harmonics_and_constants():
    pytest.importorskip("sympy")
    system = ForcedODE.from_expressions(
        ["x", "y"],
        ["y", "-k*x - c*y + a*V**2/(1 - x)**2 + b*sin(2*omega*t + 0.3)"],
        parameters={"omega": 1.3, "a": 0.2, "vac": 0.4},
        constants={"k": 1.1, "c": 0.01, "b": 0.05},
        auxiliaries={"V": "2 + vac*cos(omega*t)"})
    rng = np.random.default_rng(1)
    for _ in range(20):
        t, x, y = rng.uniform(-3, 3), rng.uniform(-0.5, 0.5), rng.uniform(-1, 1)
        w, a, vac = 1.3, 0.2, 0.4
        want = -1.1 * x - 0.01 * y + a * (2 + vac * math.cos(w * t)) ** 2 / (1 - x) ** 2 \
            + 0.05 * math.sin(2 * w * t + 0.3)
        got = system.f(t, [x, y])
        assert got[0] == y
        assert abs(got[1] - want) <= 1e-14 * (1 + abs(want))
    with pytest.raises(ValueError, match="integer"):
        ForcedODE.from_expressions(["x"], ["cos(omega*t/2)"], parameters={"omega": 1.0})
    with pytest.raises(ValueError, match="unknown names"):
        ForcedODE.from_expressions(["x"], ["zz*x"], parameters={"omega": 1.0})


# ---------------------------------------------------------------------------------------
# Forced linear oscillator: exact FRC and phase
# ---------------------------------------------------------------------------------------

ZL, FL = 0.05, 0.1


def _linear():
    return ForcedODE.from_expressions(["x", "y"], ["y", "-2*zeta*y - x + F*cos(omega*t)"],
                                      parameters={"omega": 0.5, "F": FL},
                                      constants={"zeta": ZL})


def _exact_X(w):
    return FL / complex(1 - w * w, 2 * ZL * w)


def _check_linear_branch(branch, lo, hi):
    assert branch.special("LP") == [] and branch.special("PD") == [] and branch.special("TR") == []
    assert branch.unlabelled == ()
    assert "bound" in branch.stop_reason
    ws = branch.values("omega")
    assert ws.min() <= lo + 0.02 and ws.max() >= hi - 1e-9
    amax = max(abs(_exact_X(w)) for w in ws)
    err_amp = err_phase = err_l2 = err_mu = 0.0
    for pt in branch.points:
        w = pt["omega"]
        X = _exact_X(w)
        A = abs(X)
        assert pt.stable is True
        assert pt.period == pytest.approx(2 * math.pi / w, rel=1e-9)
        err_amp = max(err_amp, abs(pt.x_max[0] - A), abs(pt.x_min[0] + A),
                      abs(pt.x_max[1] - w * A), abs(pt.x_min[1] + w * A))
        err_l2 = max(err_l2, abs(pt.l2_norm - A * math.sqrt((1 + w * w) / 2)) / A)
        _, states, phase = pt.orbit
        exact = (X * np.exp(1j * phase)).real
        err_phase = max(err_phase, np.abs(states[:, 0] - exact).max())
        mu = np.abs(pt.multipliers)
        err_mu = max(err_mu, np.abs(mu / math.exp(-ZL * pt.period) - 1).max())
    print(f"\nlinear FRC: {len(branch.points)} points, amplitude err {err_amp / amax:.1e}, "
          f"phase err {err_phase / amax:.1e}, L2 err {err_l2:.1e}, |multiplier| err {err_mu:.1e}, "
          f"{branch.wall_time:.2f} s")
    assert err_amp <= 1e-8 * amax
    assert err_phase <= 1e-8 * amax
    assert err_l2 <= 1e-7  # l2 from AUTO's 11-digit L2-NORM: sqrt(L^2 - 1) loses ~1 digit
    assert err_mu <= 1e-4  # fort.9 prints 6 digits; AUTO's Floquet solver adds ~1e-5


def test_linear_oscillator_frc_is_exact(auto_ok):
    branch = frequency_response(_linear(), (0.5, 1.5), start="linear")
    assert len(branch.points) >= 50
    _check_linear_branch(branch, 0.5, 1.5)


def test_linear_oscillator_from_time_series_both_directions(auto_ok):
    system = _linear()
    w0 = 0.9
    T = 2 * math.pi / w0
    sol = solve_ivp(lambda t, z: system.f(t, z, system.params(omega=w0)), (0, 80 * T), [0.0, 0.0],
                    method="DOP853", rtol=1e-11, atol=1e-13, dense_output=True)
    t = np.linspace(77.3 * T, 80.1 * T, 1001)  # not aligned with the forcing phase
    start = start_from_time_series(system, t, sol.sol(t), {"omega": w0})
    branch = frequency_response(system, (0.8, 1.0), omega_start=w0, start=start)
    assert len(branch.runs) == 2  # down from 0.9 and up from 0.9, joined
    ws = branch.values("omega")
    assert np.all(np.diff(ws) > 0)
    _check_linear_branch(branch, 0.8, 1.0)


# ---------------------------------------------------------------------------------------
# Forced softening Duffing: x'' + 2 zeta x' + x - 0.1 x^3 = F cos(omega t)
# ---------------------------------------------------------------------------------------

ZD, A3, FD = 0.01, 0.1, 0.02


def _duffing():
    return ForcedODE.from_expressions(
        ["x", "y"], ["y", "-2*zeta*y - x + a3*x**3 + F*cos(omega*t)"],
        parameters={"omega": 0.8, "F": FD}, constants={"zeta": ZD, "a3": A3})


@pytest.fixture(scope="module")
def duffing_branch(auto_ok):
    return frequency_response(_duffing(), (0.8, 1.2), amplitude="F", start="homotopy")


def _hb_folds():
    """One-harmonic balance folds (independent of AUTO), to place the sweep windows."""
    k = 0.75 * A3

    def eqs(q):
        A, w = q
        a = 1 - w * w - k * A * A
        return [A * A * (a * a + 4 * ZD * ZD * w * w) - FD * FD,
                2 * A * (a * a + 4 * ZD * ZD * w * w) - A * A * 2 * a * (2 * k * A)]

    return sorted(fsolve(eqs, g, xtol=1e-13)[1] for g in ((0.55, 0.973), (1.03, 0.958)))


def _settle(w, z, periods_max=2000, chunk=20, tol=1e-8):
    """Integrate at frequency w from z (at forcing phase 0) until the Poincare map settles;
    returns the state at phase 0 and the amplitude max x over one period."""
    T = 2 * math.pi / w

    def f(s, t):
        return [s[1], -2 * ZD * s[1] - s[0] + A3 * s[0] ** 3 + FD * math.cos(w * t)]

    done = 0
    while done < periods_max:
        tt = np.arange(chunk + 1) * T
        sol = odeint(f, z, tt, rtol=1e-10, atol=1e-12, mxstep=100000)
        z = sol[-1]
        done += chunk
        if np.abs(sol[-1] - sol[-2]).max() < tol:
            break
    x = odeint(f, z, np.linspace(0, T, 513), rtol=1e-10, atol=1e-12)[:, 0]
    return z, float(x.max())


def _sweep(w_start, w_fine, w_end, coarse, fine, z0):
    """Brute-force sweep w_start -> w_end (coarse steps until w_fine, then fine ones), each
    step starting from the previous settled state; returns the bracket of the first jump."""
    sgn = 1.0 if w_end > w_start else -1.0
    w, (z, amp) = w_start, _settle(w_start, z0)
    while sgn * (w_end - w) > 1e-12:
        step = coarse if sgn * (w_fine - w) > 1e-12 else fine
        w_new = w + sgn * step
        z_new, amp_new = _settle(w_new, z)
        if abs(amp_new - amp) > 0.15:
            return w, w_new
        w, z, amp = w_new, z_new, amp_new
    raise AssertionError("no jump found in the sweep")


def test_duffing_two_folds_against_brute_force_sweeps(duffing_branch):
    branch = duffing_branch
    lps = sorted(sp["omega"] for sp in branch.special("LP"))
    assert len(lps) == 2
    assert branch.special("PD") == [] and branch.special("TR") == []
    assert branch.unlabelled == ()
    # stable below the first fold (in path order), unstable between the folds, stable after
    i1, i2 = sorted(sp.index for sp in branch.special("LP"))
    stab = [pt.stable for pt in branch.points]
    assert all(stab[: i1 - 1]) and not any(stab[i1 + 1: i2 - 1]) and all(stab[i2 + 1:])
    hb_lo, hb_hi = _hb_folds()
    fine = 2e-4
    # up-sweep from below the lower fold (single attractor): jumps up just past LP(high)
    up = _sweep(hb_lo - 4e-3, hb_hi - 2e-3, hb_hi + 3e-3, 2e-3, fine, [0.0, 0.0])
    # down-sweep from above the upper fold (single attractor): jumps down just below LP(low)
    down = _sweep(hb_hi + 4e-3, hb_lo + 2e-3, hb_lo - 3e-3, 2e-3, fine, [0.0, 0.0])
    print(f"\nDuffing LPs (AUTO) {lps}; up-sweep jump in {up}, down-sweep jump in {down} "
          f"(step {fine}); AUTO {branch.wall_time:.2f} s, {len(branch.points)} points")
    assert up[0] < lps[1] <= up[1]
    assert down[1] <= lps[0] < down[0]


def _shooting_fold(w, z):
    """Fold of the forced Duffing by shooting: phi_T(z) = z and det(M - I) = 0 in (z, w)."""

    def rhs(t, s, w):
        M = s[2:].reshape(2, 2)
        J = np.array([[0.0, 1.0], [-1.0 + 3 * A3 * s[0] ** 2, -2 * ZD]])
        return np.concatenate([[s[1], -2 * ZD * s[1] - s[0] + A3 * s[0] ** 3 + FD * math.cos(w * t)],
                               (J @ M).ravel()])

    def G(q):
        s = solve_ivp(rhs, (0, 2 * math.pi / q[2]), [q[0], q[1], 1, 0, 0, 1], args=(q[2],),
                      method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
        return [s[0] - q[0], s[1] - q[1], np.linalg.det(s[2:].reshape(2, 2) - np.eye(2))]

    q = fsolve(G, [z[0], z[1], w], xtol=1e-13)
    T = 2 * math.pi / q[2]
    sol = solve_ivp(lambda t, s: rhs(t, np.concatenate([s, [1, 0, 0, 1]]), q[2])[:2], (0, T),
                    q[:2], method="DOP853", rtol=1e-13, atol=1e-14, dense_output=True)
    tt = np.linspace(0, T, 4001)
    X = sol.sol(tt)
    xmax = []
    for i in range(2):  # refine the sampled maximum between its neighbours
        j = int(np.argmax(X[i]))
        r = minimize_scalar(lambda s: -sol.sol(s % T)[i], method="bounded",
                            bounds=(tt[j] - T / 4000, tt[j] + T / 4000),
                            options={"xatol": 1e-13})
        xmax.append(max(-r.fun, X[i].max()))
    return q[2], np.array(xmax)


def test_duffing_fold_frequencies_precise_against_shooting(duffing_branch):
    errs, xerrs = [], []
    for sp in duffing_branch.special("LP"):
        _, states, phase = sp.point.orbit
        k = int(np.argmin(np.abs(np.angle(np.exp(1j * phase)))))  # forcing phase ~ 0
        w_ref, xmax_ref = _shooting_fold(sp["omega"] * (1 + 1e-6), states[k])
        errs.append(abs(sp["omega"] - w_ref) / w_ref)
        xerrs.append(np.abs(sp.point.x_max - xmax_ref).max())
    print(f"\nLP frequency relative error vs shooting: {errs}; x_max error at LP: {xerrs}")
    assert max(errs) <= 1e-9  # the issue asks 1e-7; AUTO prints 11 digits
    assert max(xerrs) <= 1e-7


# ---------------------------------------------------------------------------------------
# When AUTO misses a period doubling
# ---------------------------------------------------------------------------------------


def _escape(extra_mode_damping=None):
    states, rhs = ["x", "y"], ["y", "-beta*y - x + x**2 + F*sin(omega*t)"]
    if extra_mode_damping is not None:  # a decoupled, lightly damped second mode (z = 0)
        states += ["z", "zd"]
        rhs += ["zd", f"-2*{extra_mode_damping}*1.3*zd - 1.69*z"]
    return ForcedODE.from_expressions(states, rhs, parameters={"omega": 1.1, "F": 0.085},
                                      constants={"beta": 0.1})


def test_period_doubling_masked_by_a_lightly_damped_mode_is_reported(auto_ok):
    opts = AutoOptions(ntst=40, dsmax=0.02, max_norm=5.0)
    plain = frequency_response(_escape(), (0.6, 1.1), omega_start=1.1, amplitude="F",
                               options=opts)
    pds = plain.special("PD")
    assert len(pds) == 1 and plain.unlabelled == ()
    w_pd = pds[0]["omega"]
    assert w_pd == pytest.approx(0.812036, abs=2e-6)
    # same orbit, plus a decoupled mode with multipliers |mu| = exp(-0.002*1.3*T) ~ 0.98:
    # AUTO's PD test follows only the multiplier nearest the unit circle -> PD not labelled
    masked = frequency_response(_escape(0.002), (0.6, 1.1), omega_start=1.1, amplitude="F",
                                options=opts)
    assert masked.special("PD") == []
    missed = [u for u in masked.unlabelled if u.kind == "PD"]
    assert len(missed) == 1
    lo, hi = sorted(missed[0].bracket)
    print(f"\nPD at {w_pd:.7f} labelled without, missed with the extra mode "
          f"(unlabelled bracket {lo:.6f}..{hi:.6f})")
    assert lo <= w_pd <= hi
