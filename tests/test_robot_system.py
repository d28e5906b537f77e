"""The robot LeafSystem: its step, its scalar conversions, its linearization."""

import numpy as np
import pytest
from pydrake.symbolic import Variable
from pydrake.systems.primitives import Linearize

from tlqr_drake.core.gains import linearize
from tlqr_drake.core.models.car import car_step
from tlqr_drake.systems.robot import Robot

from robot_update import discrete_update

X = np.array([3.2, 1.1, 0.4, 0.1])
U = np.array([1.5, -0.1])
W = np.array([0.3, 0.02])


def test_discrete_update_is_the_car_step_with_noise_on_the_actuators(car):
    robot = Robot(car.model, car.parameters, car.dt, car.starts[0])
    np.testing.assert_array_equal(discrete_update(robot, X, U, W),
                                  car_step(X, U + W, car.parameters, car.dt))
    # Hand computation of one step, L = 0.5, dt = 0.1, without noise.
    v, omega = U
    expected = [3.2 + v * np.cos(0.4) * 0.1, 1.1 + v * np.sin(0.4) * 0.1,
                0.4 + v / 0.5 * np.tan(0.1) * 0.1, 0.1 + omega * 0.1]
    np.testing.assert_allclose(discrete_update(robot, X, U), expected, rtol=1e-15)


def test_converts_to_autodiff_and_expression(car):
    robot = Robot(car.model, car.parameters, car.dt, car.starts[0])
    ad = robot.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    assert context.get_discrete_state_vector().size() == 4
    sym = robot.ToSymbolic()
    xs = [Variable(f"x{i}") for i in range(4)]
    us = [Variable(f"u{i}") for i in range(2)]
    context = sym.CreateDefaultContext()
    context.SetDiscreteState(np.array(xs))
    sym.get_control_input_port().FixValue(context, np.array(us))
    update = sym.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    env = dict(zip(xs + us, np.r_[X, U]))
    np.testing.assert_allclose([e.Evaluate(env) for e in update],
                               car_step(X, U, car.parameters, car.dt), rtol=1e-14)


def test_linearization_matches_finite_differences_and_drake(car):
    A, B = linearize(car, X, U)
    h = 1e-6
    fd = np.column_stack([
        (car_step(X + h * e, U, car.parameters, car.dt)
         - car_step(X - h * e, U, car.parameters, car.dt)) / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(A, fd, atol=1e-8)
    fd = np.column_stack([
        (car_step(X, U + h * e, car.parameters, car.dt)
         - car_step(X, U - h * e, car.parameters, car.dt)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(B, fd, atol=1e-8)

    robot = Robot(car.model, car.parameters, car.dt, car.starts[0])
    context = robot.CreateDefaultContext()
    context.SetDiscreteState(X)
    robot.get_control_input_port().FixValue(context, U)
    linear = Linearize(robot, context, robot.get_control_input_port().get_index(),
                       equilibrium_check_tolerance=np.inf)
    np.testing.assert_allclose(linear.A(), A, rtol=1e-14)
    np.testing.assert_allclose(linear.B(), B, rtol=1e-14)
    assert B[2, 0] == pytest.approx(np.tan(0.1) / 0.5 * 0.1, rel=1e-14)
