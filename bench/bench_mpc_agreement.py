"""Per-run agreement of MPC's J under replan solvers against SNOPT at tight tolerances.

Every MPC run (same scenario, eps and seed, hence the same noise) is simulated
once per replan solver; each candidate's J is compared run by run with the
reference's, |J - J_ref| / J_ref, and its wall time per run is reported
(median over the runs, all in this process, so the ratios are comparable).

Run: .venv/bin/python bench/bench_mpc_agreement.py --scenario car \\
         --epsilons 0.1,0.4,0.7,1.0 --seeds 0-9 --solvers sqp,sqp:2 [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

import tlqr_drake as td
from tlqr_drake.core.scenario import Scenario, with_solvers

#: SNOPT with optimality and feasibility tolerances below its 1e-6 defaults; the
#: tightest it meets at every car MPC step (at 1e-9 or 1e-10 optimality some
#: steps end "cannot be improved" and the loop keeps the old plan).
SNOPT_TIGHT = {"Major optimality tolerance": 1e-8, "Major feasibility tolerance": 1e-9}


def reference(scenario: Scenario) -> Scenario:
    """The scenario replanning with tightly converged SNOPT."""
    return scenario.replace(solvers={"replan": {"solver": "snopt", "options": SNOPT_TIGHT}})


def measure(scenario: Scenario, labels: list[str], epsilons: list[float],
            seeds: list[int]) -> dict:
    """Per (eps, seed): J and wall time under the reference and each candidate."""
    variants = {"snopt-tight": reference(scenario)}
    variants.update({label: with_solvers(scenario, replan=label) for label in labels})
    runs = []
    for epsilon in epsilons:
        for seed in seeds:
            row = {"epsilon": epsilon, "seed": seed}
            for label, variant in variants.items():
                result = td.simulate(variant, "mpc", epsilon, seed)
                row[label] = {"J": result.J, "wall_s": result.wall_time_s,
                              "failures": len(result.solver_failures)}
            runs.append(row)
    return {"scenario": scenario.name, "reference": "snopt-tight", "candidates": labels,
            "load": os.getloadavg(), "runs": runs}


def summarize(out: dict) -> list[dict]:
    """Max and median relative J difference, and median wall time, per candidate and eps."""
    rows = []
    for label in ["snopt-tight", *out["candidates"]]:
        for epsilon in sorted({r["epsilon"] for r in out["runs"]}):
            cell = [r for r in out["runs"] if r["epsilon"] == epsilon]
            rel = np.array([abs(r[label]["J"] - r["snopt-tight"]["J"]) / r["snopt-tight"]["J"]
                            for r in cell])
            rows.append({"solver": label, "epsilon": epsilon, "runs": len(cell),
                         "max_rel": float(rel.max()), "median_rel": float(np.median(rel)),
                         "median_wall_s": float(np.median([r[label]["wall_s"] for r in cell])),
                         "failures": int(sum(r[label]["failures"] for r in cell))})
    return rows


def seeds_of(text: str) -> list[int]:
    """``0-9`` or ``0,3,7``."""
    if "-" in text:
        first, last = text.split("-")
        return list(range(int(first), int(last) + 1))
    return [int(v) for v in text.split(",")]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="car")
    parser.add_argument("--epsilons", default="0.1,0.4,0.7,1.0")
    parser.add_argument("--seeds", default="0-4", help="e.g. 0-9 or 1,5,7")
    parser.add_argument("--solvers", default="sqp,sqp:2",
                        help="candidate replan solvers (snopt, sqp, sqp:N, rti)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = measure(td.load_scenario(args.scenario), args.solvers.split(","),
                  [float(v) for v in args.epsilons.split(",")], seeds_of(args.seeds))
    out["summary"] = summarize(out)
    if args.json:
        json.dump(out, sys.stdout, indent=1)
        return 0
    print(f"{out['scenario']}: MPC J per run against SNOPT (tight tolerances); "
          f"load {out['load'][0]:.2f}")
    print("| replan solver | eps | runs | max rel. diff | median rel. diff | median wall/run |"
          " failures |")
    print("|---|---|---|---|---|---|---|")
    for row in out["summary"]:
        print(f"| {row['solver']} | {row['epsilon']:g} | {row['runs']} | {row['max_rel']:.2e} "
              f"| {row['median_rel']:.2e} | {row['median_wall_s']:.3f} s | {row['failures']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
