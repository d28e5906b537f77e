"""Registry of robot models: a robot plugs in by adding its RobotModel here."""

from tlqr_drake.models.base import RobotModel
from tlqr_drake.models.car import CAR
from tlqr_drake.models.car_trailers import CAR_TRAILERS
from tlqr_drake.models.quadrotor import QUADROTOR

ROBOT_MODELS: dict[str, RobotModel] = {
    model.name: model for model in (CAR, CAR_TRAILERS, QUADROTOR)}


def get_model(name: str) -> RobotModel:
    """The registered model called ``name``; ValueError listing the known ones."""
    try:
        return ROBOT_MODELS[name]
    except KeyError:
        raise ValueError(
            f"robot: unknown model {name!r}; known: {sorted(ROBOT_MODELS)}") from None
