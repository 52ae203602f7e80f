"""validation.sweep: stepwise up/down sweeps, jumps by bisection, against continuation folds."""

import functools

import numpy as np
import pytest

from gyroval.rom.continuation import Collocation, ContinuationOptions, continuation, periodic_orbit
from gyroval.rom.continuation.examples import duffing
from gyroval.validation.checks.sweep import SweepPlan, hysteresis, jumped, run_chains, sweep_chain
from gyroval.validation.tasks.task import Task
from gyroval.validation.tasks.cache import TaskCache

ZETA, ALPHA, F = 0.03, 0.5, 0.1   # hardening Duffing with a bistable window (tests/test_continuation_duffing.py)


@functools.lru_cache(maxsize=None)
def duffing_folds() -> tuple[float, float]:
    pr = duffing()
    p0 = np.array([0.6, F, 2 * ZETA, 1.0, ALPHA, 0.0, 0.0])
    br = continuation(pr, periodic_orbit(pr, p0), p0, "omega", Collocation(ntst=30, m=6),
                      ContinuationOptions(ds=0.05, ds_max=0.3, par_min=0.6, par_max=1.6))
    lo, hi = sorted(sp.par for sp in br.points_of("fold"))
    return lo, hi


def make_task(freq, state):
    return Task("reference.toy_tasks:duffing_step", {"freq": freq, "state": state, "zeta": ZETA,
                                                      "alpha": ALPHA, "force": F}, f"w={freq:.4f}")


def test_plan_grid_and_errors():
    plan = SweepPlan(1.0, 1.5, 0.2, 0.05)
    assert np.allclose(plan.grid(), [1.0, 1.2, 1.4, 1.5]) and plan.direction == "up"
    assert np.allclose(plan.reversed().grid(), [1.5, 1.3, 1.1, 1.0]) and plan.reversed().direction == "down"
    with pytest.raises(ValueError, match="refine_hz"):
        SweepPlan(1.0, 1.5, 0.1, 0.2)
    with pytest.raises(ValueError, match="step_hz"):
        SweepPlan(1.0, 1.5, -0.1, 0.05)
    with pytest.raises(ValueError, match="f_stop_hz"):
        SweepPlan(1.0, 1.0, 0.1, 0.05)


def test_jump_criterion():
    a = {"outcome": "steady", "q_max": 1.0, "q_min": -1.0}
    assert not jumped(a, {"outcome": "steady", "q_max": 1.1, "q_min": -1.1}, 0.2)
    assert jumped(a, {"outcome": "steady", "q_max": 1.3, "q_min": -1.3}, 0.2)
    assert jumped(a, {"outcome": "pull-in", "q_max": None, "q_min": None}, 0.2)


def test_up_and_down_sweeps_jump_at_the_continuation_folds(tmp_path):
    # hardening: the up sweep rides the upper branch to the upper fold, the down sweep the lower
    # branch to the lower fold. Bisection to 2e-3 (in units of the linear frequency) brackets
    # each fold: the jump lies within [fold, fold + 2e-3 + delay] going up (mirror going down).
    # The delay - the orbit lingering near the fold's ghost for more than the step's 400
    # periods - measured 1e-4..1e-3 here; allowed 3e-3.
    lo, hi = duffing_folds()
    plan = SweepPlan(0.9, 1.5, 0.05, 0.002)  # 13 grid steps + bisections
    cache = TaskCache(tmp_path / "cache")
    chains = {"up": sweep_chain(plan, make_task), "down": sweep_chain(plan.reversed(), make_task)}
    res = run_chains(chains, cache, progress=False)
    up, down = res["up"], res["down"]
    assert len(up.jumps) == 1 and len(down.jumps) == 1
    ju, jd = up.jumps[0], down.jumps[0]
    assert ju["uncertainty_hz"] <= 0.001 and jd["uncertainty_hz"] <= 0.001
    assert hi - 0.002 <= ju["jump_hz"] <= hi + 0.003
    assert lo - 0.003 <= jd["jump_hz"] <= lo + 0.002
    assert ju["amplitude_after"] < ju["amplitude_before"] and jd["amplitude_after"] > jd["amplitude_before"]
    h = hysteresis(up, down)
    assert h["width_hz"] == pytest.approx(hi - lo, abs=0.005)
    # a second run replays every step from the cache (no new task runs: same results)
    n_files = len(list((tmp_path / "cache").glob("*.json")))
    again = run_chains({"up": sweep_chain(plan, make_task)}, cache, progress=False)["up"]
    assert again.jumps == up.jumps and len(list((tmp_path / "cache").glob("*.json"))) == n_files


def test_chains_on_a_process_pool_match_the_in_process_run(tmp_path):
    # the same sweeps on 2 worker processes (each chain's next step submitted as soon as its
    # previous one returns) give the same steps and jumps as one after the other in process
    plan = SweepPlan(1.0, 1.4, 0.1, 0.01)
    runs = []
    for workers, sub in ((1, "a"), (2, "b")):
        chains = {"up": sweep_chain(plan, make_task), "down": sweep_chain(plan.reversed(), make_task)}
        runs.append(run_chains(chains, TaskCache(tmp_path / sub), workers=workers, progress=False))
    for d in ("up", "down"):
        assert runs[0][d].steps == runs[1][d].steps and runs[0][d].jumps == runs[1][d].jumps
    assert len(runs[0]["up"].jumps) == 1 and len(runs[0]["down"].jumps) == 1


def test_interrupted_sweep_resumes_from_its_cached_steps(tmp_path):
    # a sweep stopped after 7 finished steps (here by an exception, as Ctrl-C would) keeps
    # them on disk; the rerun replays them from the cache and computes only the rest, and
    # ends exactly as an uninterrupted sweep does
    plan = SweepPlan(1.0, 1.4, 0.1, 0.01)
    built = []

    def failing_task(freq, state):
        if len(built) == 7:
            raise KeyboardInterrupt
        built.append(freq)
        return make_task(freq, state)

    cache = TaskCache(tmp_path / "cache")
    with pytest.raises(KeyboardInterrupt):
        run_chains({"up": sweep_chain(plan, failing_task)}, cache, progress=False)
    assert len(list((tmp_path / "cache").glob("*.json"))) == 7
    resumed = run_chains({"up": sweep_chain(plan, make_task)}, cache, progress=False)["up"]
    fresh = run_chains({"up": sweep_chain(plan, make_task)}, TaskCache(tmp_path / "fresh"), progress=False)["up"]
    assert resumed.steps == fresh.steps and resumed.jumps == fresh.jumps
    assert len(list((tmp_path / "cache").glob("*.json"))) == len(list((tmp_path / "fresh").glob("*.json")))
