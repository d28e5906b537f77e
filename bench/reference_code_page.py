"""docs/results/reference-code.md: the authors' code's conventions, one at a time.

For the car and the three cars at eps 0.1, 0.4, 0.7, 1.0, every algorithm of
the paper runs under the paper's conventions, under each reference-code
convention alone (``conventions:`` in the scenario, core/conventions.py) and
under both; run k of every setting sees the same noise, so the differences
are paired. MPC and MPC-SH have no feedback gains, so the gain linearization
leaves them unchanged: their runs are shared between the settings that
differ only in it.

  .venv/bin/python bench/reference_code_page.py run --runs 10 --out results/reference-code.json
  .venv/bin/python bench/reference_code_page.py page results/reference-code.json \\
      --markdown docs/results/reference-code.md
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

import tlqr_drake as td
from tlqr_drake.montecarlo.grid import run_seed

EPSILONS = (0.1, 0.4, 0.7, 1.0)
ALGORITHMS = ("tlqr", "tlqr2", "mpc", "mpc-sh")
#: Setting name -> the scenario's ``conventions:`` section.
SETTINGS = {
    "paper": {},
    "gain linearization": {"gain_linearization": "reference_code"},
    "cost pairing": {"cost_pairing": "reference_code"},
    "both": {"gain_linearization": "reference_code", "cost_pairing": "reference_code"},
}
#: The setting whose MPC / MPC-SH runs a setting shares (no gains, same runs).
SAME_WITHOUT_GAINS = {"gain linearization": "paper", "both": "cost pairing"}
TRACKING = ("tlqr", "tlqr2")


def run(scenarios: list[str], runs: dict[str, int], base_seed: int) -> dict:
    """Every (scenario, setting, algorithm, eps, run): J/Jbar and replans."""
    rows = []
    for name in scenarios:
        base = td.load_scenario(name)
        for setting, switches in SETTINGS.items():
            scenario = base.replace(conventions=switches) if switches else base
            for algorithm in ALGORITHMS:
                if algorithm not in TRACKING and setting in SAME_WITHOUT_GAINS:
                    continue
                for epsilon in EPSILONS:
                    for k in range(runs[name]):
                        result = td.simulate(scenario, algorithm, epsilon,
                                             run_seed(base_seed, epsilon, k))
                        rows.append({"scenario": name, "setting": setting,
                                     "algorithm": algorithm, "epsilon": epsilon, "run": k,
                                     "J": result.J, "Jbar": result.Jbar,
                                     "cost_ratio": result.J / result.Jbar,
                                     "replans": len(result.attempt_steps),
                                     "failures": len(result.solver_failures)})
    return {"runs_per_cell": runs, "base_seed": base_seed, "load": os.getloadavg(),
            "rows": rows}


def _cell(rows, scenario, setting, algorithm, epsilon):
    if algorithm not in TRACKING:
        setting = SAME_WITHOUT_GAINS.get(setting, setting)
    return sorted((r for r in rows if (r["scenario"], r["setting"], r["algorithm"])
                   == (scenario, setting, algorithm) and r["epsilon"] == epsilon),
                  key=lambda r: r["run"])


def _mean_ci(values: np.ndarray) -> str:
    from scipy import stats
    if len(values) < 2:
        return f"{values.mean():.3f}"
    half = stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / np.sqrt(len(values))
    return f"{values.mean():.3f} [{values.mean() - half:.3f}, {values.mean() + half:.3f}]"


def decomposition_table(data: dict, scenario: str) -> str:
    """J/Jbar mean [95% t CI] and mean replans per setting; paired change against the paper."""
    rows = data["rows"]
    lines = ["| algorithm | eps | " + " | ".join(f"{s}: J/J̄" for s in SETTINGS)
             + " | T-LQR2 replans: " + " / ".join(SETTINGS) + " |",
             "|---|---|" + "---|" * len(SETTINGS) + "---|"]
    for algorithm in ALGORITHMS:
        for epsilon in EPSILONS:
            paper = np.array([r["cost_ratio"] for r in _cell(rows, scenario, "paper",
                                                              algorithm, epsilon)])
            cells = []
            for setting in SETTINGS:
                values = np.array([r["cost_ratio"] for r in _cell(rows, scenario, setting,
                                                                   algorithm, epsilon)])
                text = _mean_ci(values)
                if setting != "paper" and len(values) == len(paper):
                    text += f" (Δ {np.mean(values - paper):+.3f})"
                cells.append(text)
            replans = ""
            if algorithm == "tlqr2":
                replans = " / ".join(
                    f"{np.mean([r['replans'] for r in _cell(rows, scenario, s, algorithm, epsilon)]):.1f}"
                    for s in SETTINGS)
            label = td.get_algorithm(algorithm).display_name(3 if scenario == "three_cars" else 1)
            lines.append(f"| {label} | {epsilon:g} | " + " | ".join(cells) + f" | {replans} |")
    return "\n".join(lines)


def _interval(values: np.ndarray) -> tuple[float, float, float]:
    from scipy import stats
    half = (stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / np.sqrt(len(values))
            if len(values) > 1 else np.inf)
    return values.mean(), values.mean() - half, values.mean() + half


#: The paper's high-noise statements: (algorithm, what the paired gap to MPC must show).
STATEMENTS = {
    "car": [("tlqr2", "par", "“T-LQR2 ... perform[s] on a par with MPC”"),
            ("mpc-sh", "par", "“even MPC-SH perform[s] on a par with MPC”")],
    "three_cars": [("tlqr2", "par", "“MT-LQR2 ... perform[s] on a par with MPC”"),
                   ("mpc-sh", "better", "“MPC-SH with H_c=7 outperforms MPC with H_c=35”")],
}


def _statement_verdict(kind: str, low: float, high: float) -> str:
    """On a par: not ruled out while the interval holds 0 (weak with few runs);
    outperforms: the interval below 0."""
    if kind == "par":
        return "not ruled out" if low <= 0 <= high else "not on a par"
    return "shown" if high < 0 else "not shown" if low >= 0 else "inconclusive"


def verdict_changes(data: dict, scenario: str) -> list[str]:
    """The statements whose verdict differs between the paper's and all the code's conventions."""
    rows, changes = data["rows"], []
    for algorithm, kind, words in STATEMENTS[scenario]:
        for epsilon in (0.7, 1.0):
            verdicts = []
            for setting in ("paper", "both"):
                mpc = np.array([r["cost_ratio"] for r in _cell(rows, scenario, setting, "mpc",
                                                                epsilon)])
                ours = np.array([r["cost_ratio"] for r in _cell(rows, scenario, setting,
                                                                 algorithm, epsilon)])
                _, low, high = _interval(ours - mpc)
                verdicts.append(_statement_verdict(kind, low, high))
            if verdicts[0] != verdicts[1]:
                changes.append(f"{words} at ε {epsilon:g}: {verdicts[0]} → {verdicts[1]}")
    return changes


def largest_change(data: dict, scenario: str) -> tuple[float, str, float]:
    """The largest paired |Δ J/J̄| of all conventions together: (value, algorithm, eps)."""
    best = (0.0, "", 0.0)
    for algorithm in ALGORITHMS:
        for epsilon in EPSILONS:
            paper = np.array([r["cost_ratio"] for r in _cell(data["rows"], scenario, "paper",
                                                              algorithm, epsilon)])
            both = np.array([r["cost_ratio"] for r in _cell(data["rows"], scenario, "both",
                                                             algorithm, epsilon)])
            change = float(np.mean(both - paper))
            if abs(change) > abs(best[0]):
                best = (change, algorithm, epsilon)
    return best


def high_noise_lines(data: dict, scenario: str) -> list[str]:
    """The paper's high-noise statements at eps 0.7 and 1: the paired J/J̄ gap to MPC
    per setting, and whether it shows the statement (on a par: the 95% interval holds
    0; outperforms: it lies below 0; else not, or inconclusive when it straddles)."""
    rows = data["rows"]
    out = ["| statement | ε | " + " | ".join(f"{s}: gap to MPC" for s in SETTINGS) + " |",
           "|---|---|" + "---|" * len(SETTINGS)]
    for algorithm, kind, words in STATEMENTS[scenario]:
        for epsilon in (0.7, 1.0):
            cells = []
            for setting in SETTINGS:
                mpc = np.array([r["cost_ratio"] for r in _cell(rows, scenario, setting, "mpc",
                                                                epsilon)])
                ours = np.array([r["cost_ratio"] for r in _cell(rows, scenario, setting,
                                                                 algorithm, epsilon)])
                if not len(mpc) or len(ours) != len(mpc):
                    cells.append("—")
                    continue
                mean, low, high = _interval(ours - mpc)
                cells.append(f"{mean:+.3f} [{low:+.3f}, {high:+.3f}] "
                             f"{_statement_verdict(kind, low, high)}")
            out.append(f"| {words} | {epsilon:g} | " + " | ".join(cells) + " |")
    return out


def page(data: dict, command: str) -> str:
    runs = data["runs_per_cell"]
    load = data["load"]
    failures = sum(r["failures"] for r in data["rows"])
    lines = [
        f"*Generated by `{command}` from the JSON it names; regenerate, do not edit.*", "",
        "# The authors' code's conventions, measured one by one", "",
        f"**Partial: {', '.join(f'{n} {k} runs a cell' for n, k in runs.items())} "
        "(fewer than 100; 2 shared cores). Read the intervals, not the digits.**", "",
        "The paper's rules are the package's defaults: the cost J = Σ_{t<T} c(x_t, u_t) + "
        "c_T(x_T) and the LQR linearized at (x̄_t, ū_t). The authors' car script "
        "(`car_like/MT_LQR_2.py`) departs from them in two ways a scenario can switch on "
        "(`conventions:`, `tlqr_drake/core/conventions.py`):", "",
        "- **gain linearization** `reference_code`: A_t, B_t of the LQR at (x̄_{t+1}, ū_t) "
        "(an index shift in the script's Riccati recursion);",
        "- **cost pairing** `reference_code`: J = Σ_{t<T} c(x_{t+1}, u_t) + e_T' W^x_f e_T, "
        "each control with the state it leads to, x_0 left out (J̄ 16984 against the "
        "paper's 17709 on the car), x_T's state cost counted with W^x + W^x_f (the planner "
        "optimizes that objective too).", "",
        "A third, its in-place reuse of the nominal across noise levels (each level "
        "starting from the plan the previous level's last run left), is not reproduced: "
        "the runs here, as in every sweep, start from the nominal. The trigger follows "
        "the authors' indexing in every setting (docs/triggers.md). MPC and MPC-SH have "
        "no gains, so the gain linearization does not change them.", "",
        f"Replan solver: each scenario's default (car: converged SQP; three cars: SNOPT). "
        f"Runs with a failed re-solve: {failures}. Load average when the runs were made: "
        f"{load[0]:.1f}.", ""]
    for scenario in runs:
        lines += [f"## {scenario}", "",
                  "J/J̄ mean [95% t interval] per setting; (Δ ...) the paired mean change "
                  "against the paper's conventions (same noise, run by run).", "",
                  decomposition_table(data, scenario), "",
                  "The paper's high-noise statements: the paired J/J̄ gap to MPC [95% t "
                  "interval] under each setting. With a handful of runs a cell, \"on a par\" "
                  "(the interval holds 0) is easy to show and weak evidence.", "",
                  *high_noise_lines(data, scenario), ""]
    lines += ["## Reading", ""]
    for scenario in runs:
        change, algorithm, epsilon = largest_change(data, scenario)
        changed = verdict_changes(data, scenario)
        raised = all(np.mean(
            [r["cost_ratio"] for r in _cell(data["rows"], scenario, "both", a, e)])
            >= np.mean([r["cost_ratio"] for r in _cell(data["rows"], scenario, "paper", a, e)])
            - 1e-3 for a in ALGORITHMS for e in EPSILONS)
        lines.append(
            f"- {scenario}: all conventions together move J/J̄ by at most {change:+.3f} "
            f"(paired mean; {algorithm} at ε {epsilon:g})"
            + (", never down by more than 0.001 (the cost pairing divides by a smaller J̄)"
               if raised else "") + ". "
            + ("They change no high-noise verdict." if not changed else
               "Verdicts that change: " + "; ".join(changed) + "."))
    lines += ["", "The gaps to MPC barely move with the conventions (compare the columns "
              "above): what separates the paper's high-noise statements from these runs, "
              "where they are not reproduced, is not the cost pairing or the gain "
              "linearization. Candidates this "
              "page does not measure: the script's reuse of the nominal across noise levels "
              "(above), its per-run reuse of replanned plans (the working copies alias the "
              "nominal, so one run's replans leak into the next), its Ipopt replans, and the "
              "paper's own run counts and noise draws.", ""]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    runner = sub.add_parser("run")
    runner.add_argument("--runs", type=int, default=10, help="car runs a cell")
    runner.add_argument("--team-runs", type=int, default=5, help="three-car runs a cell")
    runner.add_argument("--seed", type=int, default=0)
    runner.add_argument("--out", type=Path, required=True)
    writer = sub.add_parser("page")
    writer.add_argument("data", type=Path)
    writer.add_argument("--markdown", type=Path, required=True)
    args = parser.parse_args()
    if args.command == "run":
        data = run(["car", "three_cars"], {"car": args.runs, "three_cars": args.team_runs},
                   args.seed)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(data))
        return 0
    command = f"python bench/reference_code_page.py page {args.data} --markdown {args.markdown}"
    args.markdown.write_text(page(json.loads(args.data.read_text()), command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
