"""Where `predict` leaves the Monte Carlo 95% interval, per scenario and tracking law.

For each scenario and algorithm (T-LQR / MT-LQR, T-PFC / MT-PFC), the predicted
E[J]/Jbar (core.predict: linearized closed loop, clips at bounds and rate
limits) against the Monte Carlo mean's 95% bootstrap interval over RUNS runs
(seeds 0..RUNS-1) at each eps; the range of validity is the largest eps up to
which the prediction is inside at every eps swept.

    python bench/prediction_range.py run --runs 60 --out results/prediction-range.json
    python bench/prediction_range.py table results/prediction-range.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import tlqr_drake as td
from tlqr_drake.analysis.aggregate import estimate
from tlqr_drake.analysis.regimes import inside_interval
from tlqr_drake.core.predict import predict
from tlqr_drake.core.scenario import list_scenarios, load_scenario
from tlqr_drake.diagrams.closed_loop import nominal_plan

EPSILONS = (0.01, 0.03, 0.06, 0.1, 0.2, 0.3)


def run(args: argparse.Namespace) -> None:
    epsilons = [float(e) for e in args.epsilons.split(",")]
    record = {"runs": args.runs, "epsilons": epsilons, "cells": [],
              "load": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}
    start = time.perf_counter()
    for name in args.scenarios.split(","):
        scenario = load_scenario(name)
        for algorithm in ("tlqr", "tpfc"):
            predicted = predict(scenario, algorithm, epsilons, nominal_plan(scenario))
            for eps, p in zip(epsilons, predicted):
                J = [td.simulate(scenario, algorithm, eps, seed).J for seed in range(args.runs)]
                record["cells"].append({"scenario": name, "algorithm": algorithm,
                                        "epsilon": eps, "predicted": p.expected_cost_ratio,
                                        "ratios": (np.array(J) / p.nominal_cost).tolist()})
            print(f"{name} {algorithm}: {time.perf_counter() - start:.0f} s", flush=True)
    record["load_after"] = subprocess.run(["uptime"], capture_output=True,
                                          text=True).stdout.strip()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(record))


def table(args: argparse.Namespace) -> None:
    record = json.loads(Path(args.file).read_text())
    groups: dict[tuple[str, str], list[dict]] = {}
    for cell in record["cells"]:
        groups.setdefault((cell["scenario"], cell["algorithm"]), []).append(cell)
    print(f"| scenario | law | predicted / Monte Carlo mean [95% CI] at ε = "
          f"{', '.join(f'{e:g}' for e in record['epsilons'])} | inside up to |")
    print("|---|---|---|---|")
    for (name, algorithm), cells in groups.items():
        entries, valid, broken = [], None, False
        for cell in sorted(cells, key=lambda c: c["epsilon"]):
            e = estimate(cell["ratios"])
            inside = inside_interval(cell["predicted"], e.ci_low, e.ci_high)
            broken = broken or not inside
            valid = cell["epsilon"] if not broken else valid
            mark = "" if inside else " **out**"
            entries.append(f"{cell['predicted']:.4f} / {e.mean:.4f} "
                           f"[{e.ci_low:.4f}, {e.ci_high:.4f}]{mark}")
        print(f"| {name} | {algorithm} | {'; '.join(entries)} | "
              f"{'none' if valid is None else f'ε ≤ {valid:g}'} |")


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    r = commands.add_parser("run")
    r.add_argument("--scenarios", default=",".join(list_scenarios()))
    r.add_argument("--epsilons", default=",".join(f"{e:g}" for e in EPSILONS))
    r.add_argument("--runs", type=int, default=60)
    r.add_argument("--out", required=True)
    t = commands.add_parser("table")
    t.add_argument("file")
    args = parser.parse_args(argv)
    run(args) if args.command == "run" else table(args)


if __name__ == "__main__":
    main(sys.argv[1:])
