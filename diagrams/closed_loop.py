"""Wires a scenario and an algorithm into the paper's closed loop (docs/architecture.md).

Always M agents: one robot, one noise source and one tracking controller per
agent; one coordinator, one running cost and one trigger for the team.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import (ConstantVectorSource, LogVectorOutput, RandomSource,
                                        VectorLogSink, ZeroOrderHold)

from tlqr_drake.core.algorithms import TERMINALS, Algorithm, get_algorithm
from tlqr_drake.core.gains import design_gains, tpfc_cost_to_go
from tlqr_drake.core.planner import NominalPlanner, Plan, PlannerCache
from tlqr_drake.core.scenario import Scenario
from tlqr_drake.core.seeds import check_seed
from tlqr_drake.systems.noise_scale import NoiseScale
from tlqr_drake.core.triggers import make_trigger
from tlqr_drake.systems.plan_coordinator import PlanCoordinator
from tlqr_drake.systems.replan_trigger import ReplanTrigger
from tlqr_drake.systems.robot import Robot
from tlqr_drake.systems.running_cost import RunningCost
from tlqr_drake.systems.tracking_controller import TrackingController



@dataclass
class ClosedLoop:
    """A built closed loop: the Diagram and the handles a result needs.

    The loggers record, at each step k before its updates: the robots' states
    x_k, the previous applied controls u_{k-1}, the noise w_{k-1} (through a
    zero-order hold that samples what the robot received) and J_{0:k-1}.
    """

    diagram: Diagram
    scenario: Scenario
    algorithm: Algorithm
    nominal: Plan
    initial_plan_time_s: float
    coordinator: PlanCoordinator
    robots: list
    controllers: list[TrackingController]
    state_logs: list[VectorLogSink]
    control_logs: list[VectorLogSink]
    noise_logs: list[VectorLogSink]
    noise_holds: list[ZeroOrderHold]
    running_cost: RunningCost
    cost_log: VectorLogSink
    trigger: ReplanTrigger
    #: eps's one home: a constant source whose value (a context parameter)
    #: feeds every noise gain and the trigger.
    noise_level: ConstantVectorSource

    def new_context(self, epsilon: float, seed: int) -> Context:
        """A fresh context of this run: eps set, noise sources seeded.

        The only place a run's eps and seed enter the Diagram, checked here
        once; one built Diagram thus runs any (eps, seed) with the numbers of
        a fresh build, and equal seeds give every algorithm the same noise
        (common random numbers).
        """
        check_run_arguments(epsilon, seed)
        context = self.diagram.CreateDefaultContext()
        self.diagram.SetRandomContext(context, RandomGenerator(int(seed)))
        # After SetRandomContext, which also resets parameters to defaults.
        self.noise_level.get_mutable_source_value(
            self.noise_level.GetMyMutableContextFromRoot(context)).SetAtIndex(0, float(epsilon))
        return context


#: This process's planners, one per (thread, scenario, terminal): a solve
#: changes its program's bounds, so two threads never share one.
PLANNERS = PlannerCache()


def shared_planner(scenario: Scenario, terminal: str = "goal") -> NominalPlanner:
    """This thread's planner of ``scenario``, built once (its programs are reused).

    ``terminal``: ``goal`` (plans end in the scenario's terminal cost) or
    ``cost-to-go`` (plans that end before T end in the nominal's cost-to-go).
    """
    if terminal not in TERMINALS:
        raise ValueError(f"terminal: {terminal!r} not in {TERMINALS}")
    if terminal == "goal":
        return PLANNERS.get(scenario)

    def make() -> NominalPlanner:
        nominal = nominal_plan(scenario)
        M, m = scenario.num_agents, scenario.model.num_inputs
        return NominalPlanner(scenario, terminal=tpfc_cost_to_go(
            scenario, nominal.states, nominal.controls, np.zeros((M, m))))

    return PLANNERS.get(scenario, key=terminal, make=make)


#: Scenarios (a study's variants) whose plans and loops a process keeps: a
#: grid cycles through every (variant, algorithm) once per run, so the
#: caches hold a whole study's settings rather than re-solve per run.
CACHED_SCENARIOS = 64


@lru_cache(maxsize=CACHED_SCENARIOS)
def nominal_plan(scenario: Scenario) -> Plan:
    """The full-horizon nominal that defines Jbar, with its LQR gains.

    Deterministic given the scenario, so cached per process: a sweep solves
    it once per scenario, not once per run.
    """
    return shared_planner(scenario).nominal(feedback="lqr")


def first_plan(scenario: Scenario, horizon_cap: int, feedback: str | None,
               terminal: str = "goal") -> Plan:
    """The plan applied at step 0: the nominal (with ``feedback``'s gains), or its H_c-step version."""
    return _first_plan(scenario, horizon_cap, feedback, terminal)


@lru_cache(maxsize=2 * CACHED_SCENARIOS)
def _first_plan(scenario: Scenario, horizon_cap: int, feedback: str | None,
                terminal: str) -> Plan:
    # Every argument explicit, so that one plan is one cache entry.
    if horizon_cap < scenario.horizon:
        return shared_planner(scenario, terminal).nominal(feedback=feedback,
                                                          horizon=horizon_cap)
    nominal = nominal_plan(scenario)
    M, m = scenario.num_agents, scenario.model.num_inputs
    law = design_gains(feedback, scenario, nominal.states, nominal.controls, np.zeros((M, m)))
    return dataclasses.replace(nominal, gains=law.gains, previous_gains=law.previous_gains)


def check_run_arguments(epsilon: float, seed: int) -> None:
    if not (isinstance(epsilon, (int, float)) and math.isfinite(epsilon) and epsilon >= 0):
        raise ValueError(f"epsilon: noise level must be a finite number >= 0, got {epsilon!r}")
    check_seed(seed)


def build_closed_loop(scenario: Scenario, algorithm: str | Algorithm) -> ClosedLoop:
    """Build the closed-loop Diagram of ``algorithm`` on ``scenario``, for any eps and seed.

    A run's noise level and seed are not part of the build: they enter the
    Context (``ClosedLoop.new_context``). A variant (another threshold, H_c,
    weight) is another scenario: ``scenario.replace(...)``.

    Args:
        scenario: a validated scenario.
        algorithm: a registry name (``tlqr``, ``tlqr2``, ``mpc``, ``mpc-sh``) or entry.

    Raises:
        ValueError: an unknown algorithm (before anything is solved).
    """
    if not isinstance(algorithm, Algorithm):
        algorithm = get_algorithm(algorithm)
    horizon_cap = scenario.control_horizon if algorithm.short_horizon else scenario.horizon
    nominal = nominal_plan(scenario)
    first = first_plan(scenario, horizon_cap, algorithm.feedback, algorithm.terminal)

    model, dt, M = scenario.model, scenario.dt, scenario.num_agents
    n, m = model.num_states, model.num_inputs
    builder = DiagramBuilder()
    coordinator = builder.AddNamedSystem("coordinator", PlanCoordinator(
        shared_planner(scenario, algorithm.terminal), first, horizon_cap, algorithm.feedback))
    running_cost = builder.AddNamedSystem("running_cost", RunningCost(scenario))
    trigger = builder.AddNamedSystem("replan_trigger", ReplanTrigger(
        algorithm.replan, make_trigger(scenario.trigger, scenario, nominal), dt, nominal))
    # eps: set per run in the context (new_context); 0 until then.
    noise_level = builder.AddNamedSystem("noise_level", ConstantVectorSource([0.0]))
    builder.Connect(noise_level.get_output_port(), trigger.get_epsilon_input_port())
    robots, controllers, state_logs, control_logs, noise_logs, holds = [], [], [], [], [], []
    for j in range(M):
        robot = builder.AddNamedSystem(f"robot_{j}", Robot(
            model, scenario.parameters, dt, scenario.starts[j]))
        controller = builder.AddNamedSystem(f"controller_{j}", TrackingController(
            n, m, dt, scenario.control_lower, scenario.control_upper, scenario.rate_limit,
            first.agent(j)))
        noise = builder.AddNamedSystem(
            f"noise_{j}", RandomSource(RandomDistribution.kGaussian, m, dt))
        scale = builder.AddNamedSystem(f"noise_gain_{j}", NoiseScale(scenario.noise_scale))
        builder.Connect(noise.get_output_port(0), scale.get_standard_noise_input_port())
        builder.Connect(noise_level.get_output_port(), scale.get_epsilon_input_port())
        builder.Connect(scale.get_actuator_noise_output_port(), robot.get_actuator_noise_input_port())
        builder.Connect(controller.get_control_output_port(), robot.get_control_input_port())
        builder.Connect(robot.get_state_output_port(), controller.get_state_input_port())
        builder.Connect(coordinator.get_agent_plan_output_port(j),
                        controller.get_plan_input_port())
        builder.Connect(robot.get_state_output_port(),
                        coordinator.get_agent_state_input_port(j))
        builder.Connect(controller.get_previous_control_output_port(),
                        coordinator.get_previous_control_input_port(j))
        builder.Connect(robot.get_state_output_port(),
                        running_cost.get_agent_state_input_port(j))
        builder.Connect(controller.get_control_output_port(),
                        running_cost.get_agent_control_input_port(j))
        builder.Connect(robot.get_state_output_port(), trigger.get_agent_state_input_port(j))
        builder.Connect(controller.get_control_output_port(),
                        trigger.get_agent_control_input_port(j))
        # The hold samples the noise the robot uses at step k, for the logger.
        hold = builder.AddNamedSystem(f"noise_record_{j}", ZeroOrderHold(dt, m))
        builder.Connect(scale.get_actuator_noise_output_port(), hold.get_input_port())
        state_logs.append(LogVectorOutput(robot.get_state_output_port(), builder, dt))
        control_logs.append(LogVectorOutput(
            controller.get_previous_control_output_port(), builder, dt))
        noise_logs.append(LogVectorOutput(hold.get_output_port(), builder, dt))
        holds.append(hold)
        robots.append(robot)
        controllers.append(controller)
    builder.Connect(running_cost.get_accumulated_cost_output_port(),
                    trigger.get_accumulated_cost_input_port())
    builder.Connect(running_cost.get_accumulated_cost_output_port(),
                    coordinator.get_accumulated_cost_input_port())
    builder.Connect(coordinator.get_plan_output_port(), trigger.get_plan_input_port())
    builder.Connect(trigger.get_replan_requested_output_port(),
                    coordinator.get_replan_requested_input_port())
    cost_log = LogVectorOutput(running_cost.get_accumulated_cost_output_port(), builder, dt)
    diagram = builder.Build()
    diagram.set_name(f"{scenario.name}_{algorithm.name}")
    # The nominal, plus MPC-SH's own short first plan when there is one.
    initial_time = nominal.solve_time_s + (
        first.solve_time_s if horizon_cap < scenario.horizon else 0.0)
    return ClosedLoop(diagram, scenario, algorithm, nominal, initial_time, coordinator, robots,
                      controllers, state_logs, control_logs, noise_logs, holds, running_cost,
                      cost_log, trigger, noise_level)
