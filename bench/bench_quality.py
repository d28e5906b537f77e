"""Paired quality check of a replan solver against another (e.g. rti against SNOPT).

Reads two stored sweeps of the same scenario, algorithm and seeds (run k at a
given eps has the same noise in both: common random numbers) and prints, per
eps, the mean J/Jbar of each, their paired difference with a 95% confidence
interval, and that difference relative to the reference's mean J/Jbar.

Make the two sweeps first, e.g.:
  tlqr-drake sweep --scenario car --algorithms mpc --epsilons 0.1,0.4,0.7,1.0 --runs 100 \\
      --replan-solver rti --out results/quality-rti
  (the same with --replan-solver snopt --out results/quality-snopt)
Run: .venv/bin/python bench/bench_quality.py results/quality-rti results/quality-snopt [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import RESULTS_FILE


def _ratios(folder: Path, algorithm: str) -> dict[tuple[float, int], tuple[float, str]]:
    with ResultsStore(folder / RESULTS_FILE, readonly=True) as store:
        return {(r["epsilon"], r["run"]): (r["cost_ratio"], r["noise_sha256"])
                for r in store.runs() if r["algorithm"] == algorithm and r["status"] == "ok"}


def paired(candidate: Path, reference: Path, algorithm: str) -> list[dict]:
    """Per-eps paired statistics of J/Jbar, candidate minus reference."""
    a, b = _ratios(candidate, algorithm), _ratios(reference, algorithm)
    common = sorted(set(a) & set(b))
    if any(a[k][1] != b[k][1] for k in common):
        raise SystemExit("the two sweeps' runs saw different noise: not paired")
    rows = []
    for epsilon in sorted({k[0] for k in common}):
        keys = [k for k in common if k[0] == epsilon]
        x = np.array([a[k][0] for k in keys])
        y = np.array([b[k][0] for k in keys])
        d = x - y
        half = (stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / math.sqrt(len(d))
                if len(d) > 1 else math.nan)
        rows.append({"epsilon": epsilon, "runs": len(d), "candidate": float(x.mean()),
                     "reference": float(y.mean()), "difference": float(d.mean()),
                     "ci95": [float(d.mean() - half), float(d.mean() + half)],
                     "relative": float(d.mean() / y.mean()),
                     "relative_ci95": [float((d.mean() - half) / y.mean()),
                                       float((d.mean() + half) / y.mean())]})
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("candidate", type=Path)
    parser.add_argument("reference", type=Path)
    parser.add_argument("--algorithm", default="mpc")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = paired(args.candidate, args.reference, args.algorithm)
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"{args.algorithm}: {args.candidate.name} minus {args.reference.name}, J/Jbar")
    print("| eps | runs | candidate | reference | paired difference [95% CI] | relative |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['epsilon']:g} | {r['runs']} | {r['candidate']:.4f} | {r['reference']:.4f} "
              f"| {r['difference']:+.5f} [{r['ci95'][0]:+.5f}, {r['ci95'][1]:+.5f}] "
              f"| {100 * r['relative']:+.3f}% [{100 * r['relative_ci95'][0]:+.3f}%, "
              f"{100 * r['relative_ci95'][1]:+.3f}%] |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
