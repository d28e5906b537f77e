"""The sweep grid: variants x algorithms x eps x runs, seeds from (base seed, eps, run) only,
--epsilons and --vary parsing."""

import numpy as np
import pytest

from tlqr_drake.core.scenario import ScenarioError, load_scenario
from tlqr_drake.core.seeds import MAX_SEED
from tlqr_drake.montecarlo.grid import (
    Axis, build_grid, canonical, parse_axis, parse_float_list, parse_int_list, run_seed)

CAR = load_scenario("car")


def _grid(**overrides):
    arguments = dict(algorithms=["tlqr", "mpc"], epsilons=[0.0, 0.4], runs=3, base_seed=7)
    arguments.update(overrides)
    return build_grid(CAR, **arguments).specs


def test_seed_follows_the_documented_seedsequence_rule():
    expected = np.random.SeedSequence([7, 400_000, 2]).generate_state(1, dtype=np.uint32)[0]
    assert run_seed(7, 0.4, 2) == int(expected)
    assert 0 <= run_seed(MAX_SEED, 1.0, 10**6) <= MAX_SEED == 2**32 - 1


def test_a_base_seed_beyond_the_one_bound_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"base seed: must be an integer in \[0, 4294967295\]"):
        run_seed(MAX_SEED + 1, 0.4, 0)


def test_every_algorithm_gets_the_same_seed_for_the_same_epsilon_and_run():
    seeds = {}
    for spec in _grid(algorithms=["tlqr", "tlqr2", "mpc", "mpc-sh"],
                      axes=[Axis("trigger.threshold", (0.02, 0.05)), Axis("dt", (0.1, 0.12))]):
        seeds.setdefault((spec.epsilon, spec.run), set()).add(spec.seed)
    assert all(len(s) == 1 for s in seeds.values())
    distinct = {next(iter(s)) for s in seeds.values()}
    assert len(distinct) == len(seeds)  # different runs / epsilons, different noise


def test_seed_is_keyed_by_the_epsilon_value_not_its_float_spelling():
    assert run_seed(0, 0.1 * 3, 0) == run_seed(0, 0.3, 0)
    assert canonical(0.1 * 3) == 0.3


def test_widening_a_sweep_keeps_the_runs_already_planned():
    small = _grid(runs=2, epsilons=[0.4])
    wide = _grid(runs=5, epsilons=[0.0, 0.4, 1.0], algorithms=["tlqr", "mpc", "tlqr2"])
    assert set(small) <= set(wide)


def test_base_seed_changes_every_seed():
    first = [s.seed for s in _grid(base_seed=0)]
    second = [s.seed for s in _grid(base_seed=1)]
    assert all(a != b for a, b in zip(first, second))


def test_runs_below_one_are_refused():
    with pytest.raises(ValueError, match="runs"):
        _grid(runs=0)


def test_range_includes_its_stop_and_is_exact_in_millionths():
    values = parse_float_list("0:1:0.1", option="--epsilons")
    assert values == [i / 10 for i in range(11)]
    assert parse_float_list("0.05,0.4,1", option="--epsilons") == [0.05, 0.4, 1.0]
    assert parse_float_list("0:1:0.3", option="--epsilons") == [0.0, 0.3, 0.6, 0.9]


@pytest.mark.parametrize("text, message", [
    ("0:1", "start:stop:step"),
    ("1:0:0.1", "stop < start"),
    ("0:1:0", "step must be > 0"),
    ("a,b", "'a' is not a number"),
    ("0,,1", "'' is not a number"),
    ("-0.1,0.2", "below the minimum"),
    ("0.1,0.1", "repeated"),
    ("0,nan", "not finite"),
])
def test_malformed_epsilons_name_the_option_and_the_problem(text, message):
    with pytest.raises(ValueError, match="--epsilons") as error:
        parse_float_list(text, option="--epsilons")
    assert message in str(error.value)


def test_horizons_must_be_positive_integers():
    assert parse_int_list("3,7,35", option="--control-horizons") == [3, 7, 35]
    with pytest.raises(ValueError, match="--control-horizons: 0 is below"):
        parse_int_list("0,7", option="--control-horizons")
    with pytest.raises(ValueError, match="not an integer"):
        parse_int_list("7.5", option="--control-horizons")


def _settings(grid):
    """(algorithm, threshold, H_c, rule, scope, dt) of each distinct setting of a grid."""
    out = set()
    for spec in grid.specs:
        variant = grid.variants[spec.variant].scenario
        out.add((spec.algorithm, variant.trigger.threshold, variant.control_horizon,
                 variant.trigger.rule, variant.trigger.scope, variant.dt))
    return sorted(out)


def test_an_algorithm_runs_once_over_an_axis_it_ignores_at_the_scenarios_value():
    grid = build_grid(CAR, algorithms=["tlqr2", "mpc", "mpc-sh"], epsilons=[0.1], runs=1,
                      base_seed=0, axes=[Axis("trigger.threshold", (0.0, 0.05)),
                                         Axis("control_horizon", (3, 35))])
    assert _settings(grid) == [
        ("mpc", 0.02, 7, "spliced", "team", 0.1),
        ("mpc-sh", 0.02, 3, "spliced", "team", 0.1), ("mpc-sh", 0.02, 35, "spliced", "team", 0.1),
        ("tlqr2", 0.0, 7, "spliced", "team", 0.1), ("tlqr2", 0.05, 7, "spliced", "team", 0.1)]
    # MPC ignores both axes: its variant is the scenario itself, shared with a plain sweep.
    (mpc,) = {s.variant for s in grid.specs if s.algorithm == "mpc"}
    assert mpc == CAR.hash and grid.variants[mpc].scenario is CAR


