"""A MultibodyPlant robot drawn with its own geometry: SceneGraph and MeshcatVisualizer.

A robot parsed from a URDF/SDF (``robot: {model: ...}``) is drawn by parsing the
same file into a plant registered with a SceneGraph, a MeshcatVisualizer under
the robot's Meshcat path, and, frame by frame, the plant's positions set from
the run's states and the visualizer published at the frame's time, so the
recording holds the pose of every visual geometry of the file. The position a
page traces (trail, nominal, start and goal markers, the scene's extent) is
the world position of the plant's last body's origin (the acrobot's elbow, the
cart-pole's pole mass): joint angles are not places.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder


class PlantScene:
    """The plant of ``model_url`` with a SceneGraph, optionally drawn into a Meshcat.

    Args:
        model_url: the URDF/SDF (a package:// URL or a path) the robot was parsed from.
        meshcat: where to draw (None: only the kinematics, for the traced positions).
        path: the Meshcat path the robot's geometry hangs under.
    """

    def __init__(self, model_url: str, meshcat: Meshcat | None = None, path: str = ""):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        parser = Parser(plant)
        if "://" in model_url:
            parser.AddModels(url=model_url)
        else:
            parser.AddModels(file_name=model_url)
        plant.Finalize()
        if meshcat is not None:
            MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(
                role=Role.kIllustration, prefix=path, delete_on_initialization_event=False))
        self.plant = plant
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyContextFromRoot(self.context)
        self.tip = plant.get_body(BodyIndex(plant.num_bodies() - 1))

    def show(self, states: np.ndarray, time: float) -> None:
        """Pose the plant at states [q, v] (only q is drawn) and publish at ``time``."""
        self.plant.SetPositions(self._plant_context, states[:self.plant.num_positions()])
        self.context.SetTime(time)
        self.diagram.ForcedPublish(self.context)

    def tip_positions(self, states: np.ndarray) -> np.ndarray:
        """(..., 3) world positions of the last body's origin at states (..., n)."""
        flat = states.reshape(-1, states.shape[-1])
        out = np.empty((len(flat), 3))
        for k, x in enumerate(flat):
            self.plant.SetPositions(self._plant_context, x[:self.plant.num_positions()])
            out[k] = self.plant.EvalBodyPoseInWorld(self._plant_context, self.tip).translation()
        return out.reshape(states.shape[:-1] + (3,))


@lru_cache(maxsize=8)
def kinematics(model_url: str) -> PlantScene:
    """A cached undrawn PlantScene (for the positions a page traces)."""
    return PlantScene(model_url)
