"""What a store keeps of a robot, so that reading a store never runs code.

A scenario's ``robot: module:attribute`` is imported when the scenario is
simulated or swept (a scenario file is code). A results store is data: what
report, plot, export and animate need of the robot (the names of its states,
inputs and parameters, which states are the position) is written beside the
sweep as this description, and read back as a RobotModel whose step function
refuses to run. Its drawing is the one registered for its name, else a marker.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from tlqr_drake.core.models import ROBOT_MODELS, RobotModel
from tlqr_drake.core.scenario import Scenario, ScenarioError, parse_scenario
from tlqr_drake.core.size_limits import SizeLimits

class DescriptionError(ValueError):
    """A stored robot description is missing a field or has one of the wrong type."""


def describe(model: RobotModel) -> dict[str, Any]:
    """The plain-data description of ``model`` stored with a sweep."""
    return {
        "name": model.name,
        "state_names": list(model.state_names),
        "input_names": list(model.input_names),
        "parameter_names": list(model.parameter_names),
        "position_indices": [int(i) for i in model.position_indices],
        "positive_parameters": list(model.positive_parameters),
        "state_units": list(model.state_units),
        "input_units": list(model.input_units),
        "continuous": model.continuous,
        "configuration_size": model.configuration_size,
        "model_url": model.model_url,
    }


def _names(description: Mapping[str, Any], key: str) -> tuple[str, ...]:
    value = description.get(key)
    if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
        raise DescriptionError(f"{key}: expected a list of names, got {value!r:.80}")
    return tuple(value)


def described_model(description: Any) -> RobotModel:
    """A RobotModel with the stored names and indices whose ``step`` refuses to run.

    Raises:
        DescriptionError: naming the field that is missing or malformed.
    """
    if not isinstance(description, Mapping):
        raise DescriptionError(f"expected a mapping, got {type(description).__name__}")
    name = description.get("name")
    if not isinstance(name, str) or not name:
        raise DescriptionError(f"name: expected a text, got {name!r:.80}")
    states = _names(description, "state_names")
    inputs = _names(description, "input_names")
    indices = description.get("position_indices")
    if not (isinstance(indices, list) and indices and all(
            isinstance(i, int) and not isinstance(i, bool) and 0 <= i < len(states)
            for i in indices)):
        raise DescriptionError(f"position_indices: expected state indices in "
                               f"[0, {len(states)}), got {indices!r:.80}")

    def refuse(*args) -> np.ndarray:
        raise RuntimeError(f"robot {name!r}: a results store holds its description, not "
                           "its dynamics; simulate from the scenario file instead")

    # Stores made before these fields were described: a discrete step, no plant file.
    continuous = description.get("continuous", False)
    size = description.get("configuration_size")
    url = description.get("model_url", "")
    if not (isinstance(continuous, bool) and isinstance(url, str)
            and (size is None or isinstance(size, int) and not isinstance(size, bool))):
        raise DescriptionError(f"continuous, configuration_size, model_url: expected a bool, "
                               f"an integer or null, a text; got {continuous!r:.20}, "
                               f"{size!r:.20}, {url!r:.80}")
    return RobotModel(name=name, state_names=states, input_names=inputs,
                      parameter_names=_names(description, "parameter_names"),
                      step=None if continuous else refuse,
                      derivatives=refuse if continuous else None,
                      position_indices=tuple(indices),
                      positive_parameters=_names(description, "positive_parameters"),
                      configuration_size=size, symbolic=not url, model_url=url,
                      # stores made before units were described have none
                      state_units=_units(description, "state_units", len(states)),
                      input_units=_units(description, "input_units", len(inputs)))


def _units(description: Mapping[str, Any], key: str, count: int) -> tuple[str, ...]:
    if key not in description:
        return ()
    units = _names(description, key)
    if units and len(units) != count:
        raise DescriptionError(f"{key}: expected {count} units, got {len(units)}")
    return units



def stored_scenario(text: str, name: str, description: Any,
                    limits: SizeLimits | None = SizeLimits()) -> Scenario:
    """A scenario as a results store holds it, read without importing anything.

    The robot is the registered model its ``robot`` field names (the shipped
    robots), else the stored ``description``; a ``module:attribute`` is never
    imported and no file a field names is read.

    Raises:
        ScenarioError: the text does not parse, is too large, or names a robot
            that is neither registered nor described.
    """
    def resolve(reference: Any) -> RobotModel:
        if isinstance(reference, str) and ":" not in reference and reference in ROBOT_MODELS:
            return ROBOT_MODELS[reference]
        if description is None:
            raise ScenarioError(
                f"robot: {reference!r} is not a shipped robot and the store holds no "
                "description of it (a sweep made before descriptions were stored); it is "
                "not imported from a store: rerun the sweep into a new folder")
        try:
            return described_model(description)
        except DescriptionError as error:
            raise ScenarioError(f"robot: the stored description: {error}") from None

    return parse_scenario(text, name, limits=limits, resolve=resolve)


def has_dynamics(scenario: Scenario) -> bool:
    """Whether the scenario's model can be stepped (predictions, plans): a registered one."""
    return ROBOT_MODELS.get(scenario.model.name) is scenario.model
