"""The condensed SQP subproblem and its dense QP solver, against independent oracles."""

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

from tlqr_drake import load_scenario
from scipy.linalg import block_diag

from tlqr_drake.core import dense_qp
from tlqr_drake.core.dense_qp import ActiveSet, DenseQp
from tlqr_drake.core.jacobians import step_jacobians
from tlqr_drake.core.limits import constrain_sequence
from tlqr_drake.core.planner import NominalPlanner
from tlqr_drake.core.scenario import SolverSpec
from tlqr_drake.core.sqp import DrakeQp, rollout_batched

from test_own_robot import SCENARIO as OWN_ROBOT
from test_sqp import solved_by


def random_qp(seed: int, n: int = 24, rows: int = 20) -> DenseQp:
    """A convex QP whose x = 0 is feasible, with some one-sided bounds and rows."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    C = rng.normal(size=(rows, n)) * (rng.random((rows, n)) < 0.2)
    lower, upper = -rng.uniform(0.1, 1, n), rng.uniform(0.1, 1, n)
    lower[rng.random(n) < 0.2] = -np.inf
    c_upper = rng.uniform(0.1, 1, rows)
    c_upper[rng.random(rows) < 0.2] = np.inf
    return DenseQp(M @ M.T + 0.1 * np.eye(n), 5 * rng.normal(size=n), lower, upper, C,
                   -rng.uniform(0.1, 1, rows), c_upper)


def clarabel(qp: DenseQp) -> np.ndarray:
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(len(qp.g))
    prog.AddQuadraticCost(qp.H, qp.g, x, is_convex=True)
    prog.AddBoundingBoxConstraint(qp.lower, qp.upper, x)
    prog.AddLinearConstraint(qp.C, qp.c_lower, qp.c_upper, x)
    options = SolverOptions()
    for key in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
        options.SetOption(ClarabelSolver().solver_id(), key, 1e-12)
    result = ClarabelSolver().Solve(prog, None, options)
    assert result.is_success()
    return result.GetSolution(x)


def kkt_of_active_set(qp: DenseQp, active: ActiveSet) -> np.ndarray:
    """numpy's solve of the KKT system of the active constraints, as plain rows."""
    n = len(qp.g)
    rows, targets = [], []
    for i in np.flatnonzero(active.bounds):
        rows.append(np.eye(n)[i])
        targets.append(qp.upper[i] if active.bounds[i] > 0 else qp.lower[i])
    for r in np.flatnonzero(active.rows):
        rows.append(qp.C[r])
        targets.append(qp.c_upper[r] if active.rows[r] > 0 else qp.c_lower[r])
    A = np.array(rows).reshape(-1, n)
    kkt = np.block([[qp.H, A.T], [A, np.zeros((len(A), len(A)))]])
    return np.linalg.lstsq(kkt, np.concatenate([-qp.g, targets]), rcond=None)[0][:n]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("start", ["cold", "exact_guess", "wrong_guess", "two_held_wrongly"])
@pytest.mark.parametrize("fix_at", [dense_qp.FIX_AT, 1])  # 1: the held bounds fixed first
def test_the_dense_qp_solution_is_the_kkt_point_clarabel_finds(seed, start, fix_at,
                                                                monkeypatch):
    monkeypatch.setattr(dense_qp, "FIX_AT", fix_at)
    qp = random_qp(seed)
    reference = clarabel(qp)
    cold = dense_qp.solve(qp)
    free = np.flatnonzero((cold.active.bounds == 0) & np.isfinite(qp.lower))[:2]
    wrongly = ActiveSet(cold.active.bounds.copy(), cold.active.rows)
    wrongly.bounds[free] = -1  # two controls free at the optimum, held at their lower bound
    guess = {"cold": None, "exact_guess": cold.active, "two_held_wrongly": wrongly,
             "wrong_guess": ActiveSet(-np.ones(len(qp.g), int), np.zeros(len(qp.C), int))}[start]
    solution = dense_qp.solve(qp, guess=guess)
    x, active = solution.x, solution.active
    if start == "exact_guess":
        assert solution.iterations <= 1  # the optimum's own set: nothing to change
    np.testing.assert_allclose(x, reference, atol=1e-6)
    np.testing.assert_allclose(x, kkt_of_active_set(qp, active), atol=1e-7)
    assert np.all(x >= qp.lower - 1e-9) and np.all(x <= qp.upper + 1e-9)
    assert np.all(qp.C @ x >= qp.c_lower - 1e-9) and np.all(qp.C @ x <= qp.c_upper + 1e-9)


