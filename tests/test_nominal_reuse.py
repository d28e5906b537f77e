"""Chained runs (conventions.nominal_reuse) against the oracle's in-place arrays."""

import numpy as np
import pytest

from oracle import run_algorithm_1
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.nominal_reuse import carried_plan
from tlqr_drake.core.scenario import ScenarioError
from tlqr_drake.diagrams.closed_loop import nominal_plan, shared_planner
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.montecarlo.grid import build_grid
from tlqr_drake.montecarlo.sequential import run_sequence

REUSE = {"nominal_reuse": "reference_code"}
#: Levels and seed where run 0 replans and changes what the later runs start from.
EPSILONS, RUNS, SEED = (0.1, 0.4), 2, 0


@pytest.fixture(scope="module")
def chained(car):
    scenario = car.replace(conventions=REUSE)
    return scenario, run_sequence(scenario, "tlqr2", EPSILONS, RUNS, SEED)


def test_chained_runs_agree_with_the_oracle_run_by_run(chained):
    """The oracle writes each replan into its arrays in place, as the authors' car
    script does, and hands them to the next run; the Diagram's chain composes the
    plans in force. Replan steps exact, J and states to 1e-9."""
    scenario, runs = chained
    planner, start = shared_planner(scenario), None
    for run in runs:
        oracle = run_algorithm_1(scenario, ALGORITHMS["tlqr2"], run.epsilon, run.result.noise,
                                 planner, start_plan=start)
        assert run.result.replan_steps == oracle.replan_steps
        np.testing.assert_allclose(run.result.states, oracle.states, rtol=0, atol=1e-9)
        assert run.result.J == pytest.approx(oracle.J, rel=1e-9)
        assert run.result.Jbar == pytest.approx(oracle.Jbar, rel=1e-9)
        carried = carried_plan(run.result.plans, scenario)
        np.testing.assert_allclose(carried.controls, oracle.carried.controls, rtol=0, atol=1e-9)
        np.testing.assert_allclose(carried.states, oracle.carried.states, rtol=0, atol=1e-9)
        start = oracle.carried


def test_the_chain_changes_the_later_runs(car, chained):
    """Every run the first one's replans reach differs from the same seed's run from
    the nominal; the first run itself is the independent one."""
    _, runs = chained
    fresh = [simulate(car, "tlqr2", r.epsilon, r.seed) for r in runs]
    assert runs[0].result.J == fresh[0].J
    assert runs[0].result.replan_steps  # it leaves a changed plan behind
    changed = [r.result.J != f.J for r, f in zip(runs[1:], fresh[1:])]
    assert any(changed)
    assert nominal_plan(car).cost == pytest.approx(runs[1].result.Jbar)  # Jbar stays


def test_a_carried_plan_keeps_the_older_prediction_at_a_replan_step(chained):
    scenario, runs = chained
    result = runs[0].result
    r = result.plans[1].start_step
    carried = carried_plan(result.plans, scenario)
    np.testing.assert_array_equal(carried.states[r], result.plans[0].states[r])
    np.testing.assert_array_equal(carried.states[r + 1], result.plans[1].states[1])
    np.testing.assert_array_equal(carried.controls[r], result.plans[1].controls[0])
    assert not np.allclose(carried.states[r], result.plans[1].states[0])


def test_under_the_paper_convention_the_sequence_is_independent_runs(car):
    runs = run_sequence(car, "tlqr2", (0.4, 0.7), 1, SEED)
    for run in runs:
        assert run.result.J == simulate(car, "tlqr2", run.epsilon, run.seed).J


def test_chained_runs_are_refused_where_runs_are_independent(car):
    scenario = car.replace(conventions=REUSE)
    message = r"conventions.nominal_reuse: 'reference_code' chains runs"
    with pytest.raises(ScenarioError, match=message):
        build_grid(scenario, algorithms=["tlqr2"], epsilons=[0.1], runs=1, base_seed=0)
    with pytest.raises(ValueError, match=r"conventions.nominal_reuse: .*run_sequence"):
        simulate(scenario, "tlqr2", 0.1, 0)
    with pytest.raises(ValueError, match=r"epsilons: chained runs take the levels in "
                                         r"increasing order"):
        run_sequence(scenario, "tlqr2", (0.7, 0.1), 1)


def test_a_bad_reuse_value_names_the_field(car):
    with pytest.raises(ScenarioError, match=r"conventions.nominal_reuse: 'always' not in "
                                            r"\('paper', 'reference_code'\)"):
        car.replace(conventions={"nominal_reuse": "always"})


@pytest.mark.slow
def test_the_team_chain_agrees_with_the_oracle():
    from tlqr_drake.core.scenario import load_scenario
    scenario = load_scenario("three_cars").replace(conventions=REUSE)
    planner, start = shared_planner(scenario), None
    runs = run_sequence(scenario, "tlqr2", (0.4, 0.7), 1, 5)
    assert any(r.result.replan_steps for r in runs[:-1])
    for run in runs:
        oracle = run_algorithm_1(scenario, ALGORITHMS["tlqr2"], run.epsilon, run.result.noise,
                                 planner, start_plan=start)
        assert run.result.replan_steps == oracle.replan_steps
        assert run.result.J == pytest.approx(oracle.J, rel=1e-9)
        start = oracle.carried
