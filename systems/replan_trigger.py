"""Decides at each step whether the team replans (T-LQR2's event trigger)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from tlqr_drake.core.planner import Plan
from tlqr_drake.core.scenario import TriggerSpec

REPLAN_POLICIES = ("never", "threshold", "every_step")


def cost_deviation(accumulated: float, reference: float, criterion: str) -> float:
    """(J - Jbar) / Jbar, absolute for ``two_sided``; 0 while nothing is incurred."""
    if reference <= 0.0:
        return 0.0 if accumulated <= 0.0 else np.inf
    deviation = (accumulated - reference) / reference
    return abs(deviation) if criterion == "two_sided" else deviation


class ReplanTrigger(LeafSystem):
    """Outputs 1 when the coordinator should replan at this step.

    At step k >= 1 it compares J_{0:k-1} (the ``accumulated_cost`` input) with
    the reference cumulative cost over the same steps: the initial nominal
    plan's curve (``reference: initial``, never reset), or the current plan's
    curve offset by the cost already incurred when it was made
    (``reference: current``). ``policy`` is ``never`` (T-LQR), ``threshold``
    (T-LQR2) or ``every_step`` (MPC, MPC-SH: also at step 0). Under
    ``threshold`` it also fires when the current plan has run out (a short
    H_c-step plan, T-LQR2-SH), since there is nothing left to track.

    .. pydrake_system::

        name: ReplanTrigger
        input_ports:
        - accumulated_cost
        - plan
        output_ports:
        - replan_requested
        - cost_deviation
    """

    def __init__(self, policy: str, trigger: TriggerSpec, time_step: float,
                 nominal: Plan):
        super().__init__()
        if policy not in REPLAN_POLICIES:
            raise ValueError(f"policy: {policy!r} not in {REPLAN_POLICIES}")
        self._policy = policy
        self._threshold = float(trigger.threshold)
        self._criterion = trigger.criterion
        self._use_current = trigger.reference == "current"
        self._dt = float(time_step)
        self._nominal_curve = np.concatenate([[0.0], np.cumsum(nominal.stage_costs[:-1])])
        self._cost_port = self.DeclareVectorInputPort("accumulated_cost", 1)
        self._plan_port = self.DeclareAbstractInputPort("plan", AbstractValue.Make(nominal))
        self._request_port = self.DeclareVectorOutputPort(
            "replan_requested", 1, self._calc_request)
        self._deviation_port = self.DeclareVectorOutputPort(
            "cost_deviation", 1, self._calc_deviation)

    def get_accumulated_cost_input_port(self):
        return self._cost_port

    def get_plan_input_port(self):
        return self._plan_port

    def get_replan_requested_output_port(self):
        return self._request_port

    def get_cost_deviation_output_port(self):
        return self._deviation_port

    def _deviation(self, context) -> float:
        step = int(round(context.get_time() / self._dt))
        if step == 0:
            return 0.0
        if self._use_current:
            plan: Plan = self._plan_port.Eval(context)
            done = min(step - plan.start_step, plan.horizon)
            reference = plan.cost_at_start + float(plan.stage_costs[:done].sum())
        else:
            reference = self._nominal_curve[min(step, len(self._nominal_curve) - 1)]
        return cost_deviation(float(self._cost_port.Eval(context)[0]), reference,
                              self._criterion)

    def _calc_deviation(self, context, output):
        output.SetAtIndex(0, self._deviation(context))

    def _calc_request(self, context, output):
        if self._policy == "every_step":
            fire = True
        elif self._policy == "never":
            fire = False
        else:
            plan: Plan = self._plan_port.Eval(context)
            step = int(round(context.get_time() / self._dt))
            fire = (step - plan.start_step >= plan.horizon
                    or self._deviation(context) > self._threshold)
        output.SetAtIndex(0, 1.0 if fire else 0.0)
