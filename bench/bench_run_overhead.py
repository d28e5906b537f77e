"""Per-run wall time of the closed loop, and the share of it spent outside the solve.

For each algorithm and eps it times ``td.simulate`` over several seeds (after the
programs of every horizon are built and one untimed warm-up run) and, in the same
runs, the time inside ``NominalPlanner.solve`` (the solver itself: SQP or an
NLP); the rest of a run is the replanning guard, the planner's work around
the solve (projection, rollout, gains, stage costs) and the Drake loop.
Medians over seeds, with the load average beside them.

``--against REV`` also times git revision REV of this repository (extracted to
a temporary folder) in child processes, alternating with the working tree
round by round (and which goes first) so that a change of load hits both
alike; it prints both and their ratio (the package cannot be imported twice
into one process).

Run:
    .venv/bin/python bench/bench_run_overhead.py [--scenario car]
        [--algorithms tlqr,tlqr2,mpc,mpc-sh] [--epsilons 0.1,0.4,0.7] [--seeds 5]
        [--against main --rounds 3] [--json]
    .venv/bin/python bench/bench_run_overhead.py --from-json docs/bench/run-overhead-car.json

Prints a markdown table, one row per (algorithm, eps): the medians of a run's
wall time, of its time in the solve and outside it [ms], of the share outside,
and of the CPU time outside (process time); with --against, the baseline's and
the ratio of the time outside. With ``--json`` one object with keys
``scenario``, ``load``, ``cells`` (a list of those figures) and, with --against,
``baseline`` and ``against`` (the revision's short hash).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def measure(scenario_name: str, algorithms: list[str], epsilons: list[float],
            seeds: int) -> list[dict]:
    """Every run's wall and CPU time, in all and in the solve [s], per (algorithm, eps)."""
    import tlqr_drake as td
    from tlqr_drake.core.planner import NominalPlanner
    from tlqr_drake.diagrams.closed_loop import shared_planner

    in_solve = {"wall_s": 0.0, "cpu_s": 0.0}
    solve = NominalPlanner.solve

    def timed_solve(*args, **kwargs):
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            return solve(*args, **kwargs)
        finally:
            in_solve["wall_s"] += time.perf_counter() - wall
            in_solve["cpu_s"] += time.process_time() - cpu

    NominalPlanner.solve = timed_solve
    scenario = td.load_scenario(scenario_name)
    planner = shared_planner(scenario)
    for horizon in range(1, scenario.horizon + 1):   # built once a process, not timed
        planner.qp_program(horizon)
    cells = []
    for algorithm in algorithms:
        for epsilon in epsilons:
            td.simulate(scenario, algorithm, epsilon, 0)
            cell = {"algorithm": algorithm, "epsilon": epsilon, **{k: [] for k in SERIES}}
            for seed in range(1, seeds + 1):
                in_solve.update(wall_s=0.0, cpu_s=0.0)
                wall, cpu = time.perf_counter(), time.process_time()
                td.simulate(scenario, algorithm, epsilon, seed)
                cell["wall_s"].append(time.perf_counter() - wall)
                cell["cpu_s"].append(time.process_time() - cpu)
                cell["solve_wall_s"].append(in_solve["wall_s"])
                cell["solve_cpu_s"].append(in_solve["cpu_s"])
            cells.append(cell)
    return cells


#: What ``measure`` records of each run.
SERIES = ("wall_s", "cpu_s", "solve_wall_s", "solve_cpu_s")


def summary(cells: list[dict]) -> list[dict]:
    """Medians [ms] and the median share outside the solve, per (algorithm, eps)."""
    out = []
    for cell in cells:
        walls, solves = cell["wall_s"], cell["solve_wall_s"]
        cpus, solve_cpus = cell["cpu_s"], cell["solve_cpu_s"]
        out.append({"algorithm": cell["algorithm"], "epsilon": cell["epsilon"],
                    "runs": len(walls),
                    "run_ms": 1e3 * statistics.median(walls),
                    "solve_ms": 1e3 * statistics.median(solves),
                    "outside_ms": 1e3 * statistics.median(w - s for w, s in zip(walls, solves)),
                    "outside_share": statistics.median(
                        (w - s) / w for w, s in zip(walls, solves)),
                    "run_cpu_ms": 1e3 * statistics.median(cpus),
                    "outside_cpu_ms": 1e3 * statistics.median(
                        c - s for c, s in zip(cpus, solve_cpus))})
    return out


