"""The paper's cost c(x, u) for a team, written once for every scalar type.

Every function takes the team's stacked states ``X`` (M, n) and controls ``U``
(M, m) and uses numpy operations only, so the planner can call the penalty
terms on symbolic decision variables and the simulation on floats. A whole
trajectory's stage costs take the penalties' vectorized float form
(batched_penalties), equal to ``penalties`` to rounding.
"""

from __future__ import annotations

import numpy as np

from tlqr_drake.core.batched_penalties import penalty_values
from tlqr_drake.core.conventions import excludes_initial_state
from tlqr_drake.core.scenario import Scenario


def obstacle_penalty(position: np.ndarray, scenario: Scenario):
    """M * sum_k exp(-[(p - o_k)' E_k (p - o_k) - 1]) for one agent's position p."""
    total = 0.0
    for obstacle in scenario.obstacles:
        d = position - obstacle.center
        total = total + np.exp(-(d @ obstacle.matrix @ d - 1.0))
    return scenario.obstacle_scale * total


def interagent_penalty(p_i: np.ndarray, p_j: np.ndarray, scenario: Scenario):
    """M * exp(-(|p_i - p_j|^2 - r_thresh^2)) for one pair of agents."""
    d = p_i - p_j
    return scenario.interagent_scale * np.exp(
        -(d @ d - scenario.interagent_radius ** 2))


def penalties(X: np.ndarray, scenario: Scenario):
    """Obstacle and inter-agent penalties of one team configuration."""
    positions = X[:, list(scenario.model.position_indices)]
    total = 0.0
    if scenario.obstacles and scenario.obstacle_scale > 0:
        for p in positions:
            total = total + obstacle_penalty(p, scenario)
    if scenario.interagent_scale > 0:
        for i in range(len(positions)):
            for j in range(i + 1, len(positions)):
                total = total + interagent_penalty(positions[i], positions[j], scenario)
    return total


def has_penalties(scenario: Scenario) -> bool:
    """Whether ``penalties`` can be non-zero (the planner skips them otherwise)."""
    return bool(scenario.obstacles and scenario.obstacle_scale > 0) or (
        scenario.interagent_scale > 0 and scenario.num_agents > 1)


def stage_cost(X: np.ndarray, U: np.ndarray, scenario: Scenario):
    """c(x_t, u_t) = sum_j (x_j - g_j)' W^x (x_j - g_j) + (u_j - u_ref)' W^u (u_j - u_ref)
    + penalties."""
    E, D = X - scenario.goals, U - scenario.u_ref
    quadratic = np.einsum("ji,ik,jk->", E, scenario.state_weight, E) + np.einsum(
        "ji,ik,jk->", D, scenario.control_weight, D)
    return quadratic + penalties(X, scenario)


def terminal_cost(X: np.ndarray, scenario: Scenario):
    """c_T(x_T) = sum_j (x_j - g_j)' W^x_f (x_j - g_j) + penalties."""
    E = X - scenario.goals
    return np.einsum("ji,ik,jk->", E, scenario.terminal_weight, E) + penalties(X, scenario)


def excluded_initial_cost(scenario: Scenario) -> float:
    """What J leaves out of c(x_0, u_0): x_0's state cost under the reference
    code's (u_t, x_{t+1}) pairing, else 0. With the terminal weight W^x + W^x_f
    that pairing implies, sum_t c(x_t, u_t) + c_T(x_T) minus this is the
    reference code's J = sum_{t<T} c(x_{t+1}, u_t) + e_T' W^x_f e_T."""
    if not excludes_initial_state(scenario.conventions):
        return 0.0
    zero = np.zeros((scenario.num_agents, scenario.model.num_inputs))
    return float(stage_cost(scenario.starts, zero, scenario))


def trajectory_stage_costs(states: np.ndarray, controls: np.ndarray,
                           scenario: Scenario) -> np.ndarray:
    """Per-step costs of a trajectory: H running costs, then the terminal cost.

    Args:
        states: (H + 1, M, n).
        controls: (H, M, m).
    Returns:
        (H + 1,) array; its sum is the trajectory's cost J.
    """
    E, D = states - scenario.goals, controls - scenario.u_ref
    out = np.empty(len(states))
    out[:-1] = np.einsum("tji,ik,tjk->t", E[:-1], scenario.state_weight, E[:-1]) + np.einsum(
        "tji,ik,tjk->t", D, scenario.control_weight, D)
    out[-1] = np.einsum("ji,ik,jk->", E[-1], scenario.terminal_weight, E[-1])
    if has_penalties(scenario):
        out += penalty_values(scenario, states)
    return out


def agent_stage_costs(X: np.ndarray, U: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Each agent's share of c(x_t, u_t): its own terms plus half of each pair it is in.

    The shares sum to ``stage_cost(X, U, scenario)``; an agent-scope trigger
    compares an agent's accumulated share with its share of the plan.

    Returns:
        (M,) floats.
    """
    E, D = X - scenario.goals, U - scenario.u_ref
    shares = (np.einsum("ji,ik,jk->j", E, scenario.state_weight, E)
              + np.einsum("ji,ik,jk->j", D, scenario.control_weight, D))
    positions = X[:, list(scenario.model.position_indices)]
    if scenario.obstacles and scenario.obstacle_scale > 0:
        shares = shares + np.array([obstacle_penalty(p, scenario) for p in positions])
    if scenario.interagent_scale > 0:
        shares = np.array(shares, dtype=float)
        for i in range(len(positions)):
            for j in range(i + 1, len(positions)):
                half = 0.5 * interagent_penalty(positions[i], positions[j], scenario)
                shares[i] += half
                shares[j] += half
    return np.asarray(shares, dtype=float)
