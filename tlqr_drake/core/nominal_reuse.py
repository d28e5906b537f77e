"""The authors' in-place reuse of the nominal: what one T-LQR2 run leaves for the next.

What the authors' code does (github.com/MohamedNaveed/Stochastic_Optimal_Control_algos,
commit c89dcf4, read for facts):

- ``car_like/MT_LQR_2.py`` (the car, the three cars, the obstacle case) binds
  each run's working arrays to the nominal's without copying: the controls,
  the predicted states (x_1 .. x_T, no x_0 column), the LQR gains and the
  trigger's cumulative cost curve. A replan at step r writes its controls and
  gains into columns r .. T-1 and its predicted states x_{r+1} .. x_T, and
  recomputes the curve over the spliced arrays. Nothing resets them, so every
  later run of that process starts from what the previous run left: the next
  run of the same noise level (its runs loop), the first run of the next level
  (its levels run in increasing order), the next threshold's.
- A carried plan therefore holds, at step m, the control and the gains of the
  plan that was in force at step m of the previous run, and the state x_m
  predicted by the plan in force at step m - 1: at a previous replan step r
  the next run tracks the older plan's x_r with the replan's u_r and gains.
  Its states are not a rollout of its controls.
- J-bar: the script prints the nominal's cost once, before any run, and
  writes only each level's mean J. The trigger's curve (its total included)
  moves with the arrays; the normaliser does not. Here J-bar stays the fresh
  nominal's, and the ``spliced`` rule follows the carried plan's curve.
- Which algorithms: only T-LQR2 (event replans over the remaining horizon).
  ``MPC.py`` and ``MPC_SH.py`` rebind their plan at each replan (the nominal
  is never written), ``MT_LQR.py`` never replans, ``MT_LQR_2_SH.py`` copies
  the nominal into fresh arrays at each run.
- The car-with-trailers and quadrotor T-LQR2 scripts alias too, differently:
  their state arrays include x_0, so a replan at r also overwrites x_r (with
  the run's x_r); the trailers' curve is never recomputed (``initial-stages``,
  which reads the fresh nominal here too); the quadrotor's curve is rebound
  at each replan, so its next run tests against the fresh nominal's curve
  until its first replan. This module follows the car script.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from tlqr_drake.core.algorithms import Algorithm, Replan
from tlqr_drake.core.errors import ScenarioError

if TYPE_CHECKING:  # Drake only where a plan is made: the sweep's checks load without it
    from tlqr_drake.core.planner import Plan
    from tlqr_drake.core.scenario import Scenario


def reuses_nominal(scenario: "Scenario") -> bool:
    """Whether the scenario asks for the reference code's chained runs."""
    return scenario.conventions.nominal_reuse == "reference_code"


def carries_plan(algorithm: Algorithm) -> bool:
    """Whether the authors' script of ``algorithm`` hands its replans to the next run
    (T-LQR2: event replans over the remaining horizon)."""
    return algorithm.replan == Replan.EVENT and not algorithm.short_horizon


def carried_plan(plans: Sequence["Plan"], scenario: "Scenario") -> "Plan":
    """The plan the authors' arrays hold after a run whose plans in force were ``plans``.

    Args:
        plans: the plan the run started from (step 0, the whole horizon), then
            each plan it adopted, in the order adopted (each to the horizon's end).
    """
    from tlqr_drake.core import costs
    from tlqr_drake.core.planner import Plan
    start, T = plans[0], scenario.horizon
    if start.start_step != 0 or start.horizon != T:
        raise ValueError(f"plans[0]: must start at step 0 and span the horizon {T}, got "
                         f"start {start.start_step}, horizon {start.horizon}")
    states, controls, gains = start.states.copy(), start.controls.copy(), start.gains.copy()
    previous = None if start.previous_gains is None else start.previous_gains.copy()
    for plan in plans[1:]:
        r = plan.start_step
        if not 0 < r < T or r + plan.horizon != T:
            raise ValueError(f"plans: a replan must run from its step to the horizon {T}, "
                             f"got start {r}, horizon {plan.horizon}")
        controls[r:], gains[r:] = plan.controls, plan.gains
        states[r + 1:] = plan.states[1:]  # x_r stays the older plan's prediction
        if previous is not None:
            previous[r:] = plan.previous_gains
    return Plan(start_step=0, states=states, controls=controls, gains=gains,
                stage_costs=costs.trajectory_stage_costs(states, controls, scenario),
                cost_at_start=0.0, solve_time_s=0.0, solver="carried", previous_gains=previous)


def check_start_plan(scenario: "Scenario", algorithm: Algorithm,
                     start_plan: "Plan | None") -> None:
    """One error naming the field unless a run of ``algorithm`` may start from ``start_plan``.

    A run whose scenario chains runs needs the plan the previous run left; a
    start plan must span the whole horizon from step 0, for every agent.
    """
    if start_plan is None:
        if reuses_nominal(scenario) and carries_plan(algorithm):
            raise ValueError(
                "conventions.nominal_reuse: 'reference_code' starts each T-LQR2 run from the "
                "plan the previous run left; run the chain with "
                "tlqr_drake.montecarlo.sequential.run_sequence (or pass start_plan), "
                "or set it to 'paper'")
        return
    T, M = scenario.horizon, scenario.num_agents
    shape = (T, M, scenario.model.num_inputs)
    if start_plan.start_step != 0 or start_plan.controls.shape != shape:
        raise ValueError(f"start_plan: must start at step 0 with controls of shape {shape}, "
                         f"got start {start_plan.start_step}, shape {start_plan.controls.shape}")
    if not np.allclose(start_plan.states[0], scenario.starts, rtol=0, atol=1e-12):
        raise ValueError("start_plan: its states[0] must be the scenario's start states")


def check_independent_runs(scenario: "Scenario") -> None:
    """Refuse chained runs where runs are independent and unordered (a sweep)."""
    if reuses_nominal(scenario):
        raise ScenarioError(
            "conventions.nominal_reuse: 'reference_code' chains runs (each T-LQR2 run starts "
            "from the plan the previous one left); a sweep's runs are independent and run in "
            "any order, so it takes only 'paper'; run the chain with "
            "tlqr_drake.montecarlo.sequential.run_sequence")
