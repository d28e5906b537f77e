"""The trigger registry: quantities by hand on a linear system, eps = 0, dwell, scopes, bad input."""

import numpy as np
import pytest
from scipy.stats import chi2

from tlqr_drake.core.models import RobotModel, register_model
from tlqr_drake.core.planner import Plan
from tlqr_drake.core.scenario import ScenarioError, TriggerSpec, load_scenario, parse_scenario
from tlqr_drake.core.triggers import TRIGGERS, StepInputs, make_trigger
from tlqr_drake.core.fields import with_fields
from tlqr_drake.diagrams.closed_loop import build_closed_loop
from tlqr_drake.diagrams.simulate import run_closed_loop, simulate

DT = 0.1
A = np.array([[1.0, DT], [0.0, 1.0]])
B = np.array([[0.5 * DT ** 2], [DT]])


def _double_integrator(x, u, p, dt):
    return np.array([x[0] + dt * x[1] + 0.5 * dt ** 2 * u[0], x[1] + dt * u[0]])


LINEAR = register_model(RobotModel(
    name="trigger_test_double_integrator", state_names=("p", "v"), input_names=("a",),
    parameter_names=(), step=_double_integrator, position_indices=(0,)))

LINEAR_YAML = f"""
robot: {LINEAR.name}
dt: {DT}
horizon: 6
agents: [{{start: [0.0, 0.0], goal: [1.0, 0.0]}}]
control_lower: [-2.0]
control_upper: [3.0]
cost: {{state_weight: [4.0, 1.0], control_weight: [0.5], terminal_weight: [20.0, 2.0]}}
lqr: {{Q: [1.0, 1.0], R: [1.0], Qf: [1.0, 1.0]}}
"""


@pytest.fixture(scope="module")
def linear():
    return parse_scenario(LINEAR_YAML, name="linear")


def _plan(scenario):
    """A hand-made plan: a fixed control sequence, its rollout and a constant gain."""
    H = scenario.horizon
    controls = np.linspace(1.0, -0.5, H).reshape(H, 1, 1)
    states = np.zeros((H + 1, 1, 2))
    for t in range(H):
        states[t + 1, 0] = A @ states[t, 0] + B @ controls[t, 0]
    gains = np.tile(np.array([[[2.0, 1.5]]]), (H, 1, 1, 1))
    W, R, Wf, g = (scenario.state_weight, scenario.control_weight,
                   scenario.terminal_weight, scenario.goals[0])
    stage = [(s[0] - g) @ W @ (s[0] - g) + u[0] @ R @ u[0] for s, u in zip(states, controls)]
    stage.append((states[H, 0] - g) @ Wf @ (states[H, 0] - g))
    return Plan(0, states, controls, gains, np.array(stage), 0.0, 0.0, "hand")


def _inputs(step, plan, data, X, cost, epsilon):
    """The inputs of a test at ``step`` (no control: u_k comes after the test)."""
    return StepInputs(step=step, plan=plan, plan_data=data, states=X, controls=None,
                      cost=cost, epsilon=epsilon)


def _rollout_cost(scenario, plan, t, x):
    """The cost from step t tracking the plan from x (linear: exactly quadratic in x)."""
    W, R, Wf, g = (scenario.state_weight, scenario.control_weight,
                   scenario.terminal_weight, scenario.goals[0])
    total = 0.0
    for k in range(t, plan.horizon):
        u = plan.controls[k, 0] - plan.gains[k, 0] @ (x - plan.states[k, 0])
        total += (x - g) @ W @ (x - g) + u @ R @ u
        x = A @ x + B @ u
    return total + (x - g) @ Wf @ (x - g)


def test_cost_to_go_statistic_is_the_exact_cost_of_tracking_from_the_deviated_state(linear):
    plan = _plan(linear)
    trigger = make_trigger(TriggerSpec(rule="cost-to-go", threshold=0.05,
                                       criterion="one_sided"), linear, plan)
    data = trigger.plan_data(plan)
    X = plan.states[3] + np.array([[0.2, -0.4]])
    J = float(plan.stage_costs[:3].sum()) + 0.7  # 0.7 more than planned so far
    statistic, limit = trigger.exceeds(np.zeros(0), _inputs(3, plan, data, X, J, 0.3))
    predicted = J + _rollout_cost(linear, plan, 3, X[0])
    assert statistic[0] == pytest.approx((predicted - plan.cost) / plan.cost, rel=1e-9)
    assert limit[0] == 0.05
    # The first-order term matters: the plan is not a minimum in x.
    assert abs(data.gradient[3] @ np.array([0.2, -0.4])) > 0.1


