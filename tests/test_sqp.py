"""The QP solver family: sqp reaches the NLP optimum, rti replans, failures are kept."""

import json

import numpy as np
import pytest

from oracle import run_algorithm_1
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.planner import NominalPlanner, PlanningError
from tlqr_drake.cli import main
from tlqr_drake.core.scenario import (ScenarioError, SolverSpec, check_solver, list_scenarios,
                                      load_scenario, parse_scenario, with_solvers)
from tlqr_drake.diagrams.closed_loop import shared_planner
from tlqr_drake.diagrams.simulate import simulate


def solved_by(scenario, initial=None, replan=None):
    """The scenario with these SolverSpecs for its roles (a text variant)."""
    return scenario.replace(solvers={
        role: {"solver": spec.solver, "options": dict(spec.options)}
        for role, spec in (("initial", initial), ("replan", replan)) if spec is not None})


#: From a zero-control rollout the SQP stops in another local minimum on the
#: plant robots (acrobot: cost 24008 against SNOPT's 68.4), which therefore
#: plan their nominal with SNOPT; from SNOPT's plan it stays there
#: (test_robot_sources.py).
FROM_REST = [name for name in list_scenarios() if load_scenario(name).model.symbolic]


@pytest.mark.parametrize("name", FROM_REST)
def test_sqp_reaches_the_snopt_nominal_cost(name):
    scenario = load_scenario(name)
    snopt = NominalPlanner(solved_by(scenario, SolverSpec("snopt", {}))).nominal(
        feedback=False)
    sqp = NominalPlanner(solved_by(scenario, SolverSpec("sqp", {}))).nominal(
        feedback=False)
    assert sqp.solver == "sqp"
    assert sqp.cost == pytest.approx(snopt.cost, rel=1e-6)


def test_sqp_sees_a_quadratic_cost_added_to_the_nonlinear_program(car):
    # A term any later feature adds to the NLP (e.g. a terminal cost) reaches
    # every solver, since the QP shares the NLP's cost evaluators.
    planners = {name: NominalPlanner(solved_by(car, SolverSpec(name, {})))
                for name in ("snopt", "sqp")}
    target = car.goals[0] + np.array([-1.0, 0.5, 0.0, 0.0])
    for planner in planners.values():
        program = planner.program(car.horizon)
        W = np.diag([500.0, 500.0, 0.0, 0.0])
        program.prog.AddQuadraticErrorCost(W, target, program.x[-1, 0])
    plans = {name: p.nominal(feedback=False) for name, p in planners.items()}
    assert plans["sqp"].cost == pytest.approx(plans["snopt"].cost, rel=1e-6)
    plain = NominalPlanner(solved_by(car, SolverSpec("sqp", {}))).nominal(feedback=False)
    # The extra term moved the end point towards its target.
    end = plans["sqp"].states[-1, 0, :2]
    assert np.linalg.norm(end - target[:2]) < np.linalg.norm(
        plain.states[-1, 0, :2] - target[:2]) - 0.05


def test_rti_mpc_without_noise_reproduces_the_nominal(car):
    result = simulate(solved_by(car, replan=SolverSpec("rti", {})), "mpc", 0.0, seed=1)
    assert result.J / result.Jbar == pytest.approx(1.0, abs=1e-6)
    assert len(result.replan_steps) == car.horizon and not result.solver_failures


@pytest.mark.parametrize("name", ["mpc", "tlqr2", "mpc-sh"])
def test_rti_diagram_matches_plain_numpy_algorithm_1(car, name):
    scenario = solved_by(car, replan=SolverSpec("rti", {}))
    result = simulate(scenario, name, 0.3, seed=11)
    oracle = run_algorithm_1(scenario, ALGORITHMS[name], 0.3, result.noise,
                             shared_planner(scenario))
    np.testing.assert_allclose(result.states, oracle.states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.controls, oracle.controls, rtol=0, atol=1e-6)
    assert result.J == pytest.approx(oracle.J, rel=1e-6)
    assert result.replan_steps == oracle.replan_steps
    assert {e.step for e in result.plan_events} >= set(result.replan_steps)
    assert np.abs(result.states - result.nominal_states).max() > 0.05


