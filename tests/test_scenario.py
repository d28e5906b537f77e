"""Scenario files: the shipped numbers, and one clear error per bad field."""

import numpy as np
import pytest

from tlqr_drake.core.scenario import ScenarioError, list_scenarios, load_scenario, parse_scenario


def test_car_scenario_has_table_1_numbers(car):
    assert car.model.name == "car" and car.horizon == 35 and car.dt == 0.1
    np.testing.assert_array_equal(car.starts, [[3, 1, 0, 0]])
    np.testing.assert_allclose(car.goals, [[3.5, 7, np.pi / 2, 0]])
    np.testing.assert_array_equal(car.state_weight, np.diag([20, 20, 0, 0]))
    np.testing.assert_array_equal(car.control_weight, np.diag([20, 200]))
    np.testing.assert_array_equal(car.terminal_weight, 1e3 * np.diag([7, 7, 10, 1]))
    np.testing.assert_allclose(car.control_upper, [4, np.pi / 12])
    np.testing.assert_allclose(car.rate_limit, [2, np.pi / 24])
    np.testing.assert_array_equal(car.lqr_R, 100 * np.diag([10, 100]))
    np.testing.assert_array_equal(car.lqr_Qf, 100 * np.diag([150, 150, 30, 30]))
    assert car.trigger.threshold == 0.02 and car.control_horizon == 7
    assert car.parameters.tolist() == [0.5]
    assert "car" in list_scenarios()


def _car_text(car, old, new):
    assert old in car.text, old
    return car.text.replace(old, new)


@pytest.mark.parametrize("old, new, message", [
    ("dt: 0.1", "dt: 0.1\nwheels: 4", r"\['wheels'\] were unknown"),
    ("state_weight: [20, 20, 0, 0]", "state_weight: [20, 20, 0]",
     r"cost.state_weight: expected 4 diagonal entries or a 4x4 matrix, got shape \(3,\)"),
    ("state_weight: [20, 20, 0, 0]", "state_weight: [20, -20, 0, 0]",
     "cost.state_weight: must be positive semidefinite"),
    ("control_weight: [20, 200]", "control_weight: [20, 0]",
     "cost.control_weight: must be positive definite"),
    ("R: [1000, 10000]", "R: [[1000, 0], [0, -1]]", "lqr.R: must be positive definite"),
    ("Qf: [15000, 15000, 3000, 3000]", "Qf: [[1, 2], [2, 1]]", "lqr.Qf: expected 4"),
    ("control_lower: [-4.0,", "control_lower: [5.0,", r"control_lower\[0\] \(v\): 5.0 exceeds"),
    ("horizon: 35", "horizon: 0", "horizon: must be >= 1"),
    ("control_horizon: 7 ", "control_horizon: 0 ", "control_horizon: must be >= 1"),
    ("wheelbase: 0.5", "wheelbase: -0.5", r"parameters.wheelbase: must be > 0"),
    ("wheelbase: 0.5", "mass: 1.0", r"parameters: robot 'car' takes exactly \['wheelbase'\]"),
    ("robot: car", "robot: boat", "robot: unknown model 'boat'"),
    ("threshold: 0.02", "threshold: -0.02",
     "trigger.threshold: rule 'spliced' takes a relative cost deviation >= 0"),
    ("criterion: two_sided", "criterion: sideways", "trigger.criterion"),
    ("start: [3.0, 1.0, 0.0, 0.0]", "start: [3.0, 1.0]", r"agents\[0\].start: expected 4"),
])
def test_bad_fields_give_one_error_naming_the_field(car, old, new, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(_car_text(car, old, new), "edited")


def test_duplicate_starts_and_empty_teams_are_rejected(car):
    two = _car_text(car, "agents:\n", "agents:\n  - start: [3.0, 1.0, 0.5, 0.0]\n"
                                      "    goal: [1.0, 1.0, 0.0, 0.0]\n")
    with pytest.raises(ScenarioError, match=r"agents\[1\].start: same position as agents\[0\]"):
        parse_scenario(two)
    lines = [line for line in car.text.splitlines()
             if not line.startswith(("  - start", "    goal"))]
    with pytest.raises(ScenarioError, match="agents: a team needs at least one agent"):
        parse_scenario("\n".join(lines).replace("agents:", "agents: []"))


def test_unknown_scenario_names_the_shipped_ones():
    with pytest.raises(ScenarioError, match=r"unknown scenario 'truck'; shipped: \[.*'car'"):
        load_scenario("truck")


def test_same_text_gives_the_same_scenario_object(car):
    assert parse_scenario(car.text, "car") is load_scenario("car")
    assert len(car.hash) == 64


@pytest.mark.parametrize("old, new, message", [
    ("dt: 0.1\n", "", "dt: missing"),
    ("dt: 0.1", "dt: .inf", "dt: must be > 0 seconds and finite"),
    ("Q: [10, 10, 100, 100]", "Q: [10, .nan, 100, 100]", r"lqr.Q: entries must be finite"),
    ("wheelbase: 0.5", "wheelbase: .inf", "parameters.wheelbase: must be finite"),
    ("threshold: 0.02", "threshold: .nan",
     "trigger.threshold: rule 'spliced' takes a relative cost deviation >= 0"),
    ("goal: [3.5, 7.0, 1.5707963267948966, 0.0]", "goal: [3.0, 1.0, 0.0, 0.0]",
     "every agent starts at its goal"),
    ("robot: car", "robot: car\nsolvers:\n  initial:\n    solver: ipopt\n"
                   "    options: {no_such_option: 1}",
     "solvers.initial.options: ipopt refuses them: Error setting IPOPT integer option "
     "no_such_option=1"),
])
def test_load_time_checks_name_the_field(car, old, new, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(_car_text(car, old, new), "edited")


def test_size_limits_apply_to_loaded_files_and_can_be_raised(car, tmp_path):
    from tlqr_drake.core.size_limits import SizeLimits
    path = tmp_path / "long.yaml"
    path.write_text(_car_text(car, "horizon: 35", "horizon: 12000"))
    with pytest.raises(ScenarioError, match=r"horizon: 12000 steps exceeds the limit 10000 "
                                            r"\(raise it with --limit horizon=N\)"):
        load_scenario(path)
    assert load_scenario(path, limits=SizeLimits().raised("horizon=12000")).horizon == 12000


def test_the_expanded_size_counts_aliases_like_the_loaded_document():
    import yaml
    from tlqr_drake.core.yaml_checks import expanded_size

    text = "a: &r [1, 2, 3]\nb: [*r, *r, {c: *r}]\nd: 4\n"

    def leaves(value):   # the oracle: count what PyYAML actually builds
        if isinstance(value, dict):
            return sum(1 + leaves(v) for v in value.values())
        if isinstance(value, list):
            return sum(leaves(v) for v in value)
        return 1

    assert expanded_size(text) == leaves(yaml.safe_load(text)) == 17
