"""The closed loop's outputs: noise-free tracking, seeds, the trigger, failures."""


import numpy as np
import pytest

from tlqr_drake.core import costs
from tlqr_drake.diagrams.closed_loop import build_closed_loop
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.core.scenario import SolverSpec


@pytest.mark.parametrize("name", ["tlqr", "tlqr2", "mpc"])
def test_without_noise_every_full_horizon_algorithm_follows_the_nominal(car, name):
    result = simulate(car, name, 0.0, seed=5)
    np.testing.assert_allclose(result.states, result.nominal_states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.controls, result.nominal_controls, rtol=0, atol=1e-6)
    assert result.J == pytest.approx(result.Jbar, rel=1e-6)
    assert np.all(result.noise == 0.0)
    if name == "tlqr2":
        assert result.replan_steps == []


def test_without_noise_mpc_sh_is_its_own_deterministic_receding_horizon(car):
    # A 7-step plan is not the 35-step nominal, so MPC-SH's path differs from it,
    # costs more, and is the same for every seed.
    a, b = simulate(car, "mpc-sh", 0.0, seed=1), simulate(car, "mpc-sh", 0.0, seed=2)
    np.testing.assert_array_equal(a.states, b.states)
    assert a.J > a.Jbar
    assert a.replan_steps == list(range(car.horizon))


def test_same_seed_identical_results_different_seed_different_noise(car):
    a, b = simulate(car, "tlqr2", 0.4, seed=7), simulate(car, "tlqr2", 0.4, seed=7)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.noise, b.noise)
    assert a.J == b.J and a.replan_steps == b.replan_steps
    c = simulate(car, "tlqr2", 0.4, seed=8)
    assert not np.allclose(a.noise, c.noise)
    # Common random numbers: the noise depends on the seed, not on the algorithm.
    np.testing.assert_array_equal(simulate(car, "mpc", 0.4, seed=7).noise, a.noise)


def test_noise_is_epsilon_times_u_max_times_a_standard_normal(car):
    draws = np.concatenate([simulate(car, "tlqr", 0.5, seed=s).noise[:, 0]
                            for s in range(40)])
    standardized = draws / (0.5 * car.noise_scale)
    assert standardized.shape == (40 * car.horizon, 2)
    # 1400 draws per input: mean within 4 standard errors, std within 10%.
    assert np.all(np.abs(standardized.mean(axis=0)) < 4 / np.sqrt(len(draws)))
    assert np.all(np.abs(standardized.std(axis=0) - 1) < 0.1)
    assert abs(np.corrcoef(standardized.T)[0, 1]) < 0.1


def _deviations(result, scenario):
    """|S_k - Sbar_k| / Sbar_k at k = 1..T (index k - 1): each control with the state
    it leads to, the run's and the nominal's (the authors' car indexing)."""
    pairs = [(result.states, result.controls),
             (result.nominal_states, result.nominal_controls)]
    actual, reference = (np.cumsum([costs.stage_cost(X[m + 1], U[m], scenario)
                                    for m in range(len(U))]) for X, U in pairs)
    return np.abs(actual - reference) / reference


def test_zero_threshold_replans_wherever_the_cost_deviates(car):
    result = simulate(car.replace(trigger={"threshold": 0.0, "rule": "initial"}), "tlqr2", 0.3,
                      seed=4)
    deviation = _deviations(result, car)
    # The trigger at step k looks at S_k, which ends with x_k's state cost.
    expected = [k for k in range(1, car.horizon) if deviation[k - 1] > 0]
    assert result.replan_steps == expected
    # Step 0's noise is in x_1 already, so every test fires.
    assert deviation[0] > 0.0 and expected == list(range(1, car.horizon))
    # On stages, c(x_0, u_0) is the nominal's (noise first acts on x_1): one step later.
    stages = simulate(car.replace(trigger={"threshold": 0.0, "rule": "initial-stages"}),
                      "tlqr2", 0.3, seed=4)
    assert stages.replan_steps == list(range(2, car.horizon))


