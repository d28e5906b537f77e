"""Run one closed loop and collect its result from the loggers and the context."""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator

from tlqr_drake.core import costs, metrics
from tlqr_drake.core.algorithms import Replan, get_algorithm
from tlqr_drake.core.nominal_reuse import check_start_plan
from tlqr_drake.core.planner import Plan
from tlqr_drake.diagrams.closed_loop import (
    CACHED_SCENARIOS, ClosedLoop, build_closed_loop, check_run_arguments)
from tlqr_drake.core.scenario import Scenario
from tlqr_drake.core.triggers import message_count
from tlqr_drake.systems.plan_coordinator import PlanEvent


@dataclass
class SimulationResult:
    """Everything one run produced. Arrays are (step, agent, component).

    Attributes:
        states: (T + 1, M, n) actual states, states[0] = x_0.
        controls: (T, M, m) applied controls u_t (bounded, before noise).
        noise: (T, M, m) the actuator noise eps * w_t each robot received.
        stage_costs: (T + 1,) running costs c(x_t, u_t), then the terminal cost
            (under the reference code's cost pairing the first leaves x_0's
            state cost out and the terminal weight is W^x + W^x_f: the sum is
            that convention's J).
        nominal_states, nominal_controls: the full-horizon nominal plan.
        nominal_stage_costs: (T + 1,) the same for the nominal; its sum is Jbar.
        plan_events: every replanning attempt (step, wall time, success).
        plans: every plan in force: the one the run started from, then each adopted.
        initial_plan_time_s: wall time of the plan(s) made before step 0 (the
            nominal, and MPC-SH's short first plan), as first solved in this
            process: plans are cached per scenario, so later runs reuse them.
        wall_time_s: wall time of the simulation (excluding the initial plan).
    """

    scenario_name: str
    algorithm: str
    epsilon: float
    seed: int
    states: np.ndarray
    controls: np.ndarray
    noise: np.ndarray
    stage_costs: np.ndarray
    nominal_states: np.ndarray
    nominal_controls: np.ndarray
    nominal_stage_costs: np.ndarray
    plan_events: tuple[PlanEvent, ...]
    initial_plan_time_s: float
    wall_time_s: float
    goals: np.ndarray = field(repr=False, default=None)
    plans: tuple[Plan, ...] = field(repr=False, default=())
    position_indices: tuple[int, ...] = (0, 1)
    interagent_radius: float = 0.0
    trigger: str = ""
    trigger_scope: str = "team"
    trigger_threshold: float = float("nan")
    #: messages a step the trigger needs (agents' reports at team scope; 0
    #: when the algorithm never tests it)
    trigger_reports_per_step: int = 0
    #: the scenario's state box (the defaults: unbounded)
    #: which solver found the nominal (the initial one, or a rung of the ladder)
    nominal_solver: str = ""
    state_lower: np.ndarray = field(repr=False, default=None)
    state_upper: np.ndarray = field(repr=False, default=None)

    @property
    def J(self) -> float:
        return float(self.stage_costs.sum())

    @property
    def Jbar(self) -> float:
        return float(self.nominal_stage_costs.sum())

    @property
    def num_agents(self) -> int:
        return self.states.shape[1]

    @property
    def replan_steps(self) -> list[int]:
        """Steps at which a new plan was adopted (failed attempts excluded)."""
        return [e.step for e in self.plan_events if e.success]

    @property
    def attempt_steps(self) -> list[int]:
        """Steps of every replanning attempt: each is a solve and a communication round."""
        return [e.step for e in self.plan_events]

    @property
    def communication_rounds(self) -> int:
        """Replanning attempts: each gathers the states and broadcasts a plan."""
        return len(self.plan_events)

    @property
    def messages(self) -> int:
        """M plan broadcasts a round plus the trigger's per-step reports (steps 1..T-1)."""
        return message_count(self.num_agents, self.communication_rounds,
                             self.trigger_reports_per_step, len(self.controls) - 1)

    @property
    def solver_failures(self) -> list[PlanEvent]:
        """The attempts whose solve failed (the previous plan was kept)."""
        return [e for e in self.plan_events if not e.success]

    @property
    def planning_time_per_step(self) -> np.ndarray:
        """(T,) in-loop planning wall time at each step (solves and gain design).

        The initial plan is made before the run starts, is the same for
        every algorithm and is reported apart (``initial_plan_time_s``).
        """
        per_step = np.zeros(len(self.controls))
        for event in self.plan_events:
            per_step[event.step] += event.wall_time_s
        return per_step

    def metrics(self) -> dict:
        """The run's figures as one JSON-able dict."""
        out = {
            "scenario": self.scenario_name,
            "algorithm": self.algorithm,
            "epsilon": self.epsilon,
            "seed": self.seed,
            "trigger": self.trigger,
            "trigger_scope": self.trigger_scope,
            "trigger_threshold": self.trigger_threshold,
            "J": self.J,
            "Jbar": self.Jbar,
            "cost_ratio": metrics.cost_ratio(self.J, self.Jbar),
            # every attempt counts: a failed re-solve costs the time and the
            # communication round of a successful one (solver_failures says how many)
            "replans": len(self.attempt_steps),
            "replan_steps": self.attempt_steps,
            "planning_time_s": float(self.planning_time_per_step.sum()),
            "planning_time_per_step": self.planning_time_per_step.tolist(),
            "initial_plan_time_s": self.initial_plan_time_s,
            "nominal_solver": self.nominal_solver,
            "wall_time_s": self.wall_time_s,
            "final_goal_error": metrics.final_goal_error(
                self.states, self.goals, self.position_indices),
            "solver_failures": len(self.solver_failures),
            "rejected_replans": sum(1 for e in self.plan_events if e.rejected),
            "replan_fallbacks": sum(1 for e in self.plan_events if e.fallback),
            **self._state_bound_metrics(),
        }
        if self.num_agents > 1:
            out["min_interagent_distance"] = metrics.min_interagent_distance(
                self.states, self.position_indices)
            out["close_steps"] = metrics.close_steps(
                self.states, self.position_indices, self.interagent_radius)
            out["communication_rounds"] = self.communication_rounds
            out["messages"] = self.messages
        return out

    def _state_bound_metrics(self) -> dict:
        n = self.states.shape[-1]
        lower = np.full(n, -np.inf) if self.state_lower is None else self.state_lower
        upper = np.full(n, np.inf) if self.state_upper is None else self.state_upper
        return {"state_bound_violations": metrics.state_bound_violations(
                    self.states, lower, upper),
                "state_bound_excess": metrics.state_bound_excess(self.states, lower, upper)}


