"""Planner and closed-loop timings for the supplement's robots, as a Markdown table.

For each robot: the full-horizon plan with Ipopt (the scenario's initial-plan
options) and with SNOPT, cold (from the default guess: standing still, zero
controls) and warm (from the previous optimum), then whole MPC and T-LQR2 runs
at eps = 0.4. Medians over repeats, all in one process.
Run: .venv/bin/python bench/bench_robots.py [--repeats N] [--robots a,b]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.core.planner import NominalPlanner
from tlqr_drake.core.scenario import Scenario, SolverSpec, load_scenario

ROBOTS = ("car_trailers", "quadrotor", "car_obstacles")


def plan_times(scenario: Scenario, spec: SolverSpec, repeats: int) -> tuple[float, float, float]:
    """(cold, warm) median solve times [s] of the full-horizon plan, and its cost.

    Args:
        scenario: the robot's scenario.
        spec: the solver used for the plan (as the ``initial`` role).
        repeats: solves per median.
    """
    s = scenario.replace(solvers={"initial": spec})
    planner = NominalPlanner(s)
    planner.program(s.horizon)  # building the program is not part of a plan
    plan = planner.nominal(feedback=False)
    u_prev = np.zeros((s.num_agents, s.model.num_inputs))
    cold, warm = [], []
    for _ in range(repeats):
        cold.append(planner.solve(s.starts, u_prev, s.horizon,
                                  np.repeat(s.starts[None], s.horizon + 1, axis=0),
                                  np.zeros_like(plan.controls), "initial").wall_time_s)
        start = time.perf_counter()
        planner.solve(s.starts, u_prev, s.horizon, plan.states, plan.controls, "initial")
        warm.append(time.perf_counter() - start)
    return statistics.median(cold), statistics.median(warm), plan.cost


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5, help="repeats per median")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated scenarios")
    parser.add_argument("--epsilon", type=float, default=0.4, help="noise of the runs")
    args = parser.parse_args()
    print("| robot | setup | median |\n|---|---|---|")
    for name in args.robots.split(","):
        s = load_scenario(name)
        solvers = {f"Ipopt ({s.solvers.initial.options})": s.solvers.initial,
                   "SNOPT": SolverSpec("snopt", {})}
        for label, spec in solvers.items():
            cold, warm, cost = plan_times(s, spec, args.repeats)
            print(f"| {name} | T = {s.horizon} plan, {label}, cold | {cold * 1e3:.0f} ms "
                  f"(cost {cost:.2f}) |")
            print(f"| {name} | T = {s.horizon} plan, {label}, warm | {warm * 1e3:.0f} ms |",
                  flush=True)
        simulate(s, "mpc", args.epsilon, seed=0)  # builds every horizon's program once
        mpc = [simulate(s, "mpc", args.epsilon, seed=k) for k in range(args.repeats)]
        tlqr2 = [simulate(s, "tlqr2", args.epsilon, seed=k) for k in range(args.repeats)]
        steps = [e.wall_time_s for r in mpc for e in r.plan_events]
        print(f"| {name} | one MPC step (warm SNOPT), eps = {args.epsilon:g} | "
              f"{statistics.median(steps) * 1e3:.0f} ms |")
        print(f"| {name} | whole MPC run, eps = {args.epsilon:g} | "
              f"{statistics.median(r.wall_time_s for r in mpc):.2f} s |")
        replans = statistics.median(len(r.replan_steps) for r in tlqr2)
        print(f"| {name} | whole T-LQR2 run, eps = {args.epsilon:g} | "
              f"{statistics.median(r.wall_time_s for r in tlqr2):.2f} s "
              f"(median {replans:g} replans of {s.horizon}) |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
