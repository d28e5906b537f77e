"""Replans that never fail silently: a new plan is checked before it is adopted.

A replan's solve can fail, overflow (a step function that runs away), or
return a plan worse than what the robot would do anyway. So a new plan from
x_k is accepted only if

1. it is finite (states, controls, gains, costs) and starts at x_k;
2. it satisfies the dynamics and the bounds to ``TOLERANCE``: its states are
   the rollout of its controls (the planner re-rolls them), its controls lie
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

import time
from dataclasses import dataclass

import numpy as np

from tlqr_drake.core.limits import constrain
from tlqr_drake.core.jacobians import batched_step
from tlqr_drake.core.planner import NominalPlanner, Plan, PlanningError, shifted_guess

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
    controller holds it."""
    s = planner.scenario
    M = s.num_agents
    states = np.empty((horizon + 1,) + x.shape)
    controls = np.empty((horizon, M, s.model.num_inputs))
    states[0], previous = x, u_prev
    with np.errstate(over="ignore", invalid="ignore"):
        for t in range(horizon):
            k = min(step - plan.start_step + t, plan.horizon - 1)
            for j in range(M):
                u = plan.controls[k, j] - plan.gains[k, j] @ (states[t, j] - plan.states[k, j])
                if plan.previous_gains is not None and k > 0:
                    u = u - plan.previous_gains[k, j] @ (previous[j] - plan.controls[k - 1, j])
                controls[t, j] = constrain(u, previous[j], s.control_lower, s.control_upper,
                                           s.rate_limit)
                states[t + 1, j] = s.model.step(states[t, j], controls[t, j], s.parameters,
                                                s.dt)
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
    lower, upper = s.control_lower, s.control_upper
    if np.any(plan.controls < lower - _slack(lower)) or np.any(plan.controls > upper
                                                               + _slack(upper)):
        return "its controls leave the control bounds"
    if s.rate_limit is not None:
        steps = np.diff(np.concatenate([u_prev[None], plan.controls]), axis=0)
        if np.any(np.abs(steps) > s.rate_limit * (1 + TOLERANCE)):
            return "its controls break the rate limit"
    planned = plan.states[1:]
    if np.any(planned < s.state_lower - _slack(s.state_lower)) or np.any(
            planned > s.state_upper + _slack(s.state_upper)):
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
    return bool(np.all(np.abs(a - b) <= TOLERANCE * np.maximum(1.0, np.abs(b))))


def _slack(bound: np.ndarray) -> np.ndarray:
    return TOLERANCE * np.maximum(1.0, np.where(np.isfinite(bound), np.abs(bound), 0.0))
