"""The paper's 12-state quadrotor (supplement, "Quadrotor"): Euler angles, body inputs."""

from __future__ import annotations

import numpy as np

from tlqr_drake.core.models.base import RobotModel


def quadrotor_step(x: np.ndarray, u: np.ndarray, p: np.ndarray, dt: float) -> np.ndarray:
    """One forward-Euler step of the supplement's quadrotor model.

    p' = v,  v' = g + R(eta) [0, 0, F] / m,  eta' = W(eta)^-1 omega,
    omega' = I^-1 tau, with eta = (roll, pitch, yaw) in Z-Y-X order,
    R = Rz(yaw) Ry(pitch) Rx(roll) and omega the body angular velocity. As in
    the supplement there is no gyroscopic omega x I omega term. Gravity
    g = (0, 0, -gravity) is a parameter so a scenario can set it to 0 (the
    authors' reference code multiplies its gravity term by zero, because
    Table 1's thrust bound of 1.5 N cannot hover 0.5 kg).

    Args:
        x: state (position x, y, z [m]; roll, pitch, yaw [rad]; velocity
            vx, vy, vz [m/s] in the world frame; body rates wx, wy, wz [rad/s]).
        u: input (thrust F [N] along body z; torques tx, ty, tz [N m]),
            noise included.
        p: (mass [kg], Ixx, Iyy, Izz [kg m^2], gravity [m/s^2]).
        dt: time step [s].
    """
    roll, pitch, yaw = x[3], x[4], x[5]
    vx, vy, vz = x[6], x[7], x[8]
    wx, wy, wz = x[9], x[10], x[11]
    thrust, tx, ty, tz = u[0], u[1], u[2], u[3]
    mass, ixx, iyy, izz, gravity = p[0], p[1], p[2], p[3], p[4]

    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    # Third column of R: the body z axis in the world frame.
    ax = (cy * sp * cr + sy * sr) * thrust / mass
    ay = (sy * sp * cr - cy * sr) * thrust / mass
    az = cp * cr * thrust / mass - gravity
    # W^-1 for Z-Y-X Euler angles (singular at pitch = +-pi/2).
    roll_rate = wx + (sr * wy + cr * wz) * sp / cp
    pitch_rate = cr * wy - sr * wz
    yaw_rate = (sr * wy + cr * wz) / cp
    return np.array([
        x[0] + vx * dt, x[1] + vy * dt, x[2] + vz * dt,
        roll + roll_rate * dt, pitch + pitch_rate * dt, yaw + yaw_rate * dt,
        vx + ax * dt, vy + ay * dt, vz + az * dt,
        wx + tx / ixx * dt, wy + ty / iyy * dt, wz + tz / izz * dt,
    ])


QUADROTOR = RobotModel(
    name="quadrotor",
    state_names=("x", "y", "z", "roll", "pitch", "yaw",
                 "vx", "vy", "vz", "wx", "wy", "wz"),
    input_names=("thrust", "tau_x", "tau_y", "tau_z"),
    parameter_names=("mass", "Ixx", "Iyy", "Izz", "gravity"),
    step=quadrotor_step,
    position_indices=(0, 1, 2),
    positive_parameters=("mass", "Ixx", "Iyy", "Izz"),
    state_units=("m", "m", "m", "rad", "rad", "rad",
                 "m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"),
    input_units=("N", "N m", "N m", "N m"),
)
