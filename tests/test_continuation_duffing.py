"""Forced Duffing x'' + c x' + x + alpha x^3 = F cos(w t): folds, stability, references."""

import functools

import numpy as np
import pytest
from scipy.integrate import odeint
from scipy.optimize import fsolve

from gyroval.rom.continuation import (Collocation, ContinuationOptions, Shooting, continuation,
                              periodic_orbit)
from gyroval.rom.continuation.examples import duffing

# (zeta, alpha, F): a hardening and a softening case with a clear bistable window
CASES = {"hardening": (0.03, 0.5, 0.1), "softening": (0.03, -0.1, 0.08)}


def params(w, zeta, alpha, F):
    return np.array([w, F, 2 * zeta, 1.0, alpha, 0.0, 0.0])


@functools.lru_cache(maxsize=None)
def frc(zeta, alpha, F, disc=None, **kw):
    pr = duffing()
    p0 = params(0.6, zeta, alpha, F)
    opts = ContinuationOptions(ds=0.05, ds_max=0.3, par_min=0.6, par_max=1.6, **kw)
    return pr, continuation(pr, periodic_orbit(pr, p0), p0, "omega",
                            disc or Collocation(ntst=30, m=6), opts)


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    zeta, alpha, F = CASES[request.param]
    pr, br = frc(zeta, alpha, F)
    return request.param, (zeta, alpha, F), pr, br


def assert_count_changes_explained(br):
    """Every change of the number of unstable multipliers lies in a step holding a special
    point of a matching kind (fold/branch point/PD: 1, NS: 2)."""
    weight = {"fold": 1, "branch-point": 1, "period-doubling": 1, "neimark-sacker": 2}
    for k in np.nonzero(np.diff(br.n_unstable))[0]:
        pts = [sp for sp in br.special_points if sp.index == k and sp.type in weight]
        assert pts, f"count change at step {k} without a special point"
        d = abs(int(br.n_unstable[k + 1]) - int(br.n_unstable[k]))
        total = sum(weight[sp.type] for sp in pts)
        assert d <= total and (total - d) % 2 == 0


def test_two_folds_and_middle_branch_unstable(case):
    name, _, _, br = case
    folds = br.points_of("fold")
    assert br.stop_reason == "parameter bound reached"
    assert len(folds) == 2
    i0, i1 = sorted(sp.index for sp in folds)
    # stable - unstable (one real multiplier > 1) - stable, switching exactly at the folds
    assert br.stable[:i0 + 1].all() and br.stable[i1 + 1:].all()
    assert np.all(br.n_unstable[i0 + 1:i1 + 1] == 1)
    assert np.all(np.abs(br.multipliers[i0 + 1:i1 + 1, 0].imag) == 0)
    assert np.all(br.multipliers[i0 + 1:i1 + 1, 0].real > 1)
    for sp in folds:
        # at a fold one multiplier is +1 (forced system: no trivial multiplier)
        assert abs(sp.info["critical_multiplier"] - 1.0) < 1e-8
    assert_count_changes_explained(br)
    # softening folds lie below resonance, hardening above
    side = np.sign(CASES[name][1])
    assert all(np.sign(sp.par - 1.0) == side for sp in folds)


def _sweep(c, alpha, F, omegas, x0, periods=60):
    """Quasi-static brute-force sweep (LSODA): per w, the amplitude max|x| of the last period
    and whether the motion has settled (stroboscopic drift over that period < 1e-3 max|x|)."""
    def rhs(x, t, w):
        return [x[1], -c * x[1] - x[0] - alpha * x[0] ** 3 + F * np.cos(w * t)]
    x, amps, settled = np.array(x0, dtype=float), [], []
    for w in omegas:
        T = 2 * np.pi / w
        x = odeint(rhs, x, [0.0, (periods - 1) * T], args=(w,), rtol=1e-9, atol=1e-11,
                   mxstep=100000)[-1]
        sol = odeint(rhs, x, np.linspace(0, T, 81), args=(w,), rtol=1e-9, atol=1e-11)
        amps.append(np.max(np.abs(sol[:, 0])))
        settled.append(np.max(np.abs(sol[-1] - x)) < 1e-3 * amps[-1])
        x = sol[-1]
    return np.array(amps), np.array(settled)


