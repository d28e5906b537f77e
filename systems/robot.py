"""A robot as a Drake system: x+ = f(x, u + w) every dt, for any RobotModel."""

from __future__ import annotations

import numpy as np
from pydrake.symbolic import Expression
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from tlqr_drake.core.models import RobotModel


@TemplateSystem.define("Robot_")
def Robot_(T):
    class Impl(LeafSystem_[T]):
        """Discrete-time robot driven by its controls plus actuator noise.

        The robot's only specifics are its ``RobotModel`` (one step function
        written for every scalar type), so one template serves every robot and
        converts to AutoDiffXd (linearization, FiniteHorizonLQR) and Expression.
        The physical constants live in the Context as a numeric parameter.

        .. pydrake_system::

            name: Robot
            input_ports:
            - control
            - actuator_noise
            output_ports:
            - state

        ``actuator_noise`` is optional: unconnected, it reads as zero.
        """

        def _construct(self, model: RobotModel, parameters: np.ndarray, time_step: float,
                       initial_state: np.ndarray, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.model = model
            self.parameters = np.asarray(parameters, dtype=float)
            self.time_step = float(time_step)
            self.initial_state = np.asarray(initial_state, dtype=float)
            m = model.num_inputs
            self._control_port = self.DeclareVectorInputPort("control", m)
            self._noise_port = self.DeclareVectorInputPort("actuator_noise", m)
            self._parameter_index = self.DeclareNumericParameter(
                BasicVector_[T](self.parameters))
            state_index = self.DeclareDiscreteState(self.initial_state)
            self.DeclarePeriodicDiscreteUpdateEvent(self.time_step, 0.0, self._step)
            self._state_port = self.DeclareStateOutputPort("state", state_index)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.model, other.parameters, other.time_step,
                            other.initial_state, converter=converter)

        def get_control_input_port(self):
            return self._control_port

        def get_actuator_noise_input_port(self):
            return self._noise_port

        def get_state_output_port(self):
            return self._state_port

        def _step(self, context, discrete_state):
            x = context.get_discrete_state_vector().CopyToVector()
            u = self._control_port.Eval(context)
            if self._noise_port.HasValue(context):
                u = u + self._noise_port.Eval(context)
            p = context.get_numeric_parameter(self._parameter_index).CopyToVector()
            # numpy raises spurious "invalid value" flags on symbolic object arrays.
            with np.errstate(invalid="ignore" if T is Expression else "warn"):
                x_next = self.model.step(x, u, p, self.time_step)
            discrete_state.get_mutable_vector().SetFromVector(x_next)

    return Impl


Robot = Robot_[None]
