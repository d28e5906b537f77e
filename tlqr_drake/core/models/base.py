"""The one thing a robot contributes to the framework: its discrete-time step."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

StepFunction = Callable[[np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]


@dataclass(frozen=True)
class RobotModel:
    """A robot's discrete-time model x_next = step(x, u, p, dt).

    ``step`` must use only numpy operations that act element-wise on float,
    AutoDiffXd and symbolic Expression arrays (np.cos, not math.cos; no
    branching on state values), so that the same function serves the Drake
    LeafSystem, the symbolic planner constraints and the autodiff
    linearization.

    Attributes:
        name: the key scenarios use in their ``robot`` field.
        state_names: one name per state, in order.
        input_names: one name per control input, in order.
        parameter_names: names of the physical constants in ``p``.
        step: the dynamics function.
        position_indices: which states are the planar/spatial position (for
            obstacle and inter-agent penalties and the goal error).
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    step: StepFunction
    position_indices: tuple[int, ...] = (0, 1)
    positive_parameters: tuple[str, ...] = ()

    @property
    def num_states(self) -> int:
        return len(self.state_names)

    @property
    def num_inputs(self) -> int:
        return len(self.input_names)