def run_closed_loop(loop: ClosedLoop, epsilon: float, seed: int,
                    start_plan: Plan | None = None) -> SimulationResult:
    """Simulate a built closed loop over the scenario's horizon.

    Args:
        loop: the built Diagram and its handles.
        epsilon, seed: this run's noise level and seed; a fresh context
            carries them, so reusing one loop for many runs gives the numbers
            of one build per run.
        start_plan: the plan in force at step 0 (None: the algorithm's first
            plan; core/nominal_reuse.py's chained runs pass the one left).
    """
    scenario = loop.scenario
    T, dt = scenario.horizon, scenario.dt
    context = loop.new_context(epsilon, seed)
    if start_plan is not None:
        loop.coordinator.start_from(loop.coordinator.GetMyMutableContextFromRoot(context),
                                    start_plan)
    epsilon, seed = float(epsilon), int(seed)
    simulator = Simulator(loop.diagram, context)
    start = time.perf_counter()
    # Events fire at k dt for k = 0 .. T-1; stop half a step later.
    simulator.AdvanceTo((T - 0.5) * dt)
    wall = time.perf_counter() - start

    # A periodic publish at k dt sees the values before that step's updates:
    # x_k, u_{k-1}, w_{k-1}, J_{0:k-1}. The final context holds the last ones.
    def series(sink, system):
        before = sink.FindLog(context).data().T[:T]
        last = system.GetMyContextFromRoot(context).get_discrete_state_vector().value()
        return np.concatenate([before, last[None]])

    states = np.stack([series(log, robot) for log, robot in
                       zip(loop.state_logs, loop.robots)], axis=1)
    controls = np.stack([series(log, controller)[1:] for log, controller in
                         zip(loop.control_logs, loop.controllers)], axis=1)
    noise = np.stack([series(log, hold)[1:] for log, hold in
                      zip(loop.noise_logs, loop.noise_holds)], axis=1)
    accumulated = series(loop.cost_log, loop.running_cost)[1:, 0]
    running = np.diff(np.concatenate([[0.0], accumulated]))
    stage_costs = np.append(running, costs.terminal_cost(states[-1], scenario))
    # The cost convention's J (x_0's state cost left out under the reference code's).
    excluded = costs.excluded_initial_cost(scenario)
    stage_costs[0] -= excluded
    nominal_stage_costs = loop.nominal.stage_costs.copy()
    nominal_stage_costs[0] -= excluded
    coordinator_context = loop.coordinator.GetMyContextFromRoot(context)
    coordinator_state = loop.coordinator.coordinator_state(coordinator_context)
    events = coordinator_state.events
    return SimulationResult(
        scenario_name=scenario.name, algorithm=loop.algorithm.name, epsilon=epsilon,
        seed=seed, states=states, controls=controls, noise=noise,
        stage_costs=stage_costs, nominal_states=loop.nominal.states,
        nominal_controls=loop.nominal.controls,
        nominal_stage_costs=nominal_stage_costs, plan_events=events,
        initial_plan_time_s=loop.initial_plan_time_s, wall_time_s=wall, goals=scenario.goals,
        plans=coordinator_state.plans,
        position_indices=scenario.model.position_indices,
        interagent_radius=scenario.interagent_radius,
        trigger=scenario.trigger.rule, trigger_scope=scenario.trigger.scope,
        trigger_threshold=float(scenario.trigger.threshold),
        nominal_solver=loop.nominal.solver,
        state_lower=scenario.state_lower, state_upper=scenario.state_upper,
        trigger_reports_per_step=(loop.trigger.trigger.reports_per_step()
                                  if loop.algorithm.replan == Replan.EVENT else 0))


