"""Per-run wall time of the closed loop, and the share of it spent outside the solve.

For each algorithm and eps it times ``td.simulate`` over several seeds (after the
programs of every horizon are built and one untimed warm-up run) and, in the same
runs, the time inside ``NominalPlanner.solve`` (the solver itself: SQP or an
NLP); the rest of a run is the replanning guard, the planner's work around
the solve (projection, rollout, gains, stage costs) and the Drake loop.
Medians over seeds, with the load average beside them.

``--against REV`` also times git revision REV of this repository (extracted to
a temporary folder) in child processes, alternating with the working tree
round by round so that a change of load hits both alike; it prints both and
their ratio (the package cannot be imported twice into one process).

Run:
    .venv/bin/python bench/bench_run_overhead.py [--scenario car]
        [--algorithms tlqr,tlqr2,mpc,mpc-sh] [--epsilons 0.1,0.4,0.7] [--seeds 5]
        [--against main --rounds 3] [--json]

Prints one line per (algorithm, eps): median ms per run, median ms of it in
the solve, the share outside the solve; with ``--json`` one object with keys
``load``, ``cells`` (a list of those figures) and, with --against, ``baseline``.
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
    """Every run's wall time and solve time [s], per (algorithm, eps), in this process."""
    import tlqr_drake as td
    from tlqr_drake.core.planner import NominalPlanner
    from tlqr_drake.diagrams.closed_loop import shared_planner

    in_solve = [0.0]
    solve = NominalPlanner.solve

    def timed_solve(*args, **kwargs):
        start = time.perf_counter()
        try:
            return solve(*args, **kwargs)
        finally:
            in_solve[0] += time.perf_counter() - start

    NominalPlanner.solve = timed_solve
    scenario = td.load_scenario(scenario_name)
    planner = shared_planner(scenario)
    for horizon in range(1, scenario.horizon + 1):   # built once a process, not timed
        planner.qp_program(horizon)
    cells = []
    for algorithm in algorithms:
        for epsilon in epsilons:
            td.simulate(scenario, algorithm, epsilon, 0)
            walls, solves = [], []
            for seed in range(1, seeds + 1):
                in_solve[0] = 0.0
                start = time.perf_counter()
                td.simulate(scenario, algorithm, epsilon, seed)
                walls.append(time.perf_counter() - start)
                solves.append(in_solve[0])
            cells.append({"algorithm": algorithm, "epsilon": epsilon, "wall_s": walls,
                          "solve_s": solves})
    return cells


def summary(cells: list[dict]) -> list[dict]:
    """Medians [ms] and the median share outside the solve, per (algorithm, eps)."""
    out = []
    for cell in cells:
        walls, solves = cell["wall_s"], cell["solve_s"]
        out.append({"algorithm": cell["algorithm"], "epsilon": cell["epsilon"],
                    "runs": len(walls),
                    "run_ms": 1e3 * statistics.median(walls),
                    "solve_ms": 1e3 * statistics.median(solves),
                    "outside_share": statistics.median(
                        (w - s) / w for w, s in zip(walls, solves))})
    return out


def merged(rounds: list[list[dict]]) -> list[dict]:
    """One list of cells with the runs of every round."""
    cells = [dict(cell, wall_s=[], solve_s=[]) for cell in rounds[0]]
    for cells_of_round in rounds:
        for cell, more in zip(cells, cells_of_round):
            cell["wall_s"] += more["wall_s"]
            cell["solve_s"] += more["solve_s"]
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


def print_table(title: str, rows: list[dict], baseline: list[dict] | None,
                label: str) -> None:
    print(title)
    for i, row in enumerate(rows):
        line = (f"  {row['algorithm']:8s} eps {row['epsilon']:.2f}: {row['run_ms']:7.1f} ms a "
                f"run, {row['solve_ms']:7.1f} ms in the solve, "
                f"{100 * row['outside_share']:4.1f}% outside")
        if baseline is not None:
            before = baseline[i]
            line += (f"   | {label}: {before['run_ms']:7.1f} ms, "
                     f"{100 * before['outside_share']:4.1f}% outside; "
                     f"ratio {row['run_ms'] / before['run_ms']:.3f}")
        print(line)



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
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    algorithms = args.algorithms.split(",")
    epsilons = [float(e) for e in args.epsilons.split(",")]
    if args.child:
        print(json.dumps(measure(args.scenario, algorithms, epsilons, args.seeds)))
        return 0
    load_before = os.getloadavg()
    baseline = None
    if args.against is None:
        current = summary(measure(args.scenario, algorithms, epsilons, args.seeds))
    else:
        with tempfile.TemporaryDirectory() as folder:
            tree = extract(args.against, Path(folder))
            ours, theirs = [], []
            for _ in range(args.rounds):
                ours.append(child(None, args))
                theirs.append(child(tree, args))
        current, baseline = summary(merged(ours)), summary(merged(theirs))
    load = {"before": load_before, "after": os.getloadavg()}
    if args.json:
        print(json.dumps({"scenario": args.scenario, "load": load, "cells": current,
                          **({"baseline": baseline, "against": args.against}
                             if baseline else {})}, indent=1))
        return 0
    print_table(f"{args.scenario}: per run, median over seeds (load average "
                f"{load['before'][0]:.2f} before, {load['after'][0]:.2f} after)",
                current, baseline, args.against)
    return 0


if __name__ == "__main__":
    sys.exit(main())