def test_infinite_threshold_never_replans_and_equals_tlqr(car):
    result = simulate(car.replace(trigger={"threshold": np.inf}), "tlqr2", 1.0, seed=4)
    assert result.replan_steps == []
    np.testing.assert_array_equal(result.states, simulate(car, "tlqr", 1.0, seed=4).states)


def test_two_percent_threshold_fires_exactly_where_the_deviation_exceeds_it(car):
    result = simulate(car, "tlqr2", 0.4, seed=3)
    assert 0 < len(result.replan_steps) < car.horizon - 1
    # Before the first replan the run is T-LQR's; its deviation crosses 2% there.
    first = result.replan_steps[0]
    tlqr = simulate(car, "tlqr", 0.4, seed=3)
    deviation = _deviations(tlqr, car)
    assert deviation[first - 1] > 0.02
    assert np.all(deviation[:first - 1] <= 0.02)


def test_failing_replans_keep_the_previous_plan_and_are_recorded(car):
    limited = car.replace(solvers={"replan": SolverSpec("snopt", {"Major iterations limit": 1})})
    result = simulate(limited, "tlqr2", 0.4, seed=3)
    # One SNOPT iteration cannot close the dynamics gaps: every attempt fails,
    # from the step where the 2% trigger first fires to the end.
    first = simulate(car, "tlqr2", 0.4, seed=3).replan_steps[0]
    assert [e.step for e in result.solver_failures] == list(range(first, car.horizon))
    assert all("kIterationLimit" in e.message and "dynamics[t=0,agent=0]" in e.message
               for e in result.solver_failures)
    assert result.replan_steps == []
    # The nominal was kept throughout, so the run is T-LQR's, and it completed.
    np.testing.assert_array_equal(result.states,
                                  simulate(limited, "tlqr", 0.4, seed=3).states)
    assert result.metrics()["solver_failures"] == car.horizon - first


@pytest.mark.parametrize("kwargs, field", [
    (dict(algorithm="lqg"), "algorithm"),
    (dict(epsilon=-0.1), "epsilon"),
    (dict(epsilon=float("nan")), "epsilon"),
    (dict(seed=-1), "seed"),
    (dict(seed=2**32), "seed"),
    (dict(control_horizon=0), "control_horizon"),
    (dict(threshold=-0.01), "threshold"),
])
def test_bad_run_arguments_fail_before_anything_is_simulated(car, kwargs, field):
    arguments = dict(algorithm="tlqr2", epsilon=0.1, seed=0) | kwargs
    with pytest.raises(ValueError, match=field):
        scenario = car
        if "control_horizon" in arguments:
            scenario = car.replace(control_horizon=arguments.pop("control_horizon"))
        if "threshold" in arguments:
            scenario = car.replace(trigger={"threshold": arguments.pop("threshold")})
        simulate(scenario, **arguments)


def test_metrics_keys_and_values(car):
    result = simulate(car, "tlqr2", 0.4, seed=3)
    m = result.metrics()
    assert m["cost_ratio"] == pytest.approx(m["J"] / m["Jbar"])
    assert m["replans"] == len(m["replan_steps"])
    assert m["planning_time_s"] == pytest.approx(sum(m["planning_time_per_step"]))
    assert len(m["planning_time_per_step"]) == car.horizon
    # In-loop planning happens exactly at the replan steps.
    assert [k for k, t in enumerate(m["planning_time_per_step"]) if t > 0] == m["replan_steps"]
    assert m["initial_plan_time_s"] > 0
    final = result.states[-1, 0, :2]
    assert m["final_goal_error"] == pytest.approx(np.linalg.norm(final - car.goals[0, :2]))


def test_initial_plan_time_counts_each_plan_made_before_step_0_once(car):
    from tlqr_drake.diagrams.closed_loop import first_plan, nominal_plan

    nominal = nominal_plan(car)
    short = first_plan(car, car.control_horizon, None)
    for name in ("tlqr", "tlqr2", "mpc"):
        assert simulate(car, name, 0.1, 0).initial_plan_time_s == nominal.solve_time_s
    assert simulate(car, "mpc-sh", 0.1, 0).initial_plan_time_s == pytest.approx(
        nominal.solve_time_s + short.solve_time_s)
