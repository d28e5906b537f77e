"""The sweep grid: seeds from (base seed, epsilon, run) only, and --epsilons parsing."""

import numpy as np
import pytest

from tlqr_drake.core.seeds import MAX_SEED
from tlqr_drake.montecarlo.grid import build_grid, canonical, parse_float_list, parse_int_list, run_seed


def _grid(**overrides):
    arguments = dict(algorithms=["tlqr", "mpc"], epsilons=[0.0, 0.4], runs=3,
                     base_seed=7, thresholds=[0.02], control_horizons=[7])
    arguments.update(overrides)
    return build_grid(**arguments)


def test_seed_follows_the_documented_seedsequence_rule():
    expected = np.random.SeedSequence([7, 400_000, 2]).generate_state(1, dtype=np.uint32)[0]
    assert run_seed(7, 0.4, 2) == int(expected)
    assert 0 <= run_seed(MAX_SEED, 1.0, 10**6) <= MAX_SEED == 2**32 - 1


def test_a_base_seed_beyond_the_one_bound_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"base seed: must be an integer in \[0, 4294967295\]"):
        run_seed(MAX_SEED + 1, 0.4, 0)


def test_every_algorithm_gets_the_same_seed_for_the_same_epsilon_and_run():
    seeds = {}
    for spec in _grid(algorithms=["tlqr", "tlqr2", "mpc", "mpc-sh"]):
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


def test_an_algorithm_blind_to_a_knob_runs_once_at_its_default():
    specs = build_grid(algorithms=["tlqr2", "mpc"], epsilons=[0.1], runs=1, base_seed=0,
                       thresholds=[0.0, 0.05], control_horizons=[3, 35],
                       default_threshold=0.02, default_control_horizon=7,
                       uses_threshold=lambda a: a == "tlqr2", uses_control_horizon=lambda a: a == "mpc")
    assert sorted((s.algorithm, s.threshold, s.control_horizon) for s in specs) == [
        ("mpc", 0.02, 3), ("mpc", 0.02, 35), ("tlqr2", 0.0, 7), ("tlqr2", 0.05, 7)]


def test_triggers_are_an_axis_of_the_triggered_algorithms_only():
    specs = build_grid(algorithms=["tlqr2", "mpc"], epsilons=[0.4], runs=2, base_seed=0,
                       thresholds=[0.02, 0.05], control_horizons=[7],
                       default_threshold=0.02, uses_threshold=lambda a: a == "tlqr2",
                       triggers=["spliced", "state"], default_trigger="spliced",
                       trigger_scope="agent")
    settings = sorted({(s.algorithm, s.trigger, s.threshold, s.trigger_scope) for s in specs})
    assert settings == [("mpc", "spliced", 0.02, "agent"),
                        ("tlqr2", "spliced", 0.02, "agent"), ("tlqr2", "spliced", 0.05, "agent"),
                        ("tlqr2", "state", 0.02, "agent"), ("tlqr2", "state", 0.05, "agent")]
    # Paired: every setting of run k sees run k's seed; keys tell the settings apart.
    assert len({s.seed for s in specs if s.run == 1}) == 1
    assert len({s.key for s in specs}) == len(specs) == 10
