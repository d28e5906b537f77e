"""T-PFC's order against converged MPC: the slope of mean(J_T-PFC - J_MPC)/Jbar over eps.

The supplement conjectures T-PFC within O(eps^4) of the optimal policy. This
runs T-PFC and MPC (replans iterated to convergence: SQP to tolerance 1e-10)
on the same noise, run by run, on the shipped car and on two relaxed controls
(rate limits made slack; rate limits slack and bounds x10, nothing active),
stores every run's J, then fits log mean(dJ)/Jbar = a + b log eps with the
library's power-law fit (bootstrap over runs).

    python bench/tpfc_order.py run --variant shipped --epsilons 0.05,0.1,0.2,0.3 \
        --runs 100 --out results/tpfc-order/shipped.json
    python bench/tpfc_order.py table results/tpfc-order/*.json

The "nothing active" control widens the bounds 10x, and the noise is
eps u_max with u_max the bound: its eps is scaled by 1/10 so that the
absolute noise is the same as the shipped car's at the eps reported.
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
from tlqr_drake.analysis.scaling import fit_power_law
from tlqr_drake.core.scenario import Scenario, load_scenario

CONVERGED_REPLANS = {"replan": {"solver": "sqp",
                                "options": {"max_iterations": 100, "tolerance": 1e-10}}}
SLACK = 1e4  # rate limits this many times the shipped ones never bind


def variant(name: str) -> tuple[Scenario, float]:
    """The car variant and the factor from the reported eps to the scenario's eps."""
    car = load_scenario("car").replace(solvers=CONVERGED_REPLANS)
    if name == "shipped":
        return car, 1.0
    slack_rates = (SLACK * car.rate_limit).tolist()
    if name == "no-rate-limits":
        return car.replace(rate_limit=slack_rates), 1.0
    if name == "nothing-active":
        return car.replace(rate_limit=slack_rates,
                           control_lower=(10 * car.control_lower).tolist(),
                           control_upper=(10 * car.control_upper).tolist()), 0.1
    raise SystemExit(f"--variant: one of shipped, no-rate-limits, nothing-active; got {name!r}")


def run(args: argparse.Namespace) -> None:
    scenario, factor = variant(args.variant)
    epsilons = [float(e) for e in args.epsilons.split(",")]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {"variant": args.variant, "epsilons": epsilons, "runs": args.runs,
              "replan_solver": CONVERGED_REPLANS["replan"],
              "load": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(),
              "tpfc": {}, "mpc": {}, "Jbar": None}
    start = time.perf_counter()
    for eps in epsilons:
        for algorithm in ("tpfc", "mpc"):
            results = [td.simulate(scenario, algorithm, eps * factor, seed)
                       for seed in range(args.runs)]
            record[algorithm][f"{eps:g}"] = [r.J for r in results]
            record["Jbar"] = results[0].Jbar
        record["wall_s"] = time.perf_counter() - start
        record["load_after"] = subprocess.run(["uptime"], capture_output=True,
                                              text=True).stdout.strip()
        out.write_text(json.dumps(record))  # after every eps: a killed run keeps its cells
        print(f"{args.variant} eps {eps:g}: {record['wall_s']:.0f} s", flush=True)


def table(args: argparse.Namespace) -> None:
    print("| car variant | runs | ε fitted | mean (J_T-PFC − J_MPC)/J̄ at each ε | median | "
          "largest run's share of the sum | slope of the mean [95% CI] |")
    print("|---|---|---|---|---|---|---|")
    for path in args.files:
        record = json.loads(Path(path).read_text())
        Jbar = record["Jbar"]
        gaps = {float(e): (np.array(record["tpfc"][e]) - np.array(record["mpc"][e])) / Jbar
                for e in record["tpfc"]}
        fit = fit_power_law(gaps, record["variant"], max_epsilon=max(gaps))
        means = ", ".join(f"{e:g}: {gaps[e].mean():.2e}" for e in sorted(gaps))
        medians = ", ".join(f"{np.median(gaps[e]):.1e}" for e in sorted(gaps))
        shares = ", ".join(f"{gaps[e].max() / gaps[e].sum():.0%}" for e in sorted(gaps))
        used = ", ".join(f"{e:g}" for e in fit.epsilons[fit.used]) or "-"
        slope = fit.slope_text()
        print(f"| {record['variant']} | {record['runs']} | {used} | {means} | {medians} | "
              f"{shares} | {slope} |")


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    r = commands.add_parser("run")
    r.add_argument("--variant", default="shipped")
    r.add_argument("--epsilons", default="0.05,0.1,0.2,0.3")
    r.add_argument("--runs", type=int, default=100)
    r.add_argument("--out", required=True)
    t = commands.add_parser("table")
    t.add_argument("files", nargs="+")
    args = parser.parse_args(argv)
    run(args) if args.command == "run" else table(args)


if __name__ == "__main__":
    main(sys.argv[1:])
