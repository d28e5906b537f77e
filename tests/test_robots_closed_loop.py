"""The new robots in the closed loop: nominal plans, eps = 0, and the numpy oracle.

Goal tolerances (the goal is a soft terminal cost, so no plan hits it exactly):
- car_trailers, car_obstacles: final position within 0.15 m of the goal.
  Measured 0.103 m and 0.110 m: with W^x_f = 1e3 on position the last
  decimetre is cheaper to leave than to pay for in the running cost (the
  trailers must also drive 2.8 m in 4 s at |v| <= 0.8 m/s).
- quadrotor: final position within 0.05 m (measured 0.019 m) and every other
  state within 0.1 (rad, m/s, rad/s; measured at most 0.058 m/s). W^x_f is
  1e3 on all twelve states, so the terminal cost trades position against
  coming to rest level; with torques bounded to 0.05 N m and 3 s it arrives
  nearly, not exactly, at rest.
"""

import numpy as np
import pytest

from oracle import run_algorithm_1
from tlqr_drake.core.algorithms import ALGORITHMS, Replan
from tlqr_drake.diagrams.closed_loop import shared_planner, nominal_plan
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.core.scenario import load_scenario

FAST = ["car_trailers", "car_obstacles"]
ALL = FAST + [pytest.param("quadrotor", marks=pytest.mark.slow)]


def _nominal(s):
    return nominal_plan(s)


@pytest.mark.parametrize("name", FAST)
def test_planar_nominal_reaches_the_goal_within_15_cm(name):
    s = load_scenario(name)
    error = _nominal(s).states[-1, 0, :2] - s.goals[0, :2]
    assert np.linalg.norm(error) < 0.15


@pytest.mark.slow
def test_quadrotor_nominal_reaches_the_goal_nearly_at_rest():
    s = load_scenario("quadrotor")
    error = _nominal(s).states[-1, 0] - s.goals[0]
    assert np.linalg.norm(error[:3]) < 0.05
    assert np.abs(error[3:]).max() < 0.1
    # It did fly: the nominal climbs the whole 2 m.
    assert _nominal(s).states[:, 0, 2].max() > 1.9


def test_obstacle_nominal_keeps_out_of_every_ellipse():
    s = load_scenario("car_obstacles")
    positions = _nominal(s).states[:, 0, :2]
    for obstacle in s.obstacles:
        d = positions - obstacle.center
        q = np.einsum("ti,ij,tj->t", d, obstacle.matrix, d)
        assert q.min() > 1.0
    # The layout matters: it bends the nominal out of the straight corridor
    # (x in [3, 3.5]) by more than a metre.
    assert positions[:, 0].max() > 4.5


@pytest.mark.parametrize("name", ALL)
def test_zero_noise_tlqr_reproduces_the_nominal(name):
    s = load_scenario(name)
    result = simulate(s, "tlqr", 0.0, seed=3)
    np.testing.assert_allclose(result.states, result.nominal_states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.controls, result.nominal_controls, rtol=0, atol=1e-6)
    assert result.J == pytest.approx(result.Jbar, rel=1e-9)
    assert result.replan_steps == []


# One algorithm per robot: the trailers' T-LQR2 replans at this noise, the
# obstacle car's MPC-SH plans through the penalties every step, the
# quadrotor's T-LQR exercises the 12-state gains.
ORACLE_CASES = [
    ("car_trailers", "tlqr2", 0.4, 1),
    ("car_obstacles", "mpc-sh", 0.4, 5),
    pytest.param("quadrotor", "tlqr", 0.3, 5, marks=pytest.mark.slow),
]


@pytest.mark.parametrize("name, algorithm, epsilon, seed", ORACLE_CASES)
def test_diagram_matches_plain_numpy_algorithm_1(name, algorithm, epsilon, seed):
    s = load_scenario(name)
    result = simulate(s, algorithm, epsilon, seed=seed)
    oracle = run_algorithm_1(s, ALGORITHMS[algorithm], epsilon, result.noise, shared_planner(s))
    np.testing.assert_allclose(result.states, oracle.states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.controls, oracle.controls, rtol=0, atol=1e-6)
    assert result.J == pytest.approx(oracle.J, rel=1e-6)
    assert result.Jbar == pytest.approx(oracle.Jbar, rel=1e-6)
    assert result.replan_steps == oracle.replan_steps
    if ALGORITHMS[algorithm].replan != Replan.NEVER:
        assert len(result.replan_steps) > 0
    assert np.abs(result.states - result.nominal_states).max() > 0.05


def test_a_short_quadrotor_flight_matches_plain_numpy_algorithm_1():
    """The quadrotor in the default suite: 1 s to (0.3, 0.3, 0.3), T-LQR2 with 12-state gains.

    A variant of the shipped scenario (``replace``), so the first plan takes
    about a second instead of the full flight's several.
    """
    s = load_scenario("quadrotor").replace(
        horizon=10, agents=[{"start": [0.0] * 12, "goal": [0.3] * 3 + [0.0] * 9}])
    result = simulate(s, "tlqr2", 0.3, seed=2)
    oracle = run_algorithm_1(s, ALGORITHMS["tlqr2"], 0.3, result.noise, shared_planner(s))
    np.testing.assert_allclose(result.states, oracle.states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.controls, oracle.controls, rtol=0, atol=1e-6)
    assert result.J == pytest.approx(oracle.J, rel=1e-6)
    assert result.replan_steps == oracle.replan_steps
    assert result.states.shape == (11, 1, 12)
    assert np.abs(result.states - result.nominal_states).max() > 0.05
