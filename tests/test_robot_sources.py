"""The three robot sources: hand-written step, continuous-time ODE + integrator, MultibodyPlant.

Each against an independent oracle: the ODE's rk4 step against scipy's
solve_ivp, euler and semi-implicit euler against steps written out by hand,
the URDF acrobot against Drake's own AcrobotPlant, the plant's Jacobians
against central differences.
"""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.examples import AcrobotPlant
from scipy.integrate import solve_ivp

import tlqr_drake as td
from tlqr_drake import RobotModel, ScenarioError, parse_scenario, register_model
from tlqr_drake.core.jacobians import step_jacobians
from tlqr_drake.core.models.integrators import Integrator


def pendulum_derivatives(x, u, p):
    """A torque-driven damped pendulum: theta' = w, w' = -g/l sin(theta) - b w + u/(m l^2)."""
    gravity, length, damping, mass = p[0], p[1], p[2], p[3]
    return np.array([x[1], -gravity / length * np.sin(x[0]) - damping * x[1]
                     + u[0] / (mass * length ** 2)])


PENDULUM = RobotModel(name="test_pendulum_ode", state_names=("theta", "w"),
                      input_names=("torque",),
                      parameter_names=("gravity", "length", "damping", "mass"),
                      derivatives=pendulum_derivatives, position_indices=(0, 1),
                      configuration_size=1)
P = np.array([9.81, 0.8, 0.3, 1.2])


def unicycle_derivatives(x, u, p):
    """x' = v cos(theta), y' = v sin(theta), theta' = omega."""
    return np.array([u[0] * np.cos(x[2]), u[0] * np.sin(x[2]), u[1]])


UNICYCLE = register_model(RobotModel(
    name="test_unicycle_ode", state_names=("x", "y", "theta"), input_names=("v", "omega"),
    parameter_names=(), derivatives=unicycle_derivatives))

UNICYCLE_YAML = """
robot: test_unicycle_ode
integrator: {method: rk4, substeps: 2}
dt: 0.2
horizon: 15
agents:
  - start: [0.0, 0.0, 0.0]
    goal: [2.0, 1.0, 1.5707963267948966]
control_lower: [-2.0, -1.5]
control_upper: [2.0, 1.5]
cost: {state_weight: [1, 1, 0.1], control_weight: [0.5, 0.5], terminal_weight: [200, 200, 50]}
lqr: {Q: [10, 10, 1], R: [1, 1], Qf: [100, 100, 10]}
solvers:
  initial: {solver: snopt, options: {}}
  replan: {solver: snopt, options: {}}
"""


def _exact(x0, u, dt):
    """One step of the pendulum under constant u by solve_ivp at tolerances far below rk4's."""
    solution = solve_ivp(lambda t, x: pendulum_derivatives(x, u, P), (0.0, dt), x0,
                         method="DOP853", rtol=1e-13, atol=1e-13)
    return solution.y[:, -1]


def test_rk4_step_matches_solve_ivp_with_fourth_order_error():
    x0, u = np.array([2.3, -1.1]), np.array([0.7])
    errors = []
    for dt in (0.1, 0.05):
        step = PENDULUM.with_integrator(Integrator("rk4", 1)).step
        errors.append(np.abs(step(x0, u, P, dt) - _exact(x0, u, dt)).max())
    assert errors[0] < 2e-4       # omega dt ~ 0.35 for this pendulum
    # One rk4 step's error is O(dt^5): halving dt divides it by about 32.
    assert 20 < errors[0] / errors[1] < 45
    substeps = PENDULUM.with_integrator(Integrator("rk4", 4)).step(x0, u, P, 0.1)
    np.testing.assert_allclose(substeps, _exact(x0, u, 0.1), atol=errors[0] / 100)


def test_euler_and_semi_implicit_euler_are_the_steps_written_by_hand():
    x0, u, dt = np.array([0.4, 1.5]), np.array([-0.2]), 0.1
    g, l, b, m = P

    def acceleration(theta, w):
        return -g / l * np.sin(theta) - b * w + u[0] / (m * l ** 2)

    euler = PENDULUM.with_integrator(Integrator("euler", 1)).step(x0, u, P, dt)
    np.testing.assert_allclose(euler, [0.4 + dt * 1.5, 1.5 + dt * acceleration(0.4, 1.5)],
                               rtol=0, atol=1e-15)
    # Two substeps of semi-implicit euler: velocity first, then the angle with it.
    theta, w, h = 0.4, 1.5, dt / 2
    for _ in range(2):
        w = w + h * acceleration(theta, w)
        theta = theta + h * w
    semi = PENDULUM.with_integrator(Integrator("semi_implicit_euler", 2)).step(x0, u, P, dt)
    np.testing.assert_allclose(semi, [theta, w], rtol=0, atol=1e-15)


