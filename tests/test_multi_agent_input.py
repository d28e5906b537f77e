"""Bad team input fails at parse time with a ScenarioError naming the field.

The schema expresses a team as a list of start/goal pairs, so mismatched
start and goal counts show up as an agent missing its goal (or its start).
"""

import pytest

from tlqr_drake.core.scenario import ScenarioError, load_scenario, parse_scenario


def _team_text(agents_block: str) -> str:
    """three_cars.yaml with its ``agents:`` block replaced."""
    text = load_scenario("three_cars").text
    head, rest = text.split("agents:\n", 1)
    return head + agents_block + rest[rest.index("control_lower:"):]


def _error(agents_block: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_team_text(agents_block), name="bad_team")
    return str(info.value)


def test_the_unmodified_team_parses_with_three_agents():
    scenario = parse_scenario(_team_text(
        "agents:\n"
        "  - start: [3.0, 1.0, 1.5707963267948966, 0.0]\n    goal: [3.5, 7.0, 0.0, 0.0]\n"
        "  - start: [5.0, 1.0, 0.0, 0.0]\n    goal: [2.0, 8.0, 0.0, 0.0]\n"
        "  - start: [6.0, 8.0, 0.0, 0.0]\n    goal: [8.0, 1.5, 0.0, 0.0]\n"))
    assert scenario.num_agents == 3
    assert scenario.starts.shape == scenario.goals.shape == (3, 4)


def test_an_agent_missing_its_goal_is_named():
    message = _error("agents:\n"
                     "  - start: [3.0, 1.0, 0.0, 0.0]\n    goal: [3.5, 7.0, 0.0, 0.0]\n"
                     "  - start: [5.0, 1.0, 0.0, 0.0]\n")
    assert message == "agents[1].goal: missing; expected 4 numbers"


def test_an_agent_missing_its_start_is_named():
    message = _error("agents:\n  - goal: [3.5, 7.0, 0.0, 0.0]\n")
    assert message.startswith("agents[0].start:")


def test_a_separate_goals_list_is_an_unknown_field():
    message = _error("agents:\n  - start: [3.0, 1.0, 0.0, 0.0]\n    goal: [3.5, 7.0, 0.0, 0.0]\n"
                     "goals: [[2.0, 8.0, 0.0, 0.0]]\n")
    assert "['goals']" in message and "unknown" in message


def test_a_duplicate_start_position_names_both_agents():
    # Same (x, y) as agent 0, different heading: still a collision at t = 0.
    message = _error("agents:\n"
                     "  - start: [3.0, 1.0, 0.0, 0.0]\n    goal: [3.5, 7.0, 0.0, 0.0]\n"
                     "  - start: [5.0, 1.0, 0.0, 0.0]\n    goal: [2.0, 8.0, 0.0, 0.0]\n"
                     "  - start: [3.0, 1.0, 1.0, 0.0]\n    goal: [8.0, 1.5, 0.0, 0.0]\n")
    assert message.startswith("agents[2].start: same position as agents[0].start")
    assert "[3.0, 1.0]" in message


def test_a_shared_goal_position_names_both_agents():
    message = _error("agents:\n"
                     "  - start: [3.0, 1.0, 0.0, 0.0]\n    goal: [3.5, 7.0, 0.0, 0.0]\n"
                     "  - start: [5.0, 1.0, 0.0, 0.0]\n    goal: [3.5, 7.0, 1.0, 0.0]\n")
    assert message.startswith("agents[1].goal: same position as agents[0].goal")


@pytest.mark.parametrize("block", ["agents: []\n", ""], ids=["empty_list", "omitted"])
def test_a_team_of_zero_agents_is_rejected(block):
    assert _error(block) == "agents: a team needs at least one agent, got none"
