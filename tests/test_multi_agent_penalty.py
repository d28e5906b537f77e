"""The inter-agent penalty: its value by hand, and what it does to the joint plan."""

import math

import numpy as np
import pytest

from tlqr_drake.core import costs, metrics
from tlqr_drake.diagrams.closed_loop import shared_planner
from tlqr_drake.core.planner import NominalPlanner, rollout
from tlqr_drake.core.scenario import load_scenario, parse_scenario


@pytest.fixture(scope="module")
def team():
    return load_scenario("three_cars")


@pytest.fixture(scope="module")
def nominal(team):
    return shared_planner(team).nominal()


def test_scenario_carries_the_reference_penalty(team):
    assert team.num_agents == 3
    assert team.interagent_scale == 1000.0
    assert team.interagent_radius == 1.0


def test_pair_penalty_equals_a_hand_computation(team):
    p_i, p_j = np.array([3.0, 1.0]), np.array([3.6, 1.8])  # 1.0 m apart
    assert costs.interagent_penalty(p_i, p_j, team) == pytest.approx(1000.0, rel=1e-12)
    p_j = np.array([5.0, 1.0])  # 2 m apart: 1000 exp(-(4 - 1))
    assert costs.interagent_penalty(p_i, p_j, team) == pytest.approx(
        1000.0 * math.exp(-3.0), rel=1e-12)


def test_team_penalty_sums_every_pair_once(team):
    X = np.array([[3.0, 1.0, 0.3, 0.0], [4.0, 1.5, 0.0, 0.1], [3.2, 2.4, 1.0, 0.0]])
    by_hand = 0.0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        dx, dy = X[i, 0] - X[j, 0], X[i, 1] - X[j, 1]
        by_hand += 1000.0 * math.exp(-(dx * dx + dy * dy - 1.0))
    assert costs.penalties(X, team) == pytest.approx(by_hand, rel=1e-12)
    # ... and it is the only non-quadratic part of the stage cost.
    U = np.array([[1.0, 0.1], [-2.0, 0.0], [0.5, -0.2]])
    quadratic = sum((X[j] - team.goals[j]) @ team.state_weight @ (X[j] - team.goals[j])
                    + U[j] @ team.control_weight @ U[j] for j in range(3))
    assert costs.stage_cost(X, U, team) == pytest.approx(quadratic + by_hand, rel=1e-12)
    terminal = sum((X[j] - team.goals[j]) @ team.terminal_weight @ (X[j] - team.goals[j])
                   for j in range(3))
    assert costs.terminal_cost(X, team) == pytest.approx(terminal + by_hand, rel=1e-12)


def test_joint_nominal_converges_and_reaches_the_goals(team, nominal):
    # Ipopt from the default guess (each agent held at its start).
    assert nominal.solver == "ipopt"
    assert nominal.horizon == 35
    # A local optimum of the joint problem: small feasible changes of the
    # controls (within the bounds) never lower its cost.
    rng = np.random.default_rng(0)
    for _ in range(5):
        u = np.clip(nominal.controls + 1e-3 * rng.standard_normal(nominal.controls.shape),
                    team.control_lower, team.control_upper)
        states = rollout(team, team.starts, u)
        assert costs.trajectory_stage_costs(states, u, team).sum() >= nominal.cost * (1 - 1e-7)
    # Every agent ends within 0.3 m of its goal: the goal is a soft terminal
    # cost, traded against control effort as for the single car.
    final = np.linalg.norm(nominal.states[-1, :, :2] - team.goals[:, :2], axis=1)
    assert final.max() < 0.3


def test_joint_nominal_keeps_every_pair_at_least_r_thresh_apart(team, nominal):
    distances = metrics.pairwise_distances(nominal.states, (0, 1))
    assert distances.shape == (36, 3)
    # Pairs (0,1), (0,2), (1,2): agents 0 and 1 come closest, 1.93 m > r = 1 m.
    np.testing.assert_allclose(distances.min(axis=0), [1.9267, 4.5047, 5.4685], atol=1e-3)
    assert distances.min() >= team.interagent_radius


def test_nominal_stage_costs_include_the_penalty_by_hand(team, nominal):
    for t in (0, 10, 20, 35):
        X = nominal.states[t]
        pen = sum(1000.0 * math.exp(-(np.sum((X[i, :2] - X[j, :2]) ** 2) - 1.0))
                  for i in range(3) for j in range(i + 1, 3))
        E = X - team.goals
        if t < 35:
            U = nominal.controls[t]
            quad = sum(E[j] @ team.state_weight @ E[j] + U[j] @ team.control_weight @ U[j]
                       for j in range(3))
        else:
            quad = sum(E[j] @ team.terminal_weight @ E[j] for j in range(3))
        assert nominal.stage_costs[t] == pytest.approx(quad + pen, rel=1e-10)


def test_without_the_penalty_two_agents_pass_closer_than_r_thresh(team):
    unpenalized = parse_scenario(team.text.replace("scale: 1000.0", "scale: 0.0"),
                                 name="three_cars_no_penalty")
    assert unpenalized.interagent_scale == 0.0
    plan = NominalPlanner(unpenalized).nominal(feedback=False)
    distances = metrics.pairwise_distances(plan.states, (0, 1))
    assert distances.min() < team.interagent_radius
