"""Metrics of a run: pure functions of logged data, apart from the simulation."""

from __future__ import annotations

import numpy as np


def cost_ratio(J: float, Jbar: float) -> float:
    """J / Jbar, the paper's performance measure."""
    return float(J / Jbar)


def final_goal_error(states: np.ndarray, goals: np.ndarray,
                     position_indices: tuple[int, ...]) -> float:
    """Largest distance of any agent's final position from its goal, over the
    position coordinates in their unit (RobotModel.position_unit).

    Args:
        states: (T + 1, M, n). goals: (M, n).
    """
    idx = list(position_indices)
    return float(np.max(np.linalg.norm(states[-1][:, idx] - goals[:, idx], axis=1)))


def pairwise_distances(states: np.ndarray, position_indices: tuple[int, ...]) -> np.ndarray:
    """(T + 1, P) distances of every pair of agents at every step (P = M(M-1)/2)."""
    p = states[:, :, list(position_indices)]
    i, j = np.triu_indices(states.shape[1], k=1)
    return np.linalg.norm(p[:, i] - p[:, j], axis=2)


def min_interagent_distance(states: np.ndarray, position_indices: tuple[int, ...]) -> float:
    """Smallest distance between any two agents over the run (inf for one agent)."""
    d = pairwise_distances(states, position_indices)
    return float(d.min()) if d.size else float("inf")


def close_steps(states: np.ndarray, position_indices: tuple[int, ...], radius: float) -> int:
    """Number of steps at which some pair of agents is closer than ``radius``."""
    d = pairwise_distances(states, position_indices)
    return int(np.any(d < radius, axis=1).sum()) if d.size else 0


def state_bound_violations(states: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> int:
    """Number of (step, agent) pairs whose state lies outside the box [lower, upper].

    Args:
        states: (T + 1, M, n). lower, upper: (n,), +-inf where unbounded.
    """
    outside = np.any((states < lower) | (states > upper), axis=-1)
    return int(outside.sum())


def state_bound_excess(states: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """How far the run left the state box: the largest excess over all steps,
    agents and states, as a fraction of that state's box width (0 inside it).

    A state bounded on one side only is measured against max(1, |its bound|);
    a non-finite state is an infinite excess.
    """
    finite_lower, finite_upper = np.isfinite(lower), np.isfinite(upper)
    width = upper - lower
    one_sided = np.maximum(1.0, np.abs(np.where(finite_lower, lower, np.where(
        finite_upper, upper, 1.0))))
    scale = np.where(np.isfinite(width), width, one_sided)
    with np.errstate(invalid="ignore"):
        below = np.where(finite_lower, lower - states, 0.0)
        above = np.where(finite_upper, states - upper, 0.0)
    excess = np.maximum(np.maximum(below, above), 0.0) / scale
    excess = np.where(np.isfinite(states), excess, np.inf)
    return float(excess.max()) if excess.size else 0.0
