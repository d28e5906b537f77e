"""docs/results/reference-code.md: the authors' code's conventions, one at a time.

For the car and the three cars at eps 0.1, 0.4, 0.7, 1.0, every algorithm of
the paper runs under the paper's conventions, under each of the three
reference-code conventions alone (``conventions:`` in the scenario,
core/conventions.py) and under all three together. Every setting runs as one
sequence per algorithm (montecarlo/sequential.py: levels in increasing order,
runs in order), which under ``nominal_reuse`` chains the T-LQR2 runs; run k
at eps sees the same noise in every setting, so the differences are paired.
A convention an algorithm cannot feel (the gain linearization without gains,
the nominal reuse without T-LQR2's event replans) is dropped from its
setting, and settings that then coincide share their runs.

  .venv/bin/python bench/reference_code_page.py run --runs 40 --team-runs 10 \\
      --out docs/results/reference-code.json
  .venv/bin/python bench/reference_code_page.py page docs/results/reference-code.json \\
      --markdown docs/results/reference-code.md
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

import tlqr_drake as td
from tlqr_drake.analysis.aggregate import mean_interval
from tlqr_drake.core.nominal_reuse import carries_plan
from tlqr_drake.montecarlo.sequential import run_sequence

EPSILONS = (0.1, 0.4, 0.7, 1.0)
ALGORITHMS = ("tlqr", "tlqr2", "mpc", "mpc-sh")
REFERENCE = "reference_code"
#: Setting name -> the scenario's ``conventions:`` section.
SETTINGS = {
    "paper": {},
    "gain linearization": {"gain_linearization": REFERENCE},
    "cost pairing": {"cost_pairing": REFERENCE},
    "nominal reuse": {"nominal_reuse": REFERENCE},
    "all three": {"gain_linearization": REFERENCE, "cost_pairing": REFERENCE,
                  "nominal_reuse": REFERENCE},
}


def effective(setting: str, algorithm: str) -> tuple[tuple[str, str], ...]:
    """The switches of ``setting`` that can change ``algorithm``'s runs."""
    entry = td.get_algorithm(algorithm)
    switches = dict(SETTINGS[setting])
    if entry.feedback is None:
        switches.pop("gain_linearization", None)
    if not carries_plan(entry):
        switches.pop("nominal_reuse", None)
    return tuple(sorted(switches.items()))


def run(scenarios: list[str], runs: dict[str, int], base_seed: int) -> dict:
    """Every (scenario, algorithm, distinct setting, eps, run): J/Jbar and replans."""
    rows, start = [], time.perf_counter()
    for name in scenarios:
        base = td.load_scenario(name)
        for algorithm in ALGORITHMS:
            for switches in dict.fromkeys(effective(s, algorithm) for s in SETTINGS):
                scenario = base.replace(conventions=dict(switches)) if switches else base
                for item in run_sequence(scenario, algorithm, EPSILONS, runs[name], base_seed):
                    result = item.result
                    rows.append({"scenario": name, "switches": dict(switches),
                                 "algorithm": algorithm, "epsilon": item.epsilon,
                                 "run": item.run, "J": result.J, "Jbar": result.Jbar,
                                 "cost_ratio": result.J / result.Jbar,
                                 "replans": len(result.attempt_steps),
                                 "replan_steps": result.attempt_steps,
                                 "failures": len(result.solver_failures),
                                 "start_plan_cost": item.start_plan.cost})
    return {"runs_per_cell": runs, "base_seed": base_seed, "load": os.getloadavg(),
            "wall_time_s": time.perf_counter() - start, "rows": rows}


def _cell(rows, scenario, setting, algorithm, epsilon, key="cost_ratio") -> np.ndarray:
    switches = dict(effective(setting, algorithm))
    chosen = sorted((r for r in rows if r["scenario"] == scenario and r["algorithm"] == algorithm
                     and r["switches"] == switches and r["epsilon"] == epsilon),
                    key=lambda r: r["run"])
    return np.array([r[key] for r in chosen], dtype=float)


def _interval(values: np.ndarray) -> tuple[float, float, float]:
    """Mean and its 95% interval: the results pages' studentized bootstrap
    (analysis/aggregate.py; Student's t below its minimum run count)."""
    if len(values) < 2:
        return float(values.mean()), -np.inf, np.inf
    low, high = mean_interval(np.asarray(values, dtype=float))
    return float(values.mean()), low, high


def _mean_ci(values: np.ndarray) -> str:
    mean, low, high = _interval(values)
    return f"{mean:.3f} [{low:.3f}, {high:.3f}]"


