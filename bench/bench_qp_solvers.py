"""The condensed QPs of converged MPC steps, solved again by DAQP (warm and cold) and Clarabel.

Captures every QP that ten warm MPC steps of ``sqp`` solve (from the states of one
SNOPT MPC run at eps = 0.4, as bench/step_breakdown.py), then times each solver on the
same QPs in this process: DAQP warm started as the SQP does it, DAQP from no active set,
and Clarabel through Drake (its default tolerances; the program is built
per QP, as a user calling it on such data would). Prints the median time a QP and the
largest difference of each solution from DAQP's, relative to its size.

Run: .venv/bin/python bench/bench_qp_solvers.py [--scenario car] [--steps 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from tlqr_drake.core import dense_qp
from tlqr_drake.core.dense_qp import ActiveSet
from tlqr_drake.core.planner import NominalPlanner
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.diagrams.simulate import simulate


def captured_qps(scenario, steps: int) -> list:
    """(qp, warm active set) of every QP the converged warm steps solve."""
    run = simulate(scenario.replace(solvers={"replan": {"solver": "snopt", "options": {}}}),
                   "mpc", 0.4, seed=0)
    converged = {"solver": "sqp", "options": {}}
    planner = NominalPlanner(scenario.replace(solvers={"initial": converged,
                                                       "replan": converged}))
    previous, H = planner.nominal(feedback=False), scenario.horizon
    solve, captured = dense_qp.solve, []

    def capture(qp, guess=None, **options):
        captured.append((qp, guess))
        return solve(qp, guess, **options)
    dense_qp.solve = capture
    try:
        for k in range(1, steps + 1):
            previous = planner.replan(previous, k, run.states[k], run.controls[k - 1], H - k,
                                      False, 0.0)
    finally:
        dense_qp.solve = solve
    return captured


def clarabel(qp) -> np.ndarray:
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(len(qp.g))
    prog.AddQuadraticCost(qp.H, qp.g, x, is_convex=True)
    finite = np.isfinite(qp.lower) | np.isfinite(qp.upper)
    prog.AddBoundingBoxConstraint(qp.lower[finite], qp.upper[finite], x[finite])
    if len(qp.C):
        prog.AddLinearConstraint(qp.C, qp.c_lower, qp.c_upper, x)
    result = ClarabelSolver().Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"Clarabel: {result.get_solution_result()}")
    return result.GetSolution(x)


def timed(function, qps) -> tuple[float, list[np.ndarray]]:
    times, solutions = [], []
    for qp, guess in qps:
        start = time.perf_counter()
        solutions.append(function(qp, guess))
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times), solutions


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="car")
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    qps = captured_qps(load_scenario(args.scenario), args.steps)
    load = os.getloadavg()[0]
    solvers = {
        "daqp_warm": lambda qp, guess: dense_qp.solve(qp, guess).x,
        "daqp_cold": lambda qp, guess: dense_qp.solve(
            qp, ActiveSet(np.zeros(len(qp.g), int), np.zeros(len(qp.C), int))).x,
        "clarabel": lambda qp, guess: clarabel(qp),
    }
    results = {name: timed(function, qps) for name, function in solvers.items()}
    reference = results["daqp_warm"][1]
    out = {"scenario": args.scenario, "qps": len(qps), "controls": len(qps[0][0].g),
           "ms_per_qp": {name: ms for name, (ms, _) in results.items()},
           "max_relative_difference": {
               name: max(float(np.abs(x - r).max() / (1.0 + np.abs(r).max()))
                         for x, r in zip(solutions, reference))
               for name, (_, solutions) in results.items()},
           "load_1min": [load, os.getloadavg()[0]]}
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{args.scenario}: {out['qps']} QPs of {out['controls']} controls, median per QP "
          f"(load {load:.2f})")
    for name in solvers:
        print(f"  {name:10s} {out['ms_per_qp'][name]:8.3f} ms   max rel. difference from "
              f"daqp_warm {out['max_relative_difference'][name]:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