def test_the_qp_solver_reports_its_iteration_limit():
    with pytest.raises(dense_qp.QpNotSolved, match="exit flag -4 .*iteration limit"):
        dense_qp.solve(random_qp(0), max_iter=1)


@pytest.mark.parametrize("name", ["car", "car_obstacles", "three_cars"])
def test_the_condensed_step_is_the_full_space_qp_step(name):
    # Same subproblem, two forms: the controls-only QP and Drake's QP over
    # states and controls with the linearized dynamics as equalities.
    scenario = load_scenario(name)
    planner = NominalPlanner(scenario)
    nominal = planner.nominal(feedback=False)
    H = scenario.horizon
    program = planner.program(H)
    program.initial_state.evaluator().set_bounds(scenario.starts.ravel(),
                                                 scenario.starts.ravel())
    rng = np.random.default_rng(3)
    controls = np.clip(nominal.controls + 0.05 * rng.normal(size=nominal.controls.shape),
                       scenario.control_lower, scenario.control_upper)
    controls = constrain_sequence(controls, np.zeros_like(controls[0]), scenario.control_lower,
                                  scenario.control_upper, scenario.rate_limit)
    states = rollout_batched(scenario, scenario.starts, controls)
    qp = planner.qp_program(H)
    condensed = qp.condensed()
    condensed.begin()
    subproblem = condensed.subproblem(states, controls, exact_hessian=False)  # Drake's model
    step = dense_qp.solve(subproblem).x
    full: DrakeQp = qp.drake()
    full.linearize_at(states, controls)
    options = SolverOptions()
    for key in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
        options.SetOption(ClarabelSolver().solver_id(), key, 1e-12)
    result = ClarabelSolver().Solve(full.prog, None, options)
    assert result.is_success()
    reference = result.GetSolution(full.u.ravel()) - controls.ravel()
    assert np.abs(reference).max() > 1e-3  # a real step, not a stationary point
    # Clarabel's interior point stops about 1e-6 short of its optimum here;
    # its step is feasible for the condensed QP, whose value there is no lower.
    np.testing.assert_allclose(step, reference, atol=1e-5 * np.abs(reference).max())

    def model(du):
        return subproblem.g @ du + 0.5 * du @ subproblem.H @ du
    assert model(step) <= model(reference) + 1e-12 * abs(model(reference))
    assert condensed.objective(states, controls) == pytest.approx(
        full.objective(states, controls), rel=1e-12)


@pytest.mark.parametrize("name", ["car", "car_trailers", "three_cars", "quadrotor"])
def test_the_condensed_hessian_is_the_full_space_hessian_through_the_sensitivities(name):
    # The backward recursion against plain products: G built step by step from
    # block-diagonal A_t, B_t, then sum_t [G_t; E_t]' P_t [G_t; E_t] with random
    # symmetric stage blocks P_t that couple states, controls and agents.
    scenario = load_scenario(name)
    planner = NominalPlanner(scenario)
    nominal = planner.nominal(feedback=False)
    condensed = planner.qp_program(scenario.horizon).condensed()
    condensed.begin()
    H, M, n, m = condensed.H, condensed.M, condensed.n, condensed.m
    _, A, B = step_jacobians(scenario, nominal.states[:-1].reshape(-1, n),
                             nominal.controls.reshape(-1, m))
    A, B = A.reshape(H, M, n, n), B.reshape(H, M, n, m)
    N, Mn, Mm = H * M * m, M * n, M * m
    G = np.zeros((H + 1, Mn, N))
    for t in range(H):
        E_t = np.zeros((Mm, N))
        E_t[:, t * Mm:(t + 1) * Mm] = np.eye(Mm)
        G[t + 1] = block_diag(*A[t]) @ G[t] + block_diag(*B[t]) @ E_t
    rng = np.random.default_rng(1)
    blocks = rng.normal(size=(H + 1, Mn + Mm, Mn + Mm))
    blocks = blocks + blocks.transpose(0, 2, 1)
    blocks[H, Mn:] = blocks[H, :, Mn:] = 0.0  # no control at the terminal state
    oracle = np.zeros((N, N))
    for t in range(H + 1):
        S_t = np.zeros((Mn + Mm, N))
        S_t[:Mn] = G[t]
        if t < H:
            S_t[Mn:, t * Mm:(t + 1) * Mm] = np.eye(Mm)
        oracle += S_t.T @ blocks[t] @ S_t
    hessian = condensed._condensed_hessian(A, B, G, blocks, exact=True)
    np.testing.assert_allclose(hessian, oracle, rtol=0, atol=1e-12 * np.abs(oracle).max())
    assert np.array_equal(hessian, hessian.T)


