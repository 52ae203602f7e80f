"""The one continuation driver: periodic orbits and fold curves are problems of the same loop;
the cusp is an event located by the driver's event machinery; the discretisations carry no
call-dependent state; the DOP853 tableau satisfies its order conditions."""

import numpy as np
import pytest

from gyroval.rom.continuation import (Collocation, ContinuationOptions, Shooting, continuation,
                                      fold_continuation, periodic_orbit)
from gyroval.rom.continuation import dop853_tableau as dop
from gyroval.rom.continuation.branch import PointInfo
from gyroval.rom.continuation.driver import ContinuationRun, CurvePoint, StepRecord
from gyroval.rom.continuation.examples import duffing

ALPHA, ZETA = 0.3, 0.02


def hb1_cusp(c, alpha):
    """Cusp of the one-harmonic-balance Duffing response (derived in test_continuation_folds)."""
    w = (np.sqrt(3) * c + np.sqrt(3 * c * c + 4)) / 2
    D = -c * w / np.sqrt(3)
    Z = -2 * D / (0.75 * alpha)
    return w, np.sqrt(Z * 4 * D * D), Z


@pytest.fixture(scope="module")
def duffing_folds():
    pr = duffing()
    c = 2 * ZETA
    w_c, F_c, Z_c = hb1_cusp(c, ALPHA)
    p0 = np.array([0.8, 3 * F_c, c, 1.0, ALPHA, 0.0, 0.0])
    disc = Collocation(ntst=30, m=6)
    br = continuation(pr, periodic_orbit(pr, p0), p0, "omega", disc,
                      ContinuationOptions(ds=0.05, ds_max=0.3, par_min=0.8, par_max=1.5))
    return pr, disc, br, (w_c, F_c, Z_c)


def _fold_curve(pr, disc, fold, direction, F_hi, stop_at_cusp=True):
    return fold_continuation(pr, fold, ("omega", "F"), disc,
                             ContinuationOptions(ds=0.02, ds_max=0.1, max_steps=200),
                             bounds={"F": (0.0, F_hi)}, direction=direction,
                             stop_at_cusp=stop_at_cusp)


def _check_run(run, kind, n_points):
    assert type(run) is ContinuationRun and run.problem_kind == kind
    assert len(run.points) == n_points
    assert all(type(p) is CurvePoint and type(p.info) is PointInfo for p in run.points)
    assert all(type(s) is StepRecord for s in run.steps)
    # every accepted point after the start is one "accepted" step of the log
    assert sum(s.outcome == "accepted" for s in run.steps) == n_points - 1


def test_orbits_and_fold_curves_go_through_one_driver(duffing_folds):
    pr, disc, br, (w_c, F_c, _) = duffing_folds
    _check_run(br.run, "periodic-orbit", len(br))
    fold = br.points_of("fold")[0]
    fc = _fold_curve(pr, disc, fold, -1, 1.0)
    _check_run(fc.run, "fold-curve", len(fc))
    # the records are the results: the run's points are the Branch's and the FoldCurve's
    assert np.array_equal([p.y[-1] for p in br.run.points], br.par)
    assert np.array_equal([p.y[-2] for p in fc.run.points], fc.par_a)
    assert np.array_equal([p.y[-1] for p in fc.run.points], fc.par_b)
    # each fold-curve point is a fold of the orbit problem: a multiplier at +1 (collocation:
    # exactly where Ju is singular, i.e. g = 0 to Newton's tolerance; measured 4e-14)
    for mu in fc.multipliers:
        assert np.min(np.abs(mu - 1.0)) < 1e-10


