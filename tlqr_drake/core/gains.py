"""T-LQR feedback: linearize about a plan and run the paper's Riccati recursion."""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from tlqr_drake.core.scenario import Scenario


def linearize(scenario: Scenario, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A = df/dx, B = df/du of the robot's step at (x, u), by autodiff."""
    n = len(x)
    z = InitializeAutoDiff(np.concatenate([x, u]))[:, 0]
    x_next = scenario.model.step(z[:n], z[n:], scenario.parameters, scenario.dt)
    jacobian = ExtractGradient(np.asarray(x_next))
    return jacobian[:, :n], jacobian[:, n:]


def riccati_gains(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                  Qf: np.ndarray) -> np.ndarray:
    """Finite-horizon discrete LQR gains L_t (delta u = -L_t delta x).

    L_t = (R + B_t' P_{t+1} B_t)^-1 B_t' P_{t+1} A_t,
    P_t = A_t' P_{t+1} A_t - A_t' P_{t+1} B_t L_t + Q,  P_H = Qf.

    Args:
        A: (H, n, n), B: (H, n, m) linearizations along the plan.
    Returns:
        (H, m, n) gains.
    """
    horizon = len(A)
    P = Qf
    gains = np.empty((horizon, B.shape[2], A.shape[1]))
    for t in reversed(range(horizon)):
        BtP = B[t].T @ P
        gains[t] = np.linalg.solve(R + BtP @ B[t], BtP @ A[t])
        P = A[t].T @ P @ A[t] - A[t].T @ P @ B[t] @ gains[t] + Q
        P = 0.5 * (P + P.T)
    return gains


def plan_gains(scenario: Scenario, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Each agent's own LQR gains along its own slice of a team plan.

    Args:
        states: (H + 1, M, n), controls: (H, M, m).
    Returns:
        (H, M, m, n).
    """
    horizon, agents = controls.shape[:2]
    gains = np.empty((horizon, agents, controls.shape[2], states.shape[2]))
    for j in range(agents):
        pairs = [linearize(scenario, states[t, j], controls[t, j]) for t in range(horizon)]
        A = np.array([p[0] for p in pairs])
        B = np.array([p[1] for p in pairs])
        gains[:, j] = riccati_gains(A, B, scenario.lqr_Q, scenario.lqr_R, scenario.lqr_Qf)
    return gains
