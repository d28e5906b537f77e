"""The paper's 3-agent claims, checked on a stored three_cars sweep (Markdown out).

The sweep's own summary table covers J/Jbar, replans and planning time; this
adds the team's figures (communication rounds, separation, close steps) and
the two paired comparisons the paper makes, run by run under common noise:
MT-LQR2 against MPC (on par, far fewer replans) and MPC-SH against MPC (better
at high noise). Differences are mean [95% t interval] over paired runs.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

from tlqr_drake.analysis.aggregate import Estimate, estimate, paired_difference
from tlqr_drake.montecarlo.store import ResultsStore

LABELS = {"tlqr": "MT-LQR", "tlqr2": "MT-LQR2", "mpc": "MPC", "mpc-sh": "MPC-SH"}


def _ci(e: Estimate, digits: int = 3, signed: bool = False) -> str:
    sign = "+" if signed else ""
    return (f"{e.mean:{sign}.{digits}f} [{e.ci_low:{sign}.{digits}f}, "
            f"{e.ci_high:{sign}.{digits}f}]")


def load_cells(store_path: Path) -> dict[tuple[str, float], dict[int, dict]]:
    """(algorithm, epsilon) -> run -> row, ok runs of the default threshold/control_horizon.

    Each row gains ``replan_time_s``: planning wall time after step 0, i.e.
    without the initial nominal plan every algorithm pays once.
    """
    cells: dict[tuple[str, float], dict[int, dict]] = defaultdict(dict)
    with ResultsStore(store_path, readonly=True) as store:
        manifest = store.latest_manifest()
        for row in store.runs():
            if (row["status"] == "ok"
                    and abs(row["threshold"] - manifest["default_threshold"]) < 1e-9
                    and row["control_horizon"] == manifest["default_control_horizon"]):
                per_step = store.series(row["id"])["planning_time_per_step"] or [0.0]
                row = dict(row, replan_time_s=float(sum(per_step[1:])))
                cells[(row["algorithm"], round(row["epsilon"], 6))][row["run"]] = row
    return cells


def team_table(cells) -> str:
    head = ("| algorithm | eps | runs | J/Jbar [95% CI] | replans = comm. rounds [95% CI] | "
            "min distance m [95% CI] | runs with a pair < r_thresh | close steps mean |")
    lines = [head, "|" + "---|" * 8]
    for (algorithm, eps), runs in sorted(cells.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        if algorithm not in LABELS:
            continue
        rows = list(runs.values())
        ratio = estimate(r["cost_ratio"] for r in rows)
        rounds = estimate(r["communication_rounds"] for r in rows)
        dist = estimate(r["min_interagent_distance"] for r in rows)
        close = [r["close_steps"] for r in rows]
        lines.append(
            f"| {LABELS[algorithm]} | {eps:g} | {len(rows)} | {_ci(ratio, 4)} | "
            f"{_ci(rounds, 1)} | {_ci(dist, 2)} | {sum(c > 0 for c in close)} | "
            f"{sum(close) / len(close):.2f} |")
    return "\n".join(lines) + "\n"


def claims_table(cells) -> str:
    head = ("| eps | MT-LQR2 − MPC, J/Jbar [95% CI] | MT-LQR2 / MPC replans | "
            "MT-LQR2 / MPC replanning time | "
            "MPC-SH − MPC, J/Jbar [95% CI] | MT-LQR − MPC, J/Jbar [95% CI] |")
    lines = [head, "|" + "---|" * 6]
    for eps in sorted({e for _, e in cells}):
        mpc = {k: r["cost_ratio"] for k, r in cells.get(("mpc", eps), {}).items()}
        if not mpc:
            continue

        def diff(name):
            values = {k: r["cost_ratio"] for k, r in cells.get((name, eps), {}).items()}
            d = paired_difference(values, mpc)
            return f"{_ci(d, 4, signed=True)} (n={d.n})" if d.n > 1 else "n/a"

        tlqr2 = cells.get(("tlqr2", eps), {})
        mpc_replans = [r["replans"] for r in cells[("mpc", eps)].values()]
        ratio = (sum(r["replans"] for r in tlqr2.values()) / len(tlqr2)) / (
            sum(mpc_replans) / len(mpc_replans)) if tlqr2 else float("nan")
        mpc_time = sum(r["replan_time_s"] for r in cells[("mpc", eps)].values())
        time_ratio = (sum(r["replan_time_s"] for r in tlqr2.values()) / len(tlqr2)) / (
            mpc_time / len(mpc_replans)) if tlqr2 and mpc_time > 0 else float("nan")
        lines.append(f"| {eps:g} | {diff('tlqr2')} | {ratio:.2f} | {time_ratio:.2f} | "
                     f"{diff('mpc-sh')} | {diff('tlqr')} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("dir", type=Path, nargs="?", default=Path("results/three_cars"),
                        help="results folder of the three_cars sweep")
    args = parser.parse_args()
    cells = load_cells(args.dir / "results.sqlite")
    print("## Team figures\n")
    print(team_table(cells))
    print("## Paired against MPC (same noise, run by run)\n")
    print(claims_table(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
