"""Predicted cost statistics against closed forms and Monte Carlo."""

import json

import numpy as np
import pytest

from tlqr_drake.cli import main
from tlqr_drake.core.cost_to_go import block_diagonal, evaluate_gains, expand, expand_functions
from tlqr_drake.core.predict import Slack, predict, predict_moments
from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.diagrams.simulate import simulate


def _linear_quadratic():
    rng = np.random.default_rng(1)
    n, m, H = 3, 2, 10
    A = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = 0.5 * rng.standard_normal((n, m))
    W, R, Wf = np.diag([1.0, 2.0, 0.5]), np.diag([0.3, 0.7]), np.diag([5.0, 4.0, 3.0])
    goal = np.array([1.0, -1.0, 0.5])
    controls = rng.standard_normal((H, m))
    states = [np.array([0.2, 0.1, -0.3])]
    for u in controls:
        states.append(A @ states[-1] + B @ u)
    gains = 0.3 * rng.standard_normal((H, m, n))
    local = expand_functions(lambda x, u: A @ x + B @ u,
                             lambda x, u: (x - goal) @ W @ (x - goal) + u @ R @ u,
                             lambda x: (x - goal) @ Wf @ (x - goal), np.array(states), controls)
    return A, B, W, R, Wf, goal, np.array(states), controls, gains, local


def test_linear_quadratic_mean_and_covariance_equal_the_closed_form():
    A, B, W, R, Wf, goal, states, controls, gains, local = _linear_quadratic()
    u_max, eps = np.array([2.0, 0.5]), 0.3
    p = predict_moments(local, gains, u_max, eps)
    # E[J] = Jbar + sum_t tr((W + L'RL) Sigma_t) + tr(Wf Sigma_T), Sigma from the Lyapunov recursion.
    Sigma, expected = np.zeros((3, 3)), local.c.sum()
    for t in range(len(controls)):
        expected += np.trace((W + gains[t].T @ R @ gains[t]) @ Sigma)
        np.testing.assert_allclose(p.covariances[t], Sigma, atol=1e-14)
        closed = A - B @ gains[t]
        Sigma = closed @ Sigma @ closed.T + eps ** 2 * B @ np.diag(u_max ** 2) @ B.T
    expected += np.trace(Wf @ Sigma)
    assert p.expected_cost == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(p.mean_states, states, atol=1e-14)  # no curvature, no shift


def test_linear_quadratic_std_equals_monte_carlo():
    A, B, W, R, Wf, goal, states, controls, gains, local = _linear_quadratic()
    u_max, eps = np.array([2.0, 0.5]), 0.3
    p = predict_moments(local, gains, u_max, eps)
    samples = 200_000
    rng = np.random.default_rng(7)
    x = np.repeat(states[0][:, None], samples, axis=1)
    J = np.zeros(samples)
    for t in range(len(controls)):
        u = controls[t][:, None] - gains[t] @ (x - states[t][:, None])
        e = x - goal[:, None]
        J += np.einsum("is,ij,js->s", e, W, e) + np.einsum("is,ij,js->s", u, R, u)
        x = A @ x + B @ (u + eps * u_max[:, None] * rng.standard_normal((2, samples)))
    e = x - goal[:, None]
    J += np.einsum("is,ij,js->s", e, Wf, e)
    standard_error = J.std() / np.sqrt(samples)
    assert abs(J.mean() - p.expected_cost) < 4 * standard_error
    assert p.cost_std == pytest.approx(J.std(), rel=0.01)


# A scalar linear system whose nominal rides its lower bound (steps 0-3), or its
# rate limit (steps 0-2, then turns freely), tracked with a constant gain.
SCALAR_A, SCALAR_B, SCALAR_H, LOWER, UPPER, RATE, GAIN = 1.0, 0.5, 10, -1.0, 1.0, 0.3, 0.8
SCALAR_NOMINALS = {"bound": [-1, -1, -1, -1, -0.6, -0.3, -0.2, -0.1, -0.05, 0.0],
                   "rate": [-0.3, -0.6, -0.9, -0.8, -0.6, -0.3, -0.2, -0.1, -0.05, 0.0]}


def _scalar_monte_carlo(controls, states, rate_limited, eps, samples=200_000):
    rng = np.random.default_rng(11)
    x, previous, J = np.full(samples, states[0]), np.zeros(samples), np.zeros(samples)
    for t, u_bar in enumerate(controls):
        low, high = LOWER, UPPER
        if rate_limited:
            low, high = np.maximum(LOWER, previous - RATE), np.minimum(UPPER, previous + RATE)
        u = np.clip(u_bar - GAIN * (x - states[t]), low, high)
        J += x ** 2 + 0.1 * u ** 2
        x = SCALAR_A * x + SCALAR_B * (u + eps * rng.standard_normal(samples))
        previous = u
    J += 5 * x ** 2
    return J.mean(), J.std() / np.sqrt(samples)


