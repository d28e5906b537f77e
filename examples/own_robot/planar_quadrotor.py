"""A planar quadrotor, the robot of the own-robot walkthrough (docs/own-robot.md).

Nothing here is part of tlqr_drake: the package only sees the RobotModel
below, found through the scenario's ``robot: planar_quadrotor:PLANAR_QUADROTOR``.
The model is the standard planar (x-z) quadrotor: a rigid body with two
rotors a distance ``arm`` either side of its centre, thrust along the body
axis, and gravity.
"""

from __future__ import annotations

import numpy as np

from tlqr_drake import RobotModel


def planar_quadrotor_step(x: np.ndarray, u: np.ndarray, p: np.ndarray,
                          dt: float) -> np.ndarray:
    """One semi-implicit Euler step: state (x, z, theta, xdot, zdot, thetadot), input (f1, f2).

    Only element-wise numpy (np.sin, np.cos, arithmetic), so the same function
    runs on floats (the simulation), AutoDiffXd (the LQR linearization) and
    symbolic expressions (the planner's constraints).

    Args:
        x: position x, z [m], pitch theta [rad] (0 = level), and their rates.
        u: rotor thrusts f1, f2 [N], noise included.
        p: (mass [kg], inertia [kg m^2], arm [m], gravity [m/s^2]).
        dt: time step [s].
    """
    px, pz, theta, vx, vz, rate = x[0], x[1], x[2], x[3], x[4], x[5]
    mass, inertia, arm, gravity = p[0], p[1], p[2], p[3]
    thrust = u[0] + u[1]
    vx_next = vx + dt * (-thrust * np.sin(theta) / mass)
    vz_next = vz + dt * (thrust * np.cos(theta) / mass - gravity)
    rate_next = rate + dt * (arm * (u[0] - u[1]) / inertia)
    return np.array([px + dt * vx_next, pz + dt * vz_next, theta + dt * rate_next,
                     vx_next, vz_next, rate_next])


PLANAR_QUADROTOR = RobotModel(
    name="planar_quadrotor",
    state_names=("x", "z", "theta", "xdot", "zdot", "thetadot"),
    input_names=("f1", "f2"),
    parameter_names=("mass", "inertia", "arm", "gravity"),
    step=planar_quadrotor_step,
    position_indices=(0, 1),        # the plane the figures draw: x and z
    positive_parameters=("mass", "inertia", "arm"),
    state_units=("m", "m", "rad", "m/s", "m/s", "rad/s"),
    input_units=("N", "N"),
)


def planar_quadrotor_derivatives(x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The same robot as a continuous-time model xdot = f(x, u, p) (docs/own-robot.md).

    Stepped by ``integrator: {method: semi_implicit_euler, substeps: 1}`` it is
    exactly ``planar_quadrotor_step`` (velocities first, then positions with
    the new velocities); ``rk4`` or more substeps integrate it more accurately.
    """
    theta, vx, vz, rate = x[2], x[3], x[4], x[5]
    mass, inertia, arm, gravity = p[0], p[1], p[2], p[3]
    thrust = u[0] + u[1]
    return np.array([vx, vz, rate, -thrust * np.sin(theta) / mass,
                     thrust * np.cos(theta) / mass - gravity,
                     arm * (u[0] - u[1]) / inertia])


PLANAR_QUADROTOR_ODE = RobotModel(
    name="planar_quadrotor_ode",
    state_names=PLANAR_QUADROTOR.state_names,
    input_names=PLANAR_QUADROTOR.input_names,
    parameter_names=PLANAR_QUADROTOR.parameter_names,
    derivatives=planar_quadrotor_derivatives,
    position_indices=(0, 1),
    positive_parameters=PLANAR_QUADROTOR.positive_parameters,
    configuration_size=3,           # x, z, theta; then their rates
)
