"""Runs that went wrong are not ``ok``: the divergence rule and the state-bound metrics."""

import numpy as np
import pytest

from tlqr_drake.core.metrics import state_bound_excess, state_bound_violations
from tlqr_drake.core.run_status import judge_run
from tlqr_drake.core.scenario import ScenarioError


def test_the_issues_659_is_diverged_and_15_is_ok(car):
    assert car.divergence_ratio == 100.0 and car.state_bound_margin == 0.5
    assert judge_run({"J": 6590.0, "cost_ratio": 659.0}, car) == (
        "diverged", "J/Jbar = 659 exceeds divergence_ratio = 100")
    assert judge_run({"J": 158.0, "cost_ratio": 15.8}, car) == ("ok", None)
    assert judge_run({"J": float("nan"), "cost_ratio": float("nan")}, car) == (
        "diverged", "cost not finite (J = nan, J/Jbar = nan)")
    lenient = car.replace(divergence_ratio=1000.0)
    assert judge_run({"J": 6590.0, "cost_ratio": 659.0}, lenient) == ("ok", None)


def test_a_state_far_outside_its_bounds_is_diverged(car):
    boxed = car.replace(state_lower=[0.0, 0.0, -10, -10], state_upper=[10.0, 10.0, 10, 10])
    assert judge_run({"J": 1.0, "cost_ratio": 1.2, "state_bound_excess": 0.4}, boxed) == (
        "ok", None)
    assert judge_run({"J": 1.0, "cost_ratio": 1.2, "state_bound_excess": 0.75}, boxed) == (
        "diverged", "a state left the state bounds by 0.75 of the box width "
                    "(state_bound_margin = 0.5)")


def test_state_bound_metrics_against_explicit_loops():
    rng = np.random.default_rng(0)
    states = rng.normal(scale=2.0, size=(30, 2, 3))
    lower, upper = np.array([-1.0, -np.inf, 0.5]), np.array([1.0, 2.0, np.inf])
    count, worst = 0, 0.0
    for t in range(30):
        for j in range(2):
            outside = False
            for i in range(3):
                x = states[t, j, i]
                width = upper[i] - lower[i]
                scale = width if np.isfinite(width) else max(
                    1.0, abs(lower[i] if np.isfinite(lower[i]) else upper[i]))
                excess = max(lower[i] - x, x - upper[i], 0.0) / scale
                outside |= excess > 0
                worst = max(worst, excess)
            count += outside       # (step, agent) pairs outside the box
    assert state_bound_violations(states, lower, upper) == count > 0
    assert state_bound_excess(states, lower, upper) == pytest.approx(worst, rel=1e-12)
    unbounded = np.full(3, np.inf)
    assert state_bound_excess(states, -unbounded, unbounded) == 0.0


@pytest.mark.parametrize("changes, message", [
    ({"divergence_ratio": 1.0}, "divergence_ratio: must be > 1"),
    ({"state_bound_margin": -0.1}, "state_bound_margin: must be >= 0"),
    ({"state_lower": [0, 0]}, "state_lower: expected 4 numbers"),
    ({"state_upper": [1, 1, 1, 1], "state_lower": [2, 0, 0, 0]},
     "state_lower[0] (x): 2.0 is not below state_upper[0] = 1.0"),
    ({"state_upper": [2.0, 100, 100, 100]}, "agents[0].start[0] (x): 3.0 is outside"),
    ({"u_ref": [1.0]}, "u_ref: expected 2 numbers"),
])
def test_bad_bounds_and_references_name_the_field(car, changes, message):
    with pytest.raises(ScenarioError) as caught:
        car.replace(**changes)
    assert message in str(caught.value)
