"""validation.compare: the verdict on FEM runs started on unstable ROM orbits."""

import math

import numpy as np
import pytest

from gyroval.validation.scoring.errors import LEFT_REL, SATURATION_FIT_REL, departure_periods, unstable_departure

A_ROM = 0.7135


def logistic_departure(mu: float, periods: int, offset: float = 4e-4, seed: float = 3e-4,
                       target: float = 0.8465) -> np.ndarray:
    """Amplitude per period leaving an unstable orbit at multiplier mu: a constant model
    offset plus a deviation growing as mu^k that saturates at the stable orbit ``target``."""
    k = np.arange(periods)
    span = target / A_ROM - 1.0
    dev = span / (1.0 + (span / seed - 1.0) * mu ** (-k.astype(float)))
    return A_ROM * (1.0 + offset + dev)


@pytest.mark.parametrize("mu", [1.002, 1.0046, 1.02])
def test_growth_rate_recovered_despite_a_constant_model_offset(mu):
    # the fit uses per-period changes, which cancel the offset; a logistic's growth rate falls
    # as the deviation nears its 0.19 span (the fit window reaches 2e-2, 11 % of it): measured
    # 7.4 % below mu - 1 at all three mu; allowed 10 %
    n = int(departure_periods(mu, 3e-4, 0.3)) + 400
    r = unstable_departure(list(logistic_departure(mu, n)), A_ROM, mu, "steady", "upper")
    assert r["growth_per_period"] - 1.0 == pytest.approx(mu - 1.0, rel=0.1)
    assert r["verdict"] == "left to upper" and r["final_deviation"] > 0.1


def test_leaving_and_not_left_verdicts():
    mu = 1.0046
    a = logistic_departure(mu, 900)  # deviation 0.05 after 900 periods: moving, not arrived
    r = unstable_departure(list(a), A_ROM, mu, "not-converged", "upper")
    assert r["verdict"] == "leaving toward larger amplitude"  # no curve given: sides unnamed
    a = logistic_departure(mu, 300)  # 1.2e-3: inside LEFT_REL
    r = unstable_departure(list(a), A_ROM, mu, "not-converged", "upper")
    assert r["verdict"] == "not left" and r["final_deviation"] < LEFT_REL
    down = 2 * A_ROM - logistic_departure(mu, 2000)   # toward the smaller amplitude
    r = unstable_departure(list(down), A_ROM, mu, "steady", "lower")
    assert r["verdict"] == "left to lower"


def test_departure_periods():
    assert departure_periods(1.0046, 3e-4, 0.3) == pytest.approx(math.log(1000) / math.log(1.0046))
    assert departure_periods(0.999) == math.inf


@pytest.mark.parametrize("mu, rel", [(1.002, 0.01), (1.0046, 0.01), (1.01, 0.01), (1.02, 0.05)])
def test_growth_rate_with_stable_decay_and_saturation_term(mu, rel):
    # a departure run stopped once it has left (the report's budget: departure_periods to
    # 2 LEFT_REL), its start error also carrying a stable component decaying at r_s = 0.984 (the
    # default device's other multipliers): the plain fit is biased by both (the stable decay
    # early, the saturation late: measured 8-10 % low); with stable_decay the fit starts after
    # r_s^k = 0.1 and carries the saturation's first term: measured -0.6 % (mu = 1.002, 1.0046),
    # +0.6 % (1.01), -2.8 % (1.02, which leaves within ~200 periods: a short window after the
    # stable decay); the 1 V FEM run at 34 669 Hz: 0.2-0.3 % (docs/validation.md)
    r_s = 0.984
    n = max(int(departure_periods(mu, 3e-4, 2 * LEFT_REL)), 200)
    a = logistic_departure(mu, n) + A_ROM * 3e-4 * r_s ** np.arange(n) * np.cos(0.03 * np.arange(n))
    r = unstable_departure(list(a), A_ROM, mu, "not-converged", "upper", stable_decay=r_s)
    assert r["growth_per_period"] - 1.0 == pytest.approx(mu - 1.0, rel=rel)
    plain = unstable_departure(list(a), A_ROM, mu, "not-converged", "upper")
    assert abs(plain["growth_per_period"] / mu - 1) > abs(r["growth_per_period"] / mu - 1)
    assert r["verdict"] == "leaving toward larger amplitude"


def test_growth_rate_of_a_short_run_without_the_saturation_term():
    # a run that stops with its deviation below SATURATION_FIT_REL (the quick report's 300
    # periods: 1.1e-3): the fit after the stable decay is the plain one, the saturation term
    # (nearly collinear with k there) left out; on the quick FEM run: -0.3 % against the FEM
    # multiplier, +10 % with the term, +7.9 % for the plain fit from the window's start
    mu, r_s, n = 1.0046, 0.984, 300
    a = logistic_departure(mu, n, offset=0.0, seed=3e-5)
    r = unstable_departure(list(a), A_ROM, mu, "not-converged", "upper", stable_decay=r_s)
    assert r["final_deviation"] < SATURATION_FIT_REL and r["verdict"] == "not left"
    assert r["growth_per_period"] - 1.0 == pytest.approx(mu - 1.0, rel=0.01)


@pytest.mark.parametrize("mu", [1.002, 1.0046, 1.01])
def test_kicked_start_fits_against_the_orbit_amplitude(mu):
    # a start 3e-3 off the orbit along the unstable direction (the report's kicked transient):
    # the saturation term referenced to the orbit's amplitude (orbit_q_pp) recovers mu - 1 of the
    # logistic exactly (measured <= 6e-7 relative), referenced to the first period's it reads
    # 3.2 % low (the reference offset times the saturation coefficient); allowed 1e-4 and >= 2 %
    off = 4e-4
    n = max(int(departure_periods(mu, 3e-3, 2 * LEFT_REL)), 200)
    a = logistic_departure(mu, n, offset=off, seed=3e-3)
    r = unstable_departure(list(a), A_ROM, mu, "not-converged", "upper", stable_decay=0.984,
                           orbit_q_pp=A_ROM * (1 + off))
    assert r["growth_per_period"] - 1.0 == pytest.approx(mu - 1.0, rel=1e-4)
    first = unstable_departure(list(a), A_ROM, mu, "not-converged", "upper", stable_decay=0.984)
    assert abs((first["growth_per_period"] - 1.0) / (mu - 1.0) - 1.0) > 0.02
    assert r["verdict"] == "leaving toward larger amplitude"
