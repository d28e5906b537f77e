"""The tracking law as a system: u = Constrain(ubar_k - L_k dx_k - K_k du_{k-1})."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from tlqr_drake.core.limits import constrain
from tlqr_drake.core.planner import AgentPlan


class TrackingController(LeafSystem):
    """One agent's time-varying affine feedback on its own slice of the plan.

    It reads only its own robot's state and its own plan; the step index is
    the simulation time in units of dt, relative to the plan's start (held at
    the plan's last step if the plan runs out, e.g. after failed MPC-SH
    replans). With zero gains this is the open-loop law MPC applies. The
    previous applied control is discrete state, for the rate limit.

    .. pydrake_system::

        name: TrackingController
        input_ports:
        - state
        - plan
        output_ports:
        - control
        - previous_control
    """

    def __init__(self, num_states: int, num_inputs: int, time_step: float,
                 control_lower: np.ndarray, control_upper: np.ndarray,
                 rate_limit: np.ndarray | None, initial_plan: AgentPlan):
        super().__init__()
        self._dt = float(time_step)
        self._lower = np.asarray(control_lower, dtype=float)
        self._upper = np.asarray(control_upper, dtype=float)
        self._rate_limit = None if rate_limit is None else np.asarray(rate_limit, float)
        self._state_port = self.DeclareVectorInputPort("state", num_states)
        self._plan_port = self.DeclareAbstractInputPort(
            "plan", AbstractValue.Make(initial_plan))
        previous_index = self.DeclareDiscreteState(num_inputs)
        self._control_port = self.DeclareVectorOutputPort(
            "control", num_inputs, self._calc_control)
        self._previous_port = self.DeclareStateOutputPort("previous_control", previous_index)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._remember_control)

    def get_state_input_port(self):
        return self._state_port

    def get_plan_input_port(self):
        return self._plan_port

    def get_control_output_port(self):
        return self._control_port

    def get_previous_control_output_port(self):
        return self._previous_port

    def _calc_control(self, context, output):
        plan: AgentPlan = self._plan_port.Eval(context)
        step = int(round(context.get_time() / self._dt)) - plan.start_step
        k = min(max(step, 0), len(plan.controls) - 1)
        x = self._state_port.Eval(context)
        u = plan.controls[k] - plan.gains[k] @ (x - plan.states[k])
        previous = context.get_discrete_state_vector().value()
        if plan.previous_gains is not None and k > 0:
            # At k = 0 the previous control is the one the plan was made from.
            u = u - plan.previous_gains[k] @ (previous - plan.controls[k - 1])
        output.SetFromVector(constrain(u, previous, self._lower, self._upper,
                                       self._rate_limit))

    def _remember_control(self, context, discrete_state):
        discrete_state.get_mutable_vector().SetFromVector(
            self._control_port.Eval(context))
