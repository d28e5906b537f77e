"""Accumulates the team's actual running cost J_{0:k} as the loop runs."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from tlqr_drake.core import costs
from tlqr_drake.core.scenario import Scenario


class RunningCost(LeafSystem):
    """J += c(x_k, u_k) every dt, with the applied (pre-noise) controls.

    After the update at step k the state holds J_{0:k}; the terminal cost is
    added from the final state by the simulation's result.

    .. pydrake_system::

        name: RunningCost
        input_ports:
        - agent_state_0
        - agent_control_0
        output_ports:
        - accumulated_cost
    """

    def __init__(self, scenario: Scenario):
        super().__init__()
        self._scenario = scenario
        n, m = scenario.model.num_states, scenario.model.num_inputs
        self._state_ports = [self.DeclareVectorInputPort(f"agent_state_{j}", n)
                             for j in range(scenario.num_agents)]
        self._control_ports = [self.DeclareVectorInputPort(f"agent_control_{j}", m)
                               for j in range(scenario.num_agents)]
        index = self.DeclareDiscreteState(1)
        self._cost_port = self.DeclareStateOutputPort("accumulated_cost", index)
        self.DeclarePeriodicDiscreteUpdateEvent(scenario.dt, 0.0, self._accumulate)

    def get_agent_state_input_port(self, j: int):
        return self._state_ports[j]

    def get_agent_control_input_port(self, j: int):
        return self._control_ports[j]

    def get_accumulated_cost_output_port(self):
        return self._cost_port

    def _accumulate(self, context, discrete_state):
        X = np.array([port.Eval(context) for port in self._state_ports])
        U = np.array([port.Eval(context) for port in self._control_ports])
        total = context.get_discrete_state_vector()[0] + costs.stage_cost(X, U, self._scenario)
        discrete_state.get_mutable_vector().SetAtIndex(0, total)
