"""How each robot looks: rigid parts posed from its state, one drawing per model.

A drawing turns a robot's state trajectory into poses of simple shapes (boxes,
cylinders, spheres) arranged as a kinematic tree, so that the car's front wheel
turns with the steering angle, each trailer swings about its hitch and the
quadrotor tilts with its attitude. The poses are plain 4 x 4 homogeneous
matrices computed with numpy: the Meshcat animation and the matplotlib GIF
draw the same numbers, and tests check them against the states directly.

Drawings are a registry keyed by the robot model's name, like the models
themselves; a model without a drawing is shown as a sphere at its position.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Cylinder, Rgba, Shape, Sphere


@dataclass(frozen=True)
class Part:
    """One node of a robot's drawing.

    Attributes:
        path: where the node hangs, relative to the robot's root, e.g.
            ``"trailer1/trailer2/box"`` (its parent is ``"trailer1/trailer2"``).
        pose: the node's pose in its parent's frame: (4, 4) if fixed, (N, 4, 4)
            if it moves, one matrix per drawn step.
        shape: the geometry, or None for a frame that only carries children.
        color: a fixed colour, or None for the robot's own colour.
    """

    path: str
    pose: np.ndarray
    shape: Shape | None = None
    color: Rgba | None = None

    @property
    def animated(self) -> bool:
        return self.pose.ndim == 3


@dataclass(frozen=True)
class Drawing:
    """A robot's drawing for a whole trajectory.

    Attributes:
        root: (N, 4, 4) pose of the robot's root frame in the scene.
        parts: the nodes below the root, parents before children.
    """

    root: np.ndarray
    parts: tuple[Part, ...]


#: A drawing function: states (N, n) and the model's named parameters -> Drawing.
DrawingFunction = Callable[[np.ndarray, Mapping[str, float]], Drawing]

TYRE = Rgba(0.15, 0.15, 0.15, 1.0)
ROTOR = Rgba(0.2, 0.2, 0.2, 0.8)
FRONT_ROTOR = Rgba(0.85, 0.1, 0.1, 0.8)


# -- homogeneous transforms -------------------------------------------------------


def rotation_z(angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about z by ``angle`` [rad] (any shape)."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    out[..., 2, 2] = 1.0
    return out


def rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_rpy(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(..., 3, 3) R = Rz(yaw) Ry(pitch) Rx(roll), the quadrotor model's convention."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
        np.stack([-sp, cp * sr, cp * cr], -1),
    ], -2)


def transform(rotation: np.ndarray | None = None,
              translation: np.ndarray | None = None) -> np.ndarray:
    """(..., 4, 4) homogeneous transforms; either part broadcasts over the other."""
    rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    translation = np.zeros(3) if translation is None else np.asarray(translation, float)
    batch = np.broadcast_shapes(rotation.shape[:-2], translation.shape[:-1])
    out = np.zeros(batch + (4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def _planar(x: np.ndarray, y: np.ndarray, z: float) -> np.ndarray:
    return np.stack([x, y, np.full_like(x, z)], axis=-1)


# -- the shipped robots ---------------------------------------------------------


def _car_parts(wheelbase: float, steering: np.ndarray) -> list[Part]:
    """The bicycle car in its own frame: origin at the rear axle, x forward."""
    L = wheelbase
    radius, width = 0.16 * L, 0.08 * L
    axle_up = rotation_x(np.pi / 2)  # a cylinder's axis (z) along the axle (y)
    parts = [
        Part("body", transform(translation=[0.5 * L, 0.0, radius + 0.1 * L]),
             Box(1.4 * L, 0.55 * L, 0.2 * L)),
        Part("rear_left_wheel", transform(axle_up, [0.0, 0.33 * L, radius]),
             Cylinder(radius, width), TYRE),
        Part("rear_right_wheel", transform(axle_up, [0.0, -0.33 * L, radius]),
             Cylinder(radius, width), TYRE),
        # The steered front wheel of the bicycle model, turned by phi.
        Part("front_wheel", transform(rotation_z(steering) @ axle_up, [L, 0.0, radius]),
             Cylinder(radius, width), TYRE),
    ]
    return parts


def draw_car(states: np.ndarray, parameters: Mapping[str, float]) -> Drawing:
    """Car (x, y, theta, phi): body at the rear axle, front wheel steered by phi."""
    L = parameters["wheelbase"]
    root = transform(rotation_z(states[:, 2]), _planar(states[:, 0], states[:, 1], 0.0))
    return Drawing(root, tuple(_car_parts(L, states[:, 3])))


def _trailer(path: str, hitch: float, relative_heading: np.ndarray,
             offset: float) -> list[Part]:
    """A trailer hinged at its parent's point ``offset`` behind, axle ``hitch`` back."""
    d = hitch
    radius = 0.22 * d
    axle_up = rotation_x(np.pi / 2)
    return [
        Part(path, transform(rotation_z(relative_heading), [-offset, 0.0, 0.0])),
        Part(f"{path}/drawbar", transform(translation=[-0.35 * d, 0.0, radius]),
             Box(0.7 * d, 0.06 * d, 0.06 * d)),
        Part(f"{path}/box", transform(translation=[-d, 0.0, radius + 0.2 * d]),
             Box(0.7 * d, 0.75 * d, 0.35 * d)),
        Part(f"{path}/left_wheel", transform(axle_up, [-d, 0.42 * d, radius]),
             Cylinder(radius, 0.1 * d), TYRE),
        Part(f"{path}/right_wheel", transform(axle_up, [-d, -0.42 * d, radius]),
             Cylinder(radius, 0.1 * d), TYRE),
    ]


