"""Registry of robot models: the shipped robots, and any a user registers."""

from tlqr_drake.core.models.base import RobotModel
from tlqr_drake.core.models.car import CAR
from tlqr_drake.core.models.car_trailers import CAR_TRAILERS
from tlqr_drake.core.models.quadrotor import QUADROTOR

ROBOT_MODELS: dict[str, RobotModel] = {
    model.name: model for model in (CAR, CAR_TRAILERS, QUADROTOR)}


def get_model(name: str) -> RobotModel:
    """The registered model called ``name``; ValueError listing the known ones."""
    try:
        return ROBOT_MODELS[name]
    except KeyError:
        raise ValueError(
            f"robot: unknown model {name!r}; known: {sorted(ROBOT_MODELS)}") from None


def register_model(model: RobotModel) -> RobotModel:
    """Make ``model`` available to scenarios under ``robot: <model.name>``.

    Registering the same object again is a no-op; another model under a taken
    name is refused, so a typo cannot silently replace a shipped robot.
    """
    if not isinstance(model, RobotModel):
        raise TypeError(f"register_model: expected a RobotModel, got {type(model).__name__}")
    known = ROBOT_MODELS.get(model.name)
    if known is not None and known is not model:
        raise ValueError(f"robot: a different model is already registered as {model.name!r}")
    ROBOT_MODELS[model.name] = model
    return model
