"""Predicted cost and state covariance of a tracking policy, without simulation.

The closed loop u_t = ubar_t - L_t dx_t, x_{t+1} = f(x_t, u_t + eps w_t) is
expanded about the nominal in the standardized noise nu (w = u_max nu, nu ~
N(0, I)): the states move to first order as dx_t = Phi_t nu, so the state
covariance obeys Sigma_{t+1} = (A_t - B_t L_t) Sigma_t (A_t - B_t L_t)' +
eps^2 B_t N B_t' with N = diag(u_max^2); the cost to second order is

    J = Jbar + a' nu + 1/2 nu' H nu,

where a holds the closed-loop costate times B_t eps u_max, and H the cost's
Hessian along Phi plus the dynamics' curvature weighted by the costate (the
mean shift that curvature causes). For Gaussian nu, E[J] = Jbar + tr(H)/2 and
Var[J] = a'a + tr(H H)/2; both are exact for linear dynamics, quadratic cost.

Controls that sit on a bound on the nominal are clipped one-sidedly by the
tracking controller. The prediction replaces that clip by its Gaussian
statistical linearization: half the feedback slope, plus the mean offset
-+sigma/sqrt(2 pi) of a clipped zero-mean deviation (an O(eps) cost term,
weighted by Q_u, the multiplier of the bound). Clipping at rate limits and
near (not on) a bound is not modelled: that is where prediction and Monte
Carlo part at small eps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from tlqr_drake.core.algorithms import ALGORITHMS, Algorithm, Replan, get_algorithm
from tlqr_drake.core.cost_to_go import LocalModel, block_diagonal, evaluate_gains, expand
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


def predict_moments(local: LocalModel, gains: np.ndarray, noise_scale: np.ndarray,
                    epsilon: float, at_upper: np.ndarray | None = None,
                    at_lower: np.ndarray | None = None) -> Prediction:
    """The statistics of J and x_t under joint gains L_t (H, U, N) at noise level eps.

    Args:
        local: the expansion along the nominal (joint vectors).
        noise_scale: (U,) u_max per joint input.
        at_upper, at_lower: (H, U) controls on their upper / lower bound.
    """
    H, N, U = local.horizon, local.num_states, local.controls.shape[1]
    at_upper = np.zeros((H, U), bool) if at_upper is None else at_upper
    at_lower = np.zeros((H, U), bool) if at_lower is None else at_lower
    clipped = at_upper | at_lower
    slopes = np.where(clipped, 0.5, 1.0)[:, :, None] * gains
    G = evaluate_gains(local, slopes).gradient
    scale = float(epsilon) * np.asarray(noise_scale, dtype=float)
    K = H * U
    Phi = np.zeros((N, K))
    first_order = np.zeros(K)
    hessian = np.zeros((K, K))
    clip_offset_cost = 0.0
    mean_shift = np.zeros((H + 1, N))
    covariances = np.zeros((H + 1, N, N))
    for t in range(H):
        f_x, f_u = local.f_z[t][:, :N], local.f_z[t][:, N:]
        noise = np.zeros((U, K))
        noise[:, t * U:(t + 1) * U] = np.diag(scale)
        # A clipped zero-mean deviation y = -L dx has mean -+sigma_y / sqrt(2 pi).
        sigma = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", gains[t], covariances[t],
                                             gains[t]), 0.0))
        offset = (np.where(at_lower[t], sigma, 0.0) - np.where(at_upper[t], sigma, 0.0)) / (
            math.sqrt(2 * math.pi))
        Q_u = local.c_z[t][N:] + G[t + 1] @ f_u
        clip_offset_cost += Q_u @ offset
        applied = np.vstack([Phi, -slopes[t] @ Phi])  # (dx, du) before the noise
        received = applied + np.vstack([np.zeros((N, K)), noise])  # what f sees
        curvature = np.einsum("i,ijk->jk", G[t + 1], local.f_zz[t])
        hessian += applied.T @ local.c_zz[t] @ applied + received.T @ curvature @ received
        first_order[t * U:(t + 1) * U] = G[t + 1] @ f_u @ np.diag(scale)
        closed = f_x - f_u @ slopes[t]
        mean_shift[t + 1] = (closed @ mean_shift[t] + f_u @ offset
                             + 0.5 * np.einsum("ijk,jk->i", local.f_zz[t], received @ received.T))
        Phi = closed @ Phi + f_u @ noise
        covariances[t + 1] = Phi @ Phi.T
    hessian += Phi.T @ local.terminal_xx @ Phi
    nominal = float(local.c.sum())
    expected = nominal + clip_offset_cost + 0.5 * float(np.trace(hessian))
    variance = float(first_order @ first_order + 0.5 * np.sum(hessian * hessian.T))
    return Prediction(float(epsilon), nominal, expected, math.sqrt(max(variance, 0.0)),
                      local.states + mean_shift, covariances)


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
    gains = design_gains(entry.feedback, scenario, nominal.states, nominal.controls,
                         np.zeros((M, m))).gains
    local = expand(scenario, nominal.states, nominal.controls)
    H = nominal.horizon
    controls = nominal.controls
    at_upper = (controls >= scenario.control_upper - ACTIVE_TOLERANCE).reshape(H, M * m)
    at_lower = (controls <= scenario.control_lower + ACTIVE_TOLERANCE).reshape(H, M * m)
    noise_scale = np.tile(scenario.noise_scale, M)
    predictions = []
    for epsilon in epsilons:
        p = predict_moments(local, block_diagonal(gains), noise_scale, epsilon,
                            at_upper, at_lower)
        predictions.append(Prediction(
            p.epsilon, p.nominal_cost, p.expected_cost, p.cost_std,
            p.mean_states.reshape(nominal.states.shape), p.covariances))
    return predictions