def test_mahalanobis_statistic_uses_the_propagated_covariance_and_its_rank(linear):
    plan = _plan(linear)
    eps = 0.3
    trigger = make_trigger(TriggerSpec(rule="mahalanobis", threshold=0.99), linear, plan)
    sigma = eps ** 2 * trigger.plan_data(plan)  # the plan data is at eps = 1
    F = A - B @ plan.gains[0, 0]
    N = eps ** 2 * 3.0 ** 2 * (B @ B.T)  # u_max = max(|-2|, |3|) = 3
    S1 = N
    S2 = F @ S1 @ F.T + N
    np.testing.assert_allclose(sigma[1, 0], S1, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sigma[2, 0], S2, rtol=1e-12)
    e = np.array([0.01, -0.02])
    unit = trigger.plan_data(plan)
    d2, limit = trigger.exceeds(np.zeros(0), _inputs(2, plan, unit, plan.states[2] + e, 0.0, eps))
    assert d2[0] == pytest.approx(e @ np.linalg.solve(S2, e), rel=1e-9)
    assert limit[0] == pytest.approx(chi2.ppf(0.99, 2))
    # One step after the plan's start Sigma has rank 1 (noise enters through B).
    e1 = 0.05 * B[:, 0]
    d2, limit = trigger.exceeds(np.zeros(0), _inputs(1, plan, unit, plan.states[1] + e1, 0.0,
                                                     eps))
    assert d2[0] == pytest.approx(e1 @ e1 / np.trace(S1) * 1.0, rel=1e-9)
    assert limit[0] == pytest.approx(chi2.ppf(0.99, 1))
    # Without noise nothing is predicted and the rule cannot fire.
    d2, limit = trigger.exceeds(np.zeros(0), _inputs(2, plan, unit, plan.states[2] + e, 0.0, 0.0))
    assert d2[0] == 0 and limit[0] == np.inf


def test_one_built_loop_runs_every_noise_level_of_the_mahalanobis_rule(car):
    from tlqr_drake.diagrams.closed_loop import build_closed_loop

    variant = car.replace(trigger={"rule": "mahalanobis", "threshold": 0.99})
    loop = build_closed_loop(variant, "tlqr2")
    run_closed_loop(loop, 0.1, 3)
    reused = run_closed_loop(loop, 0.4, 3)
    fresh = run_closed_loop(build_closed_loop(variant, "tlqr2"), 0.4, 3)
    assert reused.replan_steps == fresh.replan_steps and fresh.replan_steps
    np.testing.assert_array_equal(reused.states, fresh.states)


@pytest.mark.parametrize("rule, threshold", [
    ("initial", 0.0), ("spliced", 0.0), ("current", 0.0), ("cost-to-go", 1e-9),
    ("mahalanobis", 0.5), ("state", 0.0)])
def test_without_noise_no_rule_fires(car, rule, threshold):
    result = simulate(car.replace(trigger={"rule": rule, "threshold": threshold}), "tlqr2", 0.0, seed=2)
    assert result.replan_steps == []
    assert result.J == pytest.approx(result.Jbar, rel=1e-9)


def test_spliced_equals_initial_until_the_first_replan_then_differs(car):
    initial = simulate(car.replace(trigger={"rule": "initial"}), "tlqr2", 0.4, seed=3)
    spliced = simulate(car.replace(trigger={"rule": "spliced"}), "tlqr2", 0.4, seed=3)
    first = initial.replan_steps[0]
    assert spliced.replan_steps[0] == first
    np.testing.assert_array_equal(spliced.states[:first + 1], initial.states[:first + 1])
    # The spliced curve keeps the planned cost of the earlier steps: fewer replans here.
    assert spliced.replan_steps != initial.replan_steps
    assert len(spliced.replan_steps) < len(initial.replan_steps)


@pytest.mark.parametrize("rule, threshold", [("spliced", 0.02), ("current", 0.02),
                                             ("initial", 0.02), ("state", 0.2),
                                             ("mahalanobis", 0.99)])
def test_agent_scope_of_one_agent_is_team_scope(car, rule, threshold):
    team = simulate(car.replace(trigger={"rule": rule, "threshold": threshold}), "tlqr2", 0.4,
                    seed=6)
    agent = simulate(car.replace(trigger={"rule": rule, "threshold": threshold,
                                          "scope": "agent"}), "tlqr2", 0.4, seed=6)
    assert agent.replan_steps == team.replan_steps and team.replan_steps
    np.testing.assert_allclose(agent.states, team.states, rtol=0, atol=1e-9)