def draw_car_trailers(states: np.ndarray, parameters: Mapping[str, float]) -> Drawing:
    """Car with two trailers (x, y, theta, phi, theta1, theta2).

    The model's trailer equations put trailer 1's hitch at the car's rear axle
    (the state's position) and its axle d behind it; trailer 2 is hitched at
    trailer 1's axle. Each trailer node turns by its heading relative to its
    parent (theta1 - theta, theta2 - theta1).
    """
    L, d = parameters["wheelbase"], parameters["hitch_length"]
    root = transform(rotation_z(states[:, 2]), _planar(states[:, 0], states[:, 1], 0.0))
    parts = _car_parts(L, states[:, 3])
    parts += _trailer("trailer1", d, states[:, 4] - states[:, 2], 0.0)
    parts += _trailer("trailer1/trailer2", d, states[:, 5] - states[:, 4], d)
    return Drawing(root, tuple(parts))


def draw_quadrotor(states: np.ndarray, parameters: Mapping[str, float]) -> Drawing:
    """Quadrotor (x, y, z, roll, pitch, yaw, ...): body, arms and rotors tilt together.

    The rotor on the body's +x arm is red, so the yaw shows.
    """
    del parameters  # the model has no lengths; the drawing uses a 0.5 kg frame's size
    arm = 0.22
    root = transform(rotation_rpy(states[:, 3], states[:, 4], states[:, 5]), states[:, :3])
    parts = [
        Part("body", transform(), Box(0.12, 0.12, 0.05)),
        Part("arm_x", transform(), Box(2 * arm, 0.025, 0.02), ROTOR),
        Part("arm_y", transform(), Box(0.025, 2 * arm, 0.02), ROTOR),
    ]
    for name, (ax, ay), color in (("rotor_front", (arm, 0.0), FRONT_ROTOR),
                                  ("rotor_back", (-arm, 0.0), ROTOR),
                                  ("rotor_left", (0.0, arm), ROTOR),
                                  ("rotor_right", (0.0, -arm), ROTOR)):
        parts.append(Part(name, transform(translation=[ax, ay, 0.03]),
                          Cylinder(0.09, 0.008), color))
    return Drawing(root, tuple(parts))


def marker_drawing(position_indices: tuple[int, ...], size: float) -> DrawingFunction:
    """The fallback for a model without a drawing: a sphere at its position."""

    def draw(states: np.ndarray, parameters: Mapping[str, float]) -> Drawing:
        del parameters
        position = np.zeros((len(states), 3))
        for axis, index in enumerate(position_indices[:3]):
            position[:, axis] = states[:, index]
        return Drawing(transform(translation=position),
                       (Part("body", transform(), Sphere(size)),))

    return draw


ROBOT_DRAWINGS: dict[str, DrawingFunction] = {
    "car": draw_car,
    "car_trailers": draw_car_trailers,
    "quadrotor": draw_quadrotor,
}


def register_drawing(model_name: str, drawing: DrawingFunction) -> None:
    """Give a robot model (by its registry name) a drawing of its own."""
    ROBOT_DRAWINGS[model_name] = drawing


def draw_robot(model_name: str, states: np.ndarray, parameters: Mapping[str, float],
               position_indices: tuple[int, ...], size: float) -> Drawing:
    """The drawing of one robot's states (N, n), a marker if its model has none."""
    function = ROBOT_DRAWINGS.get(model_name) or marker_drawing(position_indices, size)
    return function(np.asarray(states, dtype=float), parameters)


def world_poses(drawing: Drawing) -> dict[str, np.ndarray]:
    """(N, 4, 4) pose in the scene of every node (root as ``""``), composed down the tree."""
    frames = len(drawing.root)
    poses = {"": drawing.root}
    for part in drawing.parts:
        parent = part.path.rpartition("/")[0]
        local = part.pose if part.animated else np.broadcast_to(part.pose, (frames, 4, 4))
        poses[part.path] = poses[parent] @ local
    return poses
