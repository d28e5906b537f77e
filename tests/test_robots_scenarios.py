"""The new robots' scenario files: bad input names its field; the obstacle penalty by hand."""

from importlib import resources

import numpy as np
import pytest

from tlqr_drake.core import costs
from tlqr_drake.core.scenario import ScenarioError, load_scenario, parse_scenario


def _text(name: str) -> str:
    return resources.files("tlqr_drake.scenarios").joinpath(name + ".yaml").read_text()


def _edited(name: str, old: str, new: str) -> str:
    text = _text(name)
    assert text.count(old) == 1, f"{old!r} must occur once in {name}.yaml"
    return text.replace(old, new)


@pytest.mark.parametrize("name", ["car_trailers", "quadrotor", "car_obstacles"])
def test_shipped_files_load_with_their_robot_and_table_1_horizon(name):
    s = load_scenario(name)
    horizons = {"car_trailers": 40, "quadrotor": 30, "car_obstacles": 35}
    assert s.horizon == horizons[name]
    assert s.dt == 0.1
    assert s.state_weight.shape == (s.model.num_states,) * 2


def test_quadrotor_file_turns_gravity_off_and_uses_a_5_percent_trigger():
    s = load_scenario("quadrotor")
    assert dict(zip(s.model.parameter_names, s.parameters))["gravity"] == 0.0
    assert s.trigger.threshold == 0.05
    np.testing.assert_array_equal(s.control_upper, [1.5, 0.05, 0.05, 0.05])


def test_obstacle_matrix_not_positive_definite_names_the_field():
    text = _edited("car_obstacles", "matrix: [[1.0, 0.0], [0.0, 1.0]]",
                   "matrix: [[1.0, 0.0], [0.0, -0.5]]")
    with pytest.raises(ScenarioError, match=r"obstacles\.ellipsoids\[0\]\.matrix.*"
                                            r"positive definite"):
        parse_scenario(text, "bad_obstacle")


def test_semidefinite_obstacle_matrix_is_rejected_too():
    # A degenerate "ellipse" (an infinite strip) is not an obstacle.
    text = _edited("car_obstacles", "matrix: [[1.0, 0.0], [0.0, 1.0]]",
                   "matrix: [[1.0, 0.0], [0.0, 0.0]]")
    with pytest.raises(ScenarioError, match=r"obstacles\.ellipsoids\[0\]\.matrix"):
        parse_scenario(text, "strip")


@pytest.mark.parametrize("name, old, new, field", [
    ("car_trailers", "hitch_length: 0.3", "hitch_length: 0.0", "parameters.hitch_length"),
    ("car_trailers", "wheelbase: 0.58", "wheelbase: -0.58", "parameters.wheelbase"),
    ("quadrotor", "mass: 0.5", "mass: 0.0", "parameters.mass"),
    ("quadrotor", "Izz: 0.0088", "Izz: -0.0088", "parameters.Izz"),
])
def test_non_positive_length_or_mass_names_the_parameter(name, old, new, field):
    with pytest.raises(ScenarioError, match=rf"{field}: must be > 0"):
        parse_scenario(_edited(name, old, new), "bad_parameter")


def test_car_weights_on_the_quadrotor_name_the_weight_and_its_size():
    text = _edited("quadrotor",
                   "state_weight: [10, 10, 10, 1, 1, 1, 1, 1, 1, 1, 1, 1]",
                   "state_weight: [20, 20, 0, 0]")
    with pytest.raises(ScenarioError, match=r"cost\.state_weight: expected 12 diagonal"):
        parse_scenario(text, "mixed")


def test_car_start_on_the_trailer_robot_names_the_agent_field():
    text = _edited("car_trailers", "start: [0.0, 0.0, 1.0471975511965976, 0.0, 0.0, 0.0]",
                   "start: [3.0, 1.0, 0.0, 0.0]")
    with pytest.raises(ScenarioError, match=r"agents\[0\]\.start: expected 6 numbers"):
        parse_scenario(text, "mixed")


def test_car_parameters_on_the_trailer_robot_name_the_parameters():
    text = _edited("car_trailers", "  hitch_length: 0.3         # d [m], reference code default\n",
                   "")
    with pytest.raises(ScenarioError, match=r"parameters: robot 'car_trailers' takes exactly"):
        parse_scenario(text, "mixed")


def test_quadrotor_lqr_weights_of_car_size_name_the_field():
    text = _edited("quadrotor", "R: [1, 1, 1, 1]", "R: [1000, 10000]")
    with pytest.raises(ScenarioError, match=r"lqr\.R: expected 4 diagonal"):
        parse_scenario(text, "mixed")


def test_obstacle_centre_in_3d_on_the_planar_car_names_the_field():
    text = _edited("car_obstacles", "center: [3.25, 4.0]", "center: [3.25, 4.0, 1.0]")
    with pytest.raises(ScenarioError, match=r"obstacles\.ellipsoids\[0\]\.center: expected 2"):
        parse_scenario(text, "mixed")


def test_obstacle_penalty_equals_a_hand_computation():
    s = load_scenario("car_obstacles")
    p = np.array([4.0, 2.5])
    # Circle at (3.25, 4), E = I: q = 0.75^2 + 1.5^2 = 2.8125.
    # Ellipse at (1.5, 4), E = diag(1/0.8^2, 1/1.5^2): q = 2.5^2/0.64 + 1.5^2/2.25.
    q1 = 0.75 ** 2 + 1.5 ** 2
    q2 = 2.5 ** 2 / 0.64 + 1.5 ** 2 / 2.25
    expected = 1000 * (np.exp(-(q1 - 1)) + np.exp(-(q2 - 1)))
    assert costs.obstacle_penalty(p, s) == pytest.approx(expected, rel=1e-12)
    X = np.array([[4.0, 2.5, 0.3, 0.1]])
    assert costs.penalties(X, s) == pytest.approx(expected, rel=1e-12)
    # Stage cost = goal tracking + effort + penalty, all by hand.
    U = np.array([[1.0, 0.1]])
    by_hand = 20 * (0.5 ** 2 + 4.5 ** 2) + 20 * 1.0 + 200 * 0.01 + expected
    assert costs.stage_cost(X, U, s) == pytest.approx(by_hand, rel=1e-12)
    # On an ellipse's boundary its term is exactly M.
    on_boundary = np.array([3.25, 5.0])
    q2b = 1.75 ** 2 / 0.64 + 1.0 ** 2 / 2.25
    assert costs.obstacle_penalty(on_boundary, s) == pytest.approx(
        1000 * (1 + np.exp(-(q2b - 1))), rel=1e-12)


def test_obstacles_block_the_straight_path_from_start_to_goal():
    s = load_scenario("car_obstacles")
    start, goal = s.starts[0, :2], s.goals[0, :2]
    segment = start + np.linspace(0, 1, 201)[:, None] * (goal - start)
    o = s.obstacles[0]
    d = segment - o.center
    assert np.einsum("ti,ij,tj->t", d, o.matrix, d).min() < 0.01  # passes the centre