def test_sqp_reaches_snopt_with_a_state_bound_added_to_the_nonlinear_program(car):
    # A bound on a later state is a row of the condensed QP (through G): the
    # y position half way is held below the nominal's.
    planners = {name: NominalPlanner(solved_by(car, SolverSpec(name, {})))
                for name in ("snopt", "sqp")}
    free = NominalPlanner(solved_by(car, SolverSpec("sqp", {}))).nominal(feedback=False)
    cap = free.states[20, 0, 1] - 0.3
    for planner in planners.values():
        program = planner.program(car.horizon)
        program.prog.AddBoundingBoxConstraint(-np.inf, cap, program.x[20, 0, 1])
    plans = {name: p.nominal(feedback=False) for name, p in planners.items()}
    assert plans["sqp"].cost == pytest.approx(plans["snopt"].cost, rel=1e-6)
    assert plans["sqp"].states[20, 0, 1] == pytest.approx(cap, abs=1e-6)
    assert plans["sqp"].cost > free.cost


def test_sqp_reaches_snopt_on_the_own_robot_example(monkeypatch):
    monkeypatch.syspath_prepend(str(OWN_ROBOT.parent))
    scenario = load_scenario(str(OWN_ROBOT))
    snopt = NominalPlanner(solved_by(scenario, SolverSpec("snopt", {}))).nominal(feedback=False)
    sqp = NominalPlanner(solved_by(scenario, SolverSpec("sqp", {}))).nominal(feedback=False)
    assert sqp.cost == pytest.approx(snopt.cost, rel=1e-6)


@pytest.mark.parametrize("hessian", ["exact", "gauss_newton"])
def test_a_cost_coupling_two_steps_is_condensed_and_sqp_reaches_snopt(car, hessian):
    # A smoothness cost on x_3 - x_4 and u_10 - u_11 couples steps: the condensed
    # QP takes it whole, through its variables' sensitivities.
    costs = {}
    for name, spec in (("snopt", SolverSpec("snopt", {})),
                       ("sqp", SolverSpec("sqp", {"hessian": hessian}))):
        planner = NominalPlanner(solved_by(car, spec))
        program = planner.program(car.horizon)
        program.prog.AddQuadraticCost(
            1e6 * (program.x[3, 0, 0] - program.x[4, 0, 0]) ** 2
            + 1e6 * (program.u[10, 0, 1] - program.u[11, 0, 1]) ** 2).evaluator(
        ).set_description("smoothness")
        costs[name] = planner.nominal(feedback=False).cost
    free = NominalPlanner(solved_by(car, SolverSpec("snopt", {}))).nominal(feedback=False)
    assert costs["snopt"] > free.cost * (1 + 1e-3)  # the term changes the optimum
    assert costs["sqp"] == pytest.approx(costs["snopt"], rel=1e-6)


def test_a_cost_terms_q_kept_by_its_nonzeros_multiplies_as_the_dense_q():
    # Diagonal with zero rows (a stage cost with unweighted states), dense, banded,
    # and all zeros: Q z against numpy's dense product.
    from tlqr_drake.core.condensed_qp import _SparseRows

    rng = np.random.default_rng(4)
    diagonal = np.diag(np.where(np.arange(9) % 3 == 0, 0.0, rng.uniform(1, 5, 9)))
    dense = rng.normal(size=(7, 7))
    banded = np.diag(rng.normal(size=8)) + np.diag(rng.normal(size=7), 1) \
        + np.diag(rng.normal(size=7), -1)
    for Q in (diagonal, dense, banded, np.zeros((5, 5))):
        z = rng.normal(size=len(Q))
        np.testing.assert_allclose(_SparseRows(Q).times(z), Q @ z, rtol=1e-14, atol=1e-14)
    assert len(_SparseRows(diagonal).values) == 6
