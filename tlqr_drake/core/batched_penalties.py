"""The cost penalties' value, gradient and exact Hessian in closed form, for N team
configurations at once: the numeric path of the SQP, its QPs and the plans' stage costs.

``costs.penalties`` writes the penalties once for every scalar type (the NLP's
symbolic variables, AutoDiffXd, floats) with Python loops over agents and
pairs. Both of its kinds of term are one bump of an affine map of the team's
positions p (stacked, M D long):

    v_t = s_t exp(h_t - d_t' A_t d_t),  d_t = L_t' p - c_t,

an obstacle k at agent j with L_t' p = p_j, c_t = o_k, A_t = E_k, h_t = 1, and
a pair i < j with L_t' p = p_i - p_j, c_t = 0, A_t = I, h_t = r^2. With
S_t = A_t + A_t' and u_t = S_t d_t, the derivatives in closed form are

    grad v_t = -v_t L_t u_t,   hess v_t = v_t (L_t u_t u_t' L_t' - L_t S_t L_t'),

so every term of every configuration comes from a few matrix products.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from tlqr_drake.core.scenario import Scenario


@dataclass(frozen=True)
class _Bumps:
    """A scenario's T penalty terms for teams of M agents with n states each, as the
    matrices the products take (M D positions, M n team state coordinates)."""

    at: np.ndarray         # (M D,): where the positions sit in the team's state
    maps: np.ndarray       # (M D, T D): the L_t side by side
    offsets: np.ndarray    # (T D,): the c_t
    forms: np.ndarray      # (T D, T D): block diagonal of the A_t
    turns: np.ndarray      # (T D, T M n): block diagonal of the S_t L_t' (state coordinates)
    blocks: np.ndarray     # (T D, T): adds up each term's D entries
    scales: np.ndarray     # (T,): the s_t
    shifts: np.ndarray     # (T,): the h_t
    curvature: np.ndarray  # (T, M n M n): the L_t S_t L_t' (state coordinates)


def _block_diagonal(blocks: np.ndarray) -> np.ndarray:
    """(T r, T c) from T blocks (T, r, c)."""
    T, r, c = blocks.shape
    return np.einsum("tu,tab->taub", np.eye(T), blocks).reshape(T * r, T * c)


@functools.lru_cache(maxsize=64)
def _bumps(scenario: Scenario, M: int, n: int) -> _Bumps:
    """The scenario's terms, built once per scenario and team shape (a converged MPC
    step evaluates the penalties about ten times)."""
    positions = list(scenario.model.position_indices)
    D = len(positions)
    # Each term: weights w over the agents (L_t' p = sum_j w_j p_j), c_t, A_t, s_t, h_t.
    terms = []
    if scenario.obstacles and scenario.obstacle_scale > 0:
        terms += [(np.eye(M)[j], o.center, o.matrix, scenario.obstacle_scale, 1.0)
                  for j in range(M) for o in scenario.obstacles]
    if scenario.interagent_scale > 0:
        terms += [(np.eye(M)[i] - np.eye(M)[j], np.zeros(D), np.eye(D),
                   scenario.interagent_scale, scenario.interagent_radius ** 2)
                  for i in range(M) for j in range(i + 1, M)]
    T = len(terms)
    weights, centers, forms, scales, shifts = (
        np.array([term[k] for term in terms], dtype=float).reshape((T,) + shape)
        for k, shape in enumerate([(M,), (D,), (D, D), (), ()]))
    L = np.kron(weights[:, :, None], np.eye(D))                       # (T, M D, D)
    at = (n * np.arange(M)[:, None] + np.array(positions)).ravel()
    in_state = np.zeros((T, M * n, D))
    in_state[:, at] = L
    S = forms + forms.transpose(0, 2, 1)
    return _Bumps(
        at=at, maps=L.transpose(1, 0, 2).reshape(M * D, T * D), offsets=centers.ravel(),
        forms=_block_diagonal(forms),
        turns=_block_diagonal(S @ in_state.transpose(0, 2, 1)),
        blocks=_block_diagonal(np.ones((T, D, 1))), scales=scales, shifts=shifts,
        curvature=(in_state @ S @ in_state.transpose(0, 2, 1)).reshape(T, (M * n) ** 2))


def _offsets_and_values(bumps: _Bumps, team_states: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The d_t (N, T D) and the v_t (N, T) at N team configurations (N, M, n)."""
    positions = team_states.reshape(len(team_states), -1)[:, bumps.at]
    d = positions @ bumps.maps - bumps.offsets
    quadratic = (d @ bumps.forms * d) @ bumps.blocks
    return d, bumps.scales * np.exp(bumps.shifts - quadratic)


def penalty_values(scenario: Scenario, team_states: np.ndarray) -> np.ndarray:
    """costs.penalties at N team configurations (N, M, n) -> (N,)."""
    bumps = _bumps(scenario, *team_states.shape[1:])
    return _offsets_and_values(bumps, team_states)[1].sum(axis=1)


def penalty_derivatives(scenario: Scenario, team_states: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, gradient and exact Hessian of the penalties at N team configurations.

    They depend on the agents' positions alone: every other entry of the
    gradient and every other row and column of the Hessian is exactly zero.

    Args:
        team_states: (N, M, n).
    Returns:
        value (N,), gradient (N, M n), Hessian (N, M n, M n) (symmetric).
    """
    N, M, n = team_states.shape
    bumps = _bumps(scenario, M, n)
    T = len(bumps.scales)
    d, v = _offsets_and_values(bumps, team_states)
    directions = (d @ bumps.turns).reshape(N, T, M * n)              # the L_t u_t
    gradient = -(v[:, None, :] @ directions)[:, 0]
    outer = (directions.transpose(0, 2, 1) * v[:, None, :]) @ directions
    hessian = outer - (v @ bumps.curvature).reshape(N, M * n, M * n)
    return v.sum(axis=1), gradient, 0.5 * (hessian + hessian.transpose(0, 2, 1))
