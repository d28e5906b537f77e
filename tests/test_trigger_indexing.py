"""The authors' trigger statistic, to the step, against the numpy oracle.

The car script of the authors' code accumulates each control with the state
it leads to (S_k = sum_{m<k} c(x_{m+1}, u_m)), so its test at step k includes
x_k's state cost; their quadrotor and car-with-trailers scripts accumulate
stages c(x_t, u_t) (the ``-stages`` rules). The oracle (tests/oracle.py)
writes both again; the Diagram's replan steps must equal the oracle's on
every scenario, at several noise levels and seeds.
"""

import numpy as np
import pytest

from oracle import run_algorithm_1
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.diagrams.closed_loop import shared_planner
from tlqr_drake.diagrams.simulate import simulate

SLOW = pytest.mark.slow
#: (scenario, its shipped rule, eps, seed); the fast suite keeps one case a rule.
CASES = [
    ("car", "spliced", 0.7, 5), pytest.param("car", "spliced", 0.1, 0, marks=SLOW),
    pytest.param("car", "spliced", 0.4, 3, marks=SLOW),
    pytest.param("car", "spliced", 1.0, 2, marks=SLOW),
    pytest.param("car_trailers", "initial-stages", 0.4, 2, marks=SLOW),
    pytest.param("car_trailers", "initial-stages", 0.7, 0, marks=SLOW),
    pytest.param("three_cars", "spliced", 0.4, 3, marks=SLOW),
    pytest.param("three_cars", "spliced", 1.0, 1, marks=SLOW),
    pytest.param("car_obstacles", "spliced", 0.4, 4, marks=SLOW),
    pytest.param("quadrotor", "spliced-stages", 0.4, 0, marks=SLOW),
]


def _both(scenario, epsilon, seed):
    result = simulate(scenario, "tlqr2", epsilon, seed)
    oracle = run_algorithm_1(scenario, ALGORITHMS["tlqr2"], epsilon, result.noise,
                             shared_planner(scenario))
    return result, oracle


@pytest.mark.parametrize("name, rule, epsilon, seed", CASES)
def test_replan_steps_equal_the_oracles(name, rule, epsilon, seed):
    scenario = load_scenario(name)
    assert scenario.trigger.rule == rule
    result, oracle = _both(scenario, epsilon, seed)
    assert result.replan_steps == oracle.replan_steps
    assert result.replan_steps  # the case replans: the rule is doing the choosing
    # The replan steps are exact; states to 1e-7: the SNOPT replans of the three cars and
    # the quadrotor end at their tolerances, so two solves from one state differ there.
    np.testing.assert_allclose(result.states, oracle.states, rtol=1e-7, atol=1e-7)
    assert result.J == pytest.approx(oracle.J, rel=1e-8)


@pytest.mark.parametrize("epsilon, seed", [(0.4, 3), pytest.param(0.7, 1, marks=SLOW)])
def test_pairs_fire_no_later_than_stages(car, epsilon, seed):
    """x_k's state cost enters the pairs' test at k: the first replan comes no later,
    here strictly earlier, and the oracle agrees with both readings."""
    pairs, pairs_oracle = _both(car, epsilon, seed)
    stages, stages_oracle = _both(car.replace(trigger={"rule": "spliced-stages"}),
                                  epsilon, seed)
    assert pairs.replan_steps == pairs_oracle.replan_steps
    assert stages.replan_steps == stages_oracle.replan_steps
    assert pairs.replan_steps[0] < stages.replan_steps[0]
