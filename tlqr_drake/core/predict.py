"""Predicted cost and state covariance of a tracking policy, without simulation.

The closed loop u_t = ubar_t - L_t dx_t - K_t du_{t-1}, x_{t+1} = f(x_t, u_t +
eps w_t) is expanded about the nominal in the standardized noise nu (w = u_max
nu, nu ~ N(0, I)), over the state s_t = (dx_t, du_{t-1}) (the previous control
matters to T-PFC at rate limits, and to every clip at a rate limit): to first
order s_t = Phi_t nu, and the cost to second order is

    J = Jbar + a' nu + 1/2 nu' H nu,

where a holds the closed-loop costate times B_t eps u_max, and H the cost's
Hessian along Phi plus the dynamics' curvature weighted by the costate (the
mean shift that curvature causes). For Gaussian nu, E[J] = Jbar + tr(H)/2 and
Var[J] = a'a + tr(H H)/2; both are exact for linear dynamics, quadratic cost.

The tracking controller clips each control to its bounds and rate limit:
with y the law's deviation toward a side (y = du_law at a bound, y = du_law -
du_{t-1} at a rate limit) and c the nominal's slack to it, du = du_law - (y -
c)^+ there. Each side's clip (the constraint the control reaches first, in
units of y's std) is replaced by its statistical linearization for Gaussian
y: slope P(y > c), the mean of (y - c)^+ (for c = 0 sigma/sqrt(2 pi): an
O(eps) shift of the control, so an O(eps) cost term weighted by Q_u, the
constraint's multiplier), and a residual uncorrelated with y. The shifts and
residuals are carried forward through the closed loop like the noise, and
an earlier shift moves a later y's mean. A nominal on a constraint clips at
every eps; one near it, once eps reaches its slack. Laws that do not push
past a constraint (T-PFC holds such controls) have y = 0 there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import special

from tlqr_drake.core.algorithms import ALGORITHMS, Algorithm, Replan
from tlqr_drake.core.cost_to_go import LocalModel, block_diagonal, expand
from tlqr_drake.core.gains import ACTIVE_TOLERANCE, design_gains
from tlqr_drake.core.planner import Plan
from tlqr_drake.core.scenario import Scenario


@dataclass(frozen=True)
class Prediction:
    """The predicted statistics of one tracking policy at one noise level.

    Attributes:
        epsilon: the noise level.
        nominal_cost: Jbar.
        expected_cost: E[J] to second order.
        cost_std: the standard deviation of J.
        mean_states: (T + 1, M, n) E[x_t] (the nominal plus the curvature's and
            the clips' mean shift).
        covariances: (T + 1, M n, M n) the joint state covariance Sigma_t.
    """

    epsilon: float
    nominal_cost: float
    expected_cost: float
    cost_std: float
    mean_states: np.ndarray
    covariances: np.ndarray

    @property
    def expected_cost_ratio(self) -> float:
        return float(self.expected_cost / self.nominal_cost)

    @property
    def cost_ratio_std(self) -> float:
        return float(self.cost_std / self.nominal_cost)

    def agent_covariances(self, j: int, indices: Sequence[int]) -> np.ndarray:
        """(T + 1, k, k) covariance of agent j's state entries ``indices`` (e.g. its position)."""
        n = self.mean_states.shape[2]
        index = j * n + np.asarray(indices)
        return self.covariances[:, index][:, :, index]

    def to_json(self) -> dict:
        """One JSON-able object: the cost ratio's mean and std, the covariances."""
        return {"epsilon": self.epsilon,
                "expected_cost_ratio": self.expected_cost_ratio,
                "cost_ratio_std": self.cost_ratio_std,
                "expected_cost": self.expected_cost, "cost_std": self.cost_std,
                "nominal_cost": self.nominal_cost,
                "final_state_std": np.sqrt(np.diag(self.covariances[-1])).tolist(),
                "state_covariances": self.covariances.tolist()}


#: The algorithms predict models: full-horizon tracking without replanning.
TRACKING_ALGORITHMS: dict[str, Algorithm] = {
    name: a for name, a in ALGORITHMS.items()
    if a.feedback and a.replan == Replan.NEVER and not a.short_horizon}


def tracking_algorithm(name: str) -> Algorithm:
    """The registry entry, if it is a tracking policy that predict can model.

    Raises:
        ValueError: unknown, open-loop, replanning or short-horizon algorithms.
    """
    if name not in TRACKING_ALGORITHMS:
        raise ValueError(f"algorithm: predict models full-horizon tracking without "
                         f"replanning, one of {list(TRACKING_ALGORITHMS)}; got {name!r}")
    return TRACKING_ALGORITHMS[name]


@dataclass(frozen=True)
class Slack:
    """How far each nominal control is from each constraint, (H, U) each (inf: none).

    Attributes:
        upper, lower: distance to the upper / lower bound.
        rate_up, rate_down: distance of the step u_t - u_{t-1} to +rate / -rate.
    """

    upper: np.ndarray
    lower: np.ndarray
    rate_up: np.ndarray
    rate_down: np.ndarray

    @staticmethod
    def none(horizon: int, inputs: int) -> "Slack":
        far = np.full((horizon, inputs), np.inf)
        return Slack(far, far, far, far)


def _excess_moments(sigma: np.ndarray, slack: np.ndarray):
    """Moments of e = (y - c)^+ for y ~ N(0, sigma^2), c >= 0: mean, slope dE/dmu, residual std.

    The slope is P(y > c); the residual is what the linearization slope * y
    leaves, uncorrelated with y.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sigma > 0, slack / sigma, np.inf)
    tail = special.ndtr(-z)
    density = np.exp(-0.5 * np.minimum(z, 40.0) ** 2) / math.sqrt(2 * math.pi)
    density = np.where(np.isfinite(z), density, 0.0)
    finite_slack = np.where(np.isfinite(slack), slack, 0.0)
    mean = np.where(sigma > 0, sigma * density - finite_slack * tail, 0.0)
    second = np.where(sigma > 0, (sigma ** 2 + finite_slack ** 2) * tail
                      - finite_slack * sigma * density, 0.0)
    residual = np.maximum(second - mean ** 2 - tail ** 2 * sigma ** 2, 0.0)
    return mean, tail, np.sqrt(residual)


def predict_moments(local: LocalModel, gains: np.ndarray, noise_scale: np.ndarray,
                    epsilon: float, slack: Slack | None = None,
                    previous_gains: np.ndarray | None = None) -> Prediction:
    """The statistics of J and x_t under the joint law (L_t, K_t) at noise level eps.

    Args:
        local: the expansion along the nominal (joint vectors).
        gains: (H, U, N) L_t; previous_gains: (H, U, U) K_t on du_{t-1} (None: 0).
        noise_scale: (U,) u_max per joint input.
        slack: each control's distance to its bounds and rate limits (None: no
            constraints).
    """
    H, N, U = local.horizon, local.num_states, local.controls.shape[1]
    S = N + U
    slack = Slack.none(H, U) if slack is None else slack
    K_prev = np.zeros((H, U, U)) if previous_gains is None else previous_gains
    law = np.concatenate([-gains, -K_prev], axis=2)  # du = law_t s_t, s = (dx, du_{t-1})
    step = np.zeros((U, S))
    step[:, N:] = np.eye(U)
    advance = np.zeros((H, S, N + U))  # (dx, du) -> s_{t+1}
    advance[:, :N] = local.f_z
    advance[:, N:, N:] = np.eye(U)
    scale = float(epsilon) * np.asarray(noise_scale, dtype=float)

    # Forward: each side's clip (the bound or the rate limit it reaches first,
    # in units of its own std) as slope, mean and residual. Columns of the basis:
    # 0 the clips' mean shift, then the noise (H U), then the residuals (2 H U).
    count = 1 + 3 * H * U
    slopes = np.empty((H, U, S))
    offsets = np.zeros((H, U))
    residuals = np.zeros((H, U, count))
    Phi = np.zeros((S, count))
    for t in range(H):
        effective = law[t].copy()
        for sign, bound_slack, rate_slack in ((1.0, slack.upper[t], slack.rate_up[t]),
                                              (-1.0, slack.lower[t], slack.rate_down[t])):
            # Past the upper side: y - c > 0 with y the deviation toward it.
            # y = past s, its mean (column 0: earlier clips' shifts) moves the slack.
            candidates = []
            for past, c in ((law[t], bound_slack), (law[t] - step, rate_slack)):
                y = past @ Phi
                candidates.append((past, c - sign * y[:, 0], y[:, 0],
                                   np.sqrt(np.sum(y[:, 1:] ** 2, axis=1))))
            (p_b, c_b, m_b, s_b), (p_r, c_r, m_r, s_r) = candidates
            with np.errstate(divide="ignore", invalid="ignore"):
                use_rate = (np.nan_to_num(c_r / s_r, nan=np.inf)
                            < np.nan_to_num(c_b / s_b, nan=np.inf))
            past = np.where(use_rate[:, None], p_r, p_b)
            c = np.where(use_rate, c_r, c_b)
            mu = np.where(use_rate, m_r, m_b)
            mean, slope, residual = _excess_moments(np.where(use_rate, s_r, s_b), c)
            # du = law s - sign (sign y - c)^+, the excess linearized about its mean.
            effective -= slope[:, None] * past
            offsets[t] += slope * mu - sign * mean
            column = 1 + H * U + (t * U + np.arange(U)) * 2 + (0 if sign > 0 else 1)
            residuals[t, np.arange(U), column] = residual
        slopes[t] = effective
        applied_u = slopes[t] @ Phi + residuals[t]
        applied_u[:, 0] += offsets[t]
        received_u = applied_u.copy()
        received_u[:, 1 + t * U:1 + (t + 1) * U] += np.diag(scale)
        Phi = np.vstack([local.f_z[t] @ np.vstack([Phi[:N], received_u]), applied_u])

    def through(t: int) -> np.ndarray:  # s_t -> (dx_t, du_t)
        return np.vstack([np.eye(N, S), slopes[t]])

    # Backward: the closed loop's costate over s, and Q_z of each step.
    costate = np.zeros((H + 1, S))
    costate[H, :N] = local.terminal_x
    Q_z = np.empty((H, N + U))
    for t in reversed(range(H)):
        Q_z[t] = local.c_z[t] + costate[t + 1] @ advance[t]
        costate[t] = Q_z[t] @ through(t)

    # Forward again: the cost's expansion in the basis.
    Phi = np.zeros((S, count))
    first_order = np.zeros(count)
    hessian = np.zeros((count, count))
    shift = np.zeros(S)  # the curvature's mean shift of s (the clips' is column 0)
    mean_shift = np.zeros((H + 1, N))
    covariances = np.zeros((H + 1, N, N))
    for t in range(H):
        applied = through(t) @ Phi  # (dx, du) before the noise
        applied[N:] += residuals[t]
        applied[N:, 0] += offsets[t]
        received = applied.copy()
        received[N:, 1 + t * U:1 + (t + 1) * U] += np.diag(scale)
        curvature = np.einsum("i,ijk->jk", costate[t + 1, :N], local.f_zz[t])
        hessian += applied.T @ local.c_zz[t] @ applied + received.T @ curvature @ received
        first_order[1 + t * U:1 + (t + 1) * U] = costate[t + 1, :N] @ local.f_z[t][:, N:] @ (
            np.diag(scale))
        mean_z = through(t) @ shift
        shift = np.concatenate([
            local.f_z[t] @ mean_z
            + 0.5 * np.einsum("ijk,jk->i", local.f_zz[t], received @ received.T),
            mean_z[N:]])
        Phi = np.vstack([local.f_z[t] @ received, applied[N:]])
        mean_shift[t + 1] = shift[:N] + Phi[:N, 0]
        covariances[t + 1] = Phi[:N, 1:] @ Phi[:N, 1:].T
    hessian += Phi[:N].T @ local.terminal_xx @ Phi[:N]
    nominal = float(local.c.sum())
    offset_cost = float(np.sum(Q_z[:, N:] * offsets))
    random_hessian = hessian[1:, 1:]
    expected = (nominal + offset_cost + 0.5 * float(np.trace(random_hessian))
                + 0.5 * float(hessian[0, 0]))
    variance = float(first_order[1:] @ first_order[1:]
                     + 0.5 * np.sum(random_hessian * random_hessian.T))
    return Prediction(float(epsilon), nominal, expected, math.sqrt(max(variance, 0.0)),
                      local.states + mean_shift, covariances)


def nominal_slack(scenario: Scenario, controls: np.ndarray, previous: np.ndarray) -> Slack:
    """Each control's distance to its bounds and rate limits on a team plan (H, M, m), joint."""
    H = len(controls)
    upper = np.maximum(scenario.control_upper - controls, 0.0)
    lower = np.maximum(controls - scenario.control_lower, 0.0)
    if scenario.rate_limit is None:
        up = down = np.full_like(upper, np.inf)
    else:
        steps = np.diff(np.concatenate([previous[None], controls]), axis=0)
        up = np.maximum(scenario.rate_limit - steps, 0.0)
        down = np.maximum(scenario.rate_limit + steps, 0.0)
    # Plans are projected onto the constraints: within the tolerance is on them.
    return Slack(*(np.where(d < ACTIVE_TOLERANCE, 0.0, d).reshape(H, -1)
                   for d in (upper, lower, up, down)))


