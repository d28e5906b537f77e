"""T-PFC gains (the supplement's decoupled design) against closed forms and re-solved optima."""

import numpy as np
import pytest
from scipy.optimize import minimize

from tlqr_drake.core.cost_to_go import expand, expand_functions
from tlqr_drake.core.gains import (active_controls, plan_tpfc_gains, riccati_gains,
                                   tpfc_gains)
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.diagrams.closed_loop import first_plan, nominal_plan
from tlqr_drake.diagrams.simulate import simulate

from oracle import _cost as oracle_cost


def test_linear_quadratic_tpfc_is_lqr_with_the_costs_own_weights():
    rng = np.random.default_rng(0)
    n, m, H = 3, 2, 12
    A = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    W, R, Wf = np.diag([1.0, 2.0, 0.5]), np.diag([0.3, 0.7]), np.diag([5.0, 4.0, 3.0])
    goal = np.array([1.0, -1.0, 0.5])
    states = rng.standard_normal((H + 1, n))  # any trajectory: the LQ gains do not depend on it
    controls = rng.standard_normal((H, m))
    local = expand_functions(lambda x, u: A @ x + B @ u,
                             lambda x, u: (x - goal) @ W @ (x - goal) + u @ R @ u,
                             lambda x: (x - goal) @ Wf @ (x - goal), states, controls)
    law = tpfc_gains(local)
    gains, ctg = law.gains, law.cost_to_go
    # c = x'Wx + u'Ru is 1/2 x'(2W)x + 1/2 u'(2R)u.
    np.testing.assert_allclose(gains, riccati_gains(np.repeat(A[None], H, 0),
                                                    np.repeat(B[None], H, 0),
                                                    2 * W, 2 * R, 2 * Wf), rtol=1e-10, atol=1e-12)
    # P_t is the Riccati matrix, P_H = 2 Wf.
    np.testing.assert_allclose(ctg.hessian[H], 2 * Wf)


# A scalar nonlinear system whose optimum rides its control bound for the first steps.
DT, GOAL, LOWER, UPPER = 0.2, 2.0, -1.0, 1.0


def _step(x, u):
    return np.array([x[0] + DT * (np.sin(x[0]) + x[0] * u[0] + u[0])])


def _stage(x, u):
    return (x[0] - GOAL) ** 2 + 0.5 * u[0] ** 2 + 0.003 * x[0] ** 4


def _terminal(x):
    return 5.0 * (x[0] - GOAL) ** 2


def _optimal(x0: float, steps: int, guess: np.ndarray):
    """The constrained optimum from x0 by L-BFGS-B on the controls: (controls, cost)."""

    def cost(us):
        x, total = np.array([x0]), 0.0
        for u in us:
            total += _stage(x, [u])
            x = _step(x, [u])
        return total + _terminal(x)

    result = minimize(cost, guess, method="L-BFGS-B", bounds=[(LOWER, UPPER)] * steps,
                      options=dict(ftol=1e-15, gtol=1e-12, maxiter=10000))
    return result.x, result.fun


def test_constrained_scalar_tpfc_is_the_derivative_of_the_resolved_optimum():
    H = 8
    controls, _ = _optimal(0.1, H, np.zeros(H))
    states = [np.array([0.1])]
    for u in controls:
        states.append(_step(states[-1], [u]))
    at_bound = ((controls <= LOWER + 1e-7) | (controls >= UPPER - 1e-7))[:, None]
    assert at_bound[:3].all() and not at_bound[3:].any()
    local = expand_functions(_step, _stage, _terminal, np.array(states), controls[:, None])
    law = tpfc_gains(local, at_bound)
    gains, ctg = law.gains, law.cost_to_go
    h = 1e-4
    for t in range(1, H):
        x, tail = states[t][0], controls[t:]
        u_plus, J_plus = _optimal(x + h, H - t, tail)
        u_minus, J_minus = _optimal(x - h, H - t, tail)
        _, J_zero = _optimal(x, H - t, tail)
        assert ctg.gradient[t, 0] == pytest.approx((J_plus - J_minus) / (2 * h), rel=1e-6, abs=1e-6)
        assert ctg.hessian[t, 0, 0] == pytest.approx((J_plus - 2 * J_zero + J_minus) / h ** 2,
                                                      rel=1e-5)
        # du* = -L dx: zero on the bound, the optimizer's own slope elsewhere.
        assert gains[t, 0, 0] == pytest.approx(-(u_plus[0] - u_minus[0]) / (2 * h),
                                               rel=1e-3, abs=1e-9)
    assert np.all(gains[:3] == 0.0)


# The same system under a rate limit |u_t - u_{t-1}| <= RATE from u_{-1} = 0: its optimum
# ramps up on the limit, turns freely at step 3, then ramps down on the limit.
RATE = 0.3


def _rate_limited_optimal(x0: float, previous: float, steps: int, guess: np.ndarray):
    """The rate-limited optimum from (x0, u_{-1}) by L-BFGS-B on the steps d_t = u_t - u_{t-1}."""

    def cost(d):
        x, total = np.array([x0]), 0.0
        for u in previous + np.cumsum(d):
            total += _stage(x, [u])
            x = _step(x, [u])
        return total + _terminal(x)

    result = minimize(cost, guess, method="L-BFGS-B", bounds=[(-RATE, RATE)] * steps,
                      options=dict(ftol=1e-15, gtol=1e-12, maxiter=20000))
    return previous + np.cumsum(result.x), result.fun


