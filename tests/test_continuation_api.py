"""Stopping (user predicate, failures, bounds, max steps), exports, and the start helpers."""

import csv
import json

import numpy as np
import pytest

from gyroval.rom.continuation import (Collocation, ContinuationOptions, PeriodicForcedProblem, Shooting,
                              amplitude_homotopy, continuation, periodic_orbit)
from gyroval.rom.continuation.examples import duffing

P_HARD = np.array([0.6, 0.1, 0.06, 1.0, 0.5, 0.0, 0.0])  # hardening Duffing, folds near 1.13/1.28


def test_user_stop_predicate_ends_branch_with_its_reason():
    pr = duffing()
    limit = 1.0

    def gap_closed(pt):
        return f"gap closed: x reached {limit}" if pt.xmax[0] >= limit else None

    br = continuation(pr, periodic_orbit(pr, P_HARD), P_HARD, "omega", Collocation(ntst=30, m=6),
                      ContinuationOptions(ds=0.05, ds_max=0.2, par_max=1.6, stop=gap_closed))
    assert br.stop_reason == "gap closed: x reached 1.0"
    assert br.xmax[-1, 0] >= limit and np.all(br.xmax[:-1, 0] < limit)
    end = br.special_points[-1]
    assert end.type == "endpoint" and end.info["reason"] == br.stop_reason


def electrostatic_like():
    """x'' + c x' + x = F cos(w t) + b / (1 - x)^2 - b; f raises beyond x = 0.45 ('pull-in'),
    as a user model may do where it is invalid."""
    def f(t, x, p):
        w, F, c, b = p
        if np.any(np.asarray(x[0]) > 0.45):
            raise ValueError("pull-in: x beyond 0.45")
        return np.array([x[1], -c * x[1] - x[0] + F * np.cos(w * t) + b / (1 - x[0]) ** 2 - b])

    def dfdx(t, x, p):
        w, F, c, b = p
        return np.array([[0.0, 1.0], [-1 + 2 * b / (1 - x[0]) ** 3, -c]])

    def dfdp(t, x, p):
        w, F, c, b = p
        return np.array([[0, 0, 0, 0], [-F * t * np.sin(w * t), np.cos(w * t), -x[1],
                                        1 / (1 - x[0]) ** 2 - 1]])

    def dfdt(t, x, p):
        return np.array([0.0, -p[1] * p[0] * np.sin(p[0] * t)])
    return PeriodicForcedProblem(f, dfdx, dfdp, 2, ("omega", "F", "c", "b"), "omega", dfdt=dfdt)


def test_failure_in_user_model_ends_branch_cleanly():
    pr = electrostatic_like()
    p0 = np.array([0.9, 0.02, 0.02, 0.05])
    br = continuation(pr, periodic_orbit(pr, p0), p0, "F", Collocation(ntst=20, m=4),
                      ContinuationOptions(ds=0.01, ds_max=0.05, ds_min=1e-5, par_max=1.0))
    assert br.stop_reason.startswith("corrector failed at the minimum step size")
    assert "pull-in" in br.stop_reason
    assert len(br) > 3 and np.all(br.xmax[:, 0] <= 0.451)  # f is only evaluated at collocation points


def test_bounds_max_steps_and_wrong_derivative_warning():
    pr = duffing()
    opts = ContinuationOptions(ds=0.05, par_max=0.8)
    br = continuation(pr, periodic_orbit(pr, P_HARD), P_HARD, "omega", Collocation(ntst=20, m=4), opts)
    assert br.stop_reason == "parameter bound reached" and br.par[-1] == pytest.approx(0.8, abs=1e-13)
    br = continuation(pr, periodic_orbit(pr, P_HARD), P_HARD, "omega", Collocation(ntst=20, m=4),
                      ContinuationOptions(ds=0.01, max_steps=5))
    assert br.stop_reason == "maximum number of steps reached" and len(br) == 5
    assert br.warnings == []
    with pytest.raises(KeyError, match="unknown parameter 'freq'"):
        continuation(pr, np.zeros(2), P_HARD, "freq", Collocation(), ContinuationOptions())
    bad = PeriodicForcedProblem(pr.f, pr.dfdx, lambda t, x, p: 2 * pr.dfdp(t, x, p), 2,
                                pr.par_names, "omega", dfdt=pr._dfdt, vectorized=True)
    br = continuation(bad, periodic_orbit(pr, P_HARD), P_HARD, "omega", Collocation(ntst=20, m=4),
                      ContinuationOptions(ds=0.01, max_steps=3))
    assert any("dfdp" in w for w in br.warnings)


def test_exports(tmp_path):
    pr = duffing()
    br = continuation(pr, periodic_orbit(pr, P_HARD), P_HARD, "omega", Collocation(ntst=20, m=4),
                      ContinuationOptions(ds=0.05, ds_max=0.3, par_max=1.6))
    d = json.loads(json.dumps(br.to_dict()))
    assert len(d["points"]) == len(br) and d["stop_reason"] == br.stop_reason
    assert [sp["type"] for sp in d["special_points"]].count("fold") == 2
    fold = next(sp for sp in d["special_points"] if sp["type"] == "fold")
    assert set(fold) >= {"par", "params", "xmax", "xmin", "multipliers"}
    assert fold["params"]["omega"] == fold["par"]
    assert d["points"][3]["multipliers"][0] == [br.multipliers[3, 0].real, br.multipliers[3, 0].imag]
    path = tmp_path / "frc.csv"
    br.to_csv(path)
    rows = list(csv.reader(open(path)))
    assert len(rows) == len(br) + 1 and rows[0][0] == "par"
    assert float(rows[5][rows[0].index("xmax_0")]) == br.xmax[4, 0]


def test_amplitude_homotopy_reaches_target_orbit():
    pr = duffing()
    p = P_HARD.copy()
    p[0] = 1.25  # inside the bistable window: the homotopy picks the branch connected to F = 0
    u, hb = amplitude_homotopy(pr, p, "F", Shooting())
    assert hb.stop_reason == "parameter bound reached" and hb.par[-1] == pytest.approx(p[1], abs=1e-14)
    lin = Shooting().evaluate(pr, u, p, [0])
    assert np.max(np.abs(lin.F)) < 1e-10  # a periodic orbit at exactly the target parameters
