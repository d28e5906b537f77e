"""docs/scenario.md is the reference generated from the schema dataclasses, and current."""

import dataclasses
from pathlib import Path

from tlqr_drake.core.scenario import ScenarioSpec
from tlqr_drake.core.scenario_reference import COMMAND, scenario_reference

PAGE = Path(__file__).resolve().parents[1] / "docs" / "scenario.md"


def test_the_committed_page_is_what_the_schema_generates():
    assert PAGE.read_text() == scenario_reference(), f"regenerate it: {COMMAND}"


def test_every_top_level_field_has_a_row_with_its_default():
    page = scenario_reference()
    for f in dataclasses.fields(ScenarioSpec):
        assert f"| `{f.name}` |" in page
    assert "| `divergence_ratio` | float | `100.0` |" in page
    assert "| `fallback` | section (below) | `snopt` |" in page