def merged(rounds: list[list[dict]]) -> list[dict]:
    """One list of cells with the runs of every round."""
    cells = [dict(cell, **{k: [] for k in SERIES}) for cell in rounds[0]]
    for cells_of_round in rounds:
        for cell, more in zip(cells, cells_of_round):
            for key in SERIES:
                cell[key] += more[key]
    return cells


def extract(revision: str, folder: Path) -> Path:
    """REV's tree in ``folder``, laid out so that ``import tlqr_drake`` finds all of it."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", revision],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    for package in ("systems", "diagrams"):
        (folder / "tlqr_drake" / package).symlink_to(folder / package)
    return folder


def child(tree: Path | None, args: argparse.Namespace) -> list[dict]:
    """One round's cells measured in a fresh process on ``tree`` (None: the working tree)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    command = [sys.executable, __file__, "--child", "--scenario", args.scenario,
               "--algorithms", args.algorithms, "--epsilons", args.epsilons,
               "--seeds", str(args.seeds)]
    output = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    return json.loads(output.stdout)


def markdown(result: dict) -> str:
    """The result as a markdown table (with the baseline's columns where there is one)."""
    baseline = result.get("baseline")
    load = result["load"]
    lines = [f"{result['scenario']}: medians over {result['cells'][0]['runs']} runs a cell, "
             f"load average {load['before'][0]:.2f} before, {load['after'][0]:.2f} after"
             + (f"; baseline {result['against']}" if baseline else ""), "",
             "| algorithm | eps | run [ms] | solve [ms] | outside [ms] (share) | outside, CPU [ms] |"
             + (" baseline run [ms] | baseline outside [ms] (share) | outside / baseline |"
                if baseline else ""),
             "|---|---|---|---|---|---|" + ("---|---|---|" if baseline else "")]
    for i, row in enumerate(result["cells"]):
        line = (f"| {row['algorithm']} | {row['epsilon']:g} | {row['run_ms']:.1f} | "
                f"{row['solve_ms']:.1f} | {row['outside_ms']:.1f} "
                f"({100 * row['outside_share']:.0f}%) | {row['outside_cpu_ms']:.1f} |")
        if baseline:
            before = baseline[i]
            line += (f" {before['run_ms']:.1f} | {before['outside_ms']:.1f} "
                     f"({100 * before['outside_share']:.0f}%) | "
                     f"{row['outside_ms'] / before['outside_ms']:.2f} |")
        lines.append(line)
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="car")
    parser.add_argument("--algorithms", default="tlqr,tlqr2,mpc,mpc-sh")
    parser.add_argument("--epsilons", default="0.1,0.4,0.7")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--against", default=None, help="a git revision to compare with")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--from-json", type=Path, default=None,
                        help="print the table of a stored --json run")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    algorithms = args.algorithms.split(",")
    epsilons = [float(e) for e in args.epsilons.split(",")]
    if args.child:
        print(json.dumps(measure(args.scenario, algorithms, epsilons, args.seeds)))
        return 0
    if args.from_json is not None:
        print(markdown(json.loads(args.from_json.read_text())))
        return 0
    load_before = os.getloadavg()
    baseline = None
    if args.against is None:
        current = summary(measure(args.scenario, algorithms, epsilons, args.seeds))
    else:
        with tempfile.TemporaryDirectory() as folder:
            tree = extract(args.against, Path(folder))
            ours, theirs = [], []
            for round_ in range(args.rounds):   # who goes first alternates too
                for which in ((None, tree) if round_ % 2 == 0 else (tree, None)):
                    (ours if which is None else theirs).append(child(which, args))
        current, baseline = summary(merged(ours)), summary(merged(theirs))
    result = {"scenario": args.scenario,
              "load": {"before": load_before, "after": os.getloadavg()}, "cells": current}
    if baseline:
        revision = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short",
                                   args.against], check=True, capture_output=True, text=True)
        result.update(baseline=baseline, against=revision.stdout.strip())
    print(json.dumps(result, indent=1) if args.json else markdown(result))
    return 0

if __name__ == "__main__":
    sys.exit(main())
