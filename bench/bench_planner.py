"""Planner timings by solver: nominal plan, one MPC step, a whole MPC run.

Medians over repeats, all in one process, so ratios compare like with like.
The nominal is solved cold (every agent standing still, zero controls) with
each solver as the ``initial`` solver; the MPC step and run use each solver
as the ``replan`` solver at eps = 0.4 on the same seeds (the nominal stays the
scenario's own). ``rti`` applies only to replans (it is one step from a warm
start); ``sqp:N`` is SQP stopped after N iterations, plain ``sqp`` iterates to its
tolerance.

Run: .venv/bin/python bench/bench_planner.py [--scenario car] [--repeats N] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

import numpy as np

from tlqr_drake.core.planner import NominalPlanner
from tlqr_drake.core.scenario import Scenario, load_scenario, with_solvers
from tlqr_drake.diagrams.simulate import simulate

NOMINAL_SOLVERS = ("ipopt", "snopt", "sqp")
REPLAN_SOLVERS = ("ipopt", "snopt", "sqp", "sqp:3", "sqp:2", "rti")
EPSILON = 0.4


def variant(scenario: Scenario, role: str, label: str) -> Scenario:
    """The scenario with ``label`` as its ``role`` solver; ``sqp:N`` is N-iteration SQP.

    Plain ``sqp`` iterates to its tolerance whatever the scenario's sqp options.
    """
    name, _, iterations = label.partition(":")
    if name != "sqp":
        return with_solvers(scenario, **{role: name})
    options = {"max_iterations": int(iterations)} if iterations else {}
    return scenario.replace(solvers={role: {"solver": name, "options": options}})


def nominal_ms(scenario: Scenario, solver: str, repeats: int) -> tuple[float, float]:
    """Median cold solve time [ms] of the full-horizon nominal, and its cost."""
    planner = NominalPlanner(variant(scenario, "initial", solver))
    planner.nominal(feedback=False)  # builds the programs once
    M, m, H = scenario.num_agents, scenario.model.num_inputs, scenario.horizon
    guess_states = np.repeat(scenario.starts[None], H + 1, axis=0)
    times, cost = [], None
    for _ in range(repeats):
        elapsed = planner.solve(scenario.starts, np.zeros((M, m)), H, guess_states,
                                np.zeros((H, M, m)), "initial").wall_time_s
        times.append(elapsed)
    cost = planner.nominal(feedback=False).cost
    return 1e3 * statistics.median(times), cost


def mpc_times(scenario: Scenario, solver: str, repeats: int) -> dict:
    """Median MPC step [ms] and whole run [s] with ``solver`` replanning, and J/Jbar."""
    replanning = variant(scenario, "replan", solver)
    simulate(replanning, "mpc", EPSILON, seed=10_000)  # builds every horizon's programs
    runs = [simulate(replanning, "mpc", EPSILON, seed=k) for k in range(repeats)]
    steps = [e.wall_time_s for r in runs for e in r.plan_events]
    return {"step_ms": 1e3 * statistics.median(steps),
            "run_s": statistics.median(r.wall_time_s for r in runs),
            "cost_ratio": statistics.median(r.J / r.Jbar for r in runs),
            "failures": sum(len(r.solver_failures) for r in runs)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="car", help="shipped name or YAML path")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--nominal-solvers", default=",".join(NOMINAL_SOLVERS))
    parser.add_argument("--replan-solvers", default=",".join(REPLAN_SOLVERS))
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--from-json", type=Path, default=None,
                        help="print the Markdown table of a stored --json output")
    args = parser.parse_args()
    if args.from_json is not None:
        print_table(json.loads(args.from_json.read_text()))
        return 0
    scenario = load_scenario(args.scenario)
    load_before = os.getloadavg()[0]
    out = {"scenario": scenario.name, "repeats": args.repeats, "epsilon": EPSILON,
           "nominal_ms": {}, "nominal_cost": {}, "mpc_step_ms": {}, "mpc_run_s": {},
           "mpc_cost_ratio": {}, "mpc_failures": {}}
    for solver in filter(None, args.nominal_solvers.split(",")):
        out["nominal_ms"][solver], out["nominal_cost"][solver] = nominal_ms(
            scenario, solver, args.repeats)
    for solver in filter(None, args.replan_solvers.split(",")):
        figures = mpc_times(scenario, solver, args.repeats)
        out["mpc_step_ms"][solver] = figures["step_ms"]
        out["mpc_run_s"][solver] = figures["run_s"]
        out["mpc_cost_ratio"][solver] = figures["cost_ratio"]
        out["mpc_failures"][solver] = figures["failures"]
    out["load_1min"] = [load_before, os.getloadavg()[0]]
    out["cpus"] = os.cpu_count()
    if args.json:
        print(json.dumps(out))
        return 0
    print_table(out)
    return 0


def print_table(out: dict) -> None:
    """The Markdown table of one benchmark's output."""
    print(f"{out['scenario']}: medians of {out['repeats']}, load {out['load_1min'][0]:.2f} -> "
          f"{out['load_1min'][1]:.2f} on {out['cpus']} CPUs")
    print("| solver | nominal, cold | MPC step, eps 0.4 | whole MPC run | MPC J/Jbar |")
    print("|---|---|---|---|---|")
    for solver in dict.fromkeys([*out["nominal_ms"], *out["mpc_step_ms"]]):
        nominal = out["nominal_ms"].get(solver)
        step = out["mpc_step_ms"].get(solver)
        print(f"| {solver} | " + (f"{nominal:.1f} ms" if nominal is not None else "-")
              + " | " + (f"{step:.2f} ms" if step is not None else "-") + " | "
              + (f"{out['mpc_run_s'][solver]:.3f} s | {out['mpc_cost_ratio'][solver]:.4f}"
                 if step is not None else "- | -") + " |")
    snopt = out["mpc_step_ms"].get("snopt")
    if snopt:
        print("\nSNOPT MPC step / each solver's: " + ", ".join(
            f"{k} {snopt / v:.1f}x" for k, v in out["mpc_step_ms"].items()))


if __name__ == "__main__":
    sys.exit(main())
