"""The stored path is the model's position states, wherever they sit in the state."""

import numpy as np

from tlqr_drake.core.models import RobotModel, register_model
from tlqr_drake.core.scenario import parse_scenario
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep


def _velocity_first(x, u, p, dt):
    """A double integrator whose state is (v, p): the position is the second state."""
    return np.array([x[0] + dt * u[0], x[1] + dt * x[0] + 0.5 * dt ** 2 * u[0]])


MODEL = register_model(RobotModel(
    name="stored_path_velocity_first", state_names=("v", "p"), input_names=("a",),
    parameter_names=(), step=_velocity_first, position_indices=(1,)))

YAML = f"""
robot: {MODEL.name}
dt: 0.1
horizon: 8
agents: [{{start: [0.0, 0.0], goal: [0.0, 1.0]}}]
control_lower: [-3.0]
control_upper: [3.0]
cost: {{state_weight: [1.0, 4.0], control_weight: [0.5], terminal_weight: [2.0, 20.0]}}
lqr: {{Q: [1.0, 1.0], R: [1.0], Qf: [1.0, 1.0]}}
"""


def test_the_stored_path_is_the_position_states_of_the_run(tmp_path):
    scenario = parse_scenario(YAML, name="velocity_first")
    store_path = tmp_path / "results.sqlite"
    run_sweep(scenario, SweepRequest(["tlqr"], [0.3], 1), store_path, InlineExecutor(),
              progress=False)
    with ResultsStore(store_path, readonly=True) as store:
        (row,) = store.runs()
        series = store.series(row["id"])
    result = simulate(scenario, "tlqr", 0.3, row["seed"])
    np.testing.assert_allclose(series["path"], result.states[..., [1]], atol=1e-6)
    np.testing.assert_allclose(series["nominal_path"], result.nominal_states[..., [1]],
                               atol=1e-6)
    assert np.asarray(series["path"]).shape == (9, 1, 1)
