"""The team's planner in the loop: holds the current plan, replans on request."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from tlqr_drake.core.planner import NominalPlanner, Plan
from tlqr_drake.core.replan_guard import guarded_replan


@dataclass(frozen=True)
class PlanEvent:
    """One replanning attempt: the step, its wall time and its outcome.

    ``success``: a new plan was adopted; ``rejected``: why the replan solve's
    plan was not (then ``fallback``: a fallback solve was made); ``message``:
    why nothing was adopted.
    """

    step: int
    wall_time_s: float
    success: bool
    message: str = ""
    rejected: str = ""
    fallback: bool = False


@dataclass(frozen=True)
class CoordinatorState:
    """The coordinator's abstract state: the current plan, every attempt, and every
    plan in force so far (the run's first, then each adopted one)."""

    plan: Plan
    events: tuple[PlanEvent, ...] = ()
    plans: tuple[Plan, ...] = ()

    def __deepcopy__(self, memo) -> "CoordinatorState":
        # Immutable (a plan, tuples of frozen events and of plans). Drake copies the
        # abstract state at every step; copying the growing event history was
        # a quarter of an MPC-SH run.
        return self


class PlanCoordinator(LeafSystem):
    """Replans for the whole team in an unrestricted update when asked.

    At step k (time k dt) the Simulator runs this update before the robots'
    discrete updates, so a plan made here from x_k, with u_{k-1} as the rate
    limit's reference, is the one the controllers apply at step k: the
    paper's "replan from x_{t+1}" after step t = k - 1. A new plan is adopted
    only if it passes ``core.replan_guard``'s checks (else a fallback solve,
    else the previous plan is kept); every attempt is recorded and the run
    goes on. Each successful or
    failed replan is one communication round of the team.

    Args:
        planner: solves the OCP (holds only built programs, no run state).
        initial_plan: the plan at step 0 (the nominal, or its short version).
        horizon_cap: the plan horizon is min(horizon_cap, T - k).
        feedback: the gain design of each new plan (None: open loop, MPC).

    .. pydrake_system::

        name: PlanCoordinator
        input_ports:
        - agent_state_0
        - previous_control_0
        - replan_requested
        - accumulated_cost
        output_ports:
        - plan
        - agent_plan_0
    """

    def __init__(self, planner: NominalPlanner, initial_plan: Plan, horizon_cap: int,
                 feedback: str | None):
        super().__init__()
        scenario = planner.scenario
        self._planner = planner
        self._dt = scenario.dt
        self._horizon = scenario.horizon
        self._horizon_cap = int(horizon_cap)
        self._feedback = feedback
        n, m = scenario.model.num_states, scenario.model.num_inputs
        M = scenario.num_agents
        self._state_ports = [self.DeclareVectorInputPort(f"agent_state_{j}", n)
                             for j in range(M)]
        self._previous_ports = [self.DeclareVectorInputPort(f"previous_control_{j}", m)
                                for j in range(M)]
        self._request_port = self.DeclareVectorInputPort("replan_requested", 1)
        self._cost_port = self.DeclareVectorInputPort("accumulated_cost", 1)
        self._state_index = self.DeclareAbstractState(
            AbstractValue.Make(CoordinatorState(initial_plan, plans=(initial_plan,))))
        self._plan_port = self.DeclareAbstractOutputPort(
            "plan", lambda: AbstractValue.Make(initial_plan), self._calc_plan,
            {self.abstract_state_ticket(self._state_index)})
        self._agent_ports = [
            self.DeclareAbstractOutputPort(
                f"agent_plan_{j}", lambda j=j: AbstractValue.Make(initial_plan.agent(j)),
                lambda context, output, j=j: output.set_value(
                    self._current(context).plan.agent(j)),
                {self.abstract_state_ticket(self._state_index)})
            for j in range(M)]
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self._maybe_replan)

    def get_agent_state_input_port(self, j: int):
        return self._state_ports[j]

    def get_previous_control_input_port(self, j: int):
        return self._previous_ports[j]

    def get_replan_requested_input_port(self):
        return self._request_port

    def get_accumulated_cost_input_port(self):
        return self._cost_port

    def get_plan_output_port(self):
        return self._plan_port

    def get_agent_plan_output_port(self, j: int):
        return self._agent_ports[j]

    def coordinator_state(self, context) -> CoordinatorState:
        """The plan and the replanning record in this system's context."""
        return self._current(context)

    def start_from(self, context, plan: Plan) -> None:
        """Make ``plan`` the plan in force at step 0 of this (fresh) context."""
        context.get_mutable_abstract_state(self._state_index).set_value(
            CoordinatorState(plan, plans=(plan,)))

    def _current(self, context) -> CoordinatorState:
        return context.get_abstract_state(self._state_index).get_value()

    def _calc_plan(self, context, output):
        output.set_value(self._current(context).plan)

    def _maybe_replan(self, context, state):
        step = int(round(context.get_time() / self._dt))
        if step >= self._horizon or self._request_port.Eval(context)[0] < 0.5:
            return EventStatus.DidNothing()
        current = self._current(context)
        x = np.array([port.Eval(context) for port in self._state_ports])
        u_prev = np.array([port.Eval(context) for port in self._previous_ports])
        horizon = min(self._horizon_cap, self._horizon - step)
        outcome = guarded_replan(self._planner, current.plan, step, x, u_prev, horizon,
                                 self._feedback, float(self._cost_port.Eval(context)[0]))
        event = PlanEvent(step, outcome.wall_time_s, outcome.adopted, outcome.message,
                          outcome.rejected, outcome.fallback)
        state.get_mutable_abstract_state(self._state_index).set_value(
            CoordinatorState(outcome.plan, current.events + (event,),
                             current.plans + ((outcome.plan,) if outcome.adopted else ())))
        return EventStatus.Succeeded()
