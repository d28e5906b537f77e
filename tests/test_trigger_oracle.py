"""Every trigger rule in the Diagram against the oracle's own implementation."""

import numpy as np
import pytest

from oracle import run_algorithm_1
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.diagrams.closed_loop import shared_planner
from tlqr_drake.diagrams.simulate import simulate

#: (rule, threshold, scope): thresholds at which these seeds replan a few times.
SLOW = pytest.mark.slow
# initial and current (one- and two-sided) are also in tests/test_oracle.py.
CAR_CASES = [
    pytest.param("initial", 0.02, "team", marks=SLOW), ("spliced", 0.02, "team"),
    pytest.param("current", 0.02, "team", marks=SLOW),
    ("cost-to-go", 0.02, "team"), ("mahalanobis", 0.99, "team"), ("state", 0.3, "team"),
    ("spliced", 0.05, "agent"),
    pytest.param("mahalanobis", 0.999, "agent", marks=SLOW),
    pytest.param("state", 0.2, "agent", marks=SLOW),
]
# Three agents: the fast suite keeps one case of each kind of rule bookkeeping
# (a reference curve at both scopes, a covariance per agent); -m slow runs all.
TEAM_CASES = [
    ("spliced", 0.05, "team"), ("spliced", 0.05, "agent"),
    pytest.param("mahalanobis", 0.999, "agent", marks=SLOW),
    pytest.param("initial", 0.05, "team", marks=SLOW),
    pytest.param("current", 0.02, "team", marks=SLOW),
    pytest.param("cost-to-go", 0.05, "team", marks=SLOW),
    pytest.param("mahalanobis", 0.999, "team", marks=SLOW),
    pytest.param("state", 0.5, "team", marks=SLOW),
    pytest.param("current", 0.02, "agent", marks=SLOW),
    pytest.param("initial", 0.05, "agent", marks=SLOW),
    pytest.param("state", 0.3, "agent", marks=SLOW),
]


@pytest.fixture(scope="module")
def team():
    return load_scenario("three_cars")


def _agree(scenario, rule, threshold, scope, epsilon, seed, dwell=0, algorithm="tlqr2"):
    variant = scenario.replace(trigger={"threshold": threshold, "rule": rule, "scope": scope,
                                        "dwell": dwell})
    result = simulate(variant, algorithm, epsilon, seed)
    oracle = run_algorithm_1(variant, ALGORITHMS[algorithm], epsilon, result.noise,
                             shared_planner(scenario))
    assert result.replan_steps == oracle.replan_steps
    np.testing.assert_allclose(result.states, oracle.states, rtol=0, atol=1e-6)
    assert result.J == pytest.approx(oracle.J, rel=1e-6)
    return result


@pytest.mark.parametrize("rule, threshold, scope", CAR_CASES)
def test_car_rules_agree_with_the_oracle(car, rule, threshold, scope):
    result = _agree(car, rule, threshold, scope, 0.4, seed=3)
    # Each case replans, and not at every step: the rule is doing the choosing.
    assert 0 < len(result.replan_steps) < car.horizon - 2
    assert result.metrics()["trigger"] == rule


@pytest.mark.parametrize("rule, threshold, scope", TEAM_CASES)
def test_team_rules_agree_with_the_oracle(team, rule, threshold, scope):
    result = _agree(team, rule, threshold, scope, 0.4, seed=5)
    assert 0 < len(result.replan_steps) < team.horizon - 2
    metrics = result.metrics()
    per_step = 3 * (team.horizon - 1) if scope == "team" else 0
    assert metrics["messages"] == 3 * len(result.plan_events) + per_step
    assert metrics["trigger_scope"] == scope


def test_dwell_agrees_with_the_oracle_and_spaces_replans(car):
    free = _agree(car, "spliced", 0.02, "team", 0.4, seed=3)
    spaced = _agree(car, "spliced", 0.02, "team", 0.4, seed=3, dwell=4)
    assert np.diff(spaced.replan_steps).min() >= 4 and spaced.replan_steps[0] >= 4
    assert np.diff(free.replan_steps).min() < 4


def test_tpfc2_cost_to_go_rule_agrees_with_the_oracle(car):
    # T-PFC's law follows the previous control on rate-tied steps; the rule's
    # V_k is the cost-to-go of that law, the oracle's a rollout of it.
    result = _agree(car, "cost-to-go", 0.02, "team", 0.4, seed=3, algorithm="tpfc2")
    assert 0 < len(result.replan_steps) < car.horizon - 2
