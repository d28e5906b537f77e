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
  ``plan_cost_to_go(scenario, states, controls, gains, previous_gains)``: the
  second-order cost-to-go of a deviation from a plan (``CostToGo``).
- ``TRIGGERS``: the replan trigger registry (``initial``, ``spliced``, ``current``,
  ``cost-to-go``, ``mahalanobis``, ``state``); ``TriggerSpec`` is a rule plus
  its threshold, dwell and scope (``scenario.replace(trigger={...})`` changes them);
  each rule's ``threshold`` says what its number means and which values it takes.
- ``compare_algorithms`` / ``run_example``: every algorithm on the same noise, the
  examples' one command line.

Each name is imported from its module on first use (``td.simulate`` loads
Drake then), so importing the package, or running ``tlqr-drake --help``, is
quick.
"""

import importlib
from typing import Any

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(["ALGORITHMS", "PAPER_ALGORITHMS", "Algorithm", "Replan", "get_algorithm"],
                    "tlqr_drake.core.algorithms"),
    **dict.fromkeys(["CostToGo", "plan_cost_to_go"], "tlqr_drake.core.cost_to_go"),
    "with_fields": "tlqr_drake.core.fields",
    **dict.fromkeys(["RobotModel", "get_model", "register_model"], "tlqr_drake.core.models"),
    **dict.fromkeys(["NominalPlanner", "Plan", "PlanningError"], "tlqr_drake.core.planner"),
    **dict.fromkeys(["Prediction", "predict"], "tlqr_drake.core.predict"),
    **dict.fromkeys(["Scenario", "ScenarioError", "list_scenarios", "load_scenario",
                     "parse_scenario"], "tlqr_drake.core.scenario"),
    **dict.fromkeys(["TRIGGERS", "Trigger", "TriggerSpec", "make_trigger"],
                    "tlqr_drake.core.triggers"),
    **dict.fromkeys(["compare_algorithms", "run_example"], "tlqr_drake.cli.compare"),
    **dict.fromkeys(["ClosedLoop", "build_closed_loop"], "tlqr_drake.diagrams.closed_loop"),
    **dict.fromkeys(["SimulationResult", "simulate"], "tlqr_drake.diagrams.simulate"),
    **dict.fromkeys(["InlineExecutor", "make_executor"], "tlqr_drake.montecarlo.executors"),
    **dict.fromkeys(["SweepOutcome", "SweepRequest", "run_sweep"],
                    "tlqr_drake.montecarlo.sweep"),
    "Axis": "tlqr_drake.montecarlo.grid",
    "read_runs": "tlqr_drake.analysis.sweep_data",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'tlqr_drake' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
