"""Short plans that end in the nominal's cost-to-go: the nominal stays their solution."""

import numpy as np
import pytest

from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.condensed_qp import CondensedQp
from tlqr_drake.core.gains import plan_tpfc_gains, tpfc_cost_to_go
from tlqr_drake.core.planner import NominalPlanner
from tlqr_drake.core.scenario import SolverSpec, load_scenario
from tlqr_drake.diagrams.closed_loop import shared_planner
from tlqr_drake.diagrams.simulate import simulate

from oracle import _cost as oracle_cost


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
        Q, b, c = ctg.joint_quadratic(t)
        z = np.concatenate([ctg.states[t], ctg.controls[t - 1]])
        assert 0.5 * z @ Q @ z + b @ z + c == pytest.approx(ctg.value[t], rel=1e-12)
    # Plans reaching T end in the scenario's terminal cost; shorter ones in V.
    assert planner.terminal_step(30, 5) is None
    assert planner.terminal_step(10, 7) == 17


def _stationary_car_nominal():
    """The car's nominal solved by SQP to its tolerance: stationary to ~1e-10, where
    Ipopt's leaves the cost-to-go gradient ~3e-5 (relative) off its rollouts'."""
    car = load_scenario("car").replace(solvers={"initial": SolverSpec("sqp", {})})
    return car, NominalPlanner(car).nominal(feedback=None)


def _richardson_derivatives(f, y0, h):
    """Gradient and Hessian of f at y0 by central differences, Richardson-extrapolated
    from steps h and h/2 (truncation error O(h^4))."""
    basis = np.eye(len(y0))

    def central(h):
        gradient = np.array([(f(y0 + h * e) - f(y0 - h * e)) / (2 * h) for e in basis])
        hessian = np.array([[(f(y0 + h * (a + b)) - f(y0 + h * (a - b))
                              - f(y0 - h * (a - b)) + f(y0 - h * (a + b))) / (4 * h * h)
                             for b in basis] for a in basis])
        return gradient, hessian

    (g1, h1), (g2, h2) = central(h), central(h / 2)
    return (4 * g2 - g1) / 3, (4 * h2 - h1) / 3


def test_terminal_cost_to_go_is_the_full_quadratic_of_tpfc_rollouts():
    # A short plan ending at T inside the car's rate-tied steering (steps 10-12)
    # leaves u_T tied to u_{T-1}: the cost of the rest of the run under T-PFC's
    # law depends on (x_T, u_{T-1}) jointly, cross and u_{T-1} u_{T-1} terms included.
    car, nominal = _stationary_car_nominal()
    n, m, H = car.model.num_states, car.model.num_inputs, car.horizon
    ctg = tpfc_cost_to_go(car, nominal.states, nominal.controls, np.zeros((1, m)))
    law = plan_tpfc_gains(car, nominal.states, nominal.controls, np.zeros((1, m)))
    L, K = law.gains[:, 0], law.previous_gains[:, 0]
    xbar, ubar = nominal.states[:, 0], nominal.controls[:, 0]

    def remaining_cost(t, y):
        x, last, total = y[:n], y[n:], 0.0
        for k in range(t, H):
            u = ubar[k] - L[k] @ (x - xbar[k]) - K[k] @ (last - ubar[k - 1])
            total += oracle_cost(car, x[None], u[None])
            x, last = car.model.step(x, u, car.parameters, car.dt), u
        return total + oracle_cost(car, x[None])

    for T in (10, 12):
        y0 = np.concatenate([xbar[T], ubar[T - 1]])
        gradient, hessian = _richardson_derivatives(lambda y: remaining_cost(T, y), y0, 5e-4)
        cross, tied = ctg.previous_control_cross[T], ctg.previous_control_hessian[T]
        full = np.block([[ctg.hessian[T], cross], [cross.T, tied]])
        assert ctg.value[T] == pytest.approx(remaining_cost(T, y0), rel=1e-10)
        np.testing.assert_allclose(
            np.concatenate([ctg.gradient[T], ctg.previous_control_gradient[T]]), gradient,
            rtol=0, atol=1e-6 * np.abs(gradient).max())
        np.testing.assert_allclose(full, hessian, rtol=0, atol=1e-6 * np.abs(hessian).max())
        # The second-order terms in u_{T-1} are not small against the state's.
        assert np.abs(cross).max() > 0.05 * np.abs(ctg.hessian[T]).max()
        assert np.abs(tied).max() > 1e-3 * np.abs(ctg.hessian[T]).max()
        dy = 1e-3 * (y0 - np.roll(y0, 1))
        assert ctg(T, xbar[T] + dy[:n], dy[n:]) == pytest.approx(
            ctg.value[T] + gradient @ dy + 0.5 * dy @ hessian @ dy, rel=1e-10)


