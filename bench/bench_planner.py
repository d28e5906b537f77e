"""Planner and closed-loop timings for the car (T = 35), as a Markdown table.

Medians over repeats, all in one process, so ratios compare like with like.
Run: .venv/bin/python bench/bench_planner.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.core.planner import NominalPlanner
from tlqr_drake.core.scenario import SolverSpec, load_scenario

SOLVERS = {
    "Ipopt, default options": SolverSpec("ipopt", {}),
    "Ipopt, tuned (spral_scaling=none, spral_nemin=8)": SolverSpec(
        "ipopt", {"spral_scaling": "none", "spral_nemin": 8}),
    "SNOPT": SolverSpec("snopt", {}),
}


def plan_times(scenario, spec: SolverSpec, repeats: int) -> tuple[float, float]:
    """(cold, warm) median solve times [s] of the full-horizon plan.

    Cold starts from the default guess (every agent standing still); warm from
    the previous optimum.
    """
    s = scenario.replace(solvers={"initial": spec})
    planner = NominalPlanner(s)
    planner.program(s.horizon)
    cold, warm = [], []
    plan = planner.nominal(feedback=False)
    for _ in range(repeats):
        cold.append(planner.nominal(feedback=False).solve_time_s)
        start = time.perf_counter()
        planner.solve(s.starts, np.zeros((1, 2)), s.horizon, plan.states, plan.controls,
                      "initial")
        warm.append(time.perf_counter() - start)
    return statistics.median(cold), statistics.median(warm)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    car = load_scenario("car")
    print("| setup | median |\n|---|---|")
    for label, spec in SOLVERS.items():
        cold, warm = plan_times(car, spec, args.repeats)
        print(f"| full-horizon plan, {label}, cold | {cold * 1e3:.0f} ms |")
        print(f"| full-horizon plan, {label}, warm | {warm * 1e3:.0f} ms |")
    simulate(car, "mpc", 0.4, seed=0)  # builds every horizon's program once
    mpc = [simulate(car, "mpc", 0.4, seed=s) for s in range(args.repeats)]
    tlqr2 = [simulate(car, "tlqr2", 0.4, seed=s) for s in range(args.repeats)]
    steps = [e.wall_time_s for r in mpc for e in r.plan_events]
    print(f"| one MPC step (warm SNOPT re-solve), eps = 0.4 | "
          f"{statistics.median(steps) * 1e3:.1f} ms |")
    print(f"| whole MPC run, eps = 0.4 | "
          f"{statistics.median(r.wall_time_s for r in mpc):.3f} s |")
    print(f"| whole T-LQR2 run, eps = 0.4 | "
          f"{statistics.median(r.wall_time_s for r in tlqr2):.3f} s |")
    replans = statistics.median(len(r.replan_steps) for r in tlqr2)
    ratio = [sum(e.wall_time_s for e in a.plan_events) / sum(e.wall_time_s for e in b.plan_events)
             for a, b in zip(tlqr2, mpc)]
    print(f"| T-LQR2 / MPC in-loop planning time, eps = 0.4 (same noise) | "
          f"{statistics.median(ratio):.2f} (T-LQR2 median {replans:g} replans, MPC 35) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
