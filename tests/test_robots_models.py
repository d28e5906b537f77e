"""The car with two trailers and the quadrotor as Drake systems: step, conversions, Jacobians."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient
from pydrake.symbolic import Variable

from tlqr_drake.core.gains import linearize
from tlqr_drake.core.models.car_trailers import car_trailers_step
from tlqr_drake.core.models.quadrotor import quadrotor_step
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.systems.robot import Robot

from robot_update import discrete_update

# A generic operating point per robot: every angle and rate non-zero, so no
# Jacobian entry vanishes by accident.
POINTS = {
    "car_trailers": (np.array([0.4, 0.7, 0.9, 0.15, 0.5, 0.2]), np.array([0.6, -0.3]),
                     np.array([0.05, 0.02])),
    "quadrotor": (np.array([0.3, -0.2, 1.1, 0.12, -0.08, 0.3, 0.4, -0.1, 0.2, 0.5, -0.4, 0.2]),
                  np.array([0.9, 0.01, -0.02, 0.015]),
                  np.array([0.1, 0.002, -0.003, 0.001])),
}


@pytest.fixture(scope="module", params=list(POINTS))
def robot_case(request):
    return load_scenario(request.param), *POINTS[request.param]


def test_discrete_update_is_the_step_with_noise_on_the_actuators(robot_case):
    s, x, u, w = robot_case
    robot = Robot(s.model, s.parameters, s.dt, s.starts[0])
    np.testing.assert_array_equal(discrete_update(robot, x, u, w),
                                  s.model.step(x, u + w, s.parameters, s.dt))
    np.testing.assert_array_equal(discrete_update(robot, x, u),
                                  s.model.step(x, u, s.parameters, s.dt))


def test_autodiff_conversion_gives_the_value_and_the_jacobian(robot_case):
    s, x, u, _ = robot_case
    n, m = len(x), len(u)
    ad = Robot(s.model, s.parameters, s.dt, s.starts[0]).ToAutoDiffXd()
    seeds = np.eye(n + m)
    context = ad.CreateDefaultContext()
    context.SetDiscreteState(np.array([AutoDiffXd(v, seeds[i]) for i, v in enumerate(x)]))
    ad.get_control_input_port().FixValue(
        context, np.array([AutoDiffXd(v, seeds[n + i]) for i, v in enumerate(u)]))
    update = ad.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    np.testing.assert_allclose([e.value() for e in update],
                               s.model.step(x, u, s.parameters, s.dt), rtol=1e-15)
    A, B = linearize(s, x, u)
    np.testing.assert_allclose(ExtractGradient(update), np.hstack([A, B]), rtol=1e-14)


def test_symbolic_conversion_evaluates_to_the_float_step(robot_case):
    s, x, u, _ = robot_case
    sym = Robot(s.model, s.parameters, s.dt, s.starts[0]).ToSymbolic()
    xs = [Variable(f"x{i}") for i in range(len(x))]
    us = [Variable(f"u{i}") for i in range(len(u))]
    context = sym.CreateDefaultContext()
    context.SetDiscreteState(np.array(xs))
    sym.get_control_input_port().FixValue(context, np.array(us))
    update = sym.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    env = dict(zip(xs + us, np.r_[x, u]))
    np.testing.assert_allclose([e.Evaluate(env) for e in update],
                               s.model.step(x, u, s.parameters, s.dt), rtol=1e-13)


def test_linearization_matches_central_finite_differences(robot_case):
    s, x, u, _ = robot_case
    A, B = linearize(s, x, u)
    h = 1e-6

    def f(xx, uu):
        return s.model.step(xx, uu, s.parameters, s.dt)

    fd_A = np.column_stack([(f(x + h * e, u) - f(x - h * e, u)) / (2 * h)
                            for e in np.eye(len(x))])
    fd_B = np.column_stack([(f(x, u + h * e) - f(x, u - h * e)) / (2 * h)
                            for e in np.eye(len(u))])
    np.testing.assert_allclose(A, fd_A, atol=1e-8)
    np.testing.assert_allclose(B, fd_B, atol=1e-8)
    # The Jacobians are not trivially the identity: the coupling is there.
    assert np.abs(A - np.eye(len(x))).max() > 1e-3


def test_trailer_headings_follow_the_supplement_with_the_hitch_length():
    x = np.array([0.0, 0.0, 0.9, 0.0, 0.5, 0.2])
    v, d, dt = 0.6, 0.3, 0.1
    out = car_trailers_step(x, np.array([v, 0.0]), np.array([0.58, d]), dt)
    assert out[4] == pytest.approx(0.5 + v / d * np.sin(0.9 - 0.5) * dt, rel=1e-15)
    assert out[5] == pytest.approx(
        0.2 + v / d * np.cos(0.9 - 0.5) * np.sin(0.5 - 0.2) * dt, rel=1e-15)
    # Zero steering angle: the car drives straight along its heading.
    assert out[2] == 0.9
    np.testing.assert_allclose(out[:2], [v * np.cos(0.9) * dt, v * np.sin(0.9) * dt])


def test_quadrotor_gravity_is_a_parameter_and_level_thrust_is_vertical():
    p_no_gravity = np.array([0.5, 4.86e-3, 4.86e-3, 8.8e-3, 0.0])
    p_gravity = np.array([0.5, 4.86e-3, 4.86e-3, 8.8e-3, 9.81])
    x = np.zeros(12)
    # Level attitude, 1 N thrust, no gravity: a_z = F / m = 2 m/s^2.
    out = quadrotor_step(x, np.array([1.0, 0, 0, 0]), p_no_gravity, 0.1)
    np.testing.assert_allclose(out[6:9], [0.0, 0.0, 0.2], atol=1e-15)
    # With gravity, thrust m g hovers: the vertical speed stays zero.
    out = quadrotor_step(x, np.array([0.5 * 9.81, 0, 0, 0]), p_gravity, 0.1)
    assert out[8] == pytest.approx(0.0, abs=1e-15)
    # Torque tau_x = 0.05 N m spins up roll rate by tau / Ixx dt.
    out = quadrotor_step(x, np.array([0.0, 0.05, 0, 0]), p_no_gravity, 0.1)
    assert out[9] == pytest.approx(0.05 / 4.86e-3 * 0.1, rel=1e-15)


def test_quadrotor_tilted_by_pitch_accelerates_along_world_x():
    # Pitch theta, roll = yaw = 0: body z = (sin theta, 0, cos theta).
    x = np.zeros(12)
    x[4] = 0.3
    out = quadrotor_step(x, np.array([1.0, 0, 0, 0]), np.array([0.5, 1, 1, 1, 0.0]), 0.1)
    np.testing.assert_allclose(out[6:9], [2 * np.sin(0.3) * 0.1, 0.0, 2 * np.cos(0.3) * 0.1],
                               atol=1e-15)
    # Roll rate with pitch: yaw rate = (sin r wy + cos r wz) / cos p, here wz / cos p.
    x[11] = 0.5
    out = quadrotor_step(x, np.zeros(4), np.array([0.5, 1, 1, 1, 0.0]), 0.1)
    assert out[5] == pytest.approx(0.5 / np.cos(0.3) * 0.1, rel=1e-15)
    assert out[3] == pytest.approx(0.5 * np.tan(0.3) * 0.1, rel=1e-15)
