"""The trigger registry: when T-LQR2 replans. One place knows the rules and their settings.

A scenario's ``trigger:`` section is a ``TriggerSpec`` (a rule plus its
threshold, criterion, dwell and scope), checked here by ``check_trigger``,
which the scenario's validation calls. Each rule declares what its threshold
means (``Threshold``: meaning, range, unit, example), so the scenario check,
the command line's help and ``tlqr-drake triggers`` say the same thing.

A rule is bound to a scenario and the nominal plan. The ``ReplanTrigger``
system holds its per-run memory in the Context and asks it two things each
step, both with the step's ``StepInputs``:

- ``advance``: at step k's discrete update, with the plan in force at k
  (the new one if the team replanned at k), x_k and the applied u_k, update
  the memory (reference curves, per-agent cost shares);
- ``exceeds``: at step k >= 1, before the coordinator's update, whether the
  rule fires on the accumulated cost, x_k and the current plan.

A rule that needs a new input adds a field to ``StepInputs`` and fills it in
``systems/replan_trigger.py``; no other signature changes.

Plan-derived quantities (a covariance along the plan, the cost-to-go's
gradient and Hessian) are computed once per plan (``plan_data``), which the
system keeps in a cache entry of the Context.

Scope: ``team`` tests the team as one (it needs every agent's cost or state at
every step: M reports a step); ``agent`` has each agent test its own share
and the team replans when any agent fires (no per-step reports).

This module imports neither Drake nor scipy at load time (the rules import
what they compute with when they compute), so the scenario check and
``tlqr-drake triggers`` stay fast.
"""

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from tlqr_drake.core.errors import ScenarioError

# Annotations stay evaluated (no ``from __future__ import annotations``): Drake's
# yaml_load_typed reads TriggerSpec's field types. Plan and Scenario are quoted.
if TYPE_CHECKING:
    from tlqr_drake.core.planner import Plan
    from tlqr_drake.core.scenario import Scenario

#: ``two_sided`` |J - Jbar| / Jbar (the reference code) or ``one_sided`` (J - Jbar) / Jbar.
CRITERIA: tuple[str, ...] = ("two_sided", "one_sided")
TRIGGER_SCOPES: tuple[str, ...] = ("team", "agent")
#: What the older ``reference:`` key may say (it sets ``rule``).
LEGACY_REFERENCES: tuple[str, ...] = ("initial", "current")


@dataclass
class TriggerSpec:
    """A scenario's ``trigger:`` section: when T-LQR2 replans.

    Attributes:
        rule: a name of ``TRIGGERS`` (``tlqr-drake triggers`` lists them).
        threshold: the rule's threshold; its meaning and range are the rule's
            ``threshold`` (a relative cost deviation, a chi-square level, a
            distance).
        criterion: ``two_sided`` |J - Jbar| / Jbar (the reference code) or
            ``one_sided`` (J - Jbar) / Jbar (Algorithm 1 as printed); cost rules.
        dwell: at least this many steps between replans (0: none).
        scope: ``team`` (one test on the team's cost or state, which needs
            every agent's report each step) or ``agent`` (each agent tests its
            own share; the team replans when any fires).
        reference: the older spelling of the rule (``initial`` or
            ``current``), still read: it sets ``rule``.
    """

    rule: str = "spliced"
    threshold: float = 0.02
    criterion: str = "two_sided"
    dwell: int = 0
    scope: str = "team"
    reference: str = ""


@dataclass(frozen=True)
class Threshold:
    """What a rule's threshold is: its meaning, the values it takes, its unit.

    The range is [lower, upper] with either end open; +inf is a valid upper
    end (a trigger that never fires) unless ``upper`` is finite.
    """

    meaning: str
    lower: float
    upper: float = math.inf
    lower_open: bool = False
    upper_open: bool = False
    unit: str = ""
    example: str = ""

    def contains(self, value: float) -> bool:
        value = float(value)
        if math.isnan(value):
            return False
        above = value > self.lower if self.lower_open else value >= self.lower
        below = value < self.upper if self.upper_open else value <= self.upper
        return above and below

    @property
    def range_text(self) -> str:
        """``>= 0`` or ``in (0, 1)``."""
        if self.upper == math.inf and not self.upper_open:
            return f"{'>' if self.lower_open else '>='} {self.lower:g}"
        return (f"in {'(' if self.lower_open else '['}{self.lower:g}, "
                f"{self.upper:g}{')' if self.upper_open else ']'}")

    @property
    def help(self) -> str:
        """One phrase: ``a chi-square level in (0, 1), e.g. 0.99``."""
        unit = f" [{self.unit}]" if self.unit else ""
        example = f", {self.example}" if self.example else ""
        return f"{self.meaning} {self.range_text}{unit}{example}"


