"""Where the time of one converged MPC step goes: Jacobians, QP build, QP solve, line search,
the tracked first iterate, rest.

Warm MPC steps of ``sqp`` iterated to convergence (the default condensed QP; or
``rti``'s one QP a step with ``--solver rti``)
from the states of one SNOPT MPC run at eps = 0.4, as in bench_peers.py. Each
part is timed by wrapping the function that does it (the wrappers cost a few
microseconds a call); "rest" is the step's wall time minus the parts: the
planner's Python around the solve (projection, rollout and stage costs of the
plan) and the SQP loop itself.

Run: .venv/bin/python bench/step_breakdown.py [--scenario car] [--steps 10] [--repeats 3]
         [--solver rti] > docs/bench/step-breakdown-car.json
     .venv/bin/python bench/step_breakdown.py --table docs/bench/step-breakdown-*.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections import defaultdict

from tlqr_drake.core import condensed_qp, dense_qp, sqp
from tlqr_drake.core.planner import NominalPlanner
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.diagrams.simulate import simulate

SPENT: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)


def timed(module, name: str, part: str) -> None:
    """Replace ``module.name`` by a wrapper that adds its wall time to ``part``."""
    original = getattr(module, name)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            SPENT[part] += time.perf_counter() - start
            CALLS[part] += 1
    setattr(module, name, wrapper)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="car")
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--solver", default="sqp", choices=["sqp", "rti"],
                        help="sqp iterated to convergence (default) or rti's one QP a step")
    parser.add_argument("--table", nargs="+", metavar="JSON",
                        help="print the Markdown table of stored runs (this script's output)")
    args = parser.parse_args()
    if args.table:
        print(markdown_table([json.loads(open(path).read()) for path in args.table]))
        return 0
    scenario = load_scenario(args.scenario)
    run = simulate(scenario.replace(solvers={"replan": {"solver": "snopt", "options": {}}}),
                   "mpc", 0.4, seed=0)
    converged = {"solver": "sqp", "options": {}}
    replans = {"solver": args.solver, "options": {}}
    planner = NominalPlanner(scenario.replace(solvers={"initial": converged,
                                                       "replan": replans}))
    nominal = planner.nominal(feedback=False)
    H = scenario.horizon
    for k in range(1, args.steps + 1):
        planner.program(H - k), planner.qp_program(H - k)

    def steps() -> float:
        previous, total = nominal, 0.0
        for k in range(1, args.steps + 1):
            previous = planner.replan(previous, k, run.states[k], run.controls[k - 1], H - k,
                                      False, 0.0)
            total += previous.solve_time_s
        return total
    steps()  # every horizon's condensed QP built and read once
    timed(condensed_qp, "step_jacobians", "jacobians")
    timed(condensed_qp, "step_derivatives", "jacobians")  # a Newton QP's, curvature probes too
    timed(sqp, "tracked_rollout", "first_iterate")
    timed(condensed_qp.CondensedQp, "subproblem", "qp_build_with_jacobians")
    timed(dense_qp, "solve", "qp_solve")
    timed(sqp, "rollout_batched", "line_search_rollouts")
    timed(condensed_qp.CondensedQp, "objective", "line_search_costs")
    load = os.getloadavg()[0]
    totals = []
    for _ in range(args.repeats):
        totals.append(steps())
    step_ms = 1e3 * statistics.median(totals) / args.steps
    n = args.repeats * args.steps
    parts = {
        "jacobians": SPENT["jacobians"],
        "qp_build": SPENT["qp_build_with_jacobians"] - SPENT["jacobians"],
        "qp_solve": SPENT["qp_solve"],
        "line_search": SPENT["line_search_rollouts"] + SPENT["line_search_costs"],
        "first_iterate": SPENT["first_iterate"],
    }
    parts_ms = {k: 1e3 * v / n for k, v in parts.items()}
    parts_ms["python_rest"] = 1e3 * sum(totals) / n - sum(parts_ms.values())
    out = {"scenario": scenario.name, "solver": args.solver, "step_ms_median": step_ms,
           "mean_ms_by_part": parts_ms, "qps_per_step": CALLS["qp_solve"] / n,
           "load_1min": [load, os.getloadavg()[0]]}
    print(json.dumps(out, indent=1))
    return 0


#: The parts' names in the table, in its order.
PARTS = {"jacobians": "Jacobians and curvature probes (batched complex step)",
         "qp_build": "QP build (condensing, the dynamics' curvature, the convexity check)",
         "qp_solve": "QP solve (DAQP, the fixed-bound reduction)",
         "line_search": "line search (rollouts and their costs)",
         "first_iterate": "the tracked first iterate (Jacobians along the guess, Riccati, "
                          "rollout)",
         "python_rest": "Python around it (projection, the plan's rollout and stage costs, "
                        "the SQP loop)"}


def markdown_table(runs: list[dict]) -> str:
    """One column pair (ms, share) per stored run, one row per part."""
    names = [f"{r['scenario']}{'' if r.get('solver', 'sqp') == 'sqp' else ' ' + r['solver']}"
             for r in runs]
    lines = ["| part | " + " | ".join(f"{n}: ms | share" for n in names) + " |",
             "|---|" + "---|---|" * len(runs)]
    for key, label in PARTS.items():
        parts = [r["mean_ms_by_part"][key] for r in runs]
        lines.append(f"| {label} | " + " | ".join(
            f"{ms:.2f} | {ms / r['step_ms_median']:.0%}" for ms, r in zip(parts, runs)) + " |")
    lines.append("| the step (median) | " + " | ".join(
        f"{r['step_ms_median']:.2f} | " for r in runs) + " |")
    lines.append("| QPs a step | " + " | ".join(f"{r['qps_per_step']:.1f} | " for r in runs) + " |")
    loads = ", ".join(f"{n} {r['load_1min'][0]:.1f}" for n, r in zip(names, runs))
    return "\n".join(lines) + f"\n\nLoad average on 2 cores: {loads}."


if __name__ == "__main__":
    sys.exit(main())
