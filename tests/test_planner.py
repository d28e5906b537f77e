"""The nominal planner: optimum, solvers, goal, constraints, failures, reuse."""


import numpy as np
import pytest

from tlqr_drake.core import costs
from tlqr_drake.core.planner import NominalPlanner, PlanningError, rollout
from tlqr_drake.core.scenario import SolverSpec


def _with_initial_solver(scenario, spec):
    return scenario.replace(solvers={"initial": spec})


@pytest.fixture(scope="module")
def ipopt_plan(car):
    return NominalPlanner(car).nominal()


@pytest.mark.parametrize("solver", ["sqp", "rti"])
def test_a_qp_family_replan_holds_the_states_of_its_controls_bit_for_bit(car, solver):
    """A replan's states are the step function's rollout of its (projected)
    controls from the measured state, call for call, as the tracking controller
    and the cost comparisons assume."""
    spec = {"solver": solver, "options": {}}
    planner = NominalPlanner(car.replace(solvers={"initial": {"solver": "sqp", "options": {}},
                                                  "replan": spec}))
    plan = planner.nominal(feedback=False)
    rng = np.random.default_rng(3)
    for k in (1, 2, 3):
        x = plan.states[1] + 0.05 * rng.standard_normal(plan.states[1].shape)
        plan = planner.replan(plan, k, x, plan.controls[0], car.horizon - k, False, 0.0)
        by_hand = [x[0]]
        for u in plan.controls[:, 0]:
            by_hand.append(car.model.step(by_hand[-1], u, car.parameters, car.dt))
        np.testing.assert_array_equal(plan.states[:, 0], np.array(by_hand))
        assert plan.solver == solver


def test_ipopt_and_snopt_reach_the_same_nominal_cost(car, ipopt_plan):
    snopt = NominalPlanner(_with_initial_solver(car, SolverSpec("snopt", {}))).nominal()
    default_ipopt = NominalPlanner(_with_initial_solver(car, SolverSpec("ipopt", {}))).nominal()
    assert snopt.cost == pytest.approx(ipopt_plan.cost, rel=1e-4)
    assert default_ipopt.cost == pytest.approx(ipopt_plan.cost, rel=1e-6)
    assert (ipopt_plan.solver, snopt.solver) == ("ipopt", "snopt")


def test_nominal_reaches_the_goal_position(car, ipopt_plan):
    assert np.linalg.norm(ipopt_plan.states[-1, 0, :2] - car.goals[0, :2]) < 0.05


def test_nominal_respects_bounds_and_rate_limits_exactly(car, ipopt_plan):
    u = ipopt_plan.controls[:, 0]
    assert np.all(u >= car.control_lower) and np.all(u <= car.control_upper)
    steps = np.abs(np.diff(np.vstack([np.zeros(2), u]), axis=0))
    assert np.all(steps <= car.rate_limit)
    # The limits are active: the plan is not trivially inside them.
    assert np.isclose(np.abs(u[:, 1]).max(), car.control_upper[1])
    assert np.isclose(steps[:, 0].max(), car.rate_limit[0])


def test_plan_states_are_the_noise_free_rollout_and_costs_add_up(car, ipopt_plan):
    x = car.starts[0]
    for t, u in enumerate(ipopt_plan.controls[:, 0]):
        x = car.model.step(x, u, car.parameters, car.dt)
        np.testing.assert_array_equal(ipopt_plan.states[t + 1, 0], x)
    by_hand = sum(
        (ipopt_plan.states[t, 0] - car.goals[0]) @ car.state_weight @ (
            ipopt_plan.states[t, 0] - car.goals[0])
        + ipopt_plan.controls[t, 0] @ car.control_weight @ ipopt_plan.controls[t, 0]
        for t in range(car.horizon))
    e = ipopt_plan.states[-1, 0] - car.goals[0]
    assert ipopt_plan.cost == pytest.approx(by_hand + e @ car.terminal_weight @ e, rel=1e-12)
    assert ipopt_plan.stage_costs[-1] == pytest.approx(
        costs.terminal_cost(ipopt_plan.states[-1], car), rel=1e-12)


