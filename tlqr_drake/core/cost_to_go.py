"""The second-order cost-to-go of a deviation from a trajectory under given gains.

Along a trajectory (xbar_t, ubar_t) and a linear feedback du_t = -L_t dx_t, the
cost of the rest of the run from x_t = xbar_t + dx is, to second order,

    V_t(x) = value_t + G_t dx + 1/2 dx' P_t dx,

with value_t the trajectory's remaining cost and, backwards from the terminal
cost's gradient and Hessian (Z_t = [I; -L_t], F_t = [f_x, f_u]),

    G_t = c_z Z_t + G_{t+1} F_t Z_t,
    P_t = Z_t' (c_zz + sum_i G_{t+1,i} f_zz^i) Z_t + (F_t Z_t)' P_{t+1} (F_t Z_t).

The curvature of the dynamics enters weighted by the costate G_{t+1}, as in
the T-PFC design of the supplement (Proposition "Decoupled Design") of Gul
Mohamed, Chakravorty and Shell, "Experiments with Tractable Feedback in
Robotic Planning under Uncertainty". The same recursion with gains chosen to
minimize it is T-PFC (``tlqr_drake.core.gains.tpfc_gains``); with given gains
it predicts the cost of a deviation (replan triggers, short plans' terminal,
the predicted cost of a tracking policy).

Derivatives come from Drake's symbolic differentiation of the robot's one step
function and of the scenario's cost (penalties included), evaluated at each
point of the trajectory: AutoDiffXd is first-order only, and the same
functions already run on symbolic Expressions for the planner.

Vectors are the team's joint ones: agent j's state is entries j*n .. j*n + n.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np
from pydrake.symbolic import Evaluate, Jacobian, MakeVectorVariable

from tlqr_drake.core import costs
from tlqr_drake.core.scenario import Scenario


@dataclass(frozen=True)
class LocalModel:
    """Second-order expansion of the dynamics and the cost along a trajectory.

    Attributes:
        states: (H + 1, N) the trajectory's joint states.
        controls: (H, U) its joint controls.
        f_z: (H, N, N + U) dynamics Jacobian [f_x, f_u].
        f_zz: (H, N, N + U, N + U) Hessian of each next-state entry.
        c: (H + 1,) running costs, then the terminal cost.
        c_z: (H, N + U) running cost gradient in (x, u).
        c_zz: (H, N + U, N + U) running cost Hessian.
        terminal_x: (N,) terminal cost gradient; terminal_xx: (N, N) Hessian.
    """

    states: np.ndarray
    controls: np.ndarray
    f_z: np.ndarray
    f_zz: np.ndarray
    c: np.ndarray
    c_z: np.ndarray
    c_zz: np.ndarray
    terminal_x: np.ndarray
    terminal_xx: np.ndarray

    @property
    def horizon(self) -> int:
        return len(self.controls)

    @property
    def num_states(self) -> int:
        return self.states.shape[1]

    def restricted(self, x_index: np.ndarray, u_index: np.ndarray) -> "LocalModel":
        """The model in a subset of the states and controls, the rest held at the trajectory.

        For a team whose agents' dynamics are decoupled this is agent j's own
        problem with the others on their plans (their deviations zero).
        """
        z = np.concatenate([x_index, self.num_states + np.asarray(u_index)])
        x_index = np.asarray(x_index)
        return LocalModel(
            states=self.states[:, x_index], controls=self.controls[:, u_index],
            f_z=self.f_z[:, x_index][:, :, z], f_zz=self.f_zz[:, x_index][:, :, z][:, :, :, z],
            c=self.c, c_z=self.c_z[:, z], c_zz=self.c_zz[:, z][:, :, z],
            terminal_x=self.terminal_x[x_index],
            terminal_xx=self.terminal_xx[np.ix_(x_index, x_index)])


@dataclass(frozen=True)
class CostToGo:
    """V_t(x) = value[t] + gradient[t] dx + 1/2 dx' hessian[t] dx, dx = x - states[t].

    Attributes:
        states: (H + 1, N) the trajectory it is expanded about.
        value: (H + 1,) the trajectory's remaining cost from each step.
        gradient: (H + 1, N) G_t.
        hessian: (H + 1, N, N) P_t.
        previous_control_gradient: (H + 1, U) or None: dV_t/du_{t-1}, non-zero
            where a rate limit against the previous control binds (T-PFC's
            cost-to-go of a constrained nominal sets it).
        previous_control_cross: (H + 1, N, U) or None: d2V_t/dx du_{t-1}.
        previous_control_hessian: (H + 1, U, U) or None: d2V_t/du_{t-1}^2.
            With these V_t is the full quadratic in (dx, du_{t-1}).
        controls: (H, U) or None: the trajectory's controls, the u_{t-1} that
            du_{t-1} is measured from.
    """

    states: np.ndarray
    value: np.ndarray
    gradient: np.ndarray
    hessian: np.ndarray
    previous_control_gradient: np.ndarray | None = None
    previous_control_cross: np.ndarray | None = None
    previous_control_hessian: np.ndarray | None = None
    controls: np.ndarray | None = None

    def __call__(self, t: int, x: np.ndarray,
                 previous_control_deviation: np.ndarray | None = None) -> float:
        """The predicted cost from step t on, from joint state x (N,) or (M, n), and
        u_{t-1} off its plan by ``previous_control_deviation`` (None: on it)."""
        dx = np.ravel(x) - self.states[t]
        cost = self.value[t] + self.gradient[t] @ dx + 0.5 * dx @ self.hessian[t] @ dx
        if previous_control_deviation is not None:
            du = np.ravel(previous_control_deviation)
            cost += (self.previous_control_gradient[t] @ du
                     + dx @ self.previous_control_cross[t] @ du
                     + 0.5 * du @ self.previous_control_hessian[t] @ du)
        return float(cost)

    def joint_quadratic(self, t: int) -> tuple[np.ndarray, np.ndarray, float]:
        """V_t as Drake's QuadraticCost 0.5 z'Qz + b'z + c over z = (x_t, u_{t-1}): the
        short plan's terminal, whose previous-control terms couple its last state
        with its last control (t >= 1)."""
        xbar, ubar = self.states[t], self.controls[t - 1]
        U = len(ubar)
        if self.previous_control_gradient is None:
            a, C, D = np.zeros(U), np.zeros((len(xbar), U)), np.zeros((U, U))
        else:
            a, C = self.previous_control_gradient[t], self.previous_control_cross[t]
            D = self.previous_control_hessian[t]
        W = np.block([[self.hessian[t], C], [C.T, D]])
        w, zbar = np.concatenate([self.gradient[t], a]), np.concatenate([xbar, ubar])
        return W, w - W @ zbar, float(self.value[t] - w @ zbar + 0.5 * zbar @ W @ zbar)


def evaluate_gains(local: LocalModel, gains: np.ndarray,
                   previous_gains: np.ndarray | None = None) -> CostToGo:
    """The cost-to-go of a deviation under the law du_t = -L_t dx_t - K_t du_{t-1}.

    With K (T-PFC's rate-tied controls follow the previous one) the previous
    control is part of the state: the recursion of the module docstring runs
    over y_t = (dx_t, du_{t-1}), with Z_t = [[I, 0], [-L_t, -K_t]] and the
    step (dx, du_t) -> (dx_{t+1}, du_t). The result is V_t in both: its x
    blocks, and its first and second derivatives in du_{t-1} as the
    ``previous_control_*`` fields. Without K it is the plain recursion.

    Args:
        gains: (H, U, N) L_t; previous_gains: (H, U, U) K_t (None: zero).
    """
    H, N = local.horizon, local.num_states
    U = local.controls.shape[1]
    gains = np.asarray(gains, dtype=float)
    K = np.zeros((H, U, U)) if previous_gains is None else np.asarray(previous_gains, float)
    G = np.zeros((H + 1, N + U))
    P = np.zeros((H + 1, N + U, N + U))
    G[H, :N], P[H, :N, :N] = local.terminal_x, local.terminal_xx
    # (dx, du_t) -> (dx_{t+1}, du_t)
    next_rows = np.hstack([np.zeros((U, N)), np.eye(U)])
    for t in reversed(range(H)):
        advance = np.vstack([local.f_z[t], next_rows])
        Q_z = local.c_z[t] + G[t + 1] @ advance
        Q_zz = (local.c_zz[t] + np.einsum("i,ijk->jk", G[t + 1, :N], local.f_zz[t])
                + advance.T @ P[t + 1] @ advance)
        Z = np.block([[np.eye(N), np.zeros((N, U))], [-gains[t], -K[t]]])
        G[t] = Q_z @ Z
        P[t] = Z.T @ Q_zz @ Z
        P[t] = 0.5 * (P[t] + P[t].T)
    value = np.cumsum(local.c[::-1])[::-1]
    return CostToGo(local.states, value, G[:, :N], P[:, :N, :N],
                    previous_control_gradient=G[:, N:], previous_control_cross=P[:, :N, N:],
                    previous_control_hessian=P[:, N:, N:], controls=local.controls)


def expand_functions(step: Callable, stage_cost: Callable, terminal_cost: Callable,
                     states: np.ndarray, controls: np.ndarray) -> LocalModel:
    """Expand any step x' = step(x, u) and cost c(x, u), c_T(x) along a trajectory.

    The functions must accept symbolic Expression vectors (numpy operations only).

    Args:
        states: (H + 1, N), controls: (H, U).
    """
    states, controls = np.asarray(states, float), np.asarray(controls, float)
    return _Derivatives(step, stage_cost, terminal_cost, states.shape[1],
                        controls.shape[1]).expand(states, controls)


def expand(scenario: Scenario, states: np.ndarray, controls: np.ndarray) -> LocalModel:
    """The scenario's own dynamics and cost (penalties included) along a team plan.

    Args:
        states: (H + 1, M, n), controls: (H, M, m).
    """
    H, M, n = states.shape
    return _scenario_derivatives(scenario).expand(
        states.reshape(H, M * n), controls.reshape(len(controls), -1))


def plan_cost_to_go(scenario: Scenario, states: np.ndarray, controls: np.ndarray,
                    gains: np.ndarray, previous_gains: np.ndarray | None = None) -> CostToGo:
    """The team's cost-to-go of a deviation from a plan tracked with per-agent gains.

    Args:
        states: (H + 1, M, n), controls: (H, M, m), gains: (H, M, m, n) and
            previous_gains: (H, M, m, m) or None, as in a Plan.
    """
    joint_previous = None if previous_gains is None else block_diagonal(previous_gains)
    return evaluate_gains(expand(scenario, states, controls), block_diagonal(gains),
                          joint_previous)


def block_diagonal(gains: np.ndarray) -> np.ndarray:
    """Per-agent gains (H, M, m, n) as the team's joint gains (H, M m, M n)."""
    H, M, m, n = gains.shape
    joint = np.zeros((H, M * m, M * n))
    for j in range(M):
        joint[:, j * m:(j + 1) * m, j * n:(j + 1) * n] = gains[:, j]
    return joint


class _Derivatives:
    """Symbolic first and second derivatives of a step and a cost, built once."""

    def __init__(self, step, stage_cost, terminal_cost, N: int, U: int):
        x = MakeVectorVariable(N, "x")
        u = MakeVectorVariable(U, "u")
        z = np.concatenate([x, u])
        self._x, self._z, self._N, self._U = x, z, N, U
        with np.errstate(invalid="ignore"):
            f = np.asarray(step(x, u))
            f_z = Jacobian(f, z)
            self._f_z = f_z
            self._f_zz = np.vstack([Jacobian(f_z[i], z) for i in range(N)])
            c = stage_cost(x, u)
            self._c = np.array([c])
            c_z = Jacobian(self._c, z)
            self._c_z = c_z
            self._c_zz = Jacobian(c_z[0], z)
            cT = terminal_cost(x)
            self._cT = np.array([cT])
            cT_x = Jacobian(self._cT, x)
            self._cT_x = cT_x
            self._cT_xx = Jacobian(cT_x[0], x)

    def expand(self, states: np.ndarray, controls: np.ndarray) -> LocalModel:
        H, N, U = len(controls), self._N, self._U
        f_z = np.empty((H, N, N + U))
        f_zz = np.empty((H, N, N + U, N + U))
        c = np.empty(H + 1)
        c_z = np.empty((H, N + U))
        c_zz = np.empty((H, N + U, N + U))
        for t in range(H):
            env = dict(zip(self._z, np.concatenate([states[t], controls[t]])))
            f_z[t] = Evaluate(self._f_z, env)
            f_zz[t] = Evaluate(self._f_zz, env).reshape(N, N + U, N + U)
            c[t] = Evaluate(self._c, env)[0, 0]
            c_z[t] = Evaluate(self._c_z, env)[0]
            c_zz[t] = Evaluate(self._c_zz, env)
        env = dict(zip(self._x, states[H]))
        c[H] = Evaluate(self._cT, env)[0, 0]
        return LocalModel(states=np.asarray(states, float), controls=np.asarray(controls, float),
                          f_z=f_z, f_zz=f_zz, c=c, c_z=c_z, c_zz=c_zz,
                          terminal_x=Evaluate(self._cT_x, env)[0],
                          terminal_xx=Evaluate(self._cT_xx, env))


@lru_cache(maxsize=16)
def _scenario_derivatives(scenario: Scenario) -> _Derivatives:
    model, M = scenario.model, scenario.num_agents
    if not model.symbolic:
        raise ValueError(
            f"robot {model.name!r} has no symbolic step (a MultibodyPlant), so the "
            "second-order cost-to-go (T-PFC, the cost-to-go trigger and terminal, predict) "
            "is not available for it; use tlqr, tlqr2 or mpc with a cost-deviation trigger")
    n, m = model.num_states, model.num_inputs

    def step(x, u):
        return np.concatenate([
            model.step(x[j * n:(j + 1) * n], u[j * m:(j + 1) * m], scenario.parameters,
                       scenario.dt) for j in range(M)])

    def stage(x, u):
        return costs.stage_cost(x.reshape(M, n), u.reshape(M, m), scenario)

    def terminal(x):
        return costs.terminal_cost(x.reshape(M, n), scenario)

    return _Derivatives(step, stage, terminal, M * n, M * m)