@dataclass(frozen=True)
class StepInputs:
    """What a rule sees at one step: everything ``advance`` and ``exceeds`` read.

    Attributes:
        step: the absolute step k.
        plan: the plan in force (in ``advance``, the one adopted at step k).
        plan_data: what the rule derived from ``plan`` (``Trigger.plan_data``).
        states: x_k of every agent, (M, n).
        controls: u_k of every agent, (M, m), in ``advance``; None in
            ``exceeds`` (u_k is chosen after the test).
        cost: J_{0:k-1}, the team's accumulated cost before step k.
        epsilon: this run's noise level.
    """

    step: int
    plan: "Plan"
    plan_data: Any
    states: np.ndarray
    controls: np.ndarray | None
    cost: float
    epsilon: float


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


def plan_index(plan: "Plan", step: int) -> int:
    """Index of absolute ``step`` in ``plan``, held at its last control when it runs out."""
    return min(step - plan.start_step, plan.horizon - 1)


class Trigger(ABC):
    """A rule bound to a scenario and the nominal plan (eps comes with each step).

    Subclasses set the class attributes and implement ``exceeds``; rules that
    remember something between steps override ``memory_size``, ``initial_memory``
    and ``advance``.
    """

    name: ClassVar[str]
    summary: ClassVar[str]
    threshold: ClassVar[Threshold]
    #: whether ``scope: agent`` is defined for this rule
    agent_form: ClassVar[bool] = True

    def __init__(self, spec: TriggerSpec, scenario: "Scenario", nominal: "Plan"):
        self.spec = spec
        self.scenario = scenario
        self.nominal = nominal
        self.limit = float(spec.threshold)
        self.per_agent = spec.scope == "agent"
        self.units = scenario.num_agents if self.per_agent else 1

    def reports_per_step(self) -> int:
        """Messages a step the rule needs: each agent's report at team scope."""
        return 0 if self.per_agent else self.scenario.num_agents

    @property
    def memory_size(self) -> int:
        return 0

    def initial_memory(self) -> np.ndarray:
        return np.zeros(self.memory_size)

    def advance(self, memory: np.ndarray, inputs: StepInputs) -> np.ndarray:
        """The memory after step ``inputs.step``."""
        return memory

    def plan_data(self, plan: "Plan") -> Any:
        """What this rule derives from a plan once (None: nothing)."""
        return None

    @abstractmethod
    def exceeds(self, memory: np.ndarray,
                inputs: StepInputs) -> tuple[np.ndarray, np.ndarray]:
        """(statistic, limit) per unit at step ``inputs.step``; the rule fires
        when any statistic exceeds its limit."""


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

    threshold = Threshold("a relative cost deviation", 0.0, example="e.g. 0.02 (2%)")
    pairs: ClassVar[bool] = True

    @property
    def memory_size(self) -> int:
        s = self.scenario
        return 2 * self.units + s.num_agents * s.model.num_inputs

    def _cost(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """c(X, U) per unit (each agent's share at agent scope)."""
        from tlqr_drake.core import costs
        if self.per_agent:
            return costs.agent_stage_costs(X, U, self.scenario)
        return np.array([costs.stage_cost(X, U, self.scenario)])

    def _planned(self, plan: "Plan", step: int) -> np.ndarray:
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
    def _reference_after(self, reference: np.ndarray, step: int, plan: "Plan",
                         actual: np.ndarray) -> np.ndarray:
        """The reference curve's value after step ``step`` (``actual``: S_step)."""

    def advance(self, memory, inputs):
        reference, accumulated, _ = self._unpack(memory)
        if self.pairs and inputs.step > 0:
            accumulated = self._actual(memory, inputs.states)
        reference = self._reference_after(reference, inputs.step, inputs.plan, accumulated)
        if not self.pairs:
            accumulated = accumulated + self._cost(inputs.states, inputs.controls)
        return np.concatenate([reference, accumulated,
                               np.asarray(inputs.controls, dtype=float).ravel()])

    def exceeds(self, memory, inputs):
        deviation = relative_deviation(self._actual(memory, inputs.states),
                                       self._unpack(memory)[0], self.spec.criterion)
        return deviation, np.full(self.units, self.limit)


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
    about the plan under its tracking law, terminal cost included; T-PFC's
    rate-tied controls follow the previous control, which V_k takes on its
    plan); the plan's own prediction is its cost at start plus its cost (Jbar
    for the nominal).
    """

    name = "cost-to-go"
    summary = ("predicted total cost J + V(x) (second-order cost-to-go under the tracking "
               "gains) deviating from the plan's predicted total; sees the terminal cost")
    threshold = _CostCurveTrigger.threshold
    agent_form = False

    def plan_data(self, plan):
        from tlqr_drake.core.cost_to_go import plan_cost_to_go
        return plan_cost_to_go(self.scenario, plan.states, plan.controls, plan.gains,
                               plan.previous_gains)

    def exceeds(self, memory, inputs):
        plan = inputs.plan
        value = inputs.plan_data(min(inputs.step - plan.start_step, plan.horizon),
                                 inputs.states)
        predicted = relative_deviation(inputs.cost + value, plan.cost_at_start + plan.cost,
                                       self.spec.criterion)
        return predicted, np.array([self.limit])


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
    threshold = Threshold("a chi-square level", 0.0, 1.0, lower_open=True, upper_open=True,
                          example="e.g. 0.99")
    #: eigenvalues below this fraction of the largest count as zero
    RANK_TOLERANCE = 1e-9

    def plan_data(self, plan):
        from tlqr_drake.core.gains import linearize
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

    def exceeds(self, memory, inputs):
        from scipy.stats import chi2
        plan, epsilon = inputs.plan, inputs.epsilon
        i = min(inputs.step - plan.start_step, plan.horizon)
        if epsilon <= 0:  # no noise predicted: nothing to test against
            return np.zeros(self.units), np.full(self.units, np.inf)
        d2, dof = self.distances(inputs.plan_data[i], inputs.states - plan.states[i])
        d2 = d2 / epsilon ** 2
        if not self.per_agent:
            d2, dof = np.array([d2.sum()]), np.array([dof.sum()])
        limit = np.array([chi2.ppf(self.limit, k) if k > 0 else np.inf for k in dof])
        return d2, limit


class StateDeviation(Trigger):
    """Position deviation from the plan in force above a distance (the paper's footnote).

    Team scope: the norm of the stacked positions' deviation; agent scope: each
    agent's own.
    """

    name = "state"
    summary = "position deviation from the current plan above a distance [m]"
    threshold = Threshold("a distance", 0.0, unit="m", example="e.g. 0.2")

    def exceeds(self, memory, inputs):
        plan = inputs.plan
        i = min(inputs.step - plan.start_step, plan.horizon)
        idx = list(self.scenario.model.position_indices)
        per_agent = np.linalg.norm(inputs.states[:, idx] - plan.states[i][:, idx], axis=1)
        distance = per_agent if self.per_agent else np.array([math.sqrt(
            float(np.sum(per_agent ** 2)))])
        return distance, np.full(self.units, self.limit)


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


def check_trigger(spec: TriggerSpec) -> TriggerSpec:
    """The checked section, its older ``reference:`` read as the rule.

    Every check of a trigger is here: the rule name, the threshold's range for
    the rule, the criterion, the dwell and the scope (``agent`` only for rules
    with a per-agent form). The scenario's validation calls it.

    Raises:
        ScenarioError: one, naming the field and what it takes.
    """
    if spec.reference:
        if spec.reference not in LEGACY_REFERENCES:
            raise ScenarioError(
                f"trigger.reference: {spec.reference!r} not in {LEGACY_REFERENCES} "
                f"(the older spelling of trigger.rule)")
        spec = dataclasses.replace(spec, rule=spec.reference, reference="")
    rule = get_trigger_rule(spec.rule)
    if not rule.threshold.contains(spec.threshold):
        raise ScenarioError(f"trigger.threshold: rule {rule.name!r} takes "
                            f"{rule.threshold.help}, got {spec.threshold}")
    if spec.criterion not in CRITERIA:
        raise ScenarioError(f"trigger.criterion: {spec.criterion!r} not in {CRITERIA}")
    if int(spec.dwell) != spec.dwell or spec.dwell < 0:
        raise ScenarioError(f"trigger.dwell: must be an integer >= 0 steps, got {spec.dwell}")
    if spec.scope not in TRIGGER_SCOPES:
        raise ScenarioError(f"trigger.scope: {spec.scope!r} not in {TRIGGER_SCOPES}")
    if spec.scope == "agent" and not rule.agent_form:
        raise ScenarioError(
            f"trigger.scope: rule {spec.rule!r} has no per-agent form; use scope 'team' "
            f"or one of {[n for n, r in TRIGGERS.items() if r.agent_form]}")
    return spec


def make_trigger(spec: TriggerSpec, scenario: "Scenario", nominal: "Plan") -> Trigger:
    """The checked trigger of ``spec`` on ``scenario``."""
    spec = check_trigger(spec)
    return TRIGGERS[spec.rule](spec, scenario, nominal)


def message_count(num_agents: int, rounds: int, reports_per_step: int,
                  steps_tested: int) -> int:
    """Messages of a team run: M plan broadcasts a round plus the per-step reports."""
    return int(num_agents * rounds + reports_per_step * steps_tested)
