"""The reference code's conventions, one switch at a time, against the numpy oracle."""

import numpy as np
import pytest

from oracle import run_algorithm_1
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.scenario import ScenarioError, load_scenario
from tlqr_drake.diagrams.closed_loop import nominal_plan, shared_planner
from tlqr_drake.diagrams.simulate import simulate

GAINS = {"gain_linearization": "reference_code"}
PAIRING = {"cost_pairing": "reference_code"}
BOTH = {**GAINS, **PAIRING}


def _agree(scenario, algorithm, epsilon, seed):
    result = simulate(scenario, algorithm, epsilon, seed)
    oracle = run_algorithm_1(scenario, ALGORITHMS[algorithm], epsilon, result.noise,
                             shared_planner(scenario))
    assert result.replan_steps == oracle.replan_steps
    np.testing.assert_allclose(result.states, oracle.states, rtol=0, atol=1e-9)
    assert result.J == pytest.approx(oracle.J, rel=1e-9)
    assert result.Jbar == pytest.approx(oracle.Jbar, rel=1e-9)
    return result


@pytest.mark.parametrize("switches", [GAINS, PAIRING, BOTH], ids=["gains", "pairing", "both"])
def test_each_convention_agrees_with_the_oracle(car, switches):
    result = _agree(car.replace(conventions=switches), "tlqr2", 0.4, 3)
    paper = simulate(car, "tlqr2", 0.4, 3)
    assert result.J != paper.J and result.replan_steps


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["tlqr", "mpc"])
def test_both_conventions_agree_with_the_oracle_on_the_team(algorithm):
    _agree(load_scenario("three_cars").replace(conventions=BOTH), algorithm, 0.4, 5)


def test_the_gains_move_with_the_linearization_point(car):
    shifted = nominal_plan(car.replace(conventions=GAINS)).gains
    paper = nominal_plan(car).gains
    np.testing.assert_array_equal(nominal_plan(car.replace(conventions=GAINS)).controls,
                                  nominal_plan(car).controls)  # the plan is the same
    assert np.abs(shifted - paper).max() > 1e-3 * np.abs(paper).max()


def test_pairing_drops_x0_and_weights_xT_twice(car):
    """The authors' Jbar is the paper's less x_0's state cost, 20 (0.5^2 + 6^2) = 725,
    plus x_T's (W^x + W^x_f at the end): 17709 against their 16984."""
    paired = car.replace(conventions=PAIRING)
    np.testing.assert_array_equal(paired.terminal_weight,
                                  car.terminal_weight + car.state_weight)
    paper_Jbar = simulate(car, "tlqr", 0.0, 0).Jbar
    paired_Jbar = simulate(paired, "tlqr", 0.0, 0).Jbar
    assert paper_Jbar == pytest.approx(17709.2, abs=0.1)
    assert paper_Jbar - paired_Jbar == pytest.approx(725.0, abs=1.0)


def test_a_bad_convention_names_the_field(car):
    with pytest.raises(ScenarioError, match=r"conventions.cost_pairing: 'authors' not in "
                                            r"\('paper', 'reference_code'\)"):
        car.replace(conventions={"cost_pairing": "authors"})
