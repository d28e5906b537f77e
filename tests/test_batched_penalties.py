"""The penalties' closed-form value, gradient and Hessian against Drake's symbolic
differentiation of costs.penalties, and their values against costs.penalties on floats."""

from importlib import resources

import numpy as np
import pytest
from pydrake.symbolic import Evaluate, Jacobian, MakeVectorVariable

from tlqr_drake.core import costs
from tlqr_drake.core.batched_penalties import penalty_derivatives, penalty_values
from tlqr_drake.core.scenario import load_scenario, parse_scenario

#: A tilted ellipse (off-diagonal E) and a circle for the three cars' field, so that an
#: obstacle and the pairs act at once.
TEAM_OBSTACLES = """
obstacles:
  scale: 1000
  ellipsoids:
    - center: [4.0, 4.0]
      matrix: [[1.5, 0.4], [0.4, 0.8]]
    - center: [2.5, 6.0]
      matrix: [[0.7, 0.0], [0.0, 0.7]]
"""

#: A 3-D tilted ellipsoid in the quadrotor's path (three position coordinates of twelve).
QUADROTOR_OBSTACLE = """
obstacles:
  scale: 1000
  ellipsoids:
    - center: [1.0, 1.0, 1.0]
      matrix: [[2.0, 0.3, -0.2], [0.3, 1.5, 0.4], [-0.2, 0.4, 1.2]]
"""


def _with(name: str, extra: str):
    text = resources.files("tlqr_drake.scenarios").joinpath(name + ".yaml").read_text()
    return parse_scenario(text + extra, name + "_edited")


def _scenario(case: str):
    if case == "three_cars_with_obstacles":
        return _with("three_cars", TEAM_OBSTACLES)
    if case == "quadrotor_with_obstacle":
        return _with("quadrotor", QUADROTOR_OBSTACLE)
    return load_scenario(case.removesuffix("_close"))


def _configurations(scenario, case: str, count: int) -> np.ndarray:
    """Team configurations where the penalties bite (N, M, n)."""
    M, n = scenario.num_agents, scenario.model.num_states
    rng = np.random.default_rng(3)
    team = scenario.starts + rng.normal(0, 0.6, (count, M, n))
    at = list(scenario.model.position_indices)
    if case == "three_cars_close":  # all three within ~0.3 m of one point: pairs at their largest
        team[:, :, at] = rng.uniform(2, 5, (count, 1, 2)) + rng.normal(0, 0.3, (count, M, 2))
    elif case == "three_cars":
        team[:, 1, at] = team[:, 0, at] + rng.normal(0, 0.7, (count, 2))
    else:  # agent 0 near the first obstacle, agent 1 (if any) near agent 0
        team[:, 0, at] = scenario.obstacles[0].center + rng.normal(0, 0.7, (count, len(at)))
        if M > 1:
            team[:, 1, at] = team[:, 0, at] + rng.normal(0, 0.7, (count, len(at)))
    return team


def _symbolic(scenario):
    M, n = scenario.num_agents, scenario.model.num_states
    x = MakeVectorVariable(M * n, "x")
    with np.errstate(invalid="ignore"):  # numpy's spurious flags on symbolic arrays
        penalty = costs.penalties(x.reshape(M, n), scenario)
        gradient = Jacobian([penalty], x)[0]
        hessian = Jacobian(gradient, x)
    return x, penalty, gradient, hessian


@pytest.mark.parametrize("case", ["three_cars", "three_cars_close", "car_obstacles",
                                  "three_cars_with_obstacles", "quadrotor_with_obstacle"])
def test_derivatives_equal_drakes_symbolic_ones(case):
    scenario = _scenario(case)
    x, penalty, gradient, hessian = _symbolic(scenario)
    team = _configurations(scenario, case, 10)
    value, grad, hess = penalty_derivatives(scenario, team)
    k = x.size
    assert grad.shape == (10, k) and hess.shape == (10, k, k)
    for s in range(10):
        env = dict(zip(x, team[s].ravel()))
        scale = max(1.0, abs(value[s]))
        assert value[s] == pytest.approx(penalty.Evaluate(env), rel=1e-13)
        np.testing.assert_allclose(grad[s], Evaluate(gradient, env).ravel(),
                                   rtol=1e-12, atol=1e-12 * scale)
        np.testing.assert_allclose(hess[s], Evaluate(hessian, env),
                                   rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_array_equal(hess, hess.transpose(0, 2, 1))
    assert value.max() > 100.0  # the points are where the penalty is large
    assert np.abs(hess).max() > 100.0


def test_obstacles_and_pairs_both_contribute():
    # Each kind alone (the other's scale set to zero) adds up to both together.
    scenario = _scenario("three_cars_with_obstacles")
    obstacles_only = scenario.replace(interagent={"scale": 0.0})
    pairs_only = scenario.replace(obstacles={"scale": 0.0})
    team = _configurations(scenario, "three_cars_with_obstacles", 6)
    both = penalty_derivatives(scenario, team)
    parts = [penalty_derivatives(s, team) for s in (obstacles_only, pairs_only)]
    for total, first, second in zip(both, *parts):
        np.testing.assert_allclose(total, first + second, rtol=1e-13, atol=1e-9)
        assert np.abs(first).max() > 1.0 and np.abs(second).max() > 1.0


@pytest.mark.parametrize("case", ["three_cars", "three_cars_close", "car_obstacles",
                                  "three_cars_with_obstacles", "quadrotor_with_obstacle"])
def test_values_equal_costs_penalties_on_floats(case):
    scenario = _scenario(case)
    team = _configurations(scenario, case, 40)
    expected = np.array([costs.penalties(X, scenario) for X in team])
    np.testing.assert_allclose(penalty_values(scenario, team), expected, rtol=1e-14, atol=0)
    np.testing.assert_allclose(penalty_derivatives(scenario, team)[0], expected,
                               rtol=1e-14, atol=0)
    controls = np.zeros((39, scenario.num_agents, scenario.model.num_inputs))
    stage = costs.trajectory_stage_costs(team, controls, scenario)
    by_state = [costs.stage_cost(X, U, scenario) for X, U in zip(team[:-1], controls)]
    by_state.append(costs.terminal_cost(team[-1], scenario))
    np.testing.assert_allclose(stage, by_state, rtol=1e-14, atol=0)


def test_no_penalty_scenario_gives_zeros():
    scenario = load_scenario("car")
    assert not costs.has_penalties(scenario)
    team = np.random.default_rng(0).normal(size=(5, 1, 4))
    value, grad, hess = penalty_derivatives(scenario, team)
    np.testing.assert_array_equal(penalty_values(scenario, team), np.zeros(5))
    np.testing.assert_array_equal(value, np.zeros(5))
    np.testing.assert_array_equal(grad, np.zeros((5, 4)))
    np.testing.assert_array_equal(hess, np.zeros((5, 4, 4)))
