"""The second-order cost-to-go recursion against finite differences of rollouts."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from tlqr_drake.core.cost_to_go import (block_diagonal, evaluate_gains, expand,
                                        plan_cost_to_go)
from tlqr_drake.core.gains import linearize
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.diagrams.closed_loop import first_plan, nominal_plan

from oracle import _cost as oracle_cost


def _closed_loop_cost(scenario, plan, gains, t, x, previous_gains=None, previous=None):
    """Cost from step t on of the unconstrained law u = ubar - L (x - xbar) - K du_{k-1},
    by loops; ``previous`` is u_{t-1} (None: on its plan)."""
    M, n = scenario.num_agents, scenario.model.num_states
    X = np.array(x, dtype=float).reshape(M, n)
    last = plan.controls[t - 1] if previous is None else np.asarray(previous, float)
    total = 0.0
    for k in range(t, scenario.horizon):
        U = np.array([plan.controls[k, j] - gains[k, j] @ (X[j] - plan.states[k, j])
                      for j in range(M)])
        if previous_gains is not None:
            U = U - np.array([previous_gains[k, j] @ (last[j] - plan.controls[k - 1, j])
                              for j in range(M)])
        last = U
        total += oracle_cost(scenario, X, U)
        X = np.array([scenario.model.step(X[j], U[j], scenario.parameters, scenario.dt)
                      for j in range(M)])
    return total + oracle_cost(scenario, X)


def _finite_differences(f, x0, h_gradient=1e-5, h_hessian=3e-4):
    N = len(x0)
    basis = np.eye(N)
    gradient = np.array([(f(x0 + h_gradient * e) - f(x0 - h_gradient * e)) / (2 * h_gradient)
                         for e in basis])
    h = h_hessian
    hessian = np.array([[(f(x0 + h * (a + b)) - f(x0 + h * (a - b)) - f(x0 - h * (a - b))
                          + f(x0 - h * (a + b))) / (4 * h * h) for b in basis] for a in basis])
    return gradient, hessian


@pytest.mark.parametrize("name, steps", [("car_obstacles", (0, 17, 34)),
                                         ("three_cars", (28,))])
@pytest.mark.parametrize("feedback", ["lqr", "open_loop"])
def test_gradient_and_hessian_equal_finite_differences_of_rollouts(name, steps, feedback):
    scenario = load_scenario(name)
    plan = nominal_plan(scenario)
    gains = plan.gains if feedback == "lqr" else np.zeros_like(plan.gains)
    ctg = plan_cost_to_go(scenario, plan.states, plan.controls, gains)
    for t in steps:
        x0 = plan.states[t].ravel()
        cost = lambda x: _closed_loop_cost(scenario, plan, gains, t, x)  # noqa: E731
        gradient, hessian = _finite_differences(cost, x0)
        assert ctg.value[t] == pytest.approx(cost(x0), rel=1e-12)
        np.testing.assert_allclose(ctg.gradient[t], gradient, rtol=0,
                                   atol=1e-6 * np.abs(gradient).max())
        np.testing.assert_allclose(ctg.hessian[t], hessian, rtol=0,
                                   atol=1e-4 * np.abs(hessian).max())


def test_tpfc_law_cost_to_go_equals_finite_differences_of_its_rollouts(car):
    # T-PFC's steering follows the previous control on the rate-tied steps 10-12
    # (K = -1 there); the cost-to-go of the law must carry that, both in x_t
    # and in the previous control u_{t-1}.
    plan = first_plan(car, car.horizon, "tpfc")
    assert np.any(plan.previous_gains[10:13] != 0.0)
    ctg = plan_cost_to_go(car, plan.states, plan.controls, plan.gains, plan.previous_gains)
    held = plan_cost_to_go(car, plan.states, plan.controls, plan.gains)
    for t in (5, 10):
        x0 = plan.states[t].ravel()
        cost = lambda x: _closed_loop_cost(car, plan, plan.gains, t, x,  # noqa: E731
                                           plan.previous_gains)
        # The rate-tied steps make the rollout stiff: a smaller step keeps the
        # Hessian's truncation error (which falls as h^2) inside the tolerance.
        gradient, hessian = _finite_differences(cost, x0, h_hessian=3e-5)
        assert ctg.value[t] == pytest.approx(cost(x0), rel=1e-12)
        np.testing.assert_allclose(ctg.gradient[t], gradient, rtol=0,
                                   atol=1e-6 * np.abs(gradient).max())
        np.testing.assert_allclose(ctg.hessian[t], hessian, rtol=0,
                                   atol=1e-4 * np.abs(hessian).max())
        u0 = plan.controls[t - 1].ravel()
        in_previous = lambda u: _closed_loop_cost(  # noqa: E731
            car, plan, plan.gains, t, x0, plan.previous_gains, u.reshape(1, -1))
        previous_gradient = _finite_differences(in_previous, u0)[0]
        np.testing.assert_allclose(ctg.previous_control_gradient[t], previous_gradient,
                                   rtol=0, atol=1e-6 * np.abs(gradient).max())
    # Without the previous-control term the recursion holds the tied controls,
    # another law: from step 5 the free steering of step 9 moves the tied ones
    # after it (another Hessian); from step 10 the previous control moves them.
    assert np.abs(held.hessian[5] - ctg.hessian[5]).max() > 1e-2 * np.abs(ctg.hessian[5]).max()
    assert np.abs(previous_gradient).max() > 1e-2 * np.abs(gradient).max()


def test_prediction_error_is_third_order_in_the_deviation(car):
    plan = nominal_plan(car)
    ctg = plan_cost_to_go(car, plan.states, plan.controls, plan.gains)
    direction = np.array([0.3, -0.2, 0.1, 0.05])
    errors = []
    for scale in (0.1, 0.05):
        x = plan.states[5, 0] + scale * direction
        errors.append(abs(ctg(5, x) - _closed_loop_cost(car, plan, plan.gains, 5, x)))
    assert errors[0] / errors[1] == pytest.approx(8.0, rel=0.1)


def test_dynamics_derivatives_equal_autodiff_and_its_finite_differences():
    # Any points will do: a random 3-step trajectory, tilted and spinning.
    scenario = load_scenario("quadrotor")
    n, m = scenario.model.num_states, scenario.model.num_inputs
    rng = np.random.default_rng(3)
    states = 0.5 * rng.standard_normal((4, 1, n))
    controls = rng.uniform(0.0, 1.0, (3, 1, m))
    local = expand(scenario, states, controls)

    def jacobian(z):
        z = InitializeAutoDiff(z)[:, 0]
        return ExtractGradient(np.asarray(scenario.model.step(
            z[:n], z[n:], scenario.parameters, scenario.dt)))

    for t in range(3):
        A, B = linearize(scenario, states[t, 0], controls[t, 0])
        np.testing.assert_allclose(local.f_z[t], np.hstack([A, B]), rtol=1e-13, atol=1e-13)
        z0 = np.concatenate([states[t, 0], controls[t, 0]])
        h = 1e-6
        # d/dz_k of the Jacobian's entry (i, j) is the Hessian entry (i, j, k).
        numeric = np.array([(jacobian(z0 + h * e) - jacobian(z0 - h * e)) / (2 * h)
                            for e in np.eye(len(z0))]).transpose(1, 2, 0)
        np.testing.assert_allclose(local.f_zz[t], numeric, rtol=0, atol=1e-7)


def test_team_agent_blocks_are_each_agents_own_problem():
    scenario = load_scenario("three_cars")
    plan = nominal_plan(scenario)
    local = expand(scenario, plan.states, plan.controls)
    n, m = scenario.model.num_states, scenario.model.num_inputs
    agent = local.restricted(np.arange(n, 2 * n), np.arange(m, 2 * m))
    # Agent 1 alone, the others held on their plans: its cost-to-go Hessian is
    # the joint one's diagonal block when only agent 1 has gains.
    gains = np.zeros_like(plan.gains)
    gains[:, 1] = plan.gains[:, 1]
    joint = evaluate_gains(local, block_diagonal(gains))
    alone = evaluate_gains(agent, gains[:, 1])
    np.testing.assert_allclose(alone.hessian, joint.hessian[:, n:2 * n, n:2 * n],
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(alone.gradient, joint.gradient[:, n:2 * n],
                               rtol=1e-12, atol=1e-9)
