"""A plain-numpy Algorithm 1 (the paper's T-LQR2 loop), as an oracle for the diagrams.

A straight loop over t that shares only the robot's dynamics function and the
planner's solves with the code under test. Its feedback gains (autodiff
Jacobians and its own Riccati recursion), the Constrain() step, the cost and
every trigger rule are written here again, independently of tlqr_drake: the
cost-to-go rule by finite differences of noise-free rollouts of the tracking
law (not the G_t, P_t recursion), the Mahalanobis rule with its own
covariance propagation and pseudo-inverse.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from scipy.stats import chi2

from tlqr_drake.core.algorithms import Replan
from tlqr_drake.core.gains import design_gains
from tlqr_drake.core.planner import NominalPlanner, Plan, PlanningError


@dataclass
class OracleRun:
    states: np.ndarray  # (T + 1, M, n)
    controls: np.ndarray  # (T, M, m)
    J: float
    Jbar: float
    replan_steps: list[int]
    #: the authors' working arrays after the run (controls, states, gains written in
    #: place at each replan), as a plan from step 0: what a chained run starts from
    carried: Plan | None = None


def _jacobians(step, x, u, p, dt):
    """df/dx, df/du by forward-mode autodiff, one seed vector per input."""
    n, m = len(x), len(u)
    z = np.array([AutoDiffXd(v, np.eye(n + m)[i]) for i, v in enumerate(np.r_[x, u])],
                 dtype=object)
    out = step(z[:n], z[n:], p, dt)
    J = np.array([[out[i].derivatives()[k] for k in range(n + m)] for i in range(n)])
    return J[:, :n], J[:, n:]


def _lqr_gains(scenario, plan: Plan) -> np.ndarray:
    H, M, m = plan.controls.shape
    n = plan.states.shape[2]
    L = np.zeros((H, M, m, n))
    # The reference code's gain recursion takes (xbar_{t+1}, ubar_t) as step t's point.
    shift = 1 if scenario.conventions.gain_linearization == "reference_code" else 0
    for j in range(M):
        P = scenario.lqr_Qf.copy()
        for t in range(H - 1, -1, -1):
            A, B = _jacobians(scenario.model.step, plan.states[t + shift, j],
                              plan.controls[t, j], scenario.parameters, scenario.dt)
            K = np.linalg.inv(scenario.lqr_R + B.T @ P @ B) @ B.T @ P @ A
            P = A.T @ P @ A - A.T @ P @ B @ K + scenario.lqr_Q
            L[t, j] = K
    return L


def _with_gains(scenario, algorithm, plan: Plan, previous: np.ndarray) -> Plan:
    """The plan with its tracking law: LQR gains by this file's own recursion;
    other designs (T-PFC, checked against re-solved optima in test_tpfc.py)
    from the library."""
    if algorithm.feedback == "lqr":
        return dataclasses.replace(plan, gains=_lqr_gains(scenario, plan), previous_gains=None)
    law = design_gains(algorithm.feedback, scenario, plan.states, plan.controls, previous)
    return dataclasses.replace(plan, gains=law.gains, previous_gains=law.previous_gains)


def _cost(scenario, X, U=None):
    """The paper's c(x, u) (or c_T(x) when U is None) by explicit loops."""
    total = 0.0
    W = scenario.terminal_weight if U is None else scenario.state_weight
    idx = list(scenario.model.position_indices)
    for j in range(len(X)):
        e = X[j] - scenario.goals[j]
        total += e @ W @ e
        if U is not None:
            d = U[j] - scenario.u_ref
            total += d @ scenario.control_weight @ d
        for ob in scenario.obstacles:
            d = X[j, idx] - ob.center
            total += scenario.obstacle_scale * np.exp(-(d @ ob.matrix @ d - 1))
        for i in range(j):
            d = X[j, idx] - X[i, idx]
            total += scenario.interagent_scale * np.exp(
                -(d @ d - scenario.interagent_radius ** 2))
    return total


def _total_cost(scenario, states, controls):
    """J: the paper's sum_t c(x_t, u_t) + c_T(x_T), or under the reference code's
    pairing sum_t c(x_{t+1}, u_t) + e_T' W_f e_T with the file's own W_f."""
    T = len(controls)
    if scenario.conventions.cost_pairing != "reference_code":
        return sum(_cost(scenario, states[t], controls[t]) for t in range(T)) + _cost(
            scenario, states[T])
    W_f = np.diag(scenario.spec.cost.terminal_weight) if np.ndim(
        scenario.spec.cost.terminal_weight) == 1 else np.asarray(scenario.spec.cost.terminal_weight)
    paired = sum(_cost(scenario, states[t + 1], controls[t]) for t in range(T))
    return paired + sum(e @ W_f @ e for e in states[T] - scenario.goals)


