"""MPC, the reference of every comparison, is solved to convergence by default.

The default replan solver iterates SQP to its tolerance from the shifted plan;
per run its MPC J equals that of SNOPT at tight tolerances (the oracle here:
a different algorithm on the nonlinear program itself) to 1e-5 relative.
A cap (``sqp:N``) or ``rti`` is an opt-in variant that keeps its name.
"""

import pytest

from tlqr_drake.core.scenario import ScenarioError, SolverSpec, load_scenario, with_solvers
from tlqr_drake.core.solver_labels import is_converged, parse_solver_choice, solver_label
from tlqr_drake.diagrams.simulate import simulate

SNOPT_TIGHT = {"Major optimality tolerance": 1e-8, "Major feasibility tolerance": 1e-9}


@pytest.mark.parametrize("epsilon, seed", [(0.4, 1), (1.0, 0)])
def test_default_mpc_equals_snopt_mpc_per_run(car, epsilon, seed):
    assert solver_label(car.solvers.replan) == "sqp" and is_converged(car.solvers.replan)
    snopt = car.replace(solvers={"replan": {"solver": "snopt", "options": SNOPT_TIGHT}})
    default = simulate(car, "mpc", epsilon, seed)
    reference = simulate(snopt, "mpc", epsilon, seed)
    assert not default.solver_failures and not reference.solver_failures
    assert default.J == pytest.approx(reference.J, rel=1e-5)
    # The 2-iteration cap, the old default, is measurably off on the same noise.
    capped = simulate(with_solvers(car, replan="sqp:2"), "mpc", epsilon, seed)
    assert abs(capped.J - reference.J) > 10 * abs(default.J - reference.J)


def test_every_shipped_scenario_replans_converged():
    for name in ("car", "car_trailers", "car_obstacles", "three_cars", "quadrotor"):
        assert is_converged(load_scenario(name).solvers.replan), name


def test_sqp_on_the_command_line_means_converged(car):
    capped = with_solvers(car, replan="sqp:2")
    assert capped.solvers.replan == SolverSpec("sqp", {"max_iterations": 2})
    assert solver_label(capped.solvers.replan) == "sqp:2"
    # Naming the scenario's own solver drops its cap (it used to be kept silently).
    converged = with_solvers(capped, replan="sqp")
    assert converged.solvers.replan == SolverSpec("sqp", {})
    assert solver_label(converged.solvers.replan) == "sqp"
    assert solver_label(with_solvers(car, replan="rti").solvers.replan) == "rti"
    assert not is_converged(with_solvers(car, replan="rti").solvers.replan)
    # The same solver keeps the scenario's other options.
    tuned = car.replace(solvers={"replan": {"solver": "sqp",
                                            "options": {"tolerance": 1e-9, "max_iterations": 3}}})
    assert with_solvers(tuned, replan="sqp").solvers.replan.options == {"tolerance": 1e-9}


@pytest.mark.parametrize("text, message", [
    ("sqp:0", "the cap must be an integer >= 1"), ("sqp:two", "the cap must be an integer"),
    ("rti:3", "only sqp takes an iteration cap"), ("snopt:2", "only sqp takes"),
    ("sqp:", "gives no iteration count"), ("cplex", "'cplex' is not a solver"),
])
def test_bad_solver_choices_name_the_option(text, message):
    with pytest.raises(ValueError, match=message):
        parse_solver_choice(text, "--replan-solver")
    with pytest.raises(ScenarioError, match="--replan-solver: "):
        with_solvers(load_scenario("car"), replan=text)