@pytest.mark.parametrize("kwargs, message", [
    ({"trigger": "sometimes"}, "trigger.rule: unknown 'sometimes'; choose one of"),
    ({"trigger": "mahalanobis", "threshold": 1.5},
     "rule 'mahalanobis' takes a chi-square level in (0, 1)"),
    ({"trigger": "mahalanobis", "threshold": 0.0}, "chi-square level in (0, 1), e.g. 0.99, got 0.0"),
    ({"trigger": "state", "threshold": -1.0}, "rule 'state' takes a distance >= 0 [m]"),
    ({"trigger": "cost-to-go", "trigger_scope": "agent"},
     "trigger.scope: rule 'cost-to-go' has no per-agent form"),
    ({"trigger_scope": "crowd"}, "trigger.scope: 'crowd' not in ('team', 'agent')"),
])
def test_bad_trigger_is_one_clear_error_before_anything_runs(car, kwargs, message):
    fields = {"trigger": "trigger.rule", "threshold": "trigger.threshold",
              "trigger_scope": "trigger.scope"}
    with pytest.raises(ScenarioError) as error:
        simulate(with_fields(car, {fields[k]: v for k, v in kwargs.items()}), "tlqr2", 0.4, 0)
    assert message in str(error.value)


def test_bad_trigger_in_a_file_names_the_field(car):
    text = car.text.replace("dwell: 0 ", "dwell: -2 ")
    with pytest.raises(ScenarioError, match="trigger.dwell: must be an integer >= 0"):
        parse_scenario(text, name="bad_dwell")
    with pytest.raises(ScenarioError, match="trigger.rule: unknown 'cumulative'"):
        simulate(parse_scenario(car.text.replace("rule: spliced", "rule: cumulative"),
                                name="bad_rule"), "tlqr2", 0.4, 0)


def test_registry_names_and_shipped_defaults_follow_the_reference_code():
    assert list(TRIGGERS) == ["initial", "spliced", "current", "initial-stages",
                              "spliced-stages", "cost-to-go", "mahalanobis", "state"]
    for name, rule, source in [("car", "spliced", "car_like/MT_LQR_2.py"),
                               ("car_obstacles", "spliced", "car_like/MT_LQR_2.py"),
                               ("three_cars", "spliced", "car_like/MT_LQR_2.py"),
                               ("quadrotor", "spliced-stages", "quad/TLQR2_sims.py"),
                               ("car_trailers", "initial-stages",
                                "carlike_w_trailers/TLQR_replan_sims.py")]:
        scenario = load_scenario(name)
        assert scenario.trigger.rule == rule and scenario.trigger.scope == "team"
        assert source in scenario.text


def test_trigger_memory_is_in_the_context_not_the_system(car):
    loop = build_closed_loop(car.replace(trigger={"rule": "current", "scope": "agent"}), "tlqr2")
    # Two runs of one built diagram: the second inherits nothing from the first.
    a, b = run_closed_loop(loop, 0.4, 3), run_closed_loop(loop, 0.4, 3)
    assert a.replan_steps == b.replan_steps and a.replan_steps
    np.testing.assert_array_equal(a.states, b.states)


def test_the_older_reference_key_still_reads_as_the_rule(car):
    text = car.text.replace("rule: spliced", "reference: current")
    assert parse_scenario(text, name="old_current").trigger.rule == "current"
    with pytest.raises(ScenarioError, match="trigger.reference: 'spliced' not in"):
        parse_scenario(car.text.replace("rule: spliced", "reference: spliced"), name="old")


@pytest.mark.parametrize("rule, inside, outside, help_text", [
    ("spliced", [0.0, 0.02, np.inf], [-1e-12, np.nan],
     "a relative cost deviation >= 0, e.g. 0.02 (2%)"),
    ("mahalanobis", [1e-9, 0.99], [0.0, 1.0, np.inf, np.nan],
     "a chi-square level in (0, 1), e.g. 0.99"),
    ("state", [0.0, 3.5], [-0.1, np.nan], "a distance >= 0 [m], e.g. 0.2"),
])
def test_each_rule_declares_its_threshold_range_which_the_scenario_check_applies(
        linear, rule, inside, outside, help_text):
    threshold = TRIGGERS[rule].threshold
    assert threshold.help == help_text
    for value in inside:
        assert threshold.contains(value)
        assert linear.replace(trigger={"rule": rule, "threshold": float(value)}
                              ).trigger.threshold == value
    for value in outside:
        assert not threshold.contains(value)
        with pytest.raises(ScenarioError, match=rf"trigger.threshold: rule '{rule}' takes"):
            linear.replace(trigger={"rule": rule, "threshold": float(value)})
