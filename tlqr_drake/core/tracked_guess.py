"""The SQP's first iterate: its guess rolled out under an LQR law that tracks the guess.

A replan's guess is the plan in force shifted to now (its states where the
robot was expected, its controls what it would have applied). The SQP's
iterates are rollouts, so the guess must be rolled out from the measured
state. Open loop, the controls of an unstable robot (the quadrotor) carry it
further from the shifted plan with every step, and the first QPs spend
Gauss-Newton steps pulling the rollout back. Rolled out under a time-varying
LQR law about the guess (u_t = ubar_t - L_t (x_t - xbar_t), Jacobians along
the guess), the first iterate stays next to it: the quadrotor's converged warm
MPC steps take 7 QPs instead of 11.5. The law's weights are the planning
cost's own (stage, control and terminal weights), not T-LQR's: a plan depends
on nothing its program does not. The first iterate is all this changes; the optimum is
the SQP's to find.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tlqr_drake.core.gains import riccati_gains
from tlqr_drake.core.jacobians import step_jacobians, team_step
from tlqr_drake.core.limits import scalar_maximum, scalar_minimum
from tlqr_drake.core.scenario import Scenario


def tracked_rollout(scenario: Scenario, x0: np.ndarray, u_prev: np.ndarray,
                    guess_states: np.ndarray, guess_controls: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """States (H + 1, M, n) and controls (H, M, m) from x0 under the law tracking the guess.

    Each control is constrained (bounds, rate limit from the last) before it
    is applied, so the result is a feasible plan. Where the guess's Jacobians
    or the tracked rollout are not finite (a runaway guess), or the recursion
    is singular, the guess's controls are rolled out open loop instead,
    constrained the same way.

    Args:
        x0: (M, n) the measured state; u_prev: (M, m) the last applied controls.
        guess_states: (H + 1, M, n), guess_controls: (H, M, m).
    """
    s = scenario
    H, M, m = guess_controls.shape
    n = x0.shape[1]
    with np.errstate(over="ignore", invalid="ignore"):
        _, A, B = step_jacobians(s, guess_states[:-1].reshape(-1, n),
                                 guess_controls.reshape(-1, m))
        gains = np.zeros((H, M, m, n))
        if np.isfinite(A).all() and np.isfinite(B).all():
            try:
                gains = riccati_gains(A.reshape(H, M, n, n), B.reshape(H, M, n, m),
                                      s.state_weight, s.control_weight, s.terminal_weight)
            except np.linalg.LinAlgError:  # no control cost where B' P B is singular
                pass
        states, controls = _rollout(s, x0, u_prev, guess_states, guess_controls, gains)
        if not np.isfinite(states).all():
            states, controls = _rollout(s, x0, u_prev, guess_states, guess_controls,
                                        np.zeros_like(gains))
    return states, controls


def _rollout(s: Scenario, x0: np.ndarray, u_prev: np.ndarray, reference_states: np.ndarray,
             reference_controls: np.ndarray, gains: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    H = len(reference_controls)
    states = np.empty((H + 1,) + x0.shape)
    controls = np.empty(reference_controls.shape)
    states[0] = x0
    # C-ordered float arrays for the compiled law (one specialization).
    rate = np.zeros(0) if s.rate_limit is None else s.rate_limit
    lower, upper, rate, reference_states, reference_controls, gains, previous = (
        np.ascontiguousarray(a, dtype=np.float64) for a in (
            s.control_lower, s.control_upper, rate, reference_states, reference_controls,
            gains, u_prev))
    for t in range(H):
        tracked_control(gains[t], states[t], reference_states[t], reference_controls[t],
                        previous, lower, upper, rate, controls[t])
        previous = controls[t]
        states[t + 1] = team_step(s, states[t], previous)
    return states, controls


@njit(cache=True)
def tracked_control(gain: np.ndarray, x: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray,
                    previous: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                    rate: np.ndarray, out: np.ndarray) -> None:
    """out = constrain(u_ref - gain (x - x_ref), previous, ...) for every agent, compiled
    (a dozen numpy calls a step in Python); bit for bit ``limits.constrain``'s clipping.

    Args:
        gain: (M, m, n); x, x_ref: (M, n); u_ref, previous, out: (M, m);
            lower, upper: (m,); rate: (m,), or empty for no rate limit.
    """
    M, m, n = gain.shape
    for j in range(M):
        for i in range(m):
            feedback = 0.0
            for k in range(n):
                feedback += gain[j, i, k] * (x[j, k] - x_ref[j, k])
            lo, up = lower[i], upper[i]
            if rate.size:
                lo = scalar_maximum(lo, previous[j, i] - rate[i])
                up = scalar_minimum(up, previous[j, i] + rate[i])
            out[j, i] = scalar_minimum(scalar_maximum(u_ref[j, i] - feedback, lo), up)