def test_cusp_is_a_located_event_at_the_closed_form_estimate(duffing_folds):
    pr, disc, br, (w_c, F_c, Z_c) = duffing_folds
    cusps = []
    for fold in br.points_of("fold"):
        fc = _fold_curve(pr, disc, fold, -1, 1.0)
        assert fc.stop_reason == "cusp reached (fold curve turns back)"
        (cusp,) = fc.points_of("cusp")
        # located by the driver's EventLocator: Brent on the arclength along the step,
        # test function t_b (the F-component of the unit tangent) driven to ~0 there
        # (Brent to event_tol = 1e-13 of the step; measured |t_b| 5e-14)
        assert {"sigma", "test_value", "tangent_a", "tangent_b"} <= set(cusp.info)
        assert abs(cusp.info["test_value"]) < 1e-10 and cusp.info["test_value"] == cusp.info["tangent_b"]
        # a cusp, not a mere extremum of F: t_a vanishes too (measured 1e-13; an extremum of
        # F alone keeps |t_a| ~ 1)
        assert abs(cusp.info["tangent_a"]) < 1e-8
        # the curve ends at the event: its last point is the cusp
        assert cusp.index == len(fc) - 1 and fc.par_a[-1] == cusp.par
        cusps.append((cusp.par, cusp.info["par_b"]))
    assert abs(cusps[0][0] - cusps[1][0]) < 1e-9 and abs(cusps[0][1] - cusps[1][1]) < 1e-9 * F_c
    # one-harmonic balance neglects the third harmonic (eps = alpha A^2): tolerances as in
    # test_continuation_folds (frequency O(eps^2), forcing O(eps), 3-5x the observed errors)
    eps = ALPHA * Z_c
    w, F = cusps[0]
    assert abs(w - w_c) / w_c <= 0.05 * eps**2
    assert abs(F - F_c) / F_c <= 0.1 * eps


def test_cusp_event_without_stopping_passes_onto_the_other_fold(duffing_folds):
    """stop_at_cusp=False: the cusp is reported and the curve goes on through it onto the
    other fold branch, up to the bound, where it must meet that fold's own curve."""
    pr, disc, br, (w_c, F_c, _) = duffing_folds
    lo_fold, hi_fold = sorted(br.points_of("fold"), key=lambda sp: sp.par)
    F_hi = 4 * F_c  # above the start (3 F_c)
    through = _fold_curve(pr, disc, hi_fold, -1, F_hi, stop_at_cusp=False)
    direct = _fold_curve(pr, disc, lo_fold, +1, F_hi)
    assert len(through.points_of("cusp")) == 1
    assert through.stop_reason == direct.stop_reason == "parameter bound reached"
    assert through.par_b[-1] == pytest.approx(F_hi, rel=1e-12)
    # the same fold of the orbit problem at F_hi, reached from both sides (Newton tolerance
    # 1e-10 relative, well conditioned away from the cusp; measured 2e-16)
    assert through.par_a[-1] == pytest.approx(direct.par_a[-1], rel=1e-10)


def test_dop853_tableau_order_conditions():
    """The published tableau (dop853_tableau.py) against the Runge-Kutta order conditions:
    row sums a 1 = c, quadrature b c^(q-1) = 1/q (q = 1..8), and two tree conditions."""
    A, B, C = dop.A, dop.B, dop.C
    assert A.shape == (12, 12) and np.all(np.triu(A) == 0.0)
    np.testing.assert_allclose(A.sum(axis=1), C, rtol=0, atol=1e-14)
    for q in range(1, 9):
        assert B @ C ** (q - 1) == pytest.approx(1.0 / q, abs=1e-14)
    assert B @ (A @ C) == pytest.approx(1.0 / 6.0, abs=1e-14)
    assert B @ (C * (A @ C)) == pytest.approx(1.0 / 8.0, abs=1e-14)


def test_discretisations_hold_no_call_dependent_state():
    """Results of a discretisation do not depend on what it computed before."""
    pr = duffing()
    p0 = np.array([1.1, 0.05, 0.04, 1.0, ALPHA, 0.0, 0.0])
    p1 = p0.copy()
    p1[0] = 1.2
    sh = Shooting(nseg=4, method="rk8", nsteps=30)
    u0 = sh.unknowns_from_orbit(pr, periodic_orbit(pr, p0), p0)
    u1 = sh.unknowns_from_orbit(pr, periodic_orbit(pr, p1), p1)
    fresh = sh.extrema(pr, u0, p0)
    before = dict(vars(sh))
    sh.evaluate(pr, u1, p1, [0])
    after_other = sh.extrema(pr, u0, p0)
    sh.evaluate(pr, u0, p0, [0])
    after_same = sh.extrema(pr, u0, p0)
    assert vars(sh).keys() == before.keys()
    assert all(np.all(vars(sh)[k] == v) for k, v in before.items())
    for ext in (after_other, after_same):
        assert np.array_equal(ext[0], fresh[0]) and np.array_equal(ext[1], fresh[1])
