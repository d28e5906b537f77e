"""Feedback gains along a plan: T-LQR's Riccati recursion and the supplement's T-PFC.

T-LQR uses the paper's own Q, R, Qf on the linearized dynamics. T-PFC (the
supplement's "Decoupled Design") uses the scenario's own cost and the
dynamics' second derivatives weighted by the costate, so that its gains are
the derivative of the deterministic optimal feedback law at the nominal.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from tlqr_drake.core.conventions import linearization_index
from tlqr_drake.core.cost_to_go import CostToGo, LocalModel, backward_pass, expand
from tlqr_drake.core.scenario import Scenario

#: A control component within this of a bound or rate limit counts as active
#: (plans are projected onto the bounds, so active ones sit on them exactly).
ACTIVE_TOLERANCE = 1e-7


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
        # At (xbar_t, ubar_t), or (xbar_{t+1}, ubar_t) under the reference code's convention.
        pairs = [linearize(scenario, states[linearization_index(scenario.conventions, t), j],
                           controls[t, j]) for t in range(horizon)]
        A = np.array([p[0] for p in pairs])
        B = np.array([p[1] for p in pairs])
        gains[:, j] = riccati_gains(A, B, scenario.lqr_Q, scenario.lqr_R, scenario.lqr_Qf)
    return gains


def tpfc_gains(local: LocalModel, at_bound: np.ndarray | None = None,
               at_rate_limit: np.ndarray | None = None) -> tuple[np.ndarray, CostToGo]:
    """T-PFC gains L_t (du = -L_t dx) and the optimal cost-to-go, on a local model.

    At each step, with Q_t the second-order expansion of c_t + V_{t+1}
    (dynamics curvature weighted by the costate G_{t+1}), the free controls get
    L_t = Q_uu^-1 Q_ux, P_t = Q_xx - Q_xu L_t, and G_t = c_x + G_{t+1} f_x is
    the costate. This is the supplement's recursion, for a cost that may
    couple x and u and dynamics that need not be affine in u.

    Controls held by a constraint on the nominal (``at_bound``,
    ``at_rate_limit``) get zero gain rows and are left out of Q_uu, as in
    box-constrained DDP: a bound that binds with a positive multiplier keeps
    binding near the nominal, so the optimal law does not move that control.
    For bounds this is the exact derivative of the constrained optimal law;
    for a rate limit it ignores that the limit moves with the previous
    control (an approximation along chains of rate-limited steps). The rate
    limits' multipliers give the cost-to-go's gradient in the previous
    control, which a plan that ends at step t needs to keep the nominal
    stationary (its last control is tied to the next one).

    Args:
        local: the expansion along the nominal (one agent, or any joint system).
        at_bound, at_rate_limit: (H, U) booleans, True where that constraint
            binds on the nominal.
    Returns:
        (gains (H, U, N), the cost-to-go under them).
    """
    H, U, N = local.horizon, local.controls.shape[1], local.num_states
    at_bound = np.zeros((H, U), bool) if at_bound is None else np.asarray(at_bound, bool)
    at_rate_limit = (np.zeros((H, U), bool) if at_rate_limit is None
                     else np.asarray(at_rate_limit, bool))
    held = at_bound | at_rate_limit
    control_gradients = np.empty((H, U))

    def rule(t: int, Q_z: np.ndarray, Q_zz: np.ndarray) -> np.ndarray:
        control_gradients[t] = Q_z[N:]
        gains = np.zeros((U, N))
        free = ~held[t]
        if free.any():
            Q_uu = Q_zz[N:, N:][np.ix_(free, free)]
            gains[free] = np.linalg.solve(Q_uu, Q_zz[N:, :N][free])
        return gains

    gains, ctg = backward_pass(local, rule, optimal=True)
    # KKT in u_t: Q_u + mu_t + nu_t - nu_{t+1} = 0, mu for the bound, nu for
    # the rate limit between u_{t-1} and u_t; dV_t/du_{t-1} = -nu_t. Where
    # both bind, the bound takes the multiplier (either split is a KKT point).
    nu = np.zeros((H + 1, U))
    for t in reversed(range(H)):
        rate_only = at_rate_limit[t] & ~at_bound[t]
        nu[t] = np.where(rate_only, nu[t + 1] - control_gradients[t], 0.0)
    return gains, dataclasses.replace(ctg, previous_control_gradient=-nu)


def active_controls(scenario: Scenario, controls: np.ndarray,
                    previous: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where a plan's controls sit on a bound, and on a rate limit: two (H, M, m) masks.

    Args:
        controls: (H, M, m); previous: (M, m) the control applied before the plan.
    """
    at_bound = ((controls <= scenario.control_lower + ACTIVE_TOLERANCE)
                | (controls >= scenario.control_upper - ACTIVE_TOLERANCE))
    if scenario.rate_limit is None:
        return at_bound, np.zeros_like(at_bound)
    steps = np.diff(np.concatenate([previous[None], controls]), axis=0)
    return at_bound, np.abs(steps) >= scenario.rate_limit - ACTIVE_TOLERANCE


