"""The Drake diagram against a plain-numpy Algorithm 1 fed the same noise."""

import numpy as np
import pytest

from oracle import run_algorithm_1
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.diagrams.closed_loop import shared_planner
from tlqr_drake.diagrams.simulate import simulate


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_diagram_matches_plain_numpy_algorithm_1(car, name):
    result = simulate(car, name, 0.3, seed=11)
    algorithm = ALGORITHMS[name]
    oracle = run_algorithm_1(car, algorithm, 0.3, result.noise,
                             shared_planner(car, algorithm.terminal))
    np.testing.assert_allclose(result.states, oracle.states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.controls, oracle.controls, rtol=0, atol=1e-6)
    assert result.J == pytest.approx(oracle.J, rel=1e-6)
    assert result.Jbar == pytest.approx(oracle.Jbar, rel=1e-9)
    assert result.replan_steps == oracle.replan_steps
    # The noise is real: the runs leave the nominal.
    assert np.abs(result.states - result.nominal_states).max() > 0.05


@pytest.mark.parametrize("criterion, rule", [("one_sided", "initial"),
                                             ("two_sided", "current")])
def test_trigger_options_match_the_oracle(car, criterion, rule):
    variant = car.replace(trigger={"criterion": criterion, "rule": rule})
    result = simulate(variant, "tlqr2", 0.4, seed=3)
    oracle = run_algorithm_1(variant, ALGORITHMS["tlqr2"], 0.4, result.noise,
                             shared_planner(variant))
    assert result.replan_steps == oracle.replan_steps
    np.testing.assert_allclose(result.states, oracle.states, rtol=0, atol=1e-6)
    initial = simulate(car.replace(trigger={"rule": "initial"}), "tlqr2", 0.4, seed=3)
    # Same first trigger (the current plan is the nominal until then, and this
    # run's cost rises above the nominal); a reset curve then replans less.
    assert result.replan_steps[0] == initial.replan_steps[0]
    if rule == "current":
        assert len(result.replan_steps) < len(initial.replan_steps)
    else:
        assert result.replan_steps == initial.replan_steps