def _clip(u, previous, scenario):
    lo, hi = scenario.control_lower.copy(), scenario.control_upper.copy()
    if scenario.rate_limit is not None:
        lo = np.maximum(lo, previous - scenario.rate_limit)
        hi = np.minimum(hi, previous + scenario.rate_limit)
    return np.minimum(np.maximum(u, lo), hi)


def _shares(scenario, X, U):
    """Each agent's own running cost plus half of each pair penalty it is in."""
    idx = list(scenario.model.position_indices)
    out = np.zeros(len(X))
    for j in range(len(X)):
        e = X[j] - scenario.goals[j]
        out[j] += e @ scenario.state_weight @ e + U[j] @ scenario.control_weight @ U[j]
        for ob in scenario.obstacles:
            d = X[j, idx] - ob.center
            out[j] += scenario.obstacle_scale * np.exp(-(d @ ob.matrix @ d - 1))
        for i in range(len(X)):
            if i != j:
                d = X[j, idx] - X[i, idx]
                out[j] += 0.5 * scenario.interagent_scale * np.exp(
                    -(d @ d - scenario.interagent_radius ** 2))
    return out


def _relative(actual, reference, two_sided):
    if reference <= 0:
        return 0.0 if actual <= 0 else np.inf
    value = (actual - reference) / reference
    return abs(value) if two_sided else value


def _tracking_rollout_cost(scenario, plan, i, X):
    """Cost from plan index i to the end of the plan, tracking it from X without
    noise and without bounds, the control before i on its plan (what the
    cost-to-go expands)."""
    x = X.copy()
    total = 0.0
    last = None  # at t = i the previous control is on its plan: no previous-gain term
    for t in range(i, plan.horizon):
        u = np.array([plan.controls[t, j] - plan.gains[t, j] @ (x[j] - plan.states[t, j])
                      for j in range(len(x))])
        if plan.previous_gains is not None and t > i:
            u = u - np.array([plan.previous_gains[t, j] @ (last[j] - plan.controls[t - 1, j])
                              for j in range(len(x))])
        last = u
        total += _cost(scenario, x, u)
        x = np.array([scenario.model.step(x[j], u[j], scenario.parameters, scenario.dt)
                      for j in range(len(x))])
    return total + _cost(scenario, x)