def test_the_optimum_is_a_local_minimum_of_the_cost(car, ipopt_plan):
    # Feasible perturbations of the controls (within bounds) never lower the cost.
    rng = np.random.default_rng(0)
    for _ in range(5):
        u = np.clip(ipopt_plan.controls + 1e-3 * rng.standard_normal(ipopt_plan.controls.shape),
                    car.control_lower, car.control_upper)
        u = np.clip(u, ipopt_plan.controls - 1e-3, ipopt_plan.controls + 1e-3)
        states = rollout(car, car.starts, u)
        perturbed = costs.trajectory_stage_costs(states, u, car).sum()
        assert perturbed >= ipopt_plan.cost * (1 - 1e-7)


def test_programs_are_built_once_per_horizon_and_reused(car):
    planner = NominalPlanner(car)
    first = planner.program(20)
    plan = planner.nominal()
    replanned = planner.replan(plan, 15, plan.states[15], plan.controls[14], 20, False, 0.0)
    assert planner.program(20) is first
    assert planner.program(35) is planner.program(car.horizon)
    # Re-solving the tail from the nominal's own state returns the nominal's tail.
    np.testing.assert_allclose(replanned.controls, plan.controls[15:], atol=1e-4)


def test_an_iteration_limit_of_one_raises_planning_error_with_names(car):
    planner = NominalPlanner(_with_initial_solver(car, SolverSpec("ipopt", {"max_iter": 1})))
    H, (M, n), m = car.horizon, car.starts.shape, car.model.num_inputs
    with pytest.raises(PlanningError) as failure:
        planner.solve(car.starts, np.zeros((M, m)), H, np.repeat(car.starts[None], H + 1, 0),
                      np.zeros((H, M, m)), "initial")
    assert "IterationLimit" in failure.value.status
    assert "ipopt failed on a 35-step plan" in str(failure.value)
    # The guess (standing still, zero controls) is feasible, only not optimal.
    assert failure.value.violated == []
    # The nominal goes on down the solver ladder.
    assert planner.nominal().solver == "ladder: sqp from a rollout guess"


def test_constraints_and_costs_are_named(car):
    prog = NominalPlanner(car).program(5).prog
    names = {b.evaluator().get_description() for b in prog.GetAllConstraints()}
    assert {"initial_state", "control_bounds", "rate_limit[t=0]", "rate_limit[t>0]",
            "dynamics[t=4,agent=0]"} <= names
    assert {b.evaluator().get_description() for b in prog.GetAllCosts()} == {
        "goal_tracking", "control_effort"}


@pytest.mark.parametrize("name", ["car", "three_cars", "quadrotor"])
def test_a_qp_family_solve_ends_on_projected_controls_and_the_plan_keeps_its_rollout(
        name, monkeypatch):
    """The line search projects every trial, so the solve's controls are a fixed
    point of the planner's projection and its states their rollout: the plan
    takes both as they are and rolls nothing out again (SNOPT's plan is rolled
    out once)."""
    from tlqr_drake.core import planner as planner_module
    from tlqr_drake.core.limits import constrain_sequence
    from tlqr_drake.core.scenario import load_scenario
    from tlqr_drake.core.sqp import rollout_batched
    s = load_scenario(name)
    planner = NominalPlanner(s.replace(solvers={"initial": {"solver": "sqp", "options": {}},
                                                "replan": {"solver": "rti", "options": {}},
                                                "fallback": {"solver": "snopt",
                                                             "options": {}}}))
    plan = planner.nominal(feedback=False)
    x = plan.states[1] + 0.05 * np.random.default_rng(5).standard_normal(plan.states[1].shape)
    u_prev, H = plan.controls[0], s.horizon - 1
    for role in ("initial", "replan"):
        solution = planner.solve(x, u_prev, H, plan.states[1:], plan.controls[1:], role)
        np.testing.assert_array_equal(
            constrain_sequence(solution.controls, u_prev, s.control_lower, s.control_upper,
                               s.rate_limit), solution.controls)
        np.testing.assert_array_equal(solution.states, rollout_batched(s, x, solution.controls))
        np.testing.assert_allclose(solution.states, rollout(s, x, solution.controls),
                                   rtol=1e-14, atol=1e-14)
    calls = []
    monkeypatch.setattr(planner_module, "rollout",
                        lambda *args: calls.append(1) or rollout(*args))
    for role, rolled_out_by in (("replan", rollout_batched), ("fallback", rollout)):
        made = planner.plan(x, u_prev, 1, H, plan.states[1:], plan.controls[1:], role, False)
        np.testing.assert_array_equal(made.states, rolled_out_by(s, x, made.controls))
    assert len(calls) == 1   # SNOPT's plan only