def test_rti_stays_close_to_snopt_mpc_under_noise(car):
    snopt = simulate(solved_by(car, replan=SolverSpec("snopt", {})), "mpc", 0.4, seed=2)
    rti = simulate(solved_by(car, replan=SolverSpec("rti", {})), "mpc", 0.4, seed=2)
    np.testing.assert_array_equal(rti.noise, snopt.noise)
    assert rti.J / rti.Jbar == pytest.approx(snopt.J / snopt.Jbar, rel=0.01)
    assert {e.step for e in rti.plan_events} == set(range(car.horizon))


@pytest.mark.parametrize("qp_solver", ["condensed", "clarabel"])
def test_a_qp_iteration_limit_raises_with_its_status(car, qp_solver):
    scenario = solved_by(car, replan=SolverSpec("rti", {"qp_solver": qp_solver, "max_iter": 1}))
    planner = NominalPlanner(scenario)
    nominal = planner.nominal(feedback=False)
    x = nominal.states[5] + np.array([[0.0, 0.2, 0.0, 0.0]])
    with pytest.raises(PlanningError) as failure:
        planner.replan(nominal, 5, x, nominal.controls[4], 30, False, 0.0)
    assert failure.value.status == "SolutionResult.kIterationLimit"
    assert "rti failed on a 30-step plan" in str(failure.value)
    assert failure.value.wall_time_s > 0


def test_a_failed_qp_keeps_the_previous_plan_in_the_loop(car):
    # Clarabel with one iteration fails every QP (the condensed solver's first
    # guess is exact here: without noise the shifted plan is optimal).
    starved = SolverSpec("rti", {"qp_solver": "clarabel", "max_iter": 1})
    scenario = solved_by(car, replan=starved).replace(solvers={"fallback": starved})
    result = simulate(scenario, "mpc", 0.0, seed=0)
    assert len(result.solver_failures) == car.horizon and not result.replan_steps
    # Every replan (and its fallback) failed, so the nominal was applied open loop.
    np.testing.assert_allclose(result.controls, result.nominal_controls, rtol=0, atol=1e-12)


@pytest.mark.parametrize("options, message", [
    ({"max_iterations": 3}, "solvers.replan.options.max_iterations: rti takes exactly one"),
    ({"qp_solver": "gurobi"}, "solvers.replan.options.qp_solver: 'gurobi' not in"),
    ({"tolerance": -1.0}, "solvers.replan.options.tolerance: must be > 0"),
    ({"hessian": "bfgs"}, "solvers.replan.options.hessian: 'bfgs' not in"),
    ({"hessian": "exact", "qp_solver": "osqp"},
     "solvers.replan.options.hessian: exact needs qp_solver condensed"),
])
def test_bad_qp_family_options_name_the_field(options, message):
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(")):
        check_solver("solvers.replan", SolverSpec("rti", options))


def test_sqp_iteration_limit_is_read_from_the_options(car):
    planner = NominalPlanner(solved_by(car, SolverSpec("sqp", {"max_iterations": 2})))
    two = planner.nominal(feedback=False)
    full = NominalPlanner(solved_by(car, SolverSpec("sqp", {}))).nominal(feedback=False)
    # Two iterations from standing still are far from the optimum.
    assert two.cost > 2 * full.cost


def test_solver_overrides_are_written_into_the_scenario_text(car):
    variant = with_solvers(car, initial="snopt", replan="rti")
    assert (variant.solvers.initial.solver, variant.solvers.replan.solver) == ("snopt", "rti")
    assert variant.solvers.initial.options == {}  # not Ipopt's SPRAL options
    assert variant.hash != car.hash
    # Workers rebuild scenarios from text: the override survives the trip.
    rebuilt = parse_scenario(variant.text, name=car.name)
    assert rebuilt.solvers == variant.solvers
    np.testing.assert_array_equal(rebuilt.terminal_weight, car.terminal_weight)
    assert with_solvers(car) is car
    with pytest.raises(ScenarioError, match="--replan-solver: 'cplex' is not a solver"):
        with_solvers(car, replan="cplex")


def test_the_command_line_replan_solver_reaches_the_run(car, tmp_path, capsys):
    assert main(["simulate", "--algorithm", "tlqr2", "--epsilon", "0.4", "--seed", "3",
                 "--replan-solver", "rti", "--json", "--plot", str(tmp_path / "a.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = simulate(with_solvers(car, replan="rti"), "tlqr2", 0.4, 3)
    assert out["J"] == expected.J and out["replans"] == len(expected.replan_steps) > 0
    assert out["J"] != simulate(car, "tlqr2", 0.4, 3).J  # the default (converged sqp) replans
