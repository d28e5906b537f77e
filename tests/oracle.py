"""A plain-numpy Algorithm 1 (the paper's T-LQR2 loop), as an oracle for the diagrams.

A straight loop over t that shares only the robot's dynamics function and the
planner's solves with the code under test. Its feedback gains (autodiff
Jacobians and its own Riccati recursion), the Constrain() step, the cost and
the trigger are written here again, independently of tlqr_drake.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

from tlqr_drake.core.gains import design_gains
from tlqr_drake.core.planner import NominalPlanner, Plan, PlanningError


@dataclass
class OracleRun:
    states: np.ndarray  # (T + 1, M, n)
    controls: np.ndarray  # (T, M, m)
    J: float
    Jbar: float
    replan_steps: list[int]


def _jacobians(step, x, u, p, dt):
    """df/dx, df/du by forward-mode autodiff, one seed vector per input."""
    n, m = len(x), len(u)
    z = np.array([AutoDiffXd(v, np.eye(n + m)[i]) for i, v in enumerate(np.r_[x, u])],
                 dtype=object)
    out = step(z[:n], z[n:], p, dt)
    J = np.array([[out[i].derivatives()[k] for k in range(n + m)] for i in range(n)])
    return J[:, :n], J[:, n:]


def _lqr_gains(scenario, plan: Plan) -> np.ndarray:
    H, M, m = plan.controls.shape
    n = plan.states.shape[2]
    L = np.zeros((H, M, m, n))
    for j in range(M):
        P = scenario.lqr_Qf.copy()
        for t in range(H - 1, -1, -1):
            A, B = _jacobians(scenario.model.step, plan.states[t, j], plan.controls[t, j],
                              scenario.parameters, scenario.dt)
            K = np.linalg.inv(scenario.lqr_R + B.T @ P @ B) @ B.T @ P @ A
            P = A.T @ P @ A - A.T @ P @ B @ K + scenario.lqr_Q
            L[t, j] = K
    return L


def _gains(scenario, algorithm, plan: Plan, previous: np.ndarray) -> np.ndarray:
    """LQR gains by this file's own recursion; other designs (T-PFC, checked
    against closed forms in test_tpfc.py) from the library."""
    if algorithm.feedback == "lqr":
        return _lqr_gains(scenario, plan)
    return design_gains(algorithm.feedback, scenario, plan.states, plan.controls, previous)


def _cost(scenario, X, U=None):
    """The paper's c(x, u) (or c_T(x) when U is None) by explicit loops."""
    total = 0.0
    W = scenario.terminal_weight if U is None else scenario.state_weight
    idx = list(scenario.model.position_indices)
    for j in range(len(X)):
        e = X[j] - scenario.goals[j]
        total += e @ W @ e
        if U is not None:
            total += U[j] @ scenario.control_weight @ U[j]
        for ob in scenario.obstacles:
            d = X[j, idx] - ob.center
            total += scenario.obstacle_scale * np.exp(-(d @ ob.matrix @ d - 1))
        for i in range(j):
            d = X[j, idx] - X[i, idx]
            total += scenario.interagent_scale * np.exp(
                -(d @ d - scenario.interagent_radius ** 2))
    return total


def _clip(u, previous, scenario):
    lo, hi = scenario.control_lower.copy(), scenario.control_upper.copy()
    if scenario.rate_limit is not None:
        lo = np.maximum(lo, previous - scenario.rate_limit)
        hi = np.minimum(hi, previous + scenario.rate_limit)
    return np.minimum(np.maximum(u, lo), hi)


def run_algorithm_1(scenario, algorithm, epsilon: float, noise: np.ndarray,
                    planner: NominalPlanner | None = None) -> OracleRun:
    """Algorithm 1 with the registry entry's knobs, fed a given noise sequence.

    Args:
        scenario: the (already overridden) scenario.
        algorithm: an ``Algorithm`` registry entry (only its knobs are read).
        epsilon: unused except for the record; ``noise`` is already scaled.
        noise: (T, M, m) actuator noise as the robots received it.
        planner: shared planner (a new one if None).
    """
    planner = planner or NominalPlanner(scenario)
    T, M = scenario.horizon, scenario.num_agents
    m = scenario.model.num_inputs
    nominal = planner.nominal(feedback=False)
    nominal = dataclasses.replace(nominal, gains=_lqr_gains(scenario, nominal))
    zero = np.zeros((M, m))
    nominal_running = [_cost(scenario, nominal.states[t], nominal.controls[t])
                       for t in range(T)]
    curve = np.concatenate([[0.0], np.cumsum(nominal_running)])
    Jbar = curve[-1] + _cost(scenario, nominal.states[T])
    cap = scenario.control_horizon if algorithm.short_horizon else T
    plan = nominal if cap >= T else planner.nominal(feedback=False, horizon=cap)
    plan = dataclasses.replace(plan, gains=_gains(scenario, algorithm, plan, zero))

    x = np.empty((T + 1, M, scenario.model.num_states))
    u = np.empty((T, M, m))
    x[0] = scenario.starts
    J, previous, replans, replan_now = 0.0, np.zeros((M, m)), [], False
    # The trigger's reference: J_bar_{0:t} of the initial nominal, or of the
    # current plan (cost when it was made + its own running costs).
    reference_curve, reference_start = curve, 0
    for t in range(T):
        if algorithm.replan == "every_step" or replan_now:
            try:
                new = planner.replan(plan, t, x[t], previous, min(cap, T - t), False, J)
                plan = dataclasses.replace(
                    new, gains=_gains(scenario, algorithm, new, previous))
                replans.append(t)
                if scenario.trigger.reference == "current":
                    reference_curve = J + np.concatenate([[0.0], np.cumsum(
                        [_cost(scenario, plan.states[k], plan.controls[k])
                         for k in range(plan.horizon)])])
                    reference_start = t
            except PlanningError:
                pass
        k = min(t - plan.start_step, plan.horizon - 1)
        for j in range(M):
            raw = plan.controls[k, j] - plan.gains[k, j] @ (x[t, j] - plan.states[k, j])
            u[t, j] = _clip(raw, previous[j], scenario)
            x[t + 1, j] = scenario.model.step(x[t, j], u[t, j] + noise[t, j],
                                              scenario.parameters, scenario.dt)
        previous = u[t].copy()
        J += _cost(scenario, x[t], u[t])
        if algorithm.replan == "threshold":
            reference = reference_curve[t + 1 - reference_start]
            deviation = (J - reference) / reference
            if scenario.trigger.criterion == "two_sided":
                deviation = abs(deviation)
            exhausted = t + 1 - plan.start_step >= plan.horizon
            replan_now = exhausted or deviation > scenario.trigger.threshold
    J += _cost(scenario, x[T])
    return OracleRun(x, u, J, Jbar, replans)