def decomposition_table(data: dict, scenario: str) -> str:
    """J/Jbar mean [95% t CI] per setting, the paired change against the paper; replans."""
    rows = data["rows"]
    lines = ["| algorithm | ε | " + " | ".join(f"{s}: J/J̄" for s in SETTINGS)
             + " | T-LQR2 replans: " + " / ".join(SETTINGS) + " |",
             "|---|---|" + "---|" * len(SETTINGS) + "---|"]
    for algorithm in ALGORITHMS:
        for epsilon in EPSILONS:
            paper = _cell(rows, scenario, "paper", algorithm, epsilon)
            cells = []
            for setting in SETTINGS:
                values = _cell(rows, scenario, setting, algorithm, epsilon)
                text = _mean_ci(values)
                if setting != "paper":
                    text += f" (Δ {np.mean(values - paper):+.3f})"
                cells.append(text)
            replans = ""
            if algorithm == "tlqr2":
                replans = " / ".join(
                    f"{_cell(rows, scenario, s, algorithm, epsilon, 'replans').mean():.1f}"
                    for s in SETTINGS)
            label = td.get_algorithm(algorithm).display_name(3 if scenario == "three_cars" else 1)
            lines.append(f"| {label} | {epsilon:g} | " + " | ".join(cells) + f" | {replans} |")
    return "\n".join(lines)


def reuse_lines(data: dict, scenario: str) -> list[str]:
    """What the chain does to T-LQR2: the plan each run starts from, and the paired change."""
    rows = data["rows"]
    fresh = _cell(rows, scenario, "paper", "tlqr2", EPSILONS[0], "start_plan_cost")[0]
    out = ["| ε | runs starting from a changed plan | its cost (the trigger curve's total), "
           "mean [min, max] | Δ J/J̄ against the paper [95% t] | runs whose replan steps "
           "changed |", "|---|---|---|---|---|"]
    for epsilon in EPSILONS:
        starts = _cell(rows, scenario, "nominal reuse", "tlqr2", epsilon, "start_plan_cost")
        change = (_cell(rows, scenario, "nominal reuse", "tlqr2", epsilon)
                  - _cell(rows, scenario, "paper", "tlqr2", epsilon))
        mean, low, high = _interval(change)
        steps = [[r["replan_steps"] for r in sorted(
            (r for r in rows if r["scenario"] == scenario and r["algorithm"] == "tlqr2"
             and r["switches"] == dict(effective(s, "tlqr2")) and r["epsilon"] == epsilon),
            key=lambda r: r["run"])] for s in ("paper", "nominal reuse")]
        moved = sum(a != b for a, b in zip(*steps))
        out.append(f"| {epsilon:g} | {np.sum(~np.isclose(starts, fresh))} of {len(starts)} | "
                   f"{starts.mean():.0f} [{starts.min():.0f}, {starts.max():.0f}] | "
                   f"{mean:+.3f} [{low:+.3f}, {high:+.3f}] | {moved} of {len(starts)} |")
    return [f"The fresh nominal's cost: {fresh:.0f} (J̄ in every setting).", "", *out]


#: The paper's statements its figures show: (algorithm, versus, test, quoted words, eps).
STATEMENTS = {
    "car": [
        ("tlqr", "mpc", "par", "“the decoupled feedback law (T-LQR ...) shows near-optimal "
         "performance compared to MPC” (low noise)", (0.1,)),
        ("tlqr2", "tlqr", "better", "“Beyond a limit replanning (T-LQR2 ...) is essential to "
         "constrain the cost” (medium noise)", (0.4, 0.7)),
        ("tlqr2", "mpc", "par", "“T-LQR2 ... perform[s] on a par with MPC” (high noise)",
         (0.7, 1.0)),
        ("mpc-sh", "mpc", "par", "“even MPC-SH perform[s] on a par with MPC” (high noise)",
         (0.7, 1.0))],
    "three_cars": [
        ("tlqr", "mpc", "par", "“the decoupled feedback law (... MT-LQR) shows near-optimal "
         "performance compared to MPC” (low noise)", (0.1,)),
        ("tlqr2", "tlqr", "better", "“Beyond a limit replanning (... MT-LQR2) is essential to "
         "constrain the cost” (medium noise)", (0.4, 0.7)),
        ("tlqr2", "mpc", "par", "“MT-LQR2 ... perform[s] on a par with MPC” (high noise)",
         (0.7, 1.0)),
        ("mpc-sh", "mpc", "better", "“MPC-SH with H_c=7 outperforms MPC with H_c=35” "
         "(high noise)", (0.7, 1.0))],
}


