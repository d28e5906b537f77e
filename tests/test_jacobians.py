"""Batched complex-step derivatives of the step against Drake's AutoDiffXd."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from tlqr_drake.core.jacobians import step_jacobians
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
