"""Nominal plan time by solver for the MultibodyPlant robots (acrobot, cart_pole).

The plant's step has no symbolic form, so Ipopt and SNOPT see the dynamics as
AutoDiffXd callbacks and the SQP linearizes through AutoDiffXd; this measures
what that costs. Each solver starts from the planner's usual guess (the robot
held at its start, zero controls). The median wall time of ``--repeats``
solves in this process (the program built before the first), the cost and
whether the solve succeeded; the load average is printed beside the figures.

    .venv/bin/python bench/bench_plant_nominal.py [--repeats 3] [--scenarios acrobot,cart_pole]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

from tlqr_drake.core.planner import NominalPlanner, PlanningError
from tlqr_drake.core.scenario import load_scenario

#: Each solver's options here: SNOPT's and the SQP's defaults, Ipopt's package
#: defaults with a CPU-time cap (Ipopt is the slow one on these callbacks).
SOLVERS = {"snopt": {}, "ipopt": {"spral_scaling": "none", "spral_nemin": 8,
                                  "max_cpu_time": 300.0},
           "sqp": {"max_iterations": 50}}


def measure(name: str, solver: str, repeats: int) -> str:
    scenario = load_scenario(name).replace(
        solvers={"initial": {"solver": solver, "options": SOLVERS[solver]}})
    planner = NominalPlanner(scenario)
    planner.program(scenario.horizon)
    times, result = [], ""
    for _ in range(repeats):
        try:
            plan = planner.nominal(feedback=None)
            times.append(plan.solve_time_s)
            result = f"cost {plan.cost:.4f}"
        except PlanningError as error:
            times.append(error.wall_time_s)
            result = f"failed: {error.status}"
    return (f"{name:<10} {solver:<6} median {statistics.median(times):7.2f} s over {repeats} "
            f"(min {min(times):.2f}, max {max(times):.2f})  {result}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenarios", default="acrobot,cart_pole")
    parser.add_argument("--solvers", default=",".join(SOLVERS))
    args = parser.parse_args()
    for name in args.scenarios.split(","):
        for solver in args.solvers.split(","):
            print(measure(name, solver, args.repeats), flush=True)
            print(f"  load average {' '.join(f'{v:.1f}' for v in os.getloadavg())}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
