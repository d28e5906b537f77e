"""Feedback gains along a plan: T-LQR's Riccati recursion and the supplement's T-PFC.

T-LQR uses the paper's own Q, R, Qf on the linearized dynamics. T-PFC (the
supplement's "Decoupled Design") uses the scenario's own cost and the
dynamics' second derivatives weighted by the costate, so that its gains are
the derivative of the deterministic optimal feedback law at the nominal.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from tlqr_drake.core import recursions
from tlqr_drake.core.conventions import linearization_index
from tlqr_drake.core.cost_to_go import CostToGo, LocalModel, expand
from tlqr_drake.core.jacobians import step_jacobians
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
        A: (H, ..., n, n), B: (H, ..., n, m) linearizations along the plan (the
            axes between, e.g. agents, are independent recursions).
    Returns:
        (H, ..., m, n) gains.
    """
    H, n, m = len(A), A.shape[-1], B.shape[-1]
    batch = B.shape[1:-2]
    A, B, Q, R, Qf = (np.ascontiguousarray(a, dtype=np.float64) for a in (A, B, Q, R, Qf))
    # Compiled (core/recursions.py): the axes between are flattened into one stack.
    gains = recursions.riccati(A.reshape(H, -1, n, n), B.reshape(H, -1, n, m), Q, R, Qf)
    return gains.reshape((H,) + batch + (m, n))


