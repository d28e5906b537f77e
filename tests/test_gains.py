"""T-LQR gains against Drake's FiniteHorizonLinearQuadraticRegulator and theory."""

import numpy as np
import pytest
from pydrake.systems.controllers import (FiniteHorizonLinearQuadraticRegulator,
                                         FiniteHorizonLinearQuadraticRegulatorOptions)
from pydrake.trajectories import PiecewisePolynomial

from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.core.gains import riccati_gains
from tlqr_drake.systems.robot import Robot


def test_tlqr_gains_equal_drakes_finite_horizon_lqr(car):
    nominal = nominal_plan(car)
    T, dt = car.horizon, car.dt
    robot = Robot(car.model, car.parameters, dt, car.starts[0])
    context = robot.CreateDefaultContext()
    times = dt * np.arange(T + 1)
    controls = np.vstack([nominal.controls[:, 0], nominal.controls[-1:, 0]])
    options = FiniteHorizonLinearQuadraticRegulatorOptions()
    options.Qf = car.lqr_Qf
    options.x0 = PiecewisePolynomial.ZeroOrderHold(times, nominal.states[:, 0].T)
    options.u0 = PiecewisePolynomial.ZeroOrderHold(times, controls.T)
    options.input_port_index = robot.get_control_input_port().get_index()
    drake = FiniteHorizonLinearQuadraticRegulator(
        robot, context, 0.0, T * dt, car.lqr_Q, car.lqr_R, options)
    for t in range(T):
        np.testing.assert_allclose(nominal.gains[t, 0], drake.K.value(t * dt),
                                   rtol=1e-8, atol=1e-8 * np.abs(nominal.gains[t, 0]).max())


def test_riccati_converges_to_the_scalar_algebraic_solution():
    # x+ = a x + b u: the stationary P solves P = q + a^2 P r / (r + b^2 P).
    a, b, q, r = 1.2, 0.5, 2.0, 1.0
    H = 200
    L = riccati_gains(np.full((H, 1, 1), a), np.full((H, 1, 1), b), np.eye(1) * q,
                      np.eye(1) * r, np.eye(1) * 7.0)
    c2 = b * b
    P = (q * c2 - r * (1 - a * a) + np.sqrt((q * c2 - r * (1 - a * a)) ** 2 + 4 * q * r * c2)) / (2 * c2)
    assert L[0, 0, 0] == pytest.approx(a * b * P / (r + c2 * P), rel=1e-10)
    # The last gain sees only Qf: L = b Qf a / (r + b^2 Qf).
    assert L[-1, 0, 0] == pytest.approx(b * 7.0 * a / (r + c2 * 7.0), rel=1e-12)
