"""Rewrite the README's peers table from the stored bench_peers.py runs in docs/bench/.

The table lies between two marker lines in README.md; everything between
them is replaced, nothing else is touched. One row per solver, one column
pair (cold nominal, warm MPC step) per scenario, each figure with its ratio
to CasADi + fatrop's of the same run, and each run's load under the table.

Run: .venv/bin/python bench/speed_table.py [--readme README.md] [--check]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEGIN = "<!-- peers-table: made by bench/speed_table.py from docs/bench/peers-*.json -->"
END = "<!-- peers-table end -->"
SCENARIOS = ("car", "three_cars", "quadrotor")
#: A nominal this far (relative) above the best solver's cost did not converge.
CONVERGED = 1e-6
SOLVERS = ("casadi_fatrop", "casadi_ipopt", "casadi_sqp_hpipm", "ours_default", "ours_rti",
           "ours_snopt")


def ratio_or_none(value: float | None, reference: float | None) -> float | None:
    return None if value is None or not reference else value / reference


def ratio_of(out: dict, key: str, name: str) -> float | None:
    """A solver's ratio to fatrop's: the median of the rounds' own ratios where the
    run stored them, else the ratio of the medians (runs before per-round figures)."""
    if "ratio_to_fatrop" in out:
        return out["ratio_to_fatrop"][key].get(name)
    return ratio_or_none(out[key].get(name), out[key].get("casadi_fatrop"))


def cell(runs: dict, key: str, solver: str) -> str:
    value = runs[key].get(solver)
    ratio = ratio_of(runs, key, solver)
    if value is None:
        return "failed" if solver.startswith("casadi") else "-"
    text = f"{value:.1f} ms ({ratio:.2f}x)" if ratio is not None else f"{value:.1f} ms"
    costs = [c for c in runs["nominal_cost"].values() if c is not None]
    cost = runs["nominal_cost"].get(solver)
    if key == "nominal_ms" and cost is not None and cost > min(costs) * (1 + CONVERGED):
        text += f" (not converged: cost +{100 * (cost / min(costs) - 1):.1f}%)"
    return text


def table(stored: dict[str, dict]) -> str:
    """The Markdown table (and its load line) of the stored runs by scenario."""
    names = [s for s in SCENARIOS if s in stored]
    lines = ["| solver | " + " | ".join(f"{s}: nominal | {s}: MPC step" for s in names) + " |",
             "|---|" + "---|---|" * len(names)]
    for solver in SOLVERS:
        lines.append(f"| {solver} | " + " | ".join(
            f"{cell(stored[s], 'nominal_ms', solver)} | {cell(stored[s], 'mpc_step_ms', solver)}"
            for s in names) + " |")
    loads = ", ".join(f"{s} {stored[s]['load_1min'][0]:.1f}-{stored[s]['load_1min'][1]:.1f}"
                      for s in names)
    lines += ["", "Medians over rounds in which every solver ran once (bench_peers.py "
              "--rounds), one process per scenario; (x) is the median over the rounds of "
              "each round's ratio to CasADi + fatrop's. Load average on "
              f"{stored[names[0]]['cpus']} cores: {loads}."]
    return "\n".join(lines)


def rewrite(readme: str, stored: dict[str, dict]) -> str:
    """The README with the text between the markers replaced by the table."""
    if BEGIN not in readme or END not in readme:
        raise ValueError(f"README.md lacks the marker lines {BEGIN!r} and {END!r}")
    head, rest = readme.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{table(stored)}\n{END}{tail}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 if the README's table differs from the stored runs")
    args = parser.parse_args()
    stored = {s: json.loads(p.read_text()) for s in SCENARIOS
              if (p := ROOT / "docs" / "bench" / f"peers-{s}.json").exists()}
    if not stored:
        parser.error("no docs/bench/peers-*.json: run bench/bench_peers.py --json first")
    text = args.readme.read_text()
    new = rewrite(text, stored)
    if args.check:
        return int(new != text)
    args.readme.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
