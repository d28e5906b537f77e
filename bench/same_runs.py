"""Two stores of the same sweep, run by run: did a code change move any number?

Pairs the runs by (variant, algorithm, epsilon, run) and reports, per
algorithm, the largest and median relative difference of J, how many runs
changed status or replan count, whether every noise digest matches, and the
mean wall time of a run in each store (what a speed change bought).

Run: .venv/bin/python bench/same_runs.py NEW_DIR OLD_DIR [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tlqr_drake.analysis.sweep_data import read_runs
from tlqr_drake.montecarlo.sweep import RESULTS_FILE

KEY = ["variant_hash", "algorithm", "epsilon_key", "run"]


def compare(new_dir: Path, old_dir: Path) -> dict:
    new, old = (read_runs(d / RESULTS_FILE).set_index(KEY) for d in (new_dir, old_dir))
    if set(new.index) != set(old.index):
        raise SystemExit(f"the stores hold different runs: {len(new)} and {len(old)}")
    old = old.loc[new.index]
    relative = (new["J"] - old["J"]).abs() / old["J"].abs()
    out = {"runs": len(new), "noise_digests_equal": bool((new["noise_sha256"]
                                                           == old["noise_sha256"]).all()),
           "by_algorithm": {}}
    for algorithm in sorted(set(new.index.get_level_values("algorithm"))):
        mine = new.index.get_level_values("algorithm") == algorithm
        out["by_algorithm"][algorithm] = {
            "max_relative_dJ": float(relative[mine].max()),
            "median_relative_dJ": float(np.median(relative[mine])),
            "status_changed": int((new["status"][mine] != old["status"][mine]).sum()),
            "replans_changed": int((new["replans"][mine] != old["replans"][mine]).sum()),
            "run_s_new": float(new["wall_time_s"][mine].mean()),
            "run_s_old": float(old["wall_time_s"][mine].mean())}
    out["worker_s_new"] = float(new["wall_time_s"].sum())
    out["worker_s_old"] = float(old["wall_time_s"].sum())
    return out


def markdown(out: dict) -> str:
    lines = ["| algorithm | max \\|dJ\\|/J | median | status / replan count changed | "
             "run, new | run, old |", "|---|---|---|---|---|---|"]
    for name, row in out["by_algorithm"].items():
        lines.append(f"| {name} | {row['max_relative_dJ']:.1e} | {row['median_relative_dJ']:.1e}"
                     f" | {row['status_changed']} / {row['replans_changed']} | "
                     f"{1e3 * row['run_s_new']:.1f} ms | {1e3 * row['run_s_old']:.1f} ms |")
    return "\n".join(lines) + (
        f"\n\n{out['runs']} runs; noise digests all equal: {out['noise_digests_equal']}; "
        f"worker time {out['worker_s_new']:.0f} s against {out['worker_s_old']:.0f} s.")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("new", type=Path)
    parser.add_argument("old", type=Path)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = compare(args.new, args.old)
    print(json.dumps(out) if args.json else markdown(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
