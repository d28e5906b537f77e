"""The SQP's first iterate: the guess rolled out under the LQR law that tracks it."""

import functools

import numpy as np
import pytest

from tlqr_drake.core.gains import linearize, riccati_gains
from tlqr_drake.core.limits import constrain, constrain_sequence
from tlqr_drake.core.planner import NominalPlanner, rollout, shifted_guess
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.core.tracked_guess import tracked_control, tracked_rollout


@functools.cache
def nominal_of(name):
    scenario = load_scenario(name)
    return scenario, NominalPlanner(scenario).nominal(feedback=False)


def perturbed_guess(name, seed):
    """A shifted nominal from a state the noise moved, as a replan sees it."""
    scenario, nominal = nominal_of(name)
    rng = np.random.default_rng(seed)
    x = nominal.states[3] + 0.05 * rng.standard_normal(nominal.states[3].shape)
    states, controls = shifted_guess(nominal, 3, x, scenario.horizon - 3)
    return x, nominal.controls[2], states, controls


@pytest.mark.parametrize("name", ["car", "three_cars", "quadrotor"])
def test_tracked_rollout_is_the_per_agent_lqr_law_stepped_one_by_one(name):
    # Oracle: per agent, LQR gains under the planning cost's weights on one autodiff
    # linearization a step, the law applied and constrained step by step.
    s = nominal_of(name)[0]
    x, u_prev, guess_states, guess_controls = perturbed_guess(name, seed=1)
    states, controls = tracked_rollout(s, x, u_prev, guess_states, guess_controls)
    gains = np.empty(guess_controls.shape + (s.model.num_states,))
    for j in range(s.num_agents):
        pairs = [linearize(s, guess_states[t, j], guess_controls[t, j])
                 for t in range(len(guess_controls))]
        gains[:, j] = riccati_gains(np.array([A for A, _ in pairs]),
                                    np.array([B for _, B in pairs]), s.state_weight,
                                    s.control_weight, s.terminal_weight)
    expected_x, expected_u, previous = [x], [], u_prev
    for t in range(len(guess_controls)):
        u = np.array([constrain(guess_controls[t, j] - gains[t, j] @ (expected_x[t][j]
                                                                       - guess_states[t, j]),
                                previous[j], s.control_lower, s.control_upper, s.rate_limit)
                      for j in range(s.num_agents)])
        expected_u.append(u)
        expected_x.append(np.array([s.model.step(expected_x[t][j], u[j], s.parameters, s.dt)
                                    for j in range(s.num_agents)]))
        previous = u
    np.testing.assert_allclose(controls, np.array(expected_u), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(states, np.array(expected_x), rtol=1e-9, atol=1e-9)


def test_a_guess_that_is_its_own_rollout_comes_back_unchanged(car):
    held = np.tile(np.array([[1.0, 0.05]]), (car.horizon, 1, 1))
    rolled = rollout(car, car.starts, held)
    states, controls = tracked_rollout(car, car.starts, held[0], rolled, held)
    np.testing.assert_array_equal(controls, held)
    np.testing.assert_array_equal(states, rolled)


@pytest.mark.parametrize("name", ["car", "quadrotor"])
def test_the_tracked_first_iterate_costs_less_than_the_open_loop_rollout(name):
    # Measured: 10-85% less across car, three cars and quadrotor guesses.
    s = nominal_of(name)[0]
    planner = NominalPlanner(s)
    for seed in range(3):
        x, u_prev, guess_states, guess_controls = perturbed_guess(name, seed)
        tracked = tracked_rollout(s, x, u_prev, guess_states, guess_controls)
        open_controls = constrain_sequence(guess_controls, u_prev, s.control_lower,
                                           s.control_upper, s.rate_limit)
        open_loop = rollout(s, x, open_controls), open_controls
        assert planner.objective(3, *tracked) < 0.95 * planner.objective(3, *open_loop)


def test_the_compiled_law_clips_bit_for_bit_as_constrain_does():
    # NaN, signed zeros, infinite bounds and ties included: constrain's result bit for
    # bit, with and without a rate limit; the feedback term against numpy's product.
    rng = np.random.default_rng(4)
    special = np.array([np.nan, 0.0, -0.0, np.inf, -np.inf, 1.0, -1.0])
    M, m, n = 2, 3, 4
    for trial in range(3000):
        u, previous = rng.standard_normal((2, M, m))
        u.flat[rng.integers(M * m)] = rng.choice(special)
        previous.flat[rng.integers(M * m)] = rng.choice(special)
        lower, upper = -np.abs(rng.standard_normal(m)), np.abs(rng.standard_normal(m))
        lower[0], upper[1] = rng.choice([-np.inf, 0.0, -0.0]), rng.choice([np.inf, 0.0])
        u[0, 2], lower[2] = rng.choice([0.0, -0.0]), rng.choice([0.0, -0.0])
        rate = np.abs(rng.standard_normal(m)) if trial % 2 else None
        out = np.empty((M, m))
        tracked_control(np.zeros((M, m, n)), np.zeros((M, n)), np.zeros((M, n)), u, previous,
                        lower, upper, np.zeros(0) if rate is None else rate, out)
        expected = constrain(u, previous, lower, upper, rate)
        assert out.tobytes() == expected.tobytes(), (u, previous, lower, upper, rate)
    gain, x, x_ref = rng.standard_normal((M, m, n)), *rng.standard_normal((2, M, n))
    u_ref = rng.standard_normal((M, m))
    wide = np.full(m, 1e9)
    tracked_control(gain, x, x_ref, u_ref, u_ref, -wide, wide, np.zeros(0), out)
    np.testing.assert_allclose(out, u_ref - np.einsum("jik,jk->ji", gain, x - x_ref),
                               rtol=1e-14, atol=1e-14)
