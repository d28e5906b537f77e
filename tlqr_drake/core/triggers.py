"""The trigger registry: when T-LQR2 replans. One place knows the rule names.

A trigger is a rule plus a threshold (``TriggerSpec``), bound to a scenario and
a noise level. The ``ReplanTrigger`` system holds its per-run memory in the
Context and asks it two things each step:

- ``advance``: at step k's discrete update, with the plan in force at k
  (the new one if the team replanned at k), x_k and the applied u_k, update
  the memory (reference curves, per-agent cost shares);
- ``exceeds``: at step k >= 1, before the coordinator's update, whether the
  rule fires on J_{0:k-1}, x_k and the current plan.

Plan-derived quantities (a covariance along the plan, the cost-to-go's
gradient and Hessian) are computed once per plan (``plan_data``), which the
system keeps in a cache entry of the Context.

Scope: ``team`` tests the team as one (it needs every agent's cost or state at
every step: M reports a step); ``agent`` has each agent test its own share
and the team replans when any agent fires (no per-step reports).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from scipy.stats import chi2

from tlqr_drake.core import costs
from tlqr_drake.core.cost_to_go import plan_cost_to_go
from tlqr_drake.core.gains import linearize
from tlqr_drake.core.planner import Plan
from tlqr_drake.core.scenario import Scenario, ScenarioError, TriggerSpec


def relative_deviation(actual: np.ndarray, reference: np.ndarray,
                       criterion: str) -> np.ndarray:
    """(J - Jbar) / Jbar per unit, absolute when ``two_sided``; 0 while nothing is incurred."""
    actual, reference = np.atleast_1d(actual), np.atleast_1d(reference)
    out = np.empty(len(actual))
    for i, (a, r) in enumerate(zip(actual, reference)):
        if r <= 0.0:
            out[i] = 0.0 if a <= 0.0 else np.inf
        else:
            out[i] = (a - r) / r
    return np.abs(out) if criterion == "two_sided" else out


def plan_index(plan: Plan, step: int) -> int:
    """Index of absolute ``step`` in ``plan``, held at its last control when it runs out."""
    return min(step - plan.start_step, plan.horizon - 1)


class Trigger(ABC):
    """A rule bound to a scenario and the nominal plan (eps comes with each test).

    Subclasses set the class attributes and implement ``exceeds``; rules that
    remember something between steps override ``memory_size``, ``initial_memory``
    and ``advance``.
    """

    name: ClassVar[str]
    summary: ClassVar[str]
    threshold_help: ClassVar[str]
    #: whether ``scope: agent`` is defined for this rule
    agent_form: ClassVar[bool] = True

    def __init__(self, spec: TriggerSpec, scenario: Scenario, nominal: Plan):
        self.spec = spec
        self.scenario = scenario
        self.nominal = nominal
        self.threshold = float(spec.threshold)
        self.per_agent = spec.scope == "agent"
        self.units = scenario.num_agents if self.per_agent else 1

    @classmethod
    def check_threshold(cls, threshold: float) -> None:
        """Raise ScenarioError unless ``threshold`` is in this rule's range."""
        if not threshold >= 0:
            raise ScenarioError(
                f"trigger.threshold: rule {cls.name!r} takes {cls.threshold_help}, "
                f"got {threshold}")

    def reports_per_step(self) -> int:
        """Messages a step the rule needs: each agent's report at team scope."""
        return 0 if self.per_agent else self.scenario.num_agents

    @property
    def memory_size(self) -> int:
        return 0

    def initial_memory(self) -> np.ndarray:
        return np.zeros(self.memory_size)

    def advance(self, memory: np.ndarray, step: int, plan: Plan, X: np.ndarray,
                U: np.ndarray, cost: float) -> np.ndarray:
        """The memory after step ``step`` (``cost`` is J_{0:step-1})."""
        return memory

    def plan_data(self, plan: Plan) -> Any:
        """What this rule derives from a plan once (None: nothing)."""
        return None

    @abstractmethod
    def exceeds(self, memory: np.ndarray, step: int, plan: Plan, data: Any,
                X: np.ndarray, cost: float, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
        """(statistic, limit) per unit at step ``step`` (``cost`` is J_{0:step-1},
        ``epsilon`` this run's noise level); the rule fires when any statistic
        exceeds its limit."""


class _CostCurveTrigger(Trigger):
    """|S_k - Sbar_k| / Sbar_k against a reference cumulative cost curve.

    Two indexings of the accumulated cost, both the authors' (docs/triggers.md):

    - pairs (``pairs = True``; ``car_like/MT_LQR_2.py``): each control is
      accumulated with the state it leads to, S_k = sum_{m<k} c(x_{m+1}, u_m),
      so the test at step k already includes x_k's state cost (and leaves
      x_0's out); the reference adds each plan's pair c(xbar_{m+1}, ubar_m);
    - stages (``pairs = False``; ``quad/TLQR2_sims.py``,
      ``carlike_w_trailers/TLQR_replan_sims.py``): S_k = J_{0:k-1} =
      sum_{t<k} c(x_t, u_t) against sum_{t<k} c(xbar_t, ubar_t), which sees
      x_k's state one step later.

    Memory: the reference accumulated so far and the run's accumulated cost
    (one each a unit: the team, or each agent's share), then the controls
    applied at the last step (a pair they start is completed by the next state).
    """

    threshold_help = "a relative cost deviation >= 0 (0.02 is 2%)"
    pairs: ClassVar[bool] = True

    @property
    def memory_size(self) -> int:
        s = self.scenario
        return 2 * self.units + s.num_agents * s.model.num_inputs

    def _cost(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """c(X, U) per unit (each agent's share at agent scope)."""
        if self.per_agent:
            return costs.agent_stage_costs(X, U, self.scenario)
        return np.array([costs.stage_cost(X, U, self.scenario)])

    def _planned(self, plan: Plan, step: int) -> np.ndarray:
        """The plan's term at ``step``: c(xbar_{step+1}, ubar_step), or c(xbar_step, ubar_step)."""
        index = plan_index(plan, step)
        return self._cost(plan.states[index + int(self.pairs)], plan.controls[index])

    def _unpack(self, memory: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(reference, accumulated cost, the last step's controls)."""
        s = self.scenario
        controls = memory[2 * self.units:].reshape(s.num_agents, s.model.num_inputs)
        return memory[:self.units], memory[self.units:2 * self.units], controls

    def _actual(self, memory: np.ndarray, X: np.ndarray) -> np.ndarray:
        """S_k at the step whose state is X (pairs: the stored ones and (u_{k-1}, x_k))."""
        _, accumulated, previous = self._unpack(memory)
        return accumulated + self._cost(X, previous) if self.pairs else accumulated

    @abstractmethod
    def _reference_after(self, reference: np.ndarray, step: int, plan: Plan,
                         actual: np.ndarray) -> np.ndarray:
        """The reference curve's value after step ``step`` (``actual``: S_step)."""

    def advance(self, memory, step, plan, X, U, cost):
        reference, accumulated, _ = self._unpack(memory)
        if self.pairs and step > 0:
            accumulated = self._actual(memory, X)
        reference = self._reference_after(reference, step, plan, accumulated)
        if not self.pairs:
            accumulated = accumulated + self._cost(X, U)
        return np.concatenate([reference, accumulated, np.asarray(U, dtype=float).ravel()])

    def exceeds(self, memory, step, plan, data, X, cost, epsilon):
        deviation = relative_deviation(self._actual(memory, X), self._unpack(memory)[0],
                                       self.spec.criterion)
        return deviation, np.full(self.units, self.threshold)


class InitialCurve(_CostCurveTrigger):
    name = "initial"
    summary = ("cost deviation from the initial nominal's curve, never recomputed; each "
               "control paired with the state it leads to (the reference code's car indexing)")

    def _reference_after(self, reference, step, plan, actual):
        return reference + self._planned(self.nominal, step)


class SplicedCurve(_CostCurveTrigger):
    name = "spliced"
    summary = ("cost deviation from the spliced plan's curve (earlier plans before each "
               "replan, the newest after it); each control paired with the state it leads "
               "to (the reference code's car and team rule)")

    def _reference_after(self, reference, step, plan, actual):
        return reference + self._planned(plan, step)


class InitialStages(InitialCurve):
    name = "initial-stages"
    summary = ("`initial` on the stage costs J_{0:k-1} = sum_{t<k} c(x_t, u_t) (the "
               "reference code's car-with-trailers rule)")
    pairs = False


class SplicedStages(SplicedCurve):
    name = "spliced-stages"
    summary = ("`spliced` on the stage costs J_{0:k-1} = sum_{t<k} c(x_t, u_t) (the "
               "reference code's quadrotor rule)")
    pairs = False


class CurrentCurve(_CostCurveTrigger):
    name = "current"
    summary = ("cost deviation from the current plan's curve, offset by the actual cost "
               "when it was made; controls paired with the states they lead to")

    def _reference_after(self, reference, step, plan, actual):
        if plan.start_step == step:
            reference = actual.copy()
        return reference + self._planned(plan, step)


class CostToGo(Trigger):
    """Predicted total J_{0:k-1} + V_k(x_k) against the current plan's predicted total.

    V_k(x) = the plan's remaining cost + G_k x~ + 1/2 x~' P_k x~ (second order
    about the plan under its tracking gains, terminal cost included); the
    plan's own prediction is its cost at start plus its cost (Jbar for the
    nominal).
    """

    name = "cost-to-go"
    summary = ("predicted total cost J + V(x) (second-order cost-to-go under the tracking "
               "gains) deviating from the plan's predicted total; sees the terminal cost")
    threshold_help = "a relative cost deviation >= 0 (0.02 is 2%)"
    agent_form = False

    def plan_data(self, plan):
        return plan_cost_to_go(self.scenario, plan.states, plan.controls, plan.gains)

    def exceeds(self, memory, step, plan, data, X, cost, epsilon):
        value = data(min(step - plan.start_step, plan.horizon), X)
        predicted = relative_deviation(cost + value, plan.cost_at_start + plan.cost,
                                       self.spec.criterion)
        return predicted, np.array([self.threshold])


class Mahalanobis(Trigger):
    """x~' Sigma^+ x~ against the chi-square quantile of the given level.

    Sigma_t is the closed-loop covariance along the plan in force, from zero at
    its start: Sigma_{t+1} = (A - B K) Sigma (A - B K)' + eps^2 B N B', N =
    diag(u_max^2) (the noise is eps u_max N(0, I)). It is eps^2 times the
    covariance at eps = 1, which is what the plan data holds, so one built
    Diagram serves every noise level. Sigma is singular right after
    a replan (the noise enters through B only), so the statistic uses the
    pseudo-inverse on Sigma's range and the quantile has that many degrees of
    freedom. Team scope adds the agents' statistics and degrees of freedom
    (their deviations are independent in the linearization).
    """

    name = "mahalanobis"
    summary = ("squared Mahalanobis distance of the state deviation under the predicted "
               "closed-loop covariance, against a chi-square level")
    threshold_help = "a chi-square level in (0, 1), e.g. 0.99"
    #: eigenvalues below this fraction of the largest count as zero
    RANK_TOLERANCE = 1e-9

    @classmethod
    def check_threshold(cls, threshold):
        if not 0 < threshold < 1:
            raise ScenarioError(
                f"trigger.threshold: rule {cls.name!r} takes {cls.threshold_help}, "
                f"got {threshold}")

    def plan_data(self, plan):
        s = self.scenario
        M, n = s.num_agents, s.model.num_states
        noise = np.diag(s.noise_scale ** 2)  # eps = 1; scaled by eps^2 in exceeds
        sigma = np.zeros((plan.horizon + 1, M, n, n))
        for t in range(plan.horizon):
            for j in range(M):
                A, B = linearize(s, plan.states[t, j], plan.controls[t, j])
                closed = A - B @ plan.gains[t, j]
                S = closed @ sigma[t, j] @ closed.T + B @ noise @ B.T
                sigma[t + 1, j] = 0.5 * (S + S.T)
        return sigma

    def distances(self, sigma: np.ndarray, deviation: np.ndarray) -> tuple[np.ndarray,
                                                                           np.ndarray]:
        """Per agent: x~' Sigma^+ x~ and the rank of Sigma."""
        d2, dof = np.zeros(len(sigma)), np.zeros(len(sigma), dtype=int)
        for j, (S, e) in enumerate(zip(sigma, deviation)):
            values, vectors = np.linalg.eigh(S)
            largest = values.max(initial=0.0)
            if largest <= 0.0:
                continue
            keep = values > self.RANK_TOLERANCE * largest
            projected = vectors[:, keep].T @ e
            d2[j] = float(np.sum(projected ** 2 / values[keep]))
            dof[j] = int(keep.sum())
        return d2, dof

    def exceeds(self, memory, step, plan, data, X, cost, epsilon):
        i = min(step - plan.start_step, plan.horizon)
        if epsilon <= 0:  # no noise predicted: nothing to test against
            return np.zeros(self.units), np.full(self.units, np.inf)
        d2, dof = self.distances(data[i], X - plan.states[i])
        d2 = d2 / epsilon ** 2
        if not self.per_agent:
            d2, dof = np.array([d2.sum()]), np.array([dof.sum()])
        limit = np.array([chi2.ppf(self.threshold, k) if k > 0 else np.inf for k in dof])
        return d2, limit


class StateDeviation(Trigger):
    """Position deviation from the plan in force above a distance (the paper's footnote).

    Team scope: the norm of the stacked positions' deviation; agent scope: each
    agent's own.
    """

    name = "state"
    summary = "position deviation from the current plan above a distance [m]"
    threshold_help = "a distance >= 0 [m]"

    def exceeds(self, memory, step, plan, data, X, cost, epsilon):
        i = min(step - plan.start_step, plan.horizon)
        idx = list(self.scenario.model.position_indices)
        per_agent = np.linalg.norm(X[:, idx] - plan.states[i][:, idx], axis=1)
        distance = per_agent if self.per_agent else np.array([math.sqrt(
            float(np.sum(per_agent ** 2)))])
        return distance, np.full(self.units, self.threshold)


TRIGGERS: dict[str, type[Trigger]] = {t.name: t for t in (
    InitialCurve, SplicedCurve, CurrentCurve, InitialStages, SplicedStages, CostToGo,
    Mahalanobis, StateDeviation)}


def get_trigger_rule(name: str) -> type[Trigger]:
    """The registered rule; ScenarioError naming the allowed ones."""
    try:
        return TRIGGERS[name]
    except KeyError:
        raise ScenarioError(
            f"trigger.rule: unknown {name!r}; choose one of {list(TRIGGERS)}") from None


def check_trigger(spec: TriggerSpec) -> None:
    """Raise one ScenarioError naming the field unless ``spec`` is a valid trigger.

    Checks the rule name, the threshold's range for the rule, the dwell and the
    scope (``agent`` only for rules with a per-agent form).
    """
    rule = get_trigger_rule(spec.rule)
    rule.check_threshold(float(spec.threshold))
    if int(spec.dwell) != spec.dwell or spec.dwell < 0:
        raise ScenarioError(f"trigger.dwell: must be an integer >= 0 steps, got {spec.dwell}")
    if spec.scope not in ("team", "agent"):
        raise ScenarioError(f"trigger.scope: {spec.scope!r} not in ('team', 'agent')")
    if spec.scope == "agent" and not rule.agent_form:
        raise ScenarioError(
            f"trigger.scope: rule {spec.rule!r} has no per-agent form; use scope 'team' "
            f"or one of {[n for n, r in TRIGGERS.items() if r.agent_form]}")


def make_trigger(spec: TriggerSpec, scenario: Scenario, nominal: Plan) -> Trigger:
    """The checked trigger of ``spec`` on ``scenario``."""
    check_trigger(spec)
    return TRIGGERS[spec.rule](spec, scenario, nominal)


def message_count(num_agents: int, rounds: int, reports_per_step: int,
                  steps_tested: int) -> int:
    """Messages of a team run: M plan broadcasts a round plus the per-step reports."""
    return int(num_agents * rounds + reports_per_step * steps_tested)
