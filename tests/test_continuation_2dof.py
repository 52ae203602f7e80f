"""Shooting vs collocation on a forced 2-DOF (4-state) cubic oscillator with skew
(gyroscopic) velocity coupling: orbit extrema, multipliers and folds must agree."""

import functools
import time

import numpy as np

from gyroval.rom.continuation import (Collocation, ContinuationOptions, Shooting, continuation,
                              periodic_orbit)
from gyroval.rom.continuation.examples import gyroscopic_2dof

# omega, F, g, c1, c2, k1, k2, a1, a2: weakly nonlinear (a A^2 <~ 0.08), lightly damped
P0 = np.array([0.85, 0.012, 0.1, 0.01, 0.01, 1.0, 1.1, 0.05, 0.1])


@functools.lru_cache(maxsize=None)
def frc():
    pr = gyroscopic_2dof()
    t0 = time.perf_counter()
    br = continuation(pr, periodic_orbit(pr, P0), P0, "omega", Collocation(ntst=40, m=6),
                      ContinuationOptions(ds=0.02, ds_max=0.1, par_min=0.85, par_max=1.25))
    return pr, br, time.perf_counter() - t0


def test_frc_has_two_folds_and_an_unstable_segment():
    pr, br, elapsed = frc()
    assert br.stop_reason == "parameter bound reached"
    folds = br.points_of("fold")
    assert len(folds) == 2
    i0, i1 = sorted(sp.index for sp in folds)
    assert not br.stable[i0 + 1:i1 + 1].any() and br.stable[:i0 + 1].all() and br.stable[i1 + 1:].all()
    assert br.unexplained_stability_changes() == []
    print(f"collocation FRC: {len(br)} points in {elapsed:.2f} s")


def test_extrema_and_multipliers_agree_with_shooting():
    pr, br, _ = frc()
    sh = Shooting(rtol=1e-12, atol=1e-14)
    folds = sorted(sp.index for sp in br.points_of("fold"))
    picks = sorted(set(np.linspace(0, len(br) - 1, 5).astype(int)) | {folds[0] + 1, folds[1]})
    worst_x, worst_mu = 0.0, 0.0
    for k in picks:
        p = br.params[k]
        x0 = periodic_orbit(pr, p, x_guess=br.x0[k], shooting=sh)  # Newton at fixed omega
        xmax, xmin = sh.extrema(pr, x0, p)
        mu = np.linalg.eigvals(sh.evaluate(pr, x0, p, [0]).monodromy())
        worst_x = max(worst_x, np.max(np.abs(xmax - br.xmax[k])), np.max(np.abs(xmin - br.xmin[k])))
        worst_mu = max(worst_mu, np.max(np.abs(np.sort_complex(mu) - np.sort_complex(br.multipliers[k]))))
    print(f"max extrema difference {worst_x:.2e}, multipliers {worst_mu:.2e}")
    # the requirement: <= 1e-8 in the orbit extrema (observed ~1e-11: both schemes are
    # converged to well below it; collocation m=6, ntst=40; DOP853 rtol 1e-12)
    assert worst_x <= 1e-8
    assert worst_mu <= 1e-8
    assert any(not br.stable[k] for k in picks)  # unstable orbits are compared too


def test_folds_agree_with_shooting():
    pr, br, _ = frc()
    for sp in br.points_of("fold"):
        k = sp.index
        d = int(np.sign(br.tangents[k][-1]))
        b2 = continuation(pr, br.x0[k], br.params[k], "omega",
                          Shooting(nseg=10, method="rk8", nsteps=12),
                          ContinuationOptions(ds=0.02, ds_max=0.05, max_steps=5, direction=d))
        f2 = b2.points_of("fold")
        assert len(f2) == 1, b2.stop_reason
        # 1e-10 relative: both discretisations (collocation; multiple shooting with fixed-step
        # RK8) are converged to ~1e-12 here
        assert abs(f2[0].par - sp.par) / sp.par < 1e-10
        np.testing.assert_allclose(f2[0].xmax, sp.xmax, rtol=0, atol=1e-8)
