"""Test-only robot: a pendulum under gravity that can overflow (the failure to design out).

State [theta, omega] (theta = 0 hanging down), input the joint torque. One
explicit Euler step of

    omega' = tau / (m l^2) - (g / l) sin(theta) - b omega + kappa omega^3.

The cubic term (``fragility`` kappa >= 0) makes fast swings run away: once
dt kappa omega^2 passes 1, omega grows faster than exponentially and a
rollout of a few tens of steps overflows to inf, and then NaN. Holding the
arm horizontal (theta = pi/2) needs the torque m g l, the reference control
of its scenarios.
"""

import numpy as np

from tlqr_drake import RobotModel


def step(x, u, p, dt):
    mass, length, gravity, damping, fragility = p
    theta, omega = x[0], x[1]
    acceleration = (u[0] / (mass * length ** 2) - gravity / length * np.sin(theta)
                    - damping * omega + fragility * omega ** 3)
    return np.array([theta + dt * omega, omega + dt * acceleration])


PENDULUM = RobotModel(
    name="gravity_pendulum", state_names=("theta", "omega"), input_names=("tau",),
    parameter_names=("mass", "length", "gravity", "damping", "fragility"), step=step,
    position_indices=(0,), positive_parameters=("mass", "length"),
    state_units=("rad", "rad/s"), input_units=("N m",))