@pytest.mark.parametrize("which", ["big", "small"])
def test_folds_against_brute_force_sweep(case, which):
    """Sweep across each fold towards the side where its stable branch ends: the orbit must
    stay settled on the branch up to the fold and be lost within the next sweep step."""
    name, (zeta, alpha, F), pr, br = case
    folds = sorted(br.points_of("fold"), key=lambda sp: sp.xmax[0])
    fold, other = (folds[1], folds[0]) if which == "big" else (folds[0], folds[1])
    direction = np.sign(fold.par - other.par)  # the stable branch through `fold` ends beyond it
    dw = 1e-3
    # start ~5 steps before the fold, on the stable segment of the branch that ends there
    i_f, i_o = fold.index, other.index
    seg = range(0, i_f + 1) if i_f < i_o else range(i_f + 1, len(br))
    w_start = fold.par - direction * 5 * dw
    k = min((k for k in seg if br.stable[k]), key=lambda k: abs(br.par[k] - w_start))
    n = int(np.ceil(abs(fold.par - br.par[k]) / dw)) + 4
    omegas = br.par[k] + direction * dw * np.arange(n)
    amps, settled = _sweep(2 * zeta, alpha, F, omegas, br.x0[k])
    jumped = np.concatenate([[False], np.abs(np.diff(amps)) > 0.25 * amps[:-1]])
    lost = ~settled | jumped
    assert lost.any(), "the sweep never left the branch"
    j = int(np.argmax(lost))  # first frequency where the branch is lost
    assert j > 0
    lo, hi = sorted((omegas[j - 1], omegas[j]))
    # the fold lies within the sweep step where the branch is lost
    assert lo - 1e-12 <= fold.par <= hi + 1e-12, (fold.par, omegas[j - 1], omegas[j])


def _hb1_fold(c, alpha, F, w0, a0):
    """One-harmonic balance: Z[(1 - w^2 + 3/4 alpha Z)^2 + (c w)^2] = F^2, Z = A^2; folds
    where additionally d/dZ = 0."""
    b = 0.75 * alpha

    def eq(v):
        Z, w = v
        D = 1.0 - w * w + b * Z
        return [Z * (D * D + (c * w) ** 2) - F * F, D * D + (c * w) ** 2 + 2 * b * Z * D]
    Z, w = fsolve(eq, [a0**2, w0], xtol=1e-13)
    assert np.allclose(eq([Z, w]), 0, atol=1e-14)
    return w, np.sqrt(Z)


@pytest.mark.parametrize("alpha", [0.1, -0.1])
def test_folds_against_one_harmonic_balance(alpha):
    """Small amplitude (alpha A^2 <~ 0.1, zeta = 0.005): HB1 neglects the third harmonic,
    whose effect on the fold frequency is O((alpha A^2)^2) (observed coefficient ~1/60)."""
    zeta, F = 0.005, 0.01
    _, br = frc(zeta, alpha, F)
    folds = br.points_of("fold")
    assert len(folds) == 2
    for sp in folds:
        w_hb, a_hb = _hb1_fold(2 * zeta, alpha, F, sp.par, sp.xmax[0])
        eps = abs(alpha) * sp.xmax[0] ** 2
        # tolerance 0.05 eps^2: three times the observed neglected-harmonic coefficient
        assert abs(w_hb - sp.par) / sp.par <= 0.05 * eps**2, (sp.par, w_hb, eps)
        assert abs(a_hb - sp.xmax[0]) / sp.xmax[0] <= 0.1 * eps  # amplitude: O(eps) third harmonic


def test_fold_location_precision_and_shooting_agreement():
    zeta, alpha, F = CASES["hardening"]
    pr, br = frc(zeta, alpha, F)
    folds = br.points_of("fold")
    # re-locate with much tighter Newton/location tolerances from a point before each fold
    for sp in folds:
        k = sp.index
        p0 = br.params[k]
        d = int(np.sign(br.tangents[k][-1]))
        tight = ContinuationOptions(ds=0.02, ds_max=0.05, max_steps=12, newton_tol=1e-13,
                                    event_newton_tol=1e-15, event_tol=1e-15, direction=d)
        br2 = continuation(pr, br.u[k], p0, "omega", Collocation(ntst=30, m=6), tight)
        f2 = br2.points_of("fold")
        assert f2, br2.stop_reason
        # location precision: < 1e-10 relative in the parameter
        assert abs(f2[0].par - sp.par) / sp.par < 1e-10
        # the independent discretisation (multiple shooting, fixed-step RK8) from the same start
        sh = Shooting(nseg=10, method="rk8", nsteps=12)
        opts = ContinuationOptions(ds=0.05, ds_max=0.1, max_steps=8, direction=d)
        br3 = continuation(pr, br.x0[k], p0, "omega", sh, opts)
        f3 = br3.points_of("fold")
        assert f3, br3.stop_reason
        # 1e-9: collocation (m=6, ntst=30) and RK8 truncation errors are ~1e-11
        assert abs(f3[0].par - sp.par) / sp.par < 1e-9
        np.testing.assert_allclose(f3[0].xmax, sp.xmax, rtol=0, atol=1e-8)