def _verdict(kind: str, low: float, high: float) -> str:
    """On a par: not ruled out while the interval holds 0 (weak with few runs);
    better: the interval below 0."""
    if kind == "par":
        return "not ruled out" if low <= 0 <= high else "not on a par"
    return "shown" if high < 0 else "not shown" if low >= 0 else "inconclusive"


def _gap(rows, scenario, setting, algorithm, versus, epsilon) -> np.ndarray:
    return (_cell(rows, scenario, setting, algorithm, epsilon)
            - _cell(rows, scenario, setting, versus, epsilon))


def statement_lines(data: dict, scenario: str) -> list[str]:
    """Each statement's paired J/J̄ gap per setting and its verdict."""
    rows = data["rows"]
    out = ["| statement | ε | " + " | ".join(f"{s}: gap" for s in SETTINGS) + " |",
           "|---|---|" + "---|" * len(SETTINGS)]
    for algorithm, versus, kind, words, epsilons in STATEMENTS[scenario]:
        label = td.get_algorithm(versus).display_name(3 if scenario == "three_cars" else 1)
        for epsilon in epsilons:
            cells = []
            for setting in SETTINGS:
                mean, low, high = _interval(_gap(rows, scenario, setting, algorithm, versus,
                                                 epsilon))
                cells.append(f"{mean:+.3f} [{low:+.3f}, {high:+.3f}] "
                             f"{_verdict(kind, low, high)}")
            out.append(f"| {words}, gap to {label} | {epsilon:g} | " + " | ".join(cells) + " |")
    return out


def reading(data: dict, scenario: str) -> list[str]:
    """Per statement: the verdict under the paper and under all three, and how much of
    the gap the three differences account for (the paired change of the gap)."""
    rows, out, missed, recovered, lost = data["rows"], [], 0, 0, 0
    for algorithm, versus, kind, words, epsilons in STATEMENTS[scenario]:
        for epsilon in epsilons:
            paper = _gap(rows, scenario, "paper", algorithm, versus, epsilon)
            together = _gap(rows, scenario, "all three", algorithm, versus, epsilon)
            verdicts = [_verdict(kind, *_interval(g)[1:]) for g in (paper, together)]
            held = [v in ("not ruled out", "shown") for v in verdicts]
            missed += not held[0]
            recovered += held[1] and not held[0]
            lost += held[0] and not held[1]
            shift, low, high = _interval(together - paper)
            explained = (f"the three together move the gap by {shift:+.3f} [{low:+.3f}, "
                         f"{high:+.3f}] (paired), from {paper.mean():+.3f} to "
                         f"{together.mean():+.3f}")
            if not held[0] and paper.mean() > 0:
                share = -shift / paper.mean()
                explained += (f": they close {share:.0%} of the gap" if share >= 0 else
                              f": they widen the gap by {-share:.0%}")
            out.append(f"- {words} at ε {epsilon:g}: paper's conventions {verdicts[0]}, "
                       f"all three {verdicts[1]}; {explained}.")
    out.append(f"- In all: {missed} statement-level(s) not reproduced under the paper's "
               f"conventions; all three differences together reproduce {recovered} of them, "
               f"and lose {lost} that the paper's conventions reproduce.")
    return out


def single_differences(data: dict, scenario: str) -> list[str]:
    """T-LQR2's largest paired change under each difference alone, its sign range, and
    how far the inherited plans' costs drift from J̄ under the reuse."""
    rows, parts = data["rows"], []
    for setting in list(SETTINGS)[1:-1]:
        changes = [np.mean(_cell(rows, scenario, setting, "tlqr2", e)
                           - _cell(rows, scenario, "paper", "tlqr2", e)) for e in EPSILONS]
        parts.append(f"{setting} {min(changes):+.3f} .. {max(changes):+.3f}")
    jbar = _cell(rows, scenario, "paper", "tlqr2", EPSILONS[0], "Jbar")[0]
    drift = [_cell(rows, scenario, "nominal reuse", "tlqr2", e, "start_plan_cost").max() / jbar
             for e in EPSILONS]
    return [f"- {scenario}: T-LQR2's paired mean change of J/J̄ over the four levels, each "
            f"difference alone: {'; '.join(parts)}. Under the reuse the plan a run inherits "
            f"costs up to {', '.join(f'{d:.2f}' for d in drift)} × J̄ (ε "
            f"{', '.join(f'{e:g}' for e in EPSILONS)}); the runs whose replan steps it "
            f"changed are counted in the reuse table above."]