def test_tpfc_at_a_binding_rate_limit_is_the_derivative_of_the_resolved_optimum():
    H, x0 = 8, 0.1
    controls, _ = _rate_limited_optimal(x0, 0.0, H, np.zeros(H))
    steps = np.diff(np.r_[0.0, controls])
    tied = np.abs(steps) >= RATE - 1e-7
    assert tied[[0, 1, 2, 4, 5, 6]].all() and not tied[[3, 7]].any()
    states = [np.array([x0])]
    for u in controls:
        states.append(_step(states[-1], [u]))
    local = expand_functions(_step, _stage, _terminal, np.array(states), controls[:, None])
    law = tpfc_gains(local, np.zeros((H, 1), bool), tied[:, None])
    h = 1e-4
    for t in range(H):
        x, previous, tail = states[t][0], (controls[t - 1] if t else 0.0), steps[t:]
        u_plus, J_plus = _rate_limited_optimal(x + h, previous, H - t, tail)
        u_minus, J_minus = _rate_limited_optimal(x - h, previous, H - t, tail)
        _, J_zero = _rate_limited_optimal(x, previous, H - t, tail)
        p_plus, _ = _rate_limited_optimal(x, previous + h, H - t, tail)
        p_minus, _ = _rate_limited_optimal(x, previous - h, H - t, tail)
        # du_t* = -L_t dx_t - K_t du_{t-1}: on the limit du_t = du_{t-1} (L = 0, K = -1).
        assert law.gains[t, 0, 0] == pytest.approx(-(u_plus[0] - u_minus[0]) / (2 * h),
                                                   rel=1e-3, abs=1e-6)
        assert law.previous_gains[t, 0, 0] == pytest.approx(
            -(p_plus[0] - p_minus[0]) / (2 * h), rel=1e-6, abs=1e-4)
        assert law.cost_to_go.hessian[t, 0, 0] == pytest.approx(
            (J_plus - 2 * J_zero + J_minus) / h ** 2, rel=1e-4)
    assert np.all(law.previous_gains[tied, 0, 0] == -1.0)
    # The free turn at step 3 pays for the tied ramp after it: holding the ramp
    # (the bounds' rule, du = 0) gives another gain there.
    held = tpfc_gains(local, tied[:, None])
    assert abs(held.gains[3, 0, 0] - law.gains[3, 0, 0]) > 0.05 * abs(law.gains[3, 0, 0])


@pytest.mark.parametrize("name", ["car", "car_obstacles", "car_trailers"])
def test_costate_is_the_gradient_of_the_nominal_cost(name):
    scenario = load_scenario(name)
    plan = nominal_plan(scenario)
    previous = np.zeros_like(plan.controls[0])
    at_bound, at_rate = active_controls(scenario, plan.controls, previous)
    ctg = tpfc_gains(expand(scenario, plan.states, plan.controls), at_bound[:, 0],
                     at_rate[:, 0]).cost_to_go

    def nominal_cost_from(t, x):
        total = 0.0
        for k in range(t, scenario.horizon):
            total += oracle_cost(scenario, x[None], plan.controls[k])
            x = scenario.model.step(x, plan.controls[k, 0], scenario.parameters, scenario.dt)
        return total + oracle_cost(scenario, x[None])

    h = 1e-5
    for t in (0, scenario.horizon // 2, scenario.horizon - 1):
        x0 = plan.states[t, 0]
        numeric = np.array([(nominal_cost_from(t, x0 + h * e) - nominal_cost_from(t, x0 - h * e))
                            / (2 * h) for e in np.eye(len(x0))])
        np.testing.assert_allclose(ctg.gradient[t], numeric, rtol=0,
                                   atol=1e-6 * np.abs(numeric).max())


def test_state_gains_vanish_on_controls_held_at_a_bound_or_rate_limit(car):
    plan = nominal_plan(car)
    gains = plan_tpfc_gains(car, plan.states, plan.controls, np.zeros((1, 2))).gains
    at_bound, at_rate = active_controls(car, plan.controls, np.zeros((1, 2)))
    held = at_bound | at_rate
    assert held.any() and (~held).any()
    assert np.all(gains[held] == 0.0)
    assert np.all(np.abs(gains[~held]).max(axis=-1) > 0)


def test_a_rate_tied_control_follows_the_previous_one(car):
    plan = nominal_plan(car)
    law = plan_tpfc_gains(car, plan.states, plan.controls, np.zeros((1, 2)))
    at_bound, at_rate = active_controls(car, plan.controls, np.zeros((1, 2)))
    tied = at_rate & ~at_bound
    assert tied[1:].any()  # the car's steering ramps on its rate limit after free steps
    t, j, i = np.argwhere(tied)[-1]
    np.testing.assert_array_equal(law.previous_gains[t, j, i], -np.eye(2)[i])
    assert np.all(law.previous_gains[at_bound] == 0.0)


@pytest.mark.parametrize("name", ["tpfc", "tpfc2"])
def test_without_noise_tpfc_reproduces_the_nominal(car, name):
    result = simulate(car, name, 0.0, seed=0)
    np.testing.assert_array_equal(result.states, result.nominal_states)
    assert result.J == result.Jbar
    assert result.replan_steps == []


def test_team_tpfc_gains_are_per_agent_and_reproduce_the_nominal():
    team = load_scenario("three_cars")
    plan = first_plan(team, team.horizon, "tpfc")
    nominal = nominal_plan(team)
    assert not np.array_equal(plan.gains, nominal.gains)  # not the LQR gains
    result = simulate(team, "tpfc", 0.0, seed=0)
    assert result.J == pytest.approx(result.Jbar, rel=1e-12)
