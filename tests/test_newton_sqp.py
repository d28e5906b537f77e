"""Newton SQP: the condensed QP's exact Hessian against finite differences of the
objective's gradient, its convexity rule, and the iterations it saves."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from tlqr_drake import load_scenario
from tlqr_drake.core import condensed_qp, dense_qp
from tlqr_drake.core.jacobians import (batched_step, curvature_coordinates, step_derivatives,
                                       step_jacobians, weighted_step_hessians)
from tlqr_drake.core.planner import NominalPlanner
from tlqr_drake.core.scenario import SolverSpec
from tlqr_drake.core.sqp import rollout_batched

from test_sqp import solved_by


def subproblem_at(scenario, controls, exact):
    """The condensed QP of the full horizon at the rollout of ``controls``."""
    planner = NominalPlanner(scenario)
    program = planner.program(scenario.horizon)
    program.initial_state.evaluator().set_bounds(scenario.starts.ravel(),
                                                 scenario.starts.ravel())
    condensed = planner.qp_program(scenario.horizon).condensed()
    condensed.begin()
    states = rollout_batched(scenario, scenario.starts, controls)
    return condensed, condensed.subproblem(states, controls, exact)


def unbounded(name):
    """The scenario with bounds and rate limits too wide to hold anywhere near its optimum."""
    scenario = load_scenario(name)
    wide = 100.0 * np.abs(scenario.control_upper[0]).max()
    return scenario.replace(control_lower=[-wide] * scenario.model.num_inputs,
                            control_upper=[wide] * scenario.model.num_inputs,
                            rate_limit=[wide] * scenario.model.num_inputs)


@pytest.mark.parametrize("name", ["car", "car_trailers"])
def test_the_exact_hessian_is_the_derivative_of_the_objectives_gradient(name):
    # Near the optimum the exact Hessian is convex and taken as it is.
    scenario = unbounded(name)
    optimum = NominalPlanner(solved_by(scenario, SolverSpec("snopt", {}))).nominal(
        feedback=False).controls
    controls = optimum + 1e-3 * np.random.default_rng(1).normal(size=optimum.shape)
    _, qp = subproblem_at(scenario, controls, exact=True)
    _, gauss_newton = subproblem_at(scenario, controls, exact=False)
    # Oracle: central differences of the QP's gradient, the objective's exact
    # (complex-step) gradient in the controls, along a few random directions.
    rng = np.random.default_rng(2)
    for _ in range(3):
        d = rng.normal(size=controls.shape)
        d /= np.abs(d).max()
        h = 1e-4
        plus = subproblem_at(scenario, controls + h * d, exact=False)[1].g
        minus = subproblem_at(scenario, controls - h * d, exact=False)[1].g
        oracle = (plus - minus) / (2 * h)
        np.testing.assert_allclose(qp.H @ d.ravel(), oracle, rtol=0,
                                   atol=1e-5 * np.abs(oracle).max())
        # Gauss-Newton differs from it by more than the tolerance: the test can fail.
        assert np.abs(gauss_newton.H @ d.ravel() - oracle).max() > 1e-3 * np.abs(oracle).max()


def test_weighted_step_hessians_match_second_differences_of_the_step():
    scenario = load_scenario("quadrotor")
    rng = np.random.default_rng(4)
    N, n, m = 3, scenario.model.num_states, scenario.model.num_inputs
    states, controls = 0.3 * rng.normal(size=(N, n)), 0.3 * rng.normal(size=(N, m))
    weights = rng.normal(size=(N, n))
    coordinates = curvature_coordinates(scenario, states, controls)
    # roll, pitch, yaw, wy, wz and the thrust: the rest enter the step linearly
    assert coordinates.tolist() == [3, 4, 5, 10, 11, 12]
    _, A, B, second = step_derivatives(scenario, states, controls, coordinates)
    np.testing.assert_array_equal(np.concatenate([A, B], axis=2), np.concatenate(
        step_jacobians(scenario, states, controls)[1:], axis=2))  # the same probes' Jacobians
    got = weighted_step_hessians(second, weights, coordinates, n + m)
    k, h = n + m, 1e-4
    for s in range(N):
        z = np.concatenate([states[s], controls[s]])

        def phi(v):
            return weights[s] @ batched_step(scenario, v[None, :n], v[None, n:])[0]
        oracle = np.empty((k, k))
        for a in range(k):
            for b in range(k):
                ea, eb = h * np.eye(k)[a], h * np.eye(k)[b]
                oracle[a, b] = (phi(z + ea + eb) - phi(z + ea - eb) - phi(z - ea + eb)
                                + phi(z - ea - eb)) / (4 * h * h)
        np.testing.assert_allclose(got[s], oracle, rtol=0, atol=2e-5 * np.abs(oracle).max())
    # The same second derivatives by AutoDiffXd Jacobians (a step without complex
    # numbers: every pair probed, then symmetrized).
    plain = SimpleNamespace(model=dataclasses.replace(scenario.model, symbolic=False),
                            parameters=scenario.parameters, dt=scenario.dt)
    _, A_ad, B_ad, second_ad = step_derivatives(plain, states, controls, coordinates)
    np.testing.assert_allclose(np.concatenate([A_ad, B_ad], axis=2),
                               np.concatenate([A, B], axis=2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(second_ad, second, rtol=0, atol=1e-5 * np.abs(second).max())


@pytest.mark.parametrize("name", ["car", "car_trailers", "three_cars"])
def test_far_from_a_minimum_the_qp_takes_gauss_newton(name):
    # The zero-control rollout: costates large, the exact Hessian indefinite on the
    # free controls, so the QP is Gauss-Newton's, bit for bit.
    scenario = load_scenario(name)
    controls = np.zeros((scenario.horizon, scenario.num_agents, scenario.model.num_inputs))
    _, exact = subproblem_at(scenario, controls, exact=True)
    _, gauss_newton = subproblem_at(scenario, controls, exact=False)
    assert not exact.exact_hessian
    np.testing.assert_array_equal(exact.H, gauss_newton.H)


def test_held_constraints_get_curvature_that_leaves_the_step_unchanged():
    # A QP whose exact Hessian is indefinite only along a bound that holds:
    # the convexified model has the same minimizer as the true one with that
    # bound active (solved on the free coordinate by hand).
    H = np.array([[2.0, 1.0], [1.0, -3.0]])
    g = np.array([-4.0, 1.0])
    qp = dense_qp.DenseQp(None, g, np.array([-10.0, 0.0]), np.array([10.0, 5.0]),
                          np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    model = condensed_qp._held_convex(qp, H)
    assert model is not None and np.all(np.linalg.eigvalsh(model) > 0)
    qp.H = model
    step = dense_qp.solve(qp).x
    np.testing.assert_allclose(step, [2.0, 0.0], atol=1e-12)  # min of x^2 - 4x, y held at 0
    # Indefinite on a free coordinate: no model.
    free = dense_qp.DenseQp(None, g, np.full(2, -10.0), np.full(2, 10.0),
                            np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    assert condensed_qp._held_convex(free, H) is None


def test_newton_reaches_the_tolerance_in_fewer_qps_than_gauss_newton(monkeypatch):
    scenario = load_scenario("quadrotor")
    solve, calls = dense_qp.solve, []

    def counted(*args, **kwargs):
        calls.append(1)
        return solve(*args, **kwargs)
    monkeypatch.setattr(dense_qp, "solve", counted)
    counts, costs = {}, {}
    for hessian in ("exact", "gauss_newton"):
        calls.clear()
        spec = SolverSpec("sqp", {"hessian": hessian})
        nominal = NominalPlanner(solved_by(scenario, spec)).nominal(feedback=False)
        counts[hessian], costs[hessian] = len(calls), nominal.cost
    assert costs["exact"] == pytest.approx(costs["gauss_newton"], rel=1e-8)
    assert counts["exact"] < counts["gauss_newton"]
