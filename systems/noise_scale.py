"""The actuator-noise gain eps * u_max, with eps an input (one source feeds every gain)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem


class NoiseScale(LeafSystem):
    """y = (eps * u_max) * nu, element-wise, for a standard-normal nu.

    eps arrives on an input port from the closed loop's one noise-level
    source (whose value is a context parameter), so one built Diagram runs
    every noise level and eps is set in one place per run. The product is
    the one Drake's ``Gain(eps * u_max)`` computes.

    Args:
        noise_scale: u_max per input.

    .. pydrake_system::

        name: NoiseScale
        input_ports:
        - standard_noise
        - epsilon
        output_ports:
        - actuator_noise
    """

    def __init__(self, noise_scale: np.ndarray):
        super().__init__()
        self._scale = np.asarray(noise_scale, dtype=float).copy()
        size = len(self._scale)
        self._input = self.DeclareVectorInputPort("standard_noise", size)
        self._epsilon = self.DeclareVectorInputPort("epsilon", 1)
        self._output = self.DeclareVectorOutputPort("actuator_noise", size, self._calc)

    def get_standard_noise_input_port(self):
        return self._input

    def get_epsilon_input_port(self):
        return self._epsilon

    def get_actuator_noise_output_port(self):
        return self._output

    def _calc(self, context, output):
        gain = float(self._epsilon.Eval(context)[0]) * self._scale
        output.SetFromVector(gain * self._input.Eval(context))
