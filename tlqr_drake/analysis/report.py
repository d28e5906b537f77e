"""The summary table (CSV, Markdown) and a one-page Markdown report of a sweep.

The table and the report are regenerated from the store, never kept as state:
whatever the store holds (a partial sweep, a widened one) is what they show.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from tlqr_drake.analysis.aggregate import CellSummary, estimate, markdown_table, paired_difference, write_csv
from tlqr_drake.analysis.cells import DefaultCell, nearest_value, same_value
from tlqr_drake.analysis.sweep_data import algorithm_label, load_sweep_data
from tlqr_drake.core.scenario import parse_scenario
from tlqr_drake.montecarlo.store import ResultsStore

SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
REPORT_MD = "report.md"

_FIGURE_CAPTIONS = {
    "cost_ratio.png": "J/J̄ against ε (mean, ±1 std band); right: detail for ε ≤ 0.4.",
    "replans.png": "Replanning operations per run against ε.",
    "planning_time.png": "Planning time at each time step of one run (MPC against T-LQR2).",
    "paths.png": "Paths of one run for several ε, one panel per algorithm.",
    "threshold_study.png": "J/J̄ and total planning time against J_thresh, one line per H_c.",
}


def summary_cells(store_path: Path | str) -> tuple[list[CellSummary], dict[str, str]]:
    """Every cell of the latest sweep's scenario, with the algorithms' labels."""
    with ResultsStore(store_path, readonly=True) as store:
        inputs = load_sweep_data(store)
    return inputs.summaries, {a: algorithm_label(a, inputs.num_agents) for a in inputs.algorithms}


def write_summary(store_path: Path | str, out_dir: Path | str) -> str:
    """Write summary.csv and summary.md next to the store; returns the Markdown."""
    out_dir = Path(out_dir)
    cells, labels = summary_cells(store_path)
    write_csv(cells, out_dir / SUMMARY_CSV)
    table = markdown_table(cells, labels)
    (out_dir / SUMMARY_MD).write_text(table)
    return table


def _cell(rows: Sequence[Mapping[str, Any]], algorithm: str, epsilon: float,
          metric: str) -> dict[int, float]:
    return {int(r["run"]): float(r[metric]) for r in rows
            if r["algorithm"] == algorithm and same_value(r["epsilon"], epsilon)
            and r["status"] == "ok" and r[metric] is not None}


def _nearest_epsilon(rows: Sequence[Mapping[str, Any]], target: float,
                     tolerance: float = 0.026) -> float | None:
    return nearest_value((r["epsilon"] for r in rows), target, tolerance)


def claims_markdown(rows: Sequence[Mapping[str, Any]], steps: int) -> str:
    """The paper's claims for the car (Naveed et al.), measured, with 95% CIs.

    Each claim is checked against an explicit criterion on its interval, not on
    the mean alone; claims whose cells the store lacks are left out.

    Args:
        rows: runs at the scenario's default threshold and H_c.
        steps: T, the number of steps (MPC replans at each).
    """
    lines = ["| claim | ε | measured (mean [95% CI]) | criterion | holds |",
             "|---|---|---|---|---|"]

    def fmt(est, scale=1.0, unit=""):
        return (f"{scale * est.mean:+.4g}{unit} [{scale * est.ci_low:+.4g}, "
                f"{scale * est.ci_high:+.4g}]{unit}")

    low = _nearest_epsilon(rows, 0.05)
    if low is not None and _cell(rows, "tlqr", low, "cost_ratio") and \
            _cell(rows, "mpc", low, "cost_ratio"):
        mpc = estimate(_cell(rows, "mpc", low, "cost_ratio").values())
        diff = paired_difference(_cell(rows, "tlqr", low, "cost_ratio"),
                                 _cell(rows, "mpc", low, "cost_ratio"))
        holds = abs(diff.ci_low) <= 0.01 * mpc.mean and abs(diff.ci_high) <= 0.01 * mpc.mean
        lines.append(f"| T-LQR's J/J̄ within 1% of MPC's | {low:g} | "
                     f"(T-LQR − MPC) / MPC: {fmt(diff, 100 / mpc.mean, '%')} | "
                     f"CI inside ±1% | {'yes' if holds else 'no'} |")
        replans = estimate(_cell(rows, "tlqr2", low, "replans").values())
        if replans.n:
            lines.append(f"| no replanning needed (T-LQR2's trigger) | {low:g} | "
                         f"T-LQR2 replans: {replans.mean:.3g} per run "
                         f"(max {max(_cell(rows, 'tlqr2', low, 'replans').values()):.0f}) | "
                         f"mean < 1 | {'yes' if replans.mean < 1 else 'no'} |")
    medium = _nearest_epsilon(rows, 0.4)
    if medium is not None and _cell(rows, "tlqr2", medium, "cost_ratio"):
        if _cell(rows, "tlqr", medium, "cost_ratio"):
            diff = paired_difference(_cell(rows, "tlqr2", medium, "cost_ratio"),
                                     _cell(rows, "tlqr", medium, "cost_ratio"))
            lines.append(f"| T-LQR2 well below T-LQR's cost | {medium:g} | "
                         f"J/J̄ T-LQR2 − T-LQR: {fmt(diff)} | CI below 0 | "
                         f"{'yes' if diff.ci_high < 0 else 'no'} |")
        replans = estimate(_cell(rows, "tlqr2", medium, "replans").values())
        lines.append(f"| far fewer replans than MPC's one per step | {medium:g} | "
                     f"T-LQR2 {replans.mean:.3g} [{replans.ci_low:.3g}, {replans.ci_high:.3g}]"
                     f" vs MPC {steps} | CI below T/2 | "
                     f"{'yes' if replans.ci_high < steps / 2 else 'no'} |")
        if _cell(rows, "mpc", medium, "planning_time_s"):
            ours = estimate(_cell(rows, "tlqr2", medium, "planning_time_s").values())
            mpc = estimate(_cell(rows, "mpc", medium, "planning_time_s").values())
            diff = paired_difference(_cell(rows, "tlqr2", medium, "planning_time_s"),
                                     _cell(rows, "mpc", medium, "planning_time_s"))
            lines.append(f"| a fraction of MPC's compute time | {medium:g} | "
                         f"planning s T-LQR2 {ours.mean:.3g}, MPC {mpc.mean:.3g} "
                         f"(ratio {ours.mean / mpc.mean:.2f}); paired diff {fmt(diff)} s | "
                         f"ratio < 0.5 | {'yes' if ours.mean < 0.5 * mpc.mean else 'no'} |")
    high = _nearest_epsilon(rows, 1.0)
    if high is not None and _cell(rows, "mpc-sh", high, "cost_ratio") and \
            _cell(rows, "mpc", high, "cost_ratio"):
        mpc = estimate(_cell(rows, "mpc", high, "cost_ratio").values())
        diff = paired_difference(_cell(rows, "mpc-sh", high, "cost_ratio"),
                                 _cell(rows, "mpc", high, "cost_ratio"))
        holds = diff.ci_high <= 0.05 * mpc.mean
        h_c = next(int(r["control_horizon"]) for r in rows if r["algorithm"] == "mpc-sh")
        lines.append(f"| MPC-SH (H_c = {h_c}) close to full-horizon MPC | {high:g} | "
                     f"(MPC-SH − MPC) / MPC: {fmt(diff, 100 / mpc.mean, '%')} | "
                     f"CI upper bound ≤ +5% | {'yes' if holds else 'no'} |")
    return "\n".join(lines) + "\n" if len(lines) > 2 else ""


def write_report(store_path: Path | str, out_dir: Path | str,
                 figures: Sequence[Path] = ()) -> Path:
    """One Markdown page: what was run, the table, the given figures; returns its path."""
    out_dir = Path(out_dir)
    table = write_summary(store_path, out_dir)
    with ResultsStore(store_path, readonly=True) as store:
        manifest = store.latest_manifest()
        rows = store.runs(manifest["scenario_hash"])
    statuses = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "diverged")}
    grid = manifest["grid"]
    lines = [
        f"# Sweep report: {manifest['scenario_name']}",
        "",
        f"- scenario hash `{manifest['scenario_hash'][:16]}`, "
        f"tlqr-drake {manifest['package_version']}, drake {manifest['drake_version']}",
        f"- algorithms {', '.join(grid['algorithms'])}; epsilons "
        f"{', '.join(f'{e:g}' for e in grid['epsilons'])}; {grid['runs']} runs each; "
        f"base seed {manifest['base_seed']}",
        f"- runs stored: {len(rows)} ({statuses['ok']} ok, {statuses['failed']} failed, "
        f"{statuses['diverged']} diverged)",
        f"- command: `{manifest['command']}`",
        "",
        "## Summary (95% t intervals; differences paired with MPC by run)",
        "",
        table,
    ]
    warning = solver_failure_warning(rows)
    if warning:
        lines[-1:-1] = [warning, ""]
    default = DefaultCell.of(manifest)
    claims = claims_markdown(
        [r for r in rows if default.matches(r["threshold"], r["control_horizon"])],
        steps=_scenario_horizon(manifest))
    if claims:
        lines += ["## The paper's claims, measured", "", claims]
    lines += ["## Figures", ""]
    for path in figures:
        relative = os.path.relpath(path, out_dir)
        lines += [f"![{path.stem}]({relative})", "", _FIGURE_CAPTIONS.get(path.name, ""), ""]
    report = out_dir / REPORT_MD
    report.write_text("\n".join(lines))
    return report


def solver_failure_warning(rows: Sequence[Mapping[str, Any]]) -> str:
    """A warning naming the cells whose runs had failed re-solves ('' if none).

    A failed re-solve keeps the previous plan: the run goes on and is stored
    'ok', so its cost and replans describe a controller that did not get the
    plans it asked for.
    """
    cells: dict[tuple, list[int]] = {}
    for row in rows:
        key = (row["algorithm"], float(row["epsilon"]))
        counts = cells.setdefault(key, [0, 0])
        if (row.get("solver_failures") or 0) > 0:
            counts[0] += 1
            counts[1] += int(row["solver_failures"])
    bad = [(a, e, n, total) for (a, e), (n, total) in sorted(cells.items()) if n]
    if not bad:
        return ""
    listed = "; ".join(f"{a} at eps = {e:g}: {n} run(s), {total} failed re-solve(s)"
                       for a, e, n, total in bad)
    return (f"> **Warning: solver failures.** {listed}. A failed re-solve keeps the "
            "previous plan, so these cells' costs and replans are not those of the "
            "algorithm as designed.")


def _scenario_horizon(manifest: Mapping[str, Any]) -> int:
    """T of the sweep's scenario: recorded in the grid, else parsed from its text."""
    if "horizon" in manifest["grid"]:
        return int(manifest["grid"]["horizon"])
    return int(parse_scenario(manifest["scenario_text"], name=manifest["scenario_name"]).horizon)