def predict(scenario: Scenario, algorithm: str, epsilons: Sequence[float],
            nominal: Plan) -> list[Prediction]:
    """Predicted J/Jbar statistics and state covariances of ``algorithm`` per eps.

    Args:
        nominal: the scenario's full-horizon nominal plan.
        algorithm: a full-horizon tracking algorithm without replanning (tlqr, tpfc).
    Raises:
        ValueError: an algorithm predict cannot model, or a bad epsilon.
    """
    entry = tracking_algorithm(algorithm)
    for epsilon in epsilons:
        if not (isinstance(epsilon, (int, float)) and math.isfinite(epsilon) and epsilon >= 0):
            raise ValueError(
                f"epsilon: noise level must be a finite number >= 0, got {epsilon!r}")
    M, m = scenario.num_agents, scenario.model.num_inputs
    previous = np.zeros((M, m))
    law = design_gains(entry.feedback, scenario, nominal.states, nominal.controls, previous)
    local = expand(scenario, nominal.states, nominal.controls)
    slack = nominal_slack(scenario, nominal.controls, previous)
    noise_scale = np.tile(scenario.noise_scale, M)
    predictions = []
    for epsilon in epsilons:
        p = predict_moments(local, block_diagonal(law.gains), noise_scale, epsilon, slack,
                            block_diagonal(law.previous_gains))
        predictions.append(Prediction(
            p.epsilon, p.nominal_cost, p.expected_cost, p.cost_std,
            p.mean_states.reshape(nominal.states.shape), p.covariances))
    return predictions
