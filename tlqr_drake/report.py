"""The summary table (CSV, Markdown) and a one-page Markdown report of a sweep.

The table and the report are regenerated from the store, never kept as state:
whatever the store holds (a partial sweep, a widened one) is what they show.
"""

from __future__ import annotations

import os
from pathlib import Path

from tlqr_drake.aggregate import CellSummary, markdown_table, write_csv
from tlqr_drake.figures import algorithm_label, load_inputs, write_figures
from tlqr_drake.store import ResultsStore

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
        inputs = load_inputs(store)
    return inputs.summaries, {a: algorithm_label(a, inputs.num_agents) for a in inputs.algorithms}


def write_summary(store_path: Path | str, out_dir: Path | str) -> str:
    """Write summary.csv and summary.md next to the store; returns the Markdown."""
    out_dir = Path(out_dir)
    cells, labels = summary_cells(store_path)
    write_csv(cells, out_dir / SUMMARY_CSV)
    table = markdown_table(cells, labels)
    (out_dir / SUMMARY_MD).write_text(table)
    return table


def write_report(store_path: Path | str, out_dir: Path | str) -> Path:
    """One Markdown page: what was run, the table, every figure; returns its path."""
    out_dir = Path(out_dir)
    table = write_summary(store_path, out_dir)
    figures = write_figures(store_path, out_dir)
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
        "## Figures",
        "",
    ]
    for path in figures:
        relative = os.path.relpath(path, out_dir)
        lines += [f"![{path.stem}]({relative})", "", _FIGURE_CAPTIONS.get(path.name, ""), ""]
    report = out_dir / REPORT_MD
    report.write_text("\n".join(lines))
    return report
