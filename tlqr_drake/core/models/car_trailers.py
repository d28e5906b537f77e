"""The paper's car towing two trailers (supplement, "Car-like robot with trailers")."""

from __future__ import annotations

import numpy as np

from tlqr_drake.core.models.base import RobotModel


def car_trailers_step(x: np.ndarray, u: np.ndarray, p: np.ndarray, dt: float) -> np.ndarray:
    """One forward-Euler step of the car with two trailers.

    The car part is the car's kinematic bicycle; each trailer heading follows
    the supplement's equations with the hitch length d in place of L
    (the authors' reference code does the same), all right-hand sides evaluated at the old state.

    Args:
        x: state (x [m], y [m], heading theta [rad], steering angle phi [rad],
            trailer headings theta1 [rad], theta2 [rad]).
        u: input (speed v [m/s], steering rate omega [rad/s]), noise included.
        p: (wheelbase L [m], hitch length d [m]).
        dt: time step [s].
    """
    px, py, theta, phi, theta1, theta2 = x[0], x[1], x[2], x[3], x[4], x[5]
    v, omega = u[0], u[1]
    wheelbase, hitch = p[0], p[1]
    return np.array([
        px + v * np.cos(theta) * dt,
        py + v * np.sin(theta) * dt,
        theta + v / wheelbase * np.tan(phi) * dt,
        phi + omega * dt,
        theta1 + v / hitch * np.sin(theta - theta1) * dt,
        theta2 + v / hitch * np.cos(theta - theta1) * np.sin(theta1 - theta2) * dt,
    ])


CAR_TRAILERS = RobotModel(
    name="car_trailers",
    state_names=("x", "y", "theta", "phi", "theta1", "theta2"),
    input_names=("v", "omega"),
    parameter_names=("wheelbase", "hitch_length"),
    step=car_trailers_step,
    position_indices=(0, 1),
    positive_parameters=("wheelbase", "hitch_length"),
    state_units=("m", "m", "rad", "rad", "rad", "rad"),
    input_units=("m/s", "rad/s"),
)