def page(data: dict, command: str) -> str:
    runs = data["runs_per_cell"]
    failures = sum(r["failures"] for r in data["rows"])
    lines = [
        f"*Generated by `{command}` from the JSON it names (made by `python "
        f"bench/reference_code_page.py run --runs {runs.get('car')} --team-runs "
        f"{runs.get('three_cars')} --out ...`); regenerate, do not edit.*", "",
        "# The authors' code's conventions, measured one by one", "",
        f"**Partial: {', '.join(f'{n} {k} runs a cell' for n, k in runs.items())} "
        f"(fewer than 100; {len(data['rows'])} runs in {data['wall_time_s']:.0f} s on one "
        f"process, load average {data['load'][0]:.1f}). Read the intervals, not the "
        "digits.**", "",
        "The paper's rules are the package's defaults. The authors' car script "
        "(`car_like/MT_LQR_2.py`, also the three cars) departs from them in three ways, "
        "each a switch of the scenario's `conventions:` section "
        "(`tlqr_drake/core/conventions.py`):", "",
        "- **gain linearization** (`gain_linearization: reference_code`): A_t, B_t of the "
        "LQR at (x̄_{t+1}, ū_t) instead of (x̄_t, ū_t), an index shift in the script's "
        "Riccati recursion;",
        "- **cost pairing** (`cost_pairing: reference_code`): J = Σ_{t<T} c(x_{t+1}, u_t) + "
        "e_T' W^x_f e_T instead of Σ_{t<T} c(x_t, u_t) + c_T(x_T): each control with the "
        "state it leads to, x_0 left out (J̄ 16984 against the paper's 17709 on the car), "
        "x_T's state cost counted with W^x + W^x_f (the planner optimizes that objective);",
        "- **nominal reuse** (`nominal_reuse: reference_code`): the script's T-LQR2 writes "
        "each replan into the nominal's own arrays (controls, predicted states, gains, the "
        "trigger's cost curve), so every later run in the process starts from the plan the "
        "previous run left: the next run of the same ε and, levels running in increasing "
        "order, the next level's first run. A carried plan has, at step m, the control and "
        "gains of the plan in force at m in the previous run and the state that the plan "
        "in force at m − 1 predicted. J̄ stays the fresh nominal's (the script prints it "
        "once and writes only mean J). MPC, MPC-SH and T-LQR are unchanged by it (their "
        "scripts rebind or never replan). `tlqr_drake/core/nominal_reuse.py` lists what "
        "is reused and where the trailers and quadrotor scripts differ; such runs go "
        "through `tlqr_drake.montecarlo.sequential.run_sequence` (a sweep refuses them).", "",
        "Every setting runs as one sequence per algorithm in that order; run k at ε sees "
        "the same noise in every setting (paired). The trigger follows the authors' "
        "indexing in every setting (docs/triggers.md). Replan solver: each scenario's "
        f"default (car: converged SQP; three cars: SNOPT). Runs with a failed re-solve: "
        f"{failures}.", ""]
    for scenario in runs:
        lines += [f"## {scenario}", "",
                  "J/J̄ mean [95% interval: studentized bootstrap] per setting; (Δ ...) the paired mean change "
                  "against the paper's conventions (same noise, run by run).", "",
                  decomposition_table(data, scenario), "",
                  "The nominal reuse alone, T-LQR2 (the only algorithm it reaches):", "",
                  *reuse_lines(data, scenario), "",
                  "The paper's statements about what its cost figures show: the paired J/J̄ "
                  "gap [95% interval: studentized bootstrap] under each setting. \"On a par\" is not ruled out "
                  "while the interval holds 0, which with a handful of runs is weak "
                  "evidence; \"better\" is shown when the interval lies below 0.", "",
                  *statement_lines(data, scenario), "",
                  "### Reading", "", *reading(data, scenario), ""]
    lines += [
        "## What this does and does not explain", "",
        "The readings above are measured: each says how far the authors' three "
        "differences, together and paired run by run, move the gap a statement rests on, "
        "and for a statement the paper's conventions do not reproduce, how much of the gap "
        "that closes. A difference that closes little of a gap does not explain it.", "",
        *[line for scenario in runs for line in single_differences(data, scenario)], "",
        "Not measured here, so not ruled out: the script's Ipopt "
        "replans (ours: each scenario's converged solver), its noise draws (one fixed "
        "seed a level) and run counts, and its other details (no feedback and no rate "
        "limit on the step after a replan).", ""]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    runner = sub.add_parser("run")
    runner.add_argument("--runs", type=int, default=40, help="car runs a cell")
    runner.add_argument("--team-runs", type=int, default=10, help="three-car runs a cell")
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
