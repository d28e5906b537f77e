"""The vectorized constrain_sequence and the guard's continuation give, bit for bit, the
numbers of the plain step-by-step loops they replace (the oracles below)."""

import numpy as np
import pytest

from tlqr_drake.core.limits import constrain, constrain_sequence
from tlqr_drake.core.planner import NominalPlanner, Plan
from tlqr_drake.core.replan_guard import continuation
from tlqr_drake.core.scenario import load_scenario


def stepwise_constrain(controls, previous, lower, upper, rate_limit):
    out = np.empty_like(controls)
    for t, u in enumerate(controls):
        previous = out[t] = constrain(u, previous, lower, upper, rate_limit)
    return out


def stepwise_continuation(s, plan, step, x, u_prev, horizon):
    """The tracking law applied step by step and agent by agent, as the controllers do."""
    states = np.empty((horizon + 1,) + x.shape)
    controls = np.empty((horizon, s.num_agents, s.model.num_inputs))
    states[0], previous = x, u_prev
    for t in range(horizon):
        k = min(step - plan.start_step + t, plan.horizon - 1)
        for j in range(s.num_agents):
            u = plan.controls[k, j] - plan.gains[k, j] @ (states[t, j] - plan.states[k, j])
            if plan.previous_gains is not None and k > 0:
                u = u - plan.previous_gains[k, j] @ (previous[j] - plan.controls[k - 1, j])
            controls[t, j] = constrain(u, previous[j], s.control_lower, s.control_upper,
                                       s.rate_limit)
            states[t + 1, j] = s.model.step(states[t, j], controls[t, j], s.parameters, s.dt)
        previous = controls[t]
    return states, controls


def random_controls(rng, scale):
    """(H, M, 2) controls near the car's bounds, some on its rate limit to rounding,
    some exact zeros of either sign, a few not finite."""
    H, M = rng.integers(0, 12), rng.integers(1, 4)
    controls = rng.standard_normal((H, M, 2)) * scale * np.array([4.0, 0.26])
    if rng.random() < 0.3:
        for t in range(1, H):
            controls[t] = controls[t - 1] + np.array([2.0, 0.1308996938995747]) * rng.choice(
                [-1.0, 1.0, 1 + 1e-12, 1 - 1e-12], size=(M, 2))
    for value, share in ((0.0, 0.1), (-0.0, 0.1), (np.nan, 0.02), (np.inf, 0.02)):
        controls[rng.random(controls.shape) < share] = value
    return controls


def test_constrain_sequence_is_the_stepwise_constrain_bit_for_bit(car):
    rng = np.random.default_rng(0)
    lower, upper = car.control_lower, car.control_upper
    rate_moved = 0
    for _ in range(3000):
        controls = random_controls(rng, rng.choice([0.1, 1.0, 3.0]))
        previous = rng.choice([0.0, -0.0, 2.0, rng.standard_normal()], size=controls.shape[1:])
        rate_limit = None if rng.random() < 0.1 else car.rate_limit
        low, up = lower, upper
        if rng.random() < 0.2:   # bounds per agent, and a readonly broadcast view
            low = lower * rng.uniform(0.5, 1.5, size=controls.shape[1:])
            up = np.broadcast_to(upper, controls.shape[1:])
        expected = stepwise_constrain(controls, previous, low, up, rate_limit)
        got = constrain_sequence(controls, previous, low, up, rate_limit)
        assert got.tobytes() == expected.tobytes()
        clipped = np.minimum(np.maximum(controls, low), up)
        rate_moved += not np.array_equal(expected, clipped, equal_nan=True)
    assert rate_moved > 500  # the rate limit's step-by-step part was exercised


def random_plan(rng, s, horizon, feedback):
    M, n, m = s.num_agents, s.model.num_states, s.model.num_inputs
    scale = 1.0 if feedback else 0.0
    return Plan(start_step=3,
                states=s.starts + 0.3 * rng.standard_normal((horizon + 1, M, n)),
                controls=rng.uniform(s.control_lower, s.control_upper, (horizon, M, m)),
                gains=scale * rng.standard_normal((horizon, M, m, n)),
                stage_costs=np.zeros(horizon + 1), cost_at_start=0.0, solve_time_s=0.0,
                solver="test",
                previous_gains=scale * rng.standard_normal((horizon, M, m, m)))


@pytest.mark.parametrize("name", ["car", "three_cars"])
@pytest.mark.parametrize("feedback", [True, False])
def test_continuation_is_the_stepwise_tracking_law_bit_for_bit(name, feedback):
    s = load_scenario(name)
    planner = NominalPlanner(s)
    rng = np.random.default_rng(1)
    for step, horizon in ((3, 12), (5, 12), (9, 6)):   # from the start, inside, past its end
        plan = random_plan(rng, s, 10, feedback)
        x = s.starts + 0.1 * rng.standard_normal(s.starts.shape)
        u_prev = rng.uniform(s.control_lower, s.control_upper, s.starts.shape[:1] + (2,))
        expected = stepwise_continuation(s, plan, step, x, u_prev, horizon)
        got = continuation(planner, plan, step, x, u_prev, horizon)
        for a, b in zip(got, expected):
            assert a.shape == b.shape and a.tobytes() == b.tobytes()