class ClosedLoopCache:
    """Built closed loops per (thread, scenario, algorithm), the most recent few kept.

    eps and the seed are not part of the key: they are set per run in a fresh
    context. Each thread builds its own (the planner inside a Diagram is not
    shared across threads).
    """

    def __init__(self, size: int = CACHED_SCENARIOS):
        self._local = threading.local()
        self._size = size

    def get(self, scenario: Scenario, algorithm: str) -> ClosedLoop:
        loops: collections.OrderedDict = self._local.__dict__.setdefault(
            "loops", collections.OrderedDict())
        key = (scenario, algorithm)
        if key in loops:
            loops.move_to_end(key)
        else:
            loops[key] = build_closed_loop(scenario, algorithm)
            while len(loops) > self._size:
                loops.popitem(last=False)
        return loops[key]


#: This process's built closed loops.
LOOPS = ClosedLoopCache()


def simulate(scenario: Scenario, algorithm: str, epsilon: float, seed: int,
             start_plan: Plan | None = None) -> SimulationResult:
    """One closed-loop run of ``algorithm`` on ``scenario`` at noise level eps with ``seed``.

    The Diagram is built once per (scenario, algorithm) and thread and reused
    (a fresh context a run gives the numbers of a fresh build). A variant
    (threshold, H_c, weights, ...) is another scenario: ``scenario.replace(...)``.
    ``start_plan``: the plan in force at step 0 (None: the algorithm's first
    plan); chained runs (``conventions.nominal_reuse``) need it.

    Raises:
        ValueError: a bad algorithm, trigger, epsilon, seed or start plan, before
            any simulation.
    """
    check_run_arguments(epsilon, seed)
    check_start_plan(scenario, get_algorithm(algorithm), start_plan)
    return run_closed_loop(LOOPS.get(scenario, algorithm), epsilon, seed, start_plan)