@pytest.mark.parametrize("case", ["bound", "rate"])
def test_clipped_feedback_at_a_bound_or_rate_limit_equals_monte_carlo(case):
    controls = np.array(SCALAR_NOMINALS[case], dtype=float)
    states = [3.0]
    for u in controls:
        states.append(SCALAR_A * states[-1] + SCALAR_B * u)
    local = expand_functions(lambda x, u: np.array([SCALAR_A * x[0] + SCALAR_B * u[0]]),
                             lambda x, u: x[0] ** 2 + 0.1 * u[0] ** 2,
                             lambda x: 5 * x[0] ** 2, np.array(states)[:, None],
                             controls[:, None])
    far = np.full((SCALAR_H, 1), np.inf)
    rate_up = rate_down = far
    if case == "rate":
        steps = np.diff(np.r_[0.0, controls])[:, None]
        rate_up, rate_down = RATE - steps, np.where(RATE + steps < 1e-9, 0.0, RATE + steps)
    slack = Slack(UPPER - controls[:, None], np.where(controls < LOWER + 1e-9, 0.0,
                                                      controls - LOWER)[:, None],
                  rate_up, rate_down)
    assert (np.concatenate([slack.lower, slack.rate_down]) == 0).sum() == (4 if case == "bound"
                                                                           else 3)
    gains = np.full((SCALAR_H, 1, 1), GAIN)
    for eps in (0.05, 0.2):
        mean, error = _scalar_monte_carlo(controls, states, case == "rate", eps)
        predicted = predict_moments(local, gains, np.array([1.0]), eps, slack).expected_cost
        unclipped = predict_moments(local, gains, np.array([1.0]), eps).expected_cost
        assert abs(predicted - mean) < 3 * error
        assert mean - unclipped > 30 * error  # the one-sided O(eps) term is real


def test_expected_cost_equals_the_backward_cost_to_go_recursion(car):
    # Two derivations, one number: forward along the sensitivities, and
    # backward as sum_t eps^2/2 tr(N (B'P_{t+1}B + G_{t+1} f_uu)).
    plan = nominal_plan(car)
    local = expand(car, plan.states, plan.controls)
    gains = block_diagonal(plan.gains)
    eps = 0.2
    p = predict_moments(local, gains, car.noise_scale, eps)
    ctg = evaluate_gains(local, gains)
    N = eps ** 2 * np.diag(car.noise_scale ** 2)
    n = local.num_states
    backward = local.c.sum()
    for t in range(local.horizon):
        B = local.f_z[t][:, n:]
        f_uu = local.f_zz[t][:, n:, n:]
        backward += 0.5 * np.trace(N @ (B.T @ ctg.hessian[t + 1] @ B
                                        + np.einsum("i,ijk->jk", ctg.gradient[t + 1], f_uu)))
    assert p.expected_cost == pytest.approx(backward, rel=1e-12)


def test_car_at_small_noise_agrees_with_monte_carlo(car):
    runs, eps = 80, 0.01
    prediction = predict(car, "tpfc", [eps], nominal_plan(car))[0]
    ratios = np.array([simulate(car, "tpfc", eps, seed).J for seed in range(runs)])
    ratios /= prediction.nominal_cost
    half_width = 1.96 * ratios.std(ddof=1) / np.sqrt(runs)
    assert abs(ratios.mean() - prediction.expected_cost_ratio) < half_width
    assert prediction.cost_ratio_std == pytest.approx(ratios.std(ddof=1), rel=0.25)


def test_cli_json_is_one_object_per_epsilon(car, capsys):
    assert main(["predict", "--scenario", "car", "--algorithm", "tlqr",
                 "--epsilons", "0,0.1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [o["epsilon"] for o in out] == [0.0, 0.1]
    assert out[0]["expected_cost_ratio"] == 1.0 and out[0]["cost_ratio_std"] == 0.0
    library = predict(car, "tlqr", [0.1], nominal_plan(car))[0]
    assert out[1]["expected_cost_ratio"] == pytest.approx(library.expected_cost_ratio)
    assert out[1]["cost_ratio_std"] == pytest.approx(library.cost_ratio_std)
    assert np.array(out[1]["state_covariances"]).shape == (36, 4, 4)


@pytest.mark.parametrize("argv, field", [
    (["--scenario", "nowhere"], "scenario"),
    (["--epsilons", "0.1,-2"], "--epsilons"),
    (["--epsilons", "nan"], "--epsilons"),
    (["--algorithm", "mpc"], "--algorithm"),
])
def test_cli_bad_input_is_one_error_naming_the_field(argv, field, capsys):
    try:
        code = main(["predict"] + argv)
    except SystemExit as exit_:
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err
