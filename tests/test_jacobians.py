"""Batched complex-step derivatives against Drake's AutoDiffXd and symbolic ones."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.symbolic import Evaluate, Jacobian, MakeVectorVariable

from tlqr_drake.core import costs
from tlqr_drake.core.jacobians import penalty_derivatives, step_jacobians
from tlqr_drake.core.models import ROBOT_MODELS
from tlqr_drake.core.scenario import list_scenarios, load_scenario

#: One shipped scenario per robot model (its parameters and dt).
SCENARIO_OF_ROBOT = {}
for _name in list_scenarios():
    SCENARIO_OF_ROBOT.setdefault(load_scenario(_name).model.name, _name)


def _autodiff_jacobian(scenario, x, u):
    n = len(x)
    z = InitializeAutoDiff(np.concatenate([x, u]))[:, 0]
    out = scenario.model.step(z[:n], z[n:], scenario.parameters, scenario.dt)
    return np.array([v.value() for v in out]), ExtractGradient(np.asarray(out))


@pytest.mark.parametrize("robot", sorted(ROBOT_MODELS))
def test_step_jacobians_equal_drake_autodiff(robot):
    if robot not in SCENARIO_OF_ROBOT:
        pytest.skip(f"no shipped scenario uses {robot}")
    scenario = load_scenario(SCENARIO_OF_ROBOT[robot])
    n, m = scenario.model.num_states, scenario.model.num_inputs
    rng = np.random.default_rng(7)
    # 40 points, angles well inside the models' domains (|pitch|, |phi| < pi/2).
    states = rng.uniform(-1.2, 1.2, (40, n))
    controls = rng.uniform(-1.0, 1.0, (40, m))
    f, A, B = step_jacobians(scenario, states, controls)
    for k in range(40):
        value, jacobian = _autodiff_jacobian(scenario, states[k], controls[k])
        np.testing.assert_allclose(f[k], value, rtol=0, atol=1e-12)
        np.testing.assert_allclose(A[k], jacobian[:, :n], rtol=0, atol=1e-10)
        np.testing.assert_allclose(B[k], jacobian[:, n:], rtol=0, atol=1e-10)
    assert np.abs(A).max() > 0.1 and np.abs(B).max() > 0.01  # not trivially zero


@pytest.mark.parametrize("name", ["car_obstacles", "three_cars"])
def test_penalty_derivatives_equal_symbolic_ones(name):
    scenario = load_scenario(name)
    M, n = scenario.num_agents, scenario.model.num_states
    x = MakeVectorVariable(M * n, "x")
    with np.errstate(invalid="ignore"):  # numpy's spurious flags on symbolic arrays
        penalty = costs.penalties(x.reshape(M, n), scenario)
        gradient = Jacobian([penalty], x)[0]
        hessian = Jacobian(gradient, x)
    rng = np.random.default_rng(3)
    # Points near the obstacles / the other agents, where the penalties bite.
    team = scenario.starts + rng.normal(0, 0.6, (12, M, n))
    if scenario.obstacles:
        team[:, 0, :2] = scenario.obstacles[0].center + rng.normal(0, 0.7, (12, 2))
    else:
        team[:, 1, :2] = team[:, 0, :2] + rng.normal(0, 0.7, (12, 2))
    value, grad, hess = penalty_derivatives(scenario, team)
    for k in range(12):
        env = dict(zip(x, team[k].ravel()))
        assert value[k] == pytest.approx(penalty.Evaluate(env), rel=1e-12)
        np.testing.assert_allclose(grad[k], Evaluate(gradient, env).ravel(),
                                   rtol=1e-10, atol=1e-10 * max(1.0, abs(value[k])))
        np.testing.assert_allclose(hess[k], Evaluate(hessian, env), rtol=1e-6,
                                   atol=1e-6 * max(1.0, abs(value[k])))
    assert value.max() > 1.0  # the points are where the penalty is large
