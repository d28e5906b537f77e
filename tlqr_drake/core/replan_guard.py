"""Replans that never fail silently: a new plan is checked before it is adopted.

A replan's solve can fail, overflow (a step function that runs away), or
return a plan worse than what the robot would do anyway. So a new plan from
x_k is accepted only if

1. it is finite (states, controls, gains, costs) and starts at x_k;
2. it satisfies the dynamics and the bounds to ``TOLERANCE``: its states are
   the rollout of its controls (made or kept by the planner), its controls lie
   in the control bounds and the rate limits, its states x_1 .. x_H in the
   state box;
3. its cost from x_k is not above the cost of continuing the plan in force
   from x_k: that plan's tracking law (u = ubar - L (x - xbar), with T-PFC's
   feedback on the previous control where it has one), constrained, rolled
   out on the noise-free model over the new plan's horizon, costed by the
   same objective the new plan minimized (the planner's program).

Otherwise a converged fallback solve (``solvers.fallback``, from the
continuation as its guess: a feasible trajectory) is tried and checked the
same way; failing that, the plan in force is kept. The run counts both
(``rejected_replans``, ``replan_fallbacks``); a kept plan is a solver failure.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from tlqr_drake.core.limits import constrain, constrain_sequence
from tlqr_drake.core.jacobians import batched_step
from tlqr_drake.core.planner import (NominalPlanner, Plan, PlanningError, rollout,
                                     shifted_guess)
from tlqr_drake.core.scenario import Scenario

#: Relative tolerance of the checks (bounds, dynamics, and "not above" on costs).
TOLERANCE = 1e-6


@dataclass(frozen=True)
class GuardedReplan:
    """What one replanning attempt adopted, and what it took.

    Attributes:
        plan: the plan from now on (the plan in force when nothing was accepted).
        adopted: whether ``plan`` is new.
        wall_time_s: every solve of the attempt, checks included.
        rejected: why the first solve's plan was not adopted ('' if it was).
        fallback: whether a fallback solve was made.
        message: why nothing was adopted ('' if something was).
    """

    plan: Plan
    adopted: bool
    wall_time_s: float
    rejected: str = ""
    fallback: bool = False
    message: str = ""


def guarded_replan(planner: NominalPlanner, current: Plan, step: int, x: np.ndarray,
                   u_prev: np.ndarray, horizon: int, feedback: str | None,
                   cost_at_start: float) -> GuardedReplan:
    """Replan from x at ``step``; adopt the new plan only if it passes the checks."""
    with np.errstate(over="ignore", invalid="ignore"):   # overflows are caught, not shown
        return _guarded_replan(planner, current, step, x, u_prev, horizon, feedback,
                               cost_at_start)


def _guarded_replan(planner: NominalPlanner, current: Plan, step: int, x: np.ndarray,
                    u_prev: np.ndarray, horizon: int, feedback: str | None,
                    cost_at_start: float) -> GuardedReplan:
    start = time.perf_counter()
    guess_states, guess_controls = continuation(planner, current, step, x, u_prev, horizon)
    bar = _cost(planner, step, guess_states, guess_controls)
    try:
        plan = planner.replan(current, step, x, u_prev, horizon, feedback, cost_at_start)
        rejected = plan_problem(planner, plan, x, u_prev, bar)
    except PlanningError as error:
        rejected = str(error)
    if not rejected:
        return GuardedReplan(plan, True, time.perf_counter() - start)
    if not np.isfinite(guess_states).all():
        # The plan in force runs away too: the shifted plan is the only guess.
        guess_states, guess_controls = shifted_guess(current, step, x, horizon)
    try:
        plan = planner.plan(x, u_prev, step, horizon, guess_states, guess_controls,
                            "fallback", feedback, cost_at_start)
        problem = plan_problem(planner, plan, x, u_prev, bar)
    except PlanningError as error:
        problem = str(error)
    elapsed = time.perf_counter() - start
    if not problem:
        return GuardedReplan(plan, True, elapsed, rejected=rejected, fallback=True)
    return GuardedReplan(current, False, elapsed, rejected=rejected, fallback=True,
                         message=f"replan rejected ({rejected}); fallback "
                                 f"{planner.scenario.solvers.fallback.solver} rejected "
                                 f"({problem}); the plan in force is kept")


def continuation(planner: NominalPlanner, plan: Plan, step: int, x: np.ndarray,
                 u_prev: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """States (H + 1, M, n) and controls (H, M, m) of the plan in force continued from
    x at ``step`` under its tracking law (the TrackingController's, previous-control
    feedback included), noise-free; its last step held where it ends, as the
    controller holds it.

    An open-loop plan's law (MPC's: zero gains) does not read the state, so its
    controls are its own, constrained in one ``constrain_sequence``, then
    rolled out: the numbers of the step-by-step law where the rollout stays
    finite (where it runs away the states are not finite either way).
    """
    s = planner.scenario
    k = np.minimum(np.arange(step - plan.start_step, step - plan.start_step + horizon),
                   plan.horizon - 1)
    with np.errstate(over="ignore", invalid="ignore"):
        if not _has_feedback(plan):
            controls = constrain_sequence(plan.controls[k], u_prev, s.control_lower,
                                          s.control_upper, s.rate_limit)
            return rollout(s, x, controls), controls
        return _tracked(s, plan, k, x, u_prev)


def _has_feedback(plan: Plan) -> bool:
    """Whether the plan's tracking law reads the state or the previous control."""
    return bool(plan.gains.any() or (plan.previous_gains is not None
                                     and plan.previous_gains.any()))