def test_the_grid_is_the_product_of_the_axes_and_every_run_is_paired_by_seed():
    grid = build_grid(CAR, algorithms=["tlqr2", "mpc"], epsilons=[0.4], runs=2, base_seed=0,
                      axes=[Axis("trigger.rule", ("spliced", "state")),
                            Axis("trigger.threshold", (0.02, 0.05)),
                            Axis("trigger.scope", ("agent",)), Axis("dt", (0.1, 0.12))])
    settings = _settings(grid)
    assert len(settings) == 2 * 2 * 2 + 2  # tlqr2 over every axis, MPC over dt only
    assert ("mpc", 0.02, 7, "spliced", "team", 0.12) in settings
    assert ("tlqr2", 0.05, 7, "state", "agent", 0.12) in settings
    assert len({s.seed for s in grid.specs if s.run == 1}) == 1
    assert len({s.key for s in grid.specs}) == len(grid.specs) == 2 * 10
    # A variant's recorded axis values are the ones it was made with.
    variant = next(v for v in grid.variants.values() if v.scenario.dt == 0.12
                   and v.scenario.trigger.rule == "state" and v.scenario.trigger.threshold == 0.05)
    assert dict(variant.values) == {"trigger.rule": "state", "trigger.threshold": 0.05,
                                    "trigger.scope": "agent", "dt": 0.12}


@pytest.mark.parametrize("axes, message", [
    ([Axis("lqr.R", ([1000, 10000], [0, 1]))], "lqr.R: must be positive definite"),
    ([Axis("parameters.wheelbase", (0.5, -1.0))], "parameters.wheelbase: must be > 0"),
    ([Axis("trigger.rule", ("spliced", "nope"))], "trigger.rule: unknown 'nope'"),
    ([Axis("control_horizon", (7, 2.5))], "control_horizon: expected an integer"),
    ([Axis("agents[1].goal", ([1, 2, 0, 0],))], "agents[1].goal: agents has 1 entries"),
    ([Axis("lqr.W", (1,))], "lqr.W: not a scenario field"),
    ([Axis("trigger.rule", ("cost-to-go",)), Axis("trigger.scope", ("agent",))],
     "trigger.scope: rule 'cost-to-go' has no per-agent form"),
])
def test_a_bad_axis_value_is_refused_naming_the_field_even_for_algorithms_that_ignore_it(
        axes, message):
    with pytest.raises(ScenarioError) as refused:
        build_grid(CAR, algorithms=["mpc"], epsilons=[0.1], runs=1, base_seed=0, axes=axes)
    assert message in str(refused.value)


def test_vary_values_are_json_scalars_names_or_semicolon_separated_lists():
    assert parse_axis("trigger.threshold=0.01,0.02") == Axis("trigger.threshold", (0.01, 0.02))
    assert parse_axis("trigger.rule=initial,spliced") == Axis("trigger.rule",
                                                             ("initial", "spliced"))
    assert parse_axis("lqr.R=[1000,10000];[100,1000]") == Axis(
        "lqr.R", ([1000, 10000], [100, 1000]))
    assert parse_axis("obstacles.ellipsoids[1].matrix=[[1,0],[0,2]]") == Axis(
        "obstacles.ellipsoids[1].matrix", ([[1, 0], [0, 2]],))


@pytest.mark.parametrize("text, message", [
    ("trigger.threshold", "expected FIELD=V1,V2,..."),
    ("trigger.threshold=", "trigger.threshold: no values"),
    ("trigger.threshold=0.1,0.1", "trigger.threshold: repeated value"),
    ("trigger.threshold=0.1,,0.2", "trigger.threshold: empty value"),
    ("lqr.R=[1,2],[3,4]", "lqr.R: '[1,2],[3,4]' is not a JSON list"),
    ("dt=NaN", "dt: 'NaN' is not finite"),
    ("agents[x].goal=1", "agents[x].goal: not a field path"),
])
def test_malformed_vary_options_name_the_field(text, message):
    with pytest.raises(ValueError) as refused:
        parse_axis(text)
    assert message in str(refused.value)


def test_algorithms_declare_the_fields_they_ignore():
    from tlqr_drake.core.algorithms import ALGORITHMS

    ignored = {name: entry.ignored_fields for name, entry in ALGORITHMS.items()}
    assert ignored["tlqr"] == ("trigger", "control_horizon")
    assert ignored["tlqr2"] == ("control_horizon",)
    assert ignored["mpc"] == ("lqr", "trigger", "control_horizon")
    assert ignored["mpc-sh"] == ("lqr", "trigger") and ignored["tlqr2-sh"] == ()
    assert ignored["tpfc"] == ("lqr", "trigger", "control_horizon")
    assert ALGORITHMS["mpc"].ignores("lqr.R") and not ALGORITHMS["mpc"].ignores("lqrx")
    assert ALGORITHMS["tlqr"].ignores("trigger.threshold")


@pytest.mark.parametrize("algorithm, changes", [
    ("mpc", {"lqr.R": [100, 1000], "trigger.threshold": 0.0, "control_horizon": 3}),
    ("tlqr", {"trigger.rule": "initial", "trigger.threshold": 0.0, "control_horizon": 3}),
    ("tpfc", {"lqr.Q": [1, 1, 1, 1], "trigger.threshold": 0.0}),
])
def test_an_ignored_field_does_not_change_a_run(algorithm, changes):
    from tlqr_drake.core.fields import with_fields
    from tlqr_drake.diagrams.simulate import simulate

    base = simulate(CAR, algorithm, 0.5, 9)
    variant = simulate(with_fields(CAR, changes), algorithm, 0.5, 9)
    np.testing.assert_array_equal(variant.states, base.states)
    assert variant.J == base.J and variant.replan_steps == base.replan_steps
