"""Registry of robot models: the shipped robots, any a user registers, and import paths.

A scenario's ``robot:`` is a registered name (``car``), a
``module:attribute`` path to a RobotModel (``cartpole:CART_POLE``), imported
when the scenario loads, or a map ``{model: <URDF/SDF>}`` parsed into a
MultibodyPlant (``plant.py``). The import path is what makes a robot outside the
package work in worker processes too: they rebuild the scenario from its
text, and the text names where the model lives.
"""

from __future__ import annotations

import importlib

from tlqr_drake.core.models.base import RobotModel
from tlqr_drake.core.models.car import CAR
from tlqr_drake.core.models.car_trailers import CAR_TRAILERS
from tlqr_drake.core.models.integrators import INTEGRATORS, Integrator
from tlqr_drake.core.models.plant import plant_model
from tlqr_drake.core.models.quadrotor import QUADROTOR

ROBOT_MODELS: dict[str, RobotModel] = {
    model.name: model for model in (CAR, CAR_TRAILERS, QUADROTOR)}


def get_model(name: str) -> RobotModel:
    """The registered model called ``name``; ValueError listing the known ones."""
    try:
        return ROBOT_MODELS[name]
    except KeyError:
        raise ValueError(
            f"robot: unknown model {name!r}; known: {sorted(ROBOT_MODELS)}, "
            f"or a module:attribute path to a RobotModel") from None


def resolve_model(reference: str) -> RobotModel:
    """The model a scenario's ``robot:`` names: a registered name or ``module:attribute``.

    Raises:
        ValueError: naming the ``robot`` field, for an unknown name, a module
            that does not import, a missing attribute, or an attribute that is
            not a RobotModel.
    """
    if ":" not in reference:
        return get_model(reference)
    module_name, _, attribute = reference.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"robot: {reference!r} is not of the form module:attribute")
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # noqa: BLE001 - any import failure is the user's module
        raise ValueError(
            f"robot: cannot import module {module_name!r} (from {reference!r}): "
            f"{type(error).__name__}: {error}; is its folder on PYTHONPATH?") from None
    model = module
    for part in attribute.split("."):
        try:
            model = getattr(model, part)
        except AttributeError:
            raise ValueError(
                f"robot: module {module_name!r} has no attribute {attribute!r}") from None
    if not isinstance(model, RobotModel):
        raise ValueError(
            f"robot: {reference!r} is a {type(model).__name__}, not a RobotModel")
    return model


def register_model(model: RobotModel) -> RobotModel:
    """Make ``model`` available to scenarios under ``robot: <model.name>``.

    For Python use in this process: worker processes of a sweep do not see
    the registration, so scenarios swept on workers name the model by its
    ``module:attribute`` path instead. Registering the same object again is a
    no-op; another model under a taken name is refused, so a typo cannot
    silently replace a shipped robot.
    """
    if not isinstance(model, RobotModel):
        raise TypeError(f"register_model: expected a RobotModel, got {type(model).__name__}")
    if ":" in model.name:
        raise ValueError(f"robot: a registered name cannot contain ':' (got {model.name!r})")
    known = ROBOT_MODELS.get(model.name)
    if known is not None and known is not model:
        raise ValueError(f"robot: a different model is already registered as {model.name!r}")
    ROBOT_MODELS[model.name] = model
    return model