def plan_gains(scenario: Scenario, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Each agent's own LQR gains along its own slice of a team plan.

    Args:
        states: (H + 1, M, n), controls: (H, M, m).
    Returns:
        (H, M, m, n).
    """
    horizon, agents, m = controls.shape
    n = states.shape[2]
    # At (xbar_t, ubar_t), or (xbar_{t+1}, ubar_t) under the reference code's convention;
    # every step and agent in one batched call (complex step; AutoDiffXd for a plant).
    at = [linearization_index(scenario.conventions, t) for t in range(horizon)]
    _, A, B = step_jacobians(scenario, states[at].reshape(-1, n), controls.reshape(-1, m))
    return riccati_gains(A.reshape(horizon, agents, n, n), B.reshape(horizon, agents, n, m),
                         scenario.lqr_Q, scenario.lqr_R, scenario.lqr_Qf)


@dataclass(frozen=True)
class Feedback:
    """A plan's tracking law, du_t = -gains_t dx_t - previous_gains_t du_{t-1}.

    du_{t-1} is the previous applied (constrained, pre-noise) control's
    deviation from the plan: T-PFC needs it where a rate limit binds, since
    the constrained optimal law then moves u_t with u_{t-1}.

    Attributes:
        gains: (H, M, m, n) per-agent state feedback.
        previous_gains: (H, M, m, m) per-agent feedback on the previous
            control (zeros for designs that do not use it).
    """

    gains: np.ndarray
    previous_gains: np.ndarray


@dataclass(frozen=True)
class TpfcLaw:
    """The derivative of the constrained optimal law at the nominal, and its cost-to-go.

    du_t = -gains_t dx_t - previous_gains_t du_{t-1}.

    Attributes:
        gains: (H, U, N); previous_gains: (H, U, U).
        cost_to_go: the optimal cost-to-go about the nominal, a quadratic in
            (dx_t, du_{t-1}) (its gradient in du_{t-1} from the rate limits'
            multipliers).
    """

    gains: np.ndarray
    previous_gains: np.ndarray
    cost_to_go: CostToGo


def tpfc_gains(local: LocalModel, at_bound: np.ndarray | None = None,
               at_rate_limit: np.ndarray | None = None) -> TpfcLaw:
    """T-PFC: the supplement's recursion, exact where bounds and rate limits bind.

    At each step, with Q_t the second-order expansion of c_t + V_{t+1}
    (dynamics curvature weighted by the costate G_{t+1}), the free controls
    minimize Q_t and G_t = c_x + G_{t+1} f_x is the costate. This is the
    supplement's recursion for a cost that may couple x and u and dynamics
    that need not be affine in u.

    Constraints that bind on the nominal with a positive multiplier keep
    binding near it, so the optimal law moves along them:

    - a control on a bound (``at_bound``) does not move: du_t = 0, a zero
      gain row (the box-constrained DDP rule);
    - a control on a rate limit (``at_rate_limit``, not on a bound) moves
      with the previous one: du_t = du_{t-1}.

    The second makes the previous control part of the state: V_t is
    expanded in (dx_t, du_{t-1}), and a free control pays for the rate-tied
    controls after it. Where no rate limit binds the recursion is the plain
    one (the du_{t-1} block stays zero). The rate limits' multipliers give
    the cost-to-go's gradient in the previous control, which a plan that
    ends at step t needs to keep the nominal stationary.

    Args:
        local: the expansion along the nominal (one agent, or any joint system).
        at_bound, at_rate_limit: (H, U) booleans, True where that constraint
            binds on the nominal.
    """
    H, U, N = local.horizon, local.controls.shape[1], local.num_states
    at_bound = np.zeros((H, U), bool) if at_bound is None else np.asarray(at_bound, bool)
    at_rate_limit = (np.zeros((H, U), bool) if at_rate_limit is None
                     else np.asarray(at_rate_limit, bool))
    tied = at_rate_limit & ~at_bound
    free = ~(at_bound | at_rate_limit)
    G = np.empty((H + 1, N))
    P = np.zeros((H + 1, N + U, N + U))  # over (dx_t, du_{t-1})
    G[H], P[H, :N, :N] = local.terminal_x, local.terminal_xx
    gains = np.empty((H, U, N))
    previous_gains = np.empty((H, U, U))
    control_gradients = np.empty((H, U))
    # (dx, du) -> (dx_{t+1}, du_t)
    next_rows = np.hstack([np.zeros((U, N)), np.eye(U)])
    for t in reversed(range(H)):
        F = local.f_z[t]
        Q_z = local.c_z[t] + G[t + 1] @ F
        advance = np.vstack([F, next_rows])
        Q_zz = (local.c_zz[t] + np.einsum("i,ijk->jk", G[t + 1], local.f_zz[t])
                + advance.T @ P[t + 1] @ advance)
        # (dx, du) = W (dx, du_{t-1}, v), v the free controls' deviations.
        chosen = np.flatnonzero(free[t])
        W = np.zeros((N + U, N + U + len(chosen)))
        W[:N, :N] = np.eye(N)
        W[N:, N:N + U] = np.diag(tied[t].astype(float))
        W[N + chosen, N + U + np.arange(len(chosen))] = 1.0
        Q_yy = W.T @ Q_zz @ W
        s, v = slice(0, N + U), slice(N + U, None)
        K = (np.linalg.solve(Q_yy[v, v], Q_yy[v, s]) if len(chosen)
             else np.zeros((0, N + U)))
        law = W[N:, s] - W[N:, v] @ K  # du = law (dx, du_{t-1})
        gains[t], previous_gains[t] = -law[:, :N], -law[:, N:]
        P[t] = Q_yy[s, s] - Q_yy[s, v] @ K
        P[t] = 0.5 * (P[t] + P[t].T)
        G[t] = Q_z[:N]
        control_gradients[t] = Q_z[N:]
    # KKT in u_t: Q_u + mu_t + nu_t - nu_{t+1} = 0, mu for the bound, nu for
    # the rate limit between u_{t-1} and u_t; dV_t/du_{t-1} = -nu_t. Where
    # both bind, the bound takes the multiplier (either split is a KKT point).
    nu = np.zeros((H + 1, U))
    for t in reversed(range(H)):
        nu[t] = np.where(tied[t], nu[t + 1] - control_gradients[t], 0.0)
    value = np.cumsum(local.c[::-1])[::-1]
    ctg = CostToGo(local.states, value, G, P[:, :N, :N], previous_control_gradient=-nu,
                   previous_control_cross=P[:, :N, N:], previous_control_hessian=P[:, N:, N:],
                   controls=local.controls)
    return TpfcLaw(gains, previous_gains, ctg)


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
                    previous: np.ndarray) -> Feedback:
    """Each agent's T-PFC law on a team plan, the other agents on their plans.

    Each agent's recursion uses its own block of the team cost's derivatives
    (penalties with the others at their planned positions), so an agent's
    law reads only its own state and previous control, as the tracking
    controller does.

    Args:
        states: (H + 1, M, n), controls: (H, M, m), previous: (M, m).
    """
    H, M, m = controls.shape
    n = states.shape[2]
    local = expand(scenario, states, controls)
    at_bound, at_rate_limit = active_controls(scenario, controls, previous)
    gains = np.empty((H, M, m, n))
    previous_gains = np.empty((H, M, m, m))
    for j in range(M):
        agent = local.restricted(np.arange(j * n, (j + 1) * n), np.arange(j * m, (j + 1) * m))
        law = tpfc_gains(agent, at_bound[:, j], at_rate_limit[:, j])
        gains[:, j], previous_gains[:, j] = law.gains, law.previous_gains
    return Feedback(gains, previous_gains)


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
                      at_rate_limit.reshape(H, -1)).cost_to_go


def lqr_feedback(scenario: Scenario, states: np.ndarray, controls: np.ndarray,
                 previous: np.ndarray) -> Feedback:
    """T-LQR's gains; no feedback on the previous control."""
    gains = plan_gains(scenario, states, controls)
    return Feedback(gains, np.zeros(gains.shape[:3] + (gains.shape[2],)))


GainDesign = Callable[[Scenario, np.ndarray, np.ndarray, np.ndarray], Feedback]

#: Gain designs by the name an algorithm's ``feedback`` gives.
GAIN_DESIGNS: dict[str, GainDesign] = {"lqr": lqr_feedback, "tpfc": plan_tpfc_gains}


def design_gains(feedback: str | None, scenario: Scenario, states: np.ndarray,
                 controls: np.ndarray, previous: np.ndarray) -> Feedback:
    """The tracking law of a plan under design ``feedback`` (None or False: open loop)."""
    if not feedback:
        H, M, m = controls.shape
        return Feedback(np.zeros((H, M, m, states.shape[2])), np.zeros((H, M, m, m)))
    try:
        design = GAIN_DESIGNS[feedback]
    except KeyError:
        raise ValueError(f"feedback: unknown gain design {feedback!r}; choose one of "
                         f"{list(GAIN_DESIGNS)} or None") from None
    return design(scenario, states, controls, previous)