def test_condensed_qp_takes_a_terminal_over_the_last_state_and_last_control(car):
    # The full quadratic's second-order terms couple x_T (step T's state) with
    # u_{T-1} (step T-1's control); the condensed QP takes such a cost whole,
    # and its SQP reaches SNOPT's optimum with it.
    planner = shared_planner(car, "cost-to-go")
    ctg, n, m, T = planner.terminal, car.model.num_states, car.model.num_inputs, 10
    cross, tied = ctg.previous_control_cross[T], ctg.previous_control_hessian[T]
    assert np.abs(cross).max() > 0 and np.abs(tied).max() > 0
    Q = np.block([[np.zeros((n, n)), cross], [cross.T, tied]])
    program = NominalPlanner(car, terminal=ctg).program(7, cost_to_go_terminal=True)
    program.prog.AddQuadraticCost(Q, np.zeros(n + m), 0.0, np.concatenate(
        [program.x[7].ravel(), program.u[6].ravel()])).evaluator().set_description(
        "terminal_cost_to_go_previous_control_second_order")
    qp = CondensedQp(car, program)
    qp.begin()
    assert len(qp.coupled) == 1 and qp.coupled[0][1] is not None

def test_the_short_plans_terminal_is_the_full_quadratic_over_last_state_and_control(car):
    # The program's terminal evaluated at (x_T, u_{T-1}) against CostToGo's own
    # full quadratic in (dx_T, du_{T-1}) (checked above against T-PFC rollouts).
    planner = shared_planner(car, "cost-to-go")
    ctg, H, start = planner.terminal, 7, 3
    T = start + H
    program = planner._program_ending_at(H, planner.terminal_step(start, H))
    evaluator = program.terminal.evaluator()
    rng = np.random.default_rng(5)
    values = []
    for _ in range(3):
        dx, du = 0.05 * rng.normal(size=4), 0.05 * rng.normal(size=2)
        z = np.concatenate([ctg.states[T] + dx, ctg.controls[T - 1] + du])
        value = evaluator.Eval(z)[0]
        assert value == pytest.approx(ctg(T, ctg.states[T] + dx, du), rel=1e-10)
        values.append(value - ctg(T, ctg.states[T] + dx))  # the previous-control part
    assert max(abs(v) for v in values) > 1e-3 * ctg.value[T]  # it is there


@pytest.mark.parametrize("name", ["car", "three_cars"])
def test_the_condensed_qp_kept_across_solves_reads_what_a_fresh_one_reads(name):
    """Only what the planner sets per solve (x_0, the first rate limit, the cost-to-go
    terminal) is read again; after solves from other states and steps, the kept QP's
    costs, bounds and rows equal those of a QP built fresh from the same program."""
    from tlqr_drake.core.scenario import load_scenario
    s = load_scenario(name)
    planner = shared_planner(s, "cost-to-go")
    nominal = planner.nominal(feedback=False)
    H, rng = 6, np.random.default_rng(2)
    kept = planner.qp_program(H, True).condensed()
    for start in (2, 9, 4):
        x = nominal.states[start] + 0.05 * rng.standard_normal(nominal.states[start].shape)
        u_prev = nominal.controls[start - 1] + 0.01
        planner.solve(x, u_prev, H, nominal.states[start:start + H + 1],
                      nominal.controls[start:start + H], "replan",
                      planner.terminal_step(start, H))
        fresh = CondensedQp(s, planner.program(H, True))
        fresh.begin()
        kept.begin()
        for (Q, b, c, where), (Qf, bf, cf, wf) in zip(kept.terms, fresh.terms, strict=True):
            for part in ("starts", "columns", "values"):   # Q by its nonzeros
                np.testing.assert_array_equal(getattr(Q, part), getattr(Qf, part))
            np.testing.assert_array_equal(b, bf)
            assert c == cf and (where == wf).all()
        for field in ("blocks", "convex_blocks", "lower", "upper", "row_lower", "row_upper",
                      "row_u"):
            np.testing.assert_array_equal(getattr(kept, field), getattr(fresh, field))
        assert (kept.row_x != fresh.row_x).nnz == 0
        np.testing.assert_array_equal(kept.lower[:s.num_agents * s.model.num_inputs],
                                      np.maximum(s.control_lower, u_prev - s.rate_limit).ravel())