def plan_tpfc_gains(scenario: Scenario, states: np.ndarray, controls: np.ndarray,
                    previous: np.ndarray) -> np.ndarray:
    """Each agent's T-PFC gains on a team plan, the other agents on their plans.

    Each agent's recursion uses its own block of the team cost's derivatives
    (penalties with the others at their planned positions), so an agent's
    gains read only its own state, as the tracking controller does.

    Args:
        states: (H + 1, M, n), controls: (H, M, m), previous: (M, m).
    Returns:
        (H, M, m, n).
    """
    H, M, m = controls.shape
    n = states.shape[2]
    local = expand(scenario, states, controls)
    at_bound, at_rate_limit = active_controls(scenario, controls, previous)
    gains = np.empty((H, M, m, n))
    for j in range(M):
        agent = local.restricted(np.arange(j * n, (j + 1) * n), np.arange(j * m, (j + 1) * m))
        gains[:, j] = tpfc_gains(agent, at_bound[:, j], at_rate_limit[:, j])[0]
    return gains


def tpfc_cost_to_go(scenario: Scenario, states: np.ndarray, controls: np.ndarray,
                    previous: np.ndarray) -> CostToGo:
    """The team's optimal cost-to-go along its nominal, to second order (joint T-PFC).

    The team's plans are joint, so this is the centralized recursion over the
    joint state: the ``cost-to-go`` terminal of short plans.

    Args:
        states: (H + 1, M, n), controls: (H, M, m), previous: (M, m).
    """
    H = len(controls)
    at_bound, at_rate_limit = active_controls(scenario, controls, previous)
    return tpfc_gains(expand(scenario, states, controls), at_bound.reshape(H, -1),
                      at_rate_limit.reshape(H, -1))[1]


GainDesign = Callable[[Scenario, np.ndarray, np.ndarray, np.ndarray], np.ndarray]

#: Gain designs by the name an algorithm's ``feedback`` gives.
GAIN_DESIGNS: dict[str, GainDesign] = {
    "lqr": lambda scenario, states, controls, previous: plan_gains(scenario, states, controls),
    "tpfc": plan_tpfc_gains,
}


def design_gains(feedback: str | None, scenario: Scenario, states: np.ndarray,
                 controls: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """The gains (H, M, m, n) of a plan under design ``feedback`` (None or False: open loop)."""
    if not feedback:
        return np.zeros(controls.shape + (states.shape[2],))
    try:
        design = GAIN_DESIGNS[feedback]
    except KeyError:
        raise ValueError(f"feedback: unknown gain design {feedback!r}; choose one of "
                         f"{list(GAIN_DESIGNS)} or None") from None
    return design(scenario, states, controls, previous)
