"""Robots from URDF/SDF: a Drake MultibodyPlant's own dynamics as a continuous-time model.

``robot: {model: package://drake/examples/acrobot/Acrobot.urdf}`` (or a file
path) parses the file into a continuous MultibodyPlant. The robot's state is
the plant's [q, v], its input the actuation (actuator order), so actuator
noise is added to the actuation; xdot comes from the plant's
``EvalTimeDerivatives``, and the scenario's ``integrator`` steps it like any
continuous-time model. A plant evaluates float and AutoDiffXd values (the
simulation, the planner's constraints and the linearizations, all through
AutoDiffXd for derivatives), not complex numbers, and building its symbolic
expressions is not cheap, so the model says ``symbolic=False``.
"""

from __future__ import annotations

import threading
from functools import lru_cache
from pathlib import Path

import numpy as np

from tlqr_drake.core.models.base import RobotModel


class PlantDerivatives:
    """xdot = f(x, u) of a continuous MultibodyPlant, for float and AutoDiffXd values.

    One plant per scalar type, one Context per thread and scalar type (a
    Context is changed by every evaluation).

    Args:
        plant: a finalized continuous-time (time_step 0) MultibodyPlant.
    """

    def __init__(self, plant):
        self.plants = {"float": plant, "autodiff": plant.ToAutoDiffXd()}
        self._local = threading.local()

    def _context(self, kind: str):
        contexts = self._local.__dict__.setdefault("contexts", {})
        if kind not in contexts:
            contexts[kind] = self.plants[kind].CreateDefaultContext()
        return contexts[kind]

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        kind, x, u = _common_scalar(np.asarray(x), np.asarray(u))
        plant, context = self.plants[kind], self._context(kind)
        plant.SetPositionsAndVelocities(context, x)
        plant.get_actuation_input_port().FixValue(context, u)
        return plant.EvalTimeDerivatives(context).CopyToVector()


def _common_scalar(x: np.ndarray, u: np.ndarray) -> tuple[str, np.ndarray, np.ndarray]:
    """float or AutoDiffXd for both (floats promoted); anything else is refused in one line."""
    from pydrake.autodiffutils import AutoDiffXd

    if x.dtype != object and u.dtype != object:
        if np.iscomplexobj(x) or np.iscomplexobj(u):
            raise TypeError("a MultibodyPlant robot takes float and AutoDiffXd values, not "
                            "complex ones (its Jacobians come from AutoDiffXd)")
        return "float", x.astype(float), u.astype(float)
    entries = list(x) + list(u)
    size = next((e.derivatives().size for e in entries if isinstance(e, AutoDiffXd)), None)
    if size is None:
        kinds = sorted({type(e).__name__ for e in entries})
        raise TypeError(f"a MultibodyPlant robot takes float and AutoDiffXd values, got "
                        f"{', '.join(kinds)} (its planner constraints use AutoDiffXd, not "
                        "symbolic expressions)")
    zero = np.zeros(size)

    def promote(values):
        return np.array([v if isinstance(v, AutoDiffXd) else AutoDiffXd(float(v), zero)
                         for v in values], dtype=object)

    return "autodiff", promote(x), promote(u)


def _parse(model: str):
    """A finalized continuous MultibodyPlant from a package:// (or file://) URL or a path."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    try:
        if "://" in model:
            parser.AddModels(url=model)
        elif not Path(model).is_file():
            raise ValueError(f"robot.model: no such file {model!r} (a URDF/SDF path, "
                             "absolute or relative to the working directory, or a "
                             "package:// URL)")
        else:
            parser.AddModels(file_name=model)
    except RuntimeError as error:
        raise ValueError(f"robot.model: Drake cannot parse {model!r}: "
                         f"{' '.join(str(error).split())}") from None
    plant.Finalize()
    return plant


@lru_cache(maxsize=16)
def plant_model(model: str) -> RobotModel:
    """The RobotModel of the URDF/SDF ``model`` (cached: parsing is done once per process).

    Raises:
        ValueError: naming ``robot.model``, for a file that does not parse or a
            plant without actuators.
    """
    plant = _parse(model)
    if plant.num_actuators() == 0:
        raise ValueError(f"robot.model: {model!r} has no actuators, so nothing to control")
    nq = plant.num_positions()
    return RobotModel(
        name=Path(model.split("://", 1)[-1]).stem,
        state_names=tuple(plant.GetStateNames(False)),
        input_names=tuple(plant.GetActuatorNames(False)),
        parameter_names=(),
        derivatives=PlantDerivatives(plant),
        position_indices=tuple(range(min(nq, 3))),
        configuration_size=nq,
        symbolic=False,
        model_url=model,
    )
