"""The one thing a robot contributes to the framework: its discrete-time step.

A robot gives it in one of three ways: a discrete step written by hand
(``step=``), a continuous-time model ``xdot = f(x, u, p)`` (``derivatives=``)
that an integrator turns into the step, or a Drake MultibodyPlant parsed from
a URDF/SDF (``plant.py``), whose derivatives come from the plant itself.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from tlqr_drake.core.models.integrators import (DerivativesFunction, DiscretizedStep,
                                                Integrator)

StepFunction = Callable[[np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]


@dataclass(frozen=True)
class RobotModel:
    """A robot's discrete-time model x_next = step(x, u, p, dt).

    ``step`` (or ``derivatives``) must use only numpy operations that act
    element-wise on float, AutoDiffXd and symbolic Expression arrays (np.cos,
    not math.cos; no branching on state values), so that the same function
    serves the Drake LeafSystem, the symbolic planner constraints and the
    autodiff linearization.

    Attributes:
        name: the key scenarios use in their ``robot`` field.
        state_names: one name per state, in order.
        input_names: one name per control input, in order.
        parameter_names: names of the physical constants in ``p``.
        step: the discrete dynamics; for a continuous-time model it is made
            from ``derivatives`` and ``integrator`` (give one of the two).
        position_indices: which states are the planar/spatial position (for
            obstacle and inter-agent penalties and the goal error).
        positive_parameters: constants that must be > 0.
        derivatives: xdot = f(x, u, p) of a continuous-time model.
        integrator: how ``derivatives`` is stepped (a scenario's
            ``integrator:`` section replaces it).
        configuration_size: how many leading states are the configuration q
            (the rest its velocities); semi_implicit_euler needs it.
        symbolic: whether the step takes symbolic Expressions and complex
            numbers (numpy-written functions do). False for a MultibodyPlant:
            the planner then evaluates the dynamics constraints through
            AutoDiffXd and the linearizations use AutoDiffXd too.
        model_url: the URDF/SDF a plant robot was parsed from (its drawing).
        state_units, input_units: one unit per state / input (``m``,
            ``rad/s``, ``N m``; ``""`` for none), used by every figure, table
            and printed metric. Empty: no units.
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    step: StepFunction | None = None
    position_indices: tuple[int, ...] = (0, 1)
    positive_parameters: tuple[str, ...] = ()
    derivatives: DerivativesFunction | None = None
    integrator: Integrator = Integrator()
    configuration_size: int | None = None
    symbolic: bool = True
    model_url: str = ""
    state_units: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for what, units, names in (("state_units", self.state_units, self.state_names),
                                   ("input_units", self.input_units, self.input_names)):
            if units and len(units) != len(names):
                raise ValueError(f"{self.name}: {what} has {len(units)} entries, "
                                 f"expected one per name ({len(names)})")
        if self.derivatives is None:
            if self.step is None:
                raise ValueError(f"RobotModel {self.name!r}: give step= (discrete) or "
                                 "derivatives= (continuous time)")
            return
        if self.step is not None and not isinstance(self.step, DiscretizedStep):
            raise ValueError(f"RobotModel {self.name!r}: give step= or derivatives=, not both")
        # Made here (also when dataclasses.replace changes the integrator).
        object.__setattr__(self, "step", DiscretizedStep(
            self.derivatives, self.integrator, self.configuration_size))

    @property
    def continuous(self) -> bool:
        """Whether the step integrates a continuous-time model."""
        return self.derivatives is not None

    def with_integrator(self, integrator: Integrator) -> "RobotModel":
        """This continuous-time model stepped by ``integrator`` instead."""
        if not self.continuous:
            raise ValueError(f"integrator: robot {self.name!r} is a discrete step; "
                             "an integrator applies to continuous-time models only")
        return dataclasses.replace(self, integrator=integrator)

    @property
    def num_states(self) -> int:
        return len(self.state_names)

    @property
    def num_inputs(self) -> int:
        return len(self.input_names)

    def state_unit(self, i: int) -> str:
        return self.state_units[i] if self.state_units else ""

    def input_unit(self, i: int) -> str:
        return self.input_units[i] if self.input_units else ""

    def state_label(self, i: int) -> str:
        """``name [unit]`` of state i (just the name when it has no unit)."""
        return _label(self.state_names[i], self.state_unit(i))

    def input_label(self, i: int) -> str:
        """``name [unit]`` of input i (just the name when it has no unit)."""
        return _label(self.input_names[i], self.input_unit(i))

    @property
    def position_unit(self) -> str:
        """The unit of the position coordinates (the goal error's and distances');
        ``""`` when they have none or do not share one."""
        units = {self.state_unit(i) for i in self.position_indices}
        return units.pop() if len(units) == 1 else ""


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name
