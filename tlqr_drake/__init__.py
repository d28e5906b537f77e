"""tlqr-drake: decoupled feedback (T-LQR, T-LQR2, MT-LQR) against MPC under actuator noise.

The public API, for building and simulating closed loops in Python and for
Monte Carlo sweeps. Each name is documented where it is defined:

- ``load_scenario(name_or_path)``: a shipped scenario (``car``, ``three_cars``,
  ...) or any scenario YAML file, validated; ``parse_scenario(text)`` for text.
  ``scenario.replace(horizon=50, trigger={"threshold": 0.05})`` makes a variant
  whose text and hash follow from its fields (what workers rebuild);
  ``with_fields(scenario, {"trigger.threshold": 0.05, "agents[0].goal": [...]})``
  does the same by dotted field paths (a study axis's names).
- ``build_closed_loop(scenario, algorithm)``: the Drake Diagram (robots with
  actuator-noise ports, tracking controllers, plan coordinator, running
  cost, replan trigger), built once for any eps and seed;
  ``loop.new_context(epsilon, seed)`` is where a run's eps and seed enter.
- ``simulate(scenario, algorithm, epsilon, seed)``: one closed-loop run (the
  Diagram built once per scenario and algorithm); returns a
  ``SimulationResult`` (states, controls, costs, replans).
- ``run_sweep(scenario, SweepRequest(..., axes=[Axis(field, values)]), store_path,
  executor)``: the variant x algorithm x epsilon x run grid into an SQLite
  store that resumes; ``read_runs(store_path)`` reads it back, one column
  per varied field.
- ``RobotModel`` and ``register_model(model)``: bring your own robot (one
  discrete-time step function); a scenario may also name it as
  ``robot: module:attribute`` (docs/own-robot.md).
- ``ALGORITHMS``: the algorithm registry (``tlqr``, ``tlqr2``, ``mpc``, ``tpfc``, ...).
- ``predict(scenario, algorithm, epsilons, nominal)``: predicted mean and std of
  J/Jbar and the state covariances of a tracking policy, without simulation;
  ``plan_cost_to_go(scenario, states, controls, gains)``: the second-order
  cost-to-go of a deviation from a plan (``CostToGo``).
- ``TRIGGERS``: the replan trigger registry (``initial``, ``spliced``, ``current``,
  ``cost-to-go``, ``mahalanobis``, ``state``); ``TriggerSpec`` is a rule plus
  its threshold, dwell and scope (``scenario.replace(trigger={...})`` changes them).
- ``compare_algorithms`` / ``run_example``: every algorithm on the same noise, the
  examples' one command line.
"""

from tlqr_drake.core.algorithms import ALGORITHMS, PAPER_ALGORITHMS, Algorithm, get_algorithm
from tlqr_drake.core.cost_to_go import CostToGo, plan_cost_to_go
from tlqr_drake.core.fields import with_fields
from tlqr_drake.core.models import RobotModel, get_model, register_model
from tlqr_drake.core.planner import NominalPlanner, Plan, PlanningError
from tlqr_drake.core.predict import Prediction, predict
from tlqr_drake.core.scenario import Scenario, ScenarioError, TriggerSpec, list_scenarios, load_scenario, parse_scenario
from tlqr_drake.core.triggers import TRIGGERS, Trigger, make_trigger
from tlqr_drake.cli.compare import compare_algorithms, run_example
from tlqr_drake.diagrams.closed_loop import ClosedLoop, build_closed_loop
from tlqr_drake.diagrams.simulate import SimulationResult, simulate
from tlqr_drake.montecarlo.executors import InlineExecutor, make_executor
from tlqr_drake.montecarlo.grid import Axis
from tlqr_drake.montecarlo.sweep import SweepOutcome, SweepRequest, run_sweep
from tlqr_drake.analysis.sweep_data import read_runs

__all__ = [
    "ALGORITHMS", "PAPER_ALGORITHMS", "Algorithm", "get_algorithm",
    "CostToGo", "plan_cost_to_go", "with_fields", "Axis", "read_runs", "Prediction", "predict",
    "RobotModel", "get_model", "register_model",
    "NominalPlanner", "Plan", "PlanningError",
    "Scenario", "ScenarioError", "list_scenarios", "load_scenario", "parse_scenario",
    "TRIGGERS", "Trigger", "TriggerSpec", "make_trigger",
    "compare_algorithms", "run_example",
    "ClosedLoop", "build_closed_loop", "SimulationResult", "simulate",
    "InlineExecutor", "make_executor", "SweepOutcome", "SweepRequest", "run_sweep",
]
