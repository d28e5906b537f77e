"""Decides at each step whether the team replans (T-LQR2's event trigger)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from tlqr_drake.core.algorithms import Replan
from tlqr_drake.core.planner import Plan
from tlqr_drake.core.triggers import StepInputs, Trigger


class ReplanTrigger(LeafSystem):
    """Outputs 1 when the coordinator should replan at this step.

    ``policy`` is ``Replan.NEVER`` (T-LQR), ``Replan.EVENT`` (T-LQR2: the
    rule of ``trigger``, a registry entry of ``tlqr_drake.core.triggers``) or
    ``Replan.EVERY_STEP`` (MPC, MPC-SH: also at step 0). At step k >= 1 the
    rule sees the step's ``StepInputs`` (J_{0:k-1} from ``accumulated_cost``,
    the robots' x_k, the current plan, eps), which ``_inputs`` fills, the
    one place that does; it fires no sooner than ``dwell`` steps after the
    current plan's start. Under ``Replan.EVENT`` the trigger also fires when
    the current plan has run out (a short H_c-step plan, T-LQR2-SH), since
    there is nothing left to track.

    The rule's memory (reference curves, per-agent cost shares) is this
    system's discrete state, advanced at each step's discrete update, which
    sees the plan the coordinator adopted at that step; what the rule derives
    from a plan once (a covariance, the cost-to-go's expansion) is a cache
    entry that depends on the plan input only.

    .. pydrake_system::

        name: ReplanTrigger
        input_ports:
        - accumulated_cost
        - plan
        - agent_state_0
        - agent_control_0
        - epsilon
        output_ports:
        - replan_requested
    """

    def __init__(self, policy: Replan, trigger: Trigger, time_step: float, nominal: Plan):
        super().__init__()
        if policy not in tuple(Replan):
            raise ValueError(f"policy: {policy!r} not in {[str(p) for p in Replan]}")
        self._policy = Replan(policy)
        self._trigger = trigger
        self._dwell = int(trigger.spec.dwell)
        self._dt = float(time_step)
        scenario = trigger.scenario
        n, m = scenario.model.num_states, scenario.model.num_inputs
        self._cost_port = self.DeclareVectorInputPort("accumulated_cost", 1)
        self._plan_port = self.DeclareAbstractInputPort("plan", AbstractValue.Make(nominal))
        self._state_ports = [self.DeclareVectorInputPort(f"agent_state_{j}", n)
                             for j in range(scenario.num_agents)]
        self._control_ports = [self.DeclareVectorInputPort(f"agent_control_{j}", m)
                               for j in range(scenario.num_agents)]
        # eps comes from the loop's noise-level source (set per run): one Diagram, any eps.
        self._epsilon_port = self.DeclareVectorInputPort("epsilon", 1)
        self._plan_data = self.DeclareCacheEntry(
            "the rule's plan data", ValueProducer(
                allocate=lambda: AbstractValue.Make(object()), calc=self._calc_plan_data),
            {self.input_port_ticket(self._plan_port.get_index())})
        self._memory = None
        if self._policy == Replan.EVENT and trigger.memory_size:
            self._memory = self.DeclareDiscreteState(trigger.initial_memory())
            self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._advance)
        self._request_port = self.DeclareVectorOutputPort(
            "replan_requested", 1, self._calc_request)

    @property
    def trigger(self) -> Trigger:
        return self._trigger

    def get_epsilon_input_port(self):
        return self._epsilon_port

    def get_accumulated_cost_input_port(self):
        return self._cost_port

    def get_plan_input_port(self):
        return self._plan_port

    def get_agent_state_input_port(self, j: int):
        return self._state_ports[j]

    def get_agent_control_input_port(self, j: int):
        return self._control_ports[j]

    def get_replan_requested_output_port(self):
        return self._request_port

    def _step(self, context) -> int:
        return int(round(context.get_time() / self._dt))

    def _memory_of(self, context) -> np.ndarray:
        if self._memory is None:
            return np.zeros(0)
        return context.get_discrete_state(self._memory).value()

    def _states(self, context) -> np.ndarray:
        return np.array([port.Eval(context) for port in self._state_ports])

    def _calc_plan_data(self, context, value):
        value.set_value(self._trigger.plan_data(self._plan_port.Eval(context)))

    def _inputs(self, context, with_controls: bool) -> StepInputs:
        """The step's inputs to the rule (u_k only at the update, after it is applied)."""
        controls = (np.array([port.Eval(context) for port in self._control_ports])
                    if with_controls else None)
        return StepInputs(
            step=self._step(context), plan=self._plan_port.Eval(context),
            plan_data=self._plan_data.Eval(context), states=self._states(context),
            controls=controls, cost=float(self._cost_port.Eval(context)[0]),
            epsilon=float(self._epsilon_port.Eval(context)[0]))

    def _advance(self, context, discrete_state):
        memory = self._trigger.advance(self._memory_of(context).copy(),
                                       self._inputs(context, with_controls=True))
        discrete_state.get_mutable_vector(self._memory).SetFromVector(memory)

    def _margin(self, context) -> float:
        """max(statistic - limit) over the rule's units (> 0: the rule fires)."""
        statistic, limit = self._trigger.exceeds(self._memory_of(context),
                                                 self._inputs(context, with_controls=False))
        return float(np.max(statistic - limit))

    def _calc_request(self, context, output):
        if self._policy == Replan.EVERY_STEP:
            fire = True
        elif self._policy == Replan.NEVER or self._step(context) == 0:
            fire = False
        else:
            plan: Plan = self._plan_port.Eval(context)
            since = self._step(context) - plan.start_step
            fire = since >= plan.horizon or (
                since >= self._dwell and self._margin(context) > 0)
        output.SetAtIndex(0, 1.0 if fire else 0.0)
