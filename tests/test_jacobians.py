"""Batched complex-step derivatives of the step against Drake's AutoDiffXd, and the grouped
probes against one column at a time."""

from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.symbolic import Expression, Variable

from tlqr_drake.core.jacobians import (COMPLEX_STEP, batched_step, column_groups,
                                       curvature_coordinates, step_derivatives, step_jacobians)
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


def _one_column_at_a_time(scenario, states, controls):
    """The complex step along each column alone: the probes before they were grouped."""
    n, k = states.shape[1], states.shape[1] + controls.shape[1]
    z = np.concatenate([states, controls], axis=1)
    probes = (z[:, None, :] + 1j * COMPLEX_STEP * np.eye(k)[None]).reshape(-1, k)
    out = batched_step(scenario, probes[:, :n], probes[:, n:]).reshape(len(z), k, n)
    return out.imag.transpose(0, 2, 1) / COMPLEX_STEP


#: The shipped scenarios whose step takes complex numbers (a plant's takes AutoDiffXd).
COMPLEX_STEPPED = [name for name in list_scenarios() if load_scenario(name).model.symbolic]


@pytest.mark.parametrize("name", COMPLEX_STEPPED)
def test_grouped_probes_give_each_columns_own_complex_step_bit_for_bit(name):
    # Columns sharing no output are probed together; each output's arithmetic sees
    # the same inputs as in the probe of its column alone, so nothing changes.
    scenario = load_scenario(name)
    n, m = scenario.model.num_states, scenario.model.num_inputs
    rng = np.random.default_rng(3)
    states, controls = rng.uniform(-1.2, 1.2, (12, n)), rng.uniform(-1.0, 1.0, (12, m))
    alone = _one_column_at_a_time(scenario, states, controls)
    _, A, B = step_jacobians(scenario, states, controls)
    assert np.array_equal(np.concatenate([A, B], axis=2), alone)
    coordinates = curvature_coordinates(scenario, states, controls)
    _, A2, B2, _ = step_derivatives(scenario, states, controls, coordinates)
    assert np.array_equal(np.concatenate([A2, B2], axis=2), alone)
    groups = column_groups(scenario)
    depends = np.zeros((n, n + m), bool)
    depends[groups.rows, groups.columns] = True
    for g in range(len(groups.directions)):   # a group's columns share no output
        assert depends[:, groups.group == g].sum(axis=1).max() <= 1


def test_the_car_needs_three_probes_a_point_and_the_quadrotor_five():
    assert len(column_groups(load_scenario("car")).directions) == 3          # of 6
    assert len(column_groups(load_scenario("quadrotor")).directions) == 5    # of 16


def test_a_step_without_a_symbolic_form_is_probed_one_column_at_a_time():
    car = load_scenario("car")

    def numeric_only(x, u, p, dt):
        if any(isinstance(v, Expression) or isinstance(v, Variable) for v in np.ravel(x)):
            raise TypeError("numbers only")
        return car.model.step(x, u, p, dt)

    scenario = SimpleNamespace(model=SimpleNamespace(step=numeric_only, num_states=4,
                                                     num_inputs=2, symbolic=True),
                               parameters=car.parameters, dt=car.dt)
    assert len(column_groups(scenario).directions) == 6
    rng = np.random.default_rng(5)
    states, controls = rng.normal(size=(5, 4)), rng.normal(size=(5, 2))
    _, A, B = step_jacobians(scenario, states, controls)
    assert np.array_equal(np.concatenate([A, B], axis=2),
                          _one_column_at_a_time(scenario, states, controls))
