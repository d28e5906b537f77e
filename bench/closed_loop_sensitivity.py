"""How much one run's J moves when only the replan solver's tolerance changes.

Each run (scenario, algorithm, eps, seed, hence the same noise) is simulated once
per SQP tolerance (``solvers.replan.options.tolerance``); the first tolerance is
the reference, and each other's |J - J_ref| / J_ref is reported per cell (max
and median over the seeds). A loop that amplifies a change far below the
solver's own accuracy bounds how closely any two solvers can agree run by run
there (bench_mpc_agreement.py): beyond it only their distributions compare.

Run: .venv/bin/python bench/closed_loop_sensitivity.py --scenario three_cars \\
         [--algorithms mpc,mpc-sh] [--epsilons 0.1,0.4,1.0] [--seeds 0-4] \\
         [--tolerances 1e-12,1e-13] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys

import tlqr_drake as td
from bench_mpc_agreement import seeds_of
from tlqr_drake.core.scenario import Scenario


def with_tolerance(scenario: Scenario, tolerance: float) -> Scenario:
    """The scenario replanning with ``sqp`` iterated to ``tolerance`` (its other sqp
    options kept where it already replans with sqp)."""
    replan = scenario.solvers.replan
    options = dict(replan.options) if replan.solver == "sqp" else {}
    return scenario.replace(solvers={"replan": {"solver": "sqp",
                                                "options": {**options, "tolerance": tolerance}}})


def measure(scenario: Scenario, algorithms: list[str], epsilons: list[float],
            seeds: list[int], tolerances: list[float]) -> list[dict]:
    """One row per (algorithm, eps): the relative change of J against the first tolerance."""
    variants = [with_tolerance(scenario, t) for t in tolerances]
    rows = []
    for algorithm in algorithms:
        for epsilon in epsilons:
            costs = [[td.simulate(v, algorithm, epsilon, seed=seed).J for seed in seeds]
                     for v in variants]
            reference = costs[0]
            for tolerance, values in zip(tolerances[1:], costs[1:]):
                changes = [abs(j - r) / abs(r) for j, r in zip(values, reference)]
                rows.append({"algorithm": algorithm, "epsilon": epsilon,
                             "tolerance": tolerance, "reference_tolerance": tolerances[0],
                             "runs": len(seeds), "max_rel": max(changes),
                             "median_rel": statistics.median(changes)})
            print(f"  {algorithm} eps {epsilon}: done", file=sys.stderr)
    return rows


def markdown(rows: list[dict]) -> str:
    lines = ["| algorithm | eps | tolerance vs reference | runs | max \\|ΔJ\\|/J | median |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['algorithm']} | {r['epsilon']:g} | {r['tolerance']:g} vs "
                     f"{r['reference_tolerance']:g} | {r['runs']} | {r['max_rel']:.2g} | "
                     f"{r['median_rel']:.2g} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="three_cars")
    parser.add_argument("--algorithms", default="mpc,mpc-sh")
    parser.add_argument("--epsilons", default="0.1,0.4,1.0")
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--tolerances", default="1e-12,1e-13",
                        help="SQP tolerances; the first is the reference")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    tolerances = [float(t) for t in args.tolerances.split(",")]
    if len(tolerances) < 2:
        parser.error("--tolerances: give the reference and at least one other")
    load = os.getloadavg()[0]
    rows = measure(td.load_scenario(args.scenario), args.algorithms.split(","),
                   [float(e) for e in args.epsilons.split(",")], seeds_of(args.seeds),
                   tolerances)
    if args.json:
        print(json.dumps({"scenario": args.scenario, "rows": rows,
                          "load": [load, os.getloadavg()[0]]}))
    else:
        print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