class OracleTrigger:
    """Every rule of the trigger registry, written again as one loop's bookkeeping."""

    def __init__(self, scenario, epsilon, nominal):
        spec = scenario.trigger
        self.s, self.rule, self.thr = scenario, spec.rule, spec.threshold
        self.stages = self.rule.endswith("-stages")
        self.two_sided = spec.criterion == "two_sided"
        self.agent = spec.scope == "agent"
        self.dwell = spec.dwell
        self.eps = epsilon
        self.nominal = nominal
        M = scenario.num_agents
        self.ref = np.zeros(M if self.agent else 1)
        # sum_{m<k} c(x_{m+1}, u_m), or sum_{t<k} c(x_t, u_t) for the -stages rules
        self.paired = np.zeros(M if self.agent else 1)
        self.sigma_plan, self.sigma = None, None

    def _unit_costs(self, X, U):
        return _shares(self.s, X, U) if self.agent else np.array([_cost(self.s, X, U)])

    def _planned(self, plan, t):
        """The term of the plan in force at t: ubar_t with the state it leads to
        (the authors' car indexing), or with x_t (``-stages`` rules)."""
        i = min(t - plan.start_step, plan.horizon - 1)
        return self._unit_costs(plan.states[i + (0 if self.stages else 1)], plan.controls[i])

    def after_step(self, t, plan, X, U, X_next):
        """Bookkeeping of step t (plan in force at t, x_t, u_t, x_{t+1}).

        The cost curves accumulate the authors' pairs (u_t, x_{t+1}), the run's
        and the plan's, so the test at step t + 1 includes x_{t+1}'s state cost;
        the ``-stages`` rules accumulate (x_t, u_t).
        """
        base = self.rule.removesuffix("-stages")
        if base == "initial":
            self.ref = self.ref + self._planned(self.nominal, t)
        elif base == "spliced":
            self.ref = self.ref + self._planned(plan, t)
        elif base == "current":
            if plan.start_step == t:
                self.ref = self.paired.copy()
            self.ref = self.ref + self._planned(plan, t)
        self.paired = self.paired + self._unit_costs(X if self.stages else X_next, U)

    def _covariances(self, plan, i):
        """Sigma_i per agent along the plan, from zero at its start."""
        if self.sigma_plan is not plan:
            s = self.s
            N = self.eps ** 2 * np.diag(np.maximum(np.abs(s.control_lower),
                                                   np.abs(s.control_upper)) ** 2)
            sig = [np.zeros((len(plan.states[0]),) + (s.model.num_states,) * 2)]
            for t in range(plan.horizon):
                nxt = []
                for j in range(len(plan.states[0])):
                    A, B = _jacobians(s.model.step, plan.states[t, j], plan.controls[t, j],
                                      s.parameters, s.dt)
                    F = A - B @ plan.gains[t, j]
                    nxt.append(F @ sig[-1][j] @ F.T + B @ N @ B.T)
                sig.append(np.array(nxt))
            self.sigma_plan, self.sigma = plan, sig
        return self.sigma[i]

    def fires(self, k, plan, X, J):
        """Whether the rule fires at step k on J_{0:k-1}, x_k."""
        if k - plan.start_step < self.dwell:
            return False
        i = min(k - plan.start_step, plan.horizon)
        idx = list(self.s.model.position_indices)
        if self.rule in ("initial", "spliced", "current", "initial-stages", "spliced-stages"):
            return any(_relative(a, r, self.two_sided) > self.thr
                       for a, r in zip(self.paired, self.ref))
        if self.rule == "state":
            d = [np.linalg.norm(X[j, idx] - plan.states[i][j, idx]) for j in range(len(X))]
            return max(d) > self.thr if self.agent else np.linalg.norm(d) > self.thr
        if self.rule == "mahalanobis":
            stats = []
            for S, e in zip(self._covariances(plan, i), X - plan.states[i]):
                top = np.linalg.eigvalsh(S).max()
                if top <= 0:
                    stats.append((0.0, 0))
                    continue
                rank = np.linalg.matrix_rank(S, tol=1e-9 * top, hermitian=True)
                d2 = e @ np.linalg.pinv(S, rcond=1e-9, hermitian=True) @ e
                stats.append((d2, rank))
            if not self.agent:
                stats = [(sum(a for a, _ in stats), sum(b for _, b in stats))]
            return any(k_ > 0 and d2 > chi2.ppf(self.thr, k_) for d2, k_ in stats)
        if self.rule == "cost-to-go":
            # phi(h) = V(xbar + h dev): V0 + phi'(0) + phi''(0) / 2 by central differences.
            dev = X - plan.states[i]
            h = 1e-3
            phi = [_tracking_rollout_cost(self.s, plan, i, plan.states[i] + a * dev)
                   for a in (-h, 0.0, h)]
            value = phi[1] + (phi[2] - phi[0]) / (2 * h) + 0.5 * (
                phi[2] - 2 * phi[1] + phi[0]) / h ** 2
            return _relative(J + value, plan.cost_at_start + plan.cost,
                             self.two_sided) > self.thr
        raise AssertionError(f"the oracle has no rule {self.rule!r}")


def _guarded_replan(planner, scenario, plan: Plan, t: int, x, previous, H: int, J: float):
    """The replan rule: the new plan if finite and not costlier than continuing the plan
    in force (its tracking law, noise-free, by explicit loops), else the fallback
    solve's from that continuation, else None (keep the plan in force)."""
    xs = np.empty((H + 1,) + x.shape)
    us = np.empty((H,) + previous.shape)
    xs[0], last = x, previous
    for k in range(H):
        i = min(t - plan.start_step + k, plan.horizon - 1)
        for j in range(len(x)):
            raw = plan.controls[i, j] - plan.gains[i, j] @ (xs[k, j] - plan.states[i, j])
            if plan.previous_gains is not None and i > 0:
                raw = raw - plan.previous_gains[i, j] @ (last[j] - plan.controls[i - 1, j])
            us[k, j] = _clip(raw, last[j], scenario)
            xs[k + 1, j] = scenario.model.step(xs[k, j], us[k, j], scenario.parameters,
                                               scenario.dt)
        last = us[k]
    bar = _plan_cost(planner, scenario, t, xs, us)
    for solve in (lambda: planner.replan(plan, t, x, previous, H, False, J),
                  lambda: planner.plan(x, previous, t, H, xs, us, "fallback", False, J)):
        try:
            new = solve()
        except PlanningError:
            continue
        cost = _plan_cost(planner, scenario, t, new.states, new.controls)
        if np.isfinite(cost) and cost <= bar + 1e-6 * max(1.0, abs(bar)):
            return new
    return None


