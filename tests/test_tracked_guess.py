"""The SQP's first iterate: the guess rolled out under the LQR law that tracks it."""

import functools

import numpy as np
import pytest

from tlqr_drake.core.gains import linearize, riccati_gains
from tlqr_drake.core.limits import constrain, constrain_sequence
from tlqr_drake.core.planner import NominalPlanner, rollout, shifted_guess
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.core.tracked_guess import tracked_rollout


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
