"""The paper's car-like robot (kinematic bicycle, Section 5)."""

from __future__ import annotations

import numpy as np

from tlqr_drake.core.models.base import RobotModel


def car_step(x: np.ndarray, u: np.ndarray, p: np.ndarray, dt: float) -> np.ndarray:
    """One forward-Euler step of the car: state (x, y, theta, phi), input (v, omega).

    Args:
        x: state (x [m], y [m], heading theta [rad], steering angle phi [rad]).
        u: input (speed v [m/s], steering rate omega [rad/s]), noise included.
        p: (wheelbase L [m],).
        dt: time step [s].
    """
    px, py, theta, phi = x[0], x[1], x[2], x[3]
    v, omega = u[0], u[1]
    wheelbase = p[0]
    return np.array([
        px + v * np.cos(theta) * dt,
        py + v * np.sin(theta) * dt,
        theta + v / wheelbase * np.tan(phi) * dt,
        phi + omega * dt,
    ])


CAR = RobotModel(
    name="car",
    state_names=("x", "y", "theta", "phi"),
    input_names=("v", "omega"),
    parameter_names=("wheelbase",),
    step=car_step,
    position_indices=(0, 1),
    positive_parameters=("wheelbase",),
    state_units=("m", "m", "rad", "rad"),
    input_units=("m/s", "rad/s"),
)