def _plan_cost(planner, scenario, t: int, states, controls) -> float:
    """The cost a plan from t minimizes: c over its steps and c_T, by this file's loops
    (the planner's own objective where the plan ends in a cost-to-go terminal)."""
    if planner.terminal_step(t, len(controls)) is not None:
        return planner.objective(t, states, controls)
    return (sum(_cost(scenario, states[k], controls[k]) for k in range(len(controls)))
            + _cost(scenario, states[-1]))


def _carried(scenario, U, X, L) -> Plan:
    T = len(U)
    stage = [_cost(scenario, X[t], U[t]) for t in range(T)] + [_cost(scenario, X[T])]
    return Plan(0, X, U, L, np.array(stage), 0.0, 0.0, "oracle arrays")


def run_algorithm_1(scenario, algorithm, epsilon: float, noise: np.ndarray,
                    planner: NominalPlanner | None = None,
                    start_plan: Plan | None = None) -> OracleRun:
    """Algorithm 1 with the registry entry's knobs, fed a given noise sequence.

    Args:
        scenario: the (already overridden) scenario; its trigger spec is read.
        algorithm: an ``Algorithm`` registry entry (only its knobs are read).
        epsilon: the noise level (the Mahalanobis rule's covariance); ``noise``
            is already scaled.
        noise: (T, M, m) actuator noise as the robots received it.
        planner: shared planner (a new one if None).
        start_plan: the plan in force at step 0, with its gains (None: the
            algorithm's first plan); a chained run passes the previous run's
            ``carried``.
    """
    planner = planner or NominalPlanner(scenario)
    T, M = scenario.horizon, scenario.num_agents
    m = scenario.model.num_inputs
    nominal = planner.nominal(feedback=False)
    nominal = dataclasses.replace(nominal, gains=_lqr_gains(scenario, nominal))
    zero = np.zeros((M, m))
    Jbar = _total_cost(scenario, nominal.states, nominal.controls)
    cap = scenario.control_horizon if algorithm.short_horizon else T
    plan = nominal if cap >= T else planner.nominal(feedback=False, horizon=cap)
    plan = _with_gains(scenario, algorithm, plan, zero) if start_plan is None else start_plan
    # The authors' car script's arrays, overwritten in place from each replan's step:
    # controls and gains from r, predicted states x_{r+1} .. x_T (its arrays have no x_0).
    arrays = (plan.controls.copy(), plan.states.copy(), plan.gains.copy()) if (
        plan.horizon == T) else None

    x = np.empty((T + 1, M, scenario.model.num_states))
    u = np.empty((T, M, m))
    x[0] = scenario.starts
    J, previous, replans, replan_now = 0.0, np.zeros((M, m)), [], False
    trigger = OracleTrigger(scenario, epsilon, nominal)
    for t in range(T):
        if algorithm.replan == Replan.EVERY_STEP or replan_now:
            new = _guarded_replan(planner, scenario, plan, t, x[t], previous,
                                  min(cap, T - t), J)
            if new is not None:
                plan = _with_gains(scenario, algorithm, new, previous)
                replans.append(t)
                if arrays is not None:
                    arrays[0][t:], arrays[2][t:] = plan.controls, plan.gains
                    arrays[1][t + 1:] = plan.states[1:]
        k = min(t - plan.start_step, plan.horizon - 1)
        for j in range(M):
            raw = plan.controls[k, j] - plan.gains[k, j] @ (x[t, j] - plan.states[k, j])
            if plan.previous_gains is not None and k > 0:
                raw = raw - plan.previous_gains[k, j] @ (previous[j] - plan.controls[k - 1, j])
            u[t, j] = _clip(raw, previous[j], scenario)
            x[t + 1, j] = scenario.model.step(x[t, j], u[t, j] + noise[t, j],
                                              scenario.parameters, scenario.dt)
        previous = u[t].copy()
        trigger.after_step(t, plan, x[t], u[t], x[t + 1])
        J += _cost(scenario, x[t], u[t])  # J_{0:t}, the stage rules' statistic
        if algorithm.replan == Replan.EVENT and t + 1 < T:
            exhausted = t + 1 - plan.start_step >= plan.horizon
            replan_now = exhausted or trigger.fires(t + 1, plan, x[t + 1], J)
    carried = None if arrays is None else _carried(scenario, *arrays)
    return OracleRun(x, u, _total_cost(scenario, x, u), Jbar, replans, carried)