def test_the_discretized_step_runs_on_every_scalar_type_with_the_same_jacobians():
    """Complex-step (the planner's SQP) and AutoDiffXd (the gains) derivatives agree."""
    scenario = parse_scenario(UNICYCLE_YAML, name="unicycle")
    rng = np.random.default_rng(2)
    states, controls = rng.normal(size=(6, 3)), rng.normal(size=(6, 2))
    f, A, B = step_jacobians(scenario, states, controls)
    for k in range(6):
        z = InitializeAutoDiff(np.concatenate([states[k], controls[k]]))[:, 0]
        out = np.asarray(scenario.model.step(z[:3], z[3:], scenario.parameters, scenario.dt))
        np.testing.assert_allclose(np.hstack([A[k], B[k]]), ExtractGradient(out), atol=1e-12)
        np.testing.assert_allclose(f[k], scenario.model.step(
            states[k], controls[k], scenario.parameters, scenario.dt), atol=1e-15)


def test_an_ode_robot_closed_loop_follows_the_continuous_dynamics():
    """At eps = 0, T-LQR's simulated states are the ODE integrated under its controls."""
    scenario = parse_scenario(UNICYCLE_YAML, name="unicycle")
    result = td.simulate(scenario, "tlqr", 0.0, 0)
    assert result.metrics()["cost_ratio"] == pytest.approx(1.0, abs=1e-9)
    x = result.states[0, 0]
    for t, u in enumerate(result.controls[:, 0]):
        x = solve_ivp(lambda _, s: unicycle_derivatives(s, u, None), (0.0, scenario.dt), x,
                      rtol=1e-12, atol=1e-12).y[:, -1]
        # rk4 with 2 substeps of 0.1 s: local error ~1e-7 a step.
        np.testing.assert_allclose(result.states[t + 1, 0], x, atol=1e-5)
        x = result.states[t + 1, 0]
    assert np.abs(result.states[-1, 0, :2] - [2.0, 1.0]).max() < 0.1


def test_integrator_section_errors_name_the_field():
    with pytest.raises(ScenarioError, match=r"^integrator: robot 'car' is a discrete step"):
        td.load_scenario("car").replace(integrator={"method": "rk4"})
    base = parse_scenario(UNICYCLE_YAML, name="unicycle")
    with pytest.raises(ScenarioError, match=r"^integrator.method: 'rk5' not in"):
        base.replace(integrator={"method": "rk5"})
    with pytest.raises(ScenarioError, match=r"^integrator.substeps: must be an integer >= 1"):
        base.replace(integrator={"substeps": 0})
    with pytest.raises(ScenarioError, match=r"semi_implicit_euler needs the model's "
                                            "configuration_size"):
        base.replace(integrator={"method": "semi_implicit_euler"})
    with pytest.raises(ValueError, match="give step= or derivatives=, not both"):
        RobotModel("both", ("x",), ("u",), (), step=lambda x, u, p, dt: x,
                   derivatives=lambda x, u, p: u)


# ---------------------------------------------------------------------------
# MultibodyPlant robots


def _acrobot_oracle_derivatives(x, u):
    """xdot from Drake's hand-written AcrobotPlant (the same parameters as Acrobot.urdf)."""
    plant = AcrobotPlant()
    context = plant.CreateDefaultContext()
    context.SetContinuousState(x)
    plant.get_input_port(0).FixValue(context, u)
    return plant.EvalTimeDerivatives(context).CopyToVector()


def test_urdf_acrobot_dynamics_equal_drakes_acrobot_plant():
    acrobot = td.load_scenario("acrobot")
    assert acrobot.model.state_names == ("shoulder_q", "elbow_q", "shoulder_w", "elbow_w")
    assert acrobot.model.input_names == ("elbow",)
    rng = np.random.default_rng(5)
    for _ in range(20):
        x, u = rng.uniform(-3, 3, 4), rng.uniform(-5, 5, 1)
        np.testing.assert_allclose(acrobot.model.derivatives(x, u, acrobot.parameters),
                                   _acrobot_oracle_derivatives(x, u), rtol=0, atol=1e-9)