def _tracked(s: Scenario, plan: Plan, k: np.ndarray, x: np.ndarray,
             u_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The continuation step by step at the plan's steps ``k``, as the controllers apply it."""
    horizon, M = len(k), s.num_agents
    states = np.empty((horizon + 1,) + x.shape)
    controls = np.empty((horizon, M, s.model.num_inputs))
    states[0], previous = x, u_prev
    step, p, dt = s.model.step, s.parameters, s.dt
    lower, upper, rate_limit = s.control_lower, s.control_upper, s.rate_limit
    nominal_states, nominal_controls, gains = plan.states[k], plan.controls[k], plan.gains[k]
    on_previous = plan.previous_gains is not None
    if on_previous:
        previous_gains, nominal_before = plan.previous_gains[k], plan.controls[k - 1]
    for t in range(horizon):
        for j in range(M):
            u = nominal_controls[t, j] - gains[t, j] @ (states[t, j] - nominal_states[t, j])
            if on_previous and k[t] > 0:
                u = u - previous_gains[t, j] @ (previous[j] - nominal_before[t, j])
            controls[t, j] = constrain(u, previous[j], lower, upper, rate_limit)
            states[t + 1, j] = step(states[t, j], controls[t, j], p, dt)
        previous = controls[t]
    return states, controls


def plan_problem(planner: NominalPlanner, plan: Plan, x: np.ndarray, u_prev: np.ndarray,
                 bar: float) -> str:
    """Why ``plan`` (made from x) may not replace the plan in force whose
    continuation costs ``bar``; '' when it may."""
    s = planner.scenario
    arrays = {"states": plan.states, "controls": plan.controls, "gains": plan.gains,
              "stage costs": plan.stage_costs}
    for name, array in arrays.items():
        if not np.isfinite(array).all():
            return f"its {name} are not finite"
    if not _close(plan.states[0], x):
        return "it does not start at the measured state"
    n, m = s.model.num_states, s.model.num_inputs
    with np.errstate(over="ignore", invalid="ignore"):   # every step in one batched call
        stepped = batched_step(s, plan.states[:-1].reshape(-1, n), plan.controls.reshape(-1, m))
    if not _close(stepped.reshape(plan.states[1:].shape), plan.states[1:]):
        return "its states do not follow its controls through the dynamics"
    limits = _widened_limits(s)
    if (plan.controls < limits.control_lower).any() or (
            plan.controls > limits.control_upper).any():
        return "its controls leave the control bounds"
    if limits.rate_limit is not None:
        controls = np.concatenate([u_prev[None], plan.controls])
        if (np.abs(controls[1:] - controls[:-1]) > limits.rate_limit).any():
            return "its controls break the rate limit"
    planned = plan.states[1:]
    if (planned < limits.state_lower).any() or (planned > limits.state_upper).any():
        return "its states leave the state bounds"
    cost = _cost(planner, plan.start_step, plan.states, plan.controls)
    if not cost <= bar + TOLERANCE * max(1.0, abs(bar)):
        return (f"its cost {cost:.6g} is above the {bar:.6g} of continuing the plan in "
                "force")
    return ""


def _cost(planner: NominalPlanner, step: int, states: np.ndarray,
          controls: np.ndarray) -> float:
    """The planner's objective at the trajectory; +inf where it is not finite."""
    if not (np.isfinite(states).all() and np.isfinite(controls).all()):
        return np.inf
    value = planner.objective(step, states, controls)
    return value if np.isfinite(value) else np.inf


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    return bool((np.abs(a - b) <= TOLERANCE * np.maximum(1.0, np.abs(b))).all())


@dataclass(frozen=True)
class _WidenedLimits:
    """A scenario's bounds and rate limit, each widened by the checks' tolerance."""

    control_lower: np.ndarray
    control_upper: np.ndarray
    rate_limit: np.ndarray | None
    state_lower: np.ndarray
    state_upper: np.ndarray


@functools.lru_cache(maxsize=16)
def _widened_limits(s: Scenario) -> _WidenedLimits:
    """Made once per scenario (a check a replan, every step of an MPC run)."""
    return _WidenedLimits(
        s.control_lower - _slack(s.control_lower), s.control_upper + _slack(s.control_upper),
        None if s.rate_limit is None else s.rate_limit * (1 + TOLERANCE),
        s.state_lower - _slack(s.state_lower), s.state_upper + _slack(s.state_upper))


def _slack(bound: np.ndarray) -> np.ndarray:
    return TOLERANCE * np.maximum(1.0, np.where(np.isfinite(bound), np.abs(bound), 0.0))
