"""M = 1 through the team file gives exactly the single car's numbers.

The one-agent team is three_cars.yaml (inter-agent penalty on, M = 1000,
r = 1 m) with its agents replaced by car.yaml's one agent: with no pair to
penalize it must be the same problem and the same runs, bit for bit.
"""

import numpy as np
import pytest

from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.core.scenario import load_scenario, parse_scenario

TIMING_KEYS = {"scenario", "planning_time_s", "planning_time_per_step", "wall_time_s",
               "initial_plan_time_s"}


@pytest.fixture(scope="module")
def one_agent_team(car):
    team_text = load_scenario("three_cars").text
    car_text = car.text
    head, rest = team_text.split("agents:\n", 1)
    car_agents = car_text[car_text.index("agents:\n"):car_text.index("control_lower:")]
    # The team file's solvers: section (SNOPT replans) is not the problem: drop it.
    body = rest[rest.index("control_lower:"):]
    text = head + car_agents + (body[:body.index("\nsolvers:")] + "\n"
                                if "\nsolvers:" in body else body)
    return parse_scenario(text, name="one_agent_team")


def test_the_one_agent_team_differs_from_car_only_in_the_penalty(car, one_agent_team):
    assert one_agent_team.text != car.text
    assert one_agent_team.num_agents == car.num_agents == 1
    assert (one_agent_team.interagent_scale, car.interagent_scale) == (1000.0, 0.0)
    np.testing.assert_array_equal(one_agent_team.starts, car.starts)
    np.testing.assert_array_equal(one_agent_team.goals, car.goals)


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_one_agent_team_runs_are_identical_to_the_single_car(car, one_agent_team, name):
    team = simulate(one_agent_team, name, 0.3, seed=5)
    single = simulate(car, name, 0.3, seed=5)
    np.testing.assert_array_equal(team.noise, single.noise)
    np.testing.assert_array_equal(team.nominal_states, single.nominal_states)
    np.testing.assert_array_equal(team.states, single.states)
    np.testing.assert_array_equal(team.controls, single.controls)
    np.testing.assert_array_equal(team.stage_costs, single.stage_costs)
    assert team.J == single.J and team.Jbar == single.Jbar
    assert team.replan_steps == single.replan_steps
    team_metrics = {k: v for k, v in team.metrics().items() if k not in TIMING_KEYS}
    single_metrics = {k: v for k, v in single.metrics().items() if k not in TIMING_KEYS}
    assert team_metrics == single_metrics
    # One agent: no team columns (nothing to communicate with or collide into).
    assert "communication_rounds" not in team_metrics