def test_plant_step_jacobians_by_autodiff_equal_central_differences():
    acrobot = td.load_scenario("acrobot")
    rng = np.random.default_rng(6)
    states, controls = rng.uniform(-2, 2, (4, 4)), rng.uniform(-4, 4, (4, 1))
    f, A, B = step_jacobians(acrobot, states, controls)
    h = 1e-6

    def step(x, u):
        return acrobot.model.step(x, u, acrobot.parameters, acrobot.dt)

    for k in range(4):
        x, u = states[k], controls[k]
        np.testing.assert_allclose(f[k], step(x, u), atol=1e-15)
        fd_A = np.array([step(x + h * e, u) - step(x - h * e, u) for e in np.eye(4)]).T / (2 * h)
        fd_B = (step(x, u + h) - step(x, u - h))[:, None] / (2 * h)
        np.testing.assert_allclose(A[k], fd_A, atol=1e-7)
        np.testing.assert_allclose(B[k], fd_B, atol=1e-7)
    assert np.abs(B).max() > 1e-3


def test_a_plant_robot_refuses_symbolic_values_in_one_line():
    from pydrake.symbolic import MakeVectorVariable
    acrobot = td.load_scenario("acrobot")
    with pytest.raises(TypeError, match="takes float and AutoDiffXd values, got Variable"):
        acrobot.model.derivatives(MakeVectorVariable(4, "x"), np.zeros(1), ())


def test_a_plant_robot_plans_and_tracks_with_snopt():
    """A short acrobot horizon: SNOPT's plan through the AutoDiffXd constraints, tracked at eps 0."""
    acrobot = td.load_scenario("acrobot").replace(horizon=12)
    result = td.simulate(acrobot, "tlqr", 0.0, 0)
    assert result.metrics()["cost_ratio"] == pytest.approx(1.0, abs=1e-9)
    # The simulated robot is the same plant and the same rk4 step.
    x = result.states[0, 0]
    for t, u in enumerate(result.controls[:, 0]):
        x = acrobot.model.step(x, u, acrobot.parameters, acrobot.dt)
    np.testing.assert_allclose(result.states[-1, 0], x, atol=1e-12)
    assert np.abs(result.controls).max() > 0.5  # it does push


def test_robot_model_errors_name_the_field(tmp_path):
    acrobot = td.load_scenario("acrobot")
    with pytest.raises(ScenarioError, match=r"^robot.model: no such file 'nowhere.urdf'"):
        acrobot.replace(robot={"model": "nowhere.urdf"})
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(ScenarioError, match=r"^robot.model: .* has no actuators"):
        acrobot.replace(robot={"model": str(bad)})


@pytest.mark.slow
def test_sqp_started_at_snopts_acrobot_plan_stays_at_its_cost():
    from tlqr_drake.core import costs
    from tlqr_drake.core.planner import NominalPlanner, rollout
    acrobot = td.load_scenario("acrobot")
    snopt = NominalPlanner(acrobot).nominal()
    sqp = NominalPlanner(acrobot.replace(solvers={"initial": {
        "solver": "sqp", "options": {"max_iterations": 50}}}))
    controls, _, name, _ = sqp.solve(acrobot.starts, np.zeros((1, 1)), acrobot.horizon,
                                     snopt.states, snopt.controls, "initial")
    cost = costs.trajectory_stage_costs(rollout(acrobot, acrobot.starts, controls), controls,
                                        acrobot).sum()
    assert name == "sqp" and cost == pytest.approx(snopt.cost, rel=1e-6)


def test_a_store_reads_a_plant_scenario_from_its_description_without_the_plant():
    from tlqr_drake.core.robot_description import describe, stored_scenario
    acrobot = td.load_scenario("acrobot")
    stored = stored_scenario(acrobot.text, "acrobot", describe(acrobot.model))
    assert stored.model is not acrobot.model and not stored.model.symbolic
    assert stored.model.state_names == acrobot.model.state_names
    assert stored.model.model_url == "package://drake/examples/acrobot/Acrobot.urdf"
    with pytest.raises(RuntimeError, match="holds its description, not its dynamics"):
        stored.model.step(acrobot.starts[0], np.zeros(1), (), acrobot.dt)
