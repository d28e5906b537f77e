"""YAML shapes named by field before the typed loader sees them (issue 19, item 9)."""

import pytest

from tlqr_drake.core.scenario import ScenarioError, parse_scenario


@pytest.mark.parametrize("edit, message", [
    (lambda t: t + "solvers: {replan: 7}\n",
     "scenario x: solvers.replan: expected a mapping (solver, options), got '7'"),
    (lambda t: t + "solvers: fast\n",
     "scenario x: solvers: expected a mapping (initial, replan, fallback), got 'fast'"),
    (lambda t: t.replace("dt: 0.1", "dt: fast"), "scenario x: dt: expected a number, got 'fast'"),
    (lambda t: t.replace("dt: 0.1", "dt: '0.1'"), "scenario x: dt: expected a number, got '0.1'"),
    (lambda t: t.replace("horizon: 35", "horizon: 35.5"),
     "scenario x: horizon: expected an integer, got '35.5'"),
    (lambda t: t.replace("dt: 0.1", "dt: 0.1\ndt: 0.2"),
     "scenario x: duplicate key 'dt' at line {second} (first given at line {first}); give "
     "each key once"),
])
def test_a_malformed_field_is_one_line_naming_it(car, edit, message):
    text = edit(car.text)
    first = next(i for i, line in enumerate(text.splitlines(), 1) if line.startswith("dt:"))
    with pytest.raises(ScenarioError) as refused:
        parse_scenario(text, "x")
    assert str(refused.value) == message.format(first=first, second=first + 1)


def test_numbers_the_typed_loader_reads_stay_accepted(car):
    assert parse_scenario(car.text.replace("dt: 0.1", "dt: 1e-1"), "x").dt == 0.1
    assert parse_scenario(car.text.replace("horizon: 35", "horizon: 0x23"), "x").horizon == 35
