"""Short plans that end in the nominal's cost-to-go: the nominal stays their solution."""

import numpy as np
import pytest

from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.scenario import SolverSpec, load_scenario
from tlqr_drake.diagrams.closed_loop import shared_planner
from tlqr_drake.diagrams.simulate import simulate


def _short_horizon_ctg():
    return [a.name for a in ALGORITHMS.values()
            if a.short_horizon and a.terminal == "cost-to-go"]


def test_registry_has_cost_to_go_variants_of_the_short_horizon_algorithms():
    assert {"mpc-sh-ctg", "tlqr2-sh-ctg"} <= set(_short_horizon_ctg())


@pytest.mark.parametrize("name", ["car", "car_trailers"])
@pytest.mark.parametrize("control_horizon", [3, 7])
@pytest.mark.parametrize("replan_solver", ["snopt", "sqp"])
def test_without_noise_mpc_sh_ctg_reproduces_the_full_nominal(name, control_horizon,
                                                              replan_solver):
    # Replans solved to convergence: the claim is about the short problems'
    # optimum, not about a solver stopped after a fixed number of iterations.
    scenario = load_scenario(name).replace(
        solvers={"replan": SolverSpec(replan_solver, {})})
    scenario = scenario.replace(control_horizon=control_horizon)
    goal = simulate(scenario, "mpc-sh", 0.0, 0)
    ctg = simulate(scenario, "mpc-sh-ctg", 0.0, 0)
    # The goal terminal makes short plans greedy; the cost-to-go one does not.
    assert goal.J / goal.Jbar > 1.03
    assert ctg.J / ctg.Jbar == pytest.approx(1.0, abs=1e-7)
    # SNOPT's tolerance; SQP stops on a 1e-8 relative cost decrease, which on
    # this flat optimum leaves the states up to a few 1e-4 away.
    atol = {"snopt": 1e-4, "sqp": 1e-3}[replan_solver]
    np.testing.assert_allclose(ctg.states, ctg.nominal_states, atol=atol)
    assert ctg.solver_failures == []


@pytest.mark.slow
@pytest.mark.parametrize("name", ["car", "car_obstacles", "car_trailers", "quadrotor",
                                  "three_cars"])
@pytest.mark.parametrize("control_horizon", [1, 3, 7, 15])
@pytest.mark.parametrize("algorithm", ["mpc-sh-ctg", "tlqr2-sh-ctg"])
def test_every_scenario_and_horizon_reproduces_the_nominal(name, control_horizon, algorithm):
    scenario = load_scenario(name).replace(control_horizon=control_horizon)
    result = simulate(scenario, algorithm, 0.0, 0)
    assert result.J / result.Jbar == pytest.approx(1.0, abs=1e-6)


def test_terminal_is_the_nominals_remaining_cost_at_the_nominal(car):
    planner = shared_planner(car, "cost-to-go")
    ctg = planner.terminal
    for t in (3, 20):
        Q, b, c = ctg.quadratic(t)
        x = ctg.states[t]
        assert 0.5 * x @ Q @ x + b @ x + c == pytest.approx(ctg.value[t], rel=1e-12)
    # Plans reaching T end in the scenario's terminal cost; shorter ones in V.
    assert planner.terminal_step(30, 5) is None
    assert planner.terminal_step(10, 7) == 17
