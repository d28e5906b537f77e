"""The actuator-noise gain eps * u_max, with eps a parameter of the context."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class NoiseScale(LeafSystem):
    """y = (eps * u_max) * nu, element-wise, for a standard-normal nu.

    eps lives in the context (a numeric parameter), so one built Diagram runs
    every noise level: a worker builds its closed loop once and sets eps per
    run. The product is the one Drake's ``Gain(eps * u_max)`` computes.

    Args:
        noise_scale: u_max per input.
        epsilon: the default noise level.

    .. pydrake_system::

        name: NoiseScale
        input_ports:
        - standard_noise
        output_ports:
        - actuator_noise
    """

    def __init__(self, noise_scale: np.ndarray, epsilon: float):
        super().__init__()
        self._scale = np.asarray(noise_scale, dtype=float).copy()
        size = len(self._scale)
        self._epsilon = self.DeclareNumericParameter(BasicVector([float(epsilon)]))
        self._input = self.DeclareVectorInputPort("standard_noise", size)
        self._output = self.DeclareVectorOutputPort("actuator_noise", size, self._calc)

    def get_standard_noise_input_port(self):
        return self._input

    def get_actuator_noise_output_port(self):
        return self._output

    def set_epsilon(self, context, epsilon: float) -> None:
        """Set eps in this system's (sub)context."""
        context.get_mutable_numeric_parameter(self._epsilon).SetAtIndex(0, float(epsilon))

    def epsilon(self, context) -> float:
        return float(context.get_numeric_parameter(self._epsilon).GetAtIndex(0))

    def _calc(self, context, output):
        gain = self.epsilon(context) * self._scale
        output.SetFromVector(gain * self._input.Eval(context))
