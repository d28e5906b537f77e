"""The summary table (CSV, Markdown), a one-page report of a sweep, and results pages.

Everything here is regenerated from the store, never kept as state: whatever
the store holds (a partial sweep, a widened one) is what the pages show. A
results page (``report DIR --markdown docs/results/car.md``) is the same
report written elsewhere, with its figures copied beside it and, on its first
line, the command that wrote it.
"""

from __future__ import annotations

import json
import os
import shutil
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from tlqr_drake.analysis.nominal_solvers import nominal_solver_line
from tlqr_drake.analysis.went_wrong import went_wrong_summary
from tlqr_drake.analysis.aggregate import CellSummary, estimate, markdown_table, write_csv
from tlqr_drake.analysis.claims import ReportSpec, claims_markdown, evaluate
from tlqr_drake.analysis.markdown import to_markdown
from tlqr_drake.analysis.regimes import measure_regimes
from tlqr_drake.analysis.run_setting import run_setting
from tlqr_drake.analysis.scaling import (MAX_FIT_EPSILON, SMALL_NOISE_EPSILON, scaling_fits,
                                         scaling_markdown)
from tlqr_drake.analysis.frontier import (MARGIN, cheapest_markdown, frontier, frontier_markdown,
                                         is_frontier_study)
from tlqr_drake.analysis.sweep_data import (
    SweepData, algorithm_label, load_sweep_data, read_runs, varied_fields)
from tlqr_drake.core.algorithms import REFERENCE_ALGORITHM
from tlqr_drake.core.file_errors import naming
from tlqr_drake.core.robot_description import has_dynamics
from tlqr_drake.core.robot_description import stored_scenario as read_stored_scenario
from tlqr_drake.core.scenario import Scenario, ScenarioError
from tlqr_drake.montecarlo.store import ResultsStore, StoreError

SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
REPORT_MD = "report.md"

_FIGURE_CAPTIONS = {
    "cost_ratio.png": "J/J̄ against ε: mean with its 95% bootstrap interval (band), median "
                      "dotted; shaded: the measured regimes, dashed: the paper's captioned "
                      "levels; right: detail for low ε.",
    "replans.png": "Replanning operations per run against ε: mean with its 95% bootstrap "
                   "interval (band), median dotted.",
    "planning_time.png": "Planning time at each time step of one run (the run with the "
                         "median replan count).",
    "paths.png": "Paths of one run for several ε, one panel per algorithm.",
    "time_series.png": "States and controls against time at one ε (median and 10%-90% band "
                       "of the runs, per algorithm; black: the nominal; dashed: the bounds).",
    "threshold_study.png": "J/J̄ and total planning time against J_thresh, one line per H_c.",
    "prediction.png": "Predicted (linearized closed loop) against Monte Carlo mean and std "
                      "of J/J̄ for the tracking algorithms.",
    "scaling.png": "Log-log: excess cost J/J̄ − 1 and the paired gap to MPC against ε, "
                   "with fitted power laws (slopes with 95% bootstrap intervals).",
    "frontier.png": "Mean replans (messages for a team) against mean J/J̄ with 95% CIs, one "
                    "line per trigger rule through its thresholds; MPC and T-LQR as points; "
                    "grey: MPC's J/J̄ to +2%.",
}
#: Every figure a report may show, by file name (what plot/report may overwrite).
FIGURE_NAMES = tuple(_FIGURE_CAPTIONS)


def sweep_data(store_path: Path | str, by: str | None = None) -> SweepData:
    """``load_sweep_data`` of the store at ``store_path`` (read-only)."""
    with ResultsStore(store_path, readonly=True) as store:
        return load_sweep_data(store, by)


def summary_cells(store_path: Path | str, by: str | None = None,
                  data: SweepData | None = None
                  ) -> tuple[list[CellSummary], dict[str, str]]:
    """Every cell of the latest sweep's scenario (grouped by the field ``by``), with labels
    (``data``: the store's SweepData where the caller has read it)."""
    inputs = data if data is not None else sweep_data(store_path, by)
    return inputs.summaries, {a: algorithm_label(a, inputs.num_agents) for a in inputs.algorithms}


def setting_line(store_path: Path | str) -> str:
    """The sweep's replan solver and trigger as one Markdown line ('' if unreadable)."""
    with ResultsStore(store_path, readonly=True) as store:
        setting = run_setting(store.latest_manifest())
    return setting.markdown() if setting is not None else ""


def write_summary(store_path: Path | str, out_dir: Path | str, by: str | None = None,
                  data: SweepData | None = None) -> str:
    """Write summary.csv and summary.md next to the store; returns the Markdown
    (the table under the line that names its replan solver and trigger).

    ``by``: a varied field whose values get rows of their own (a column named
    by its path); without it the cells are at the scenario's own values.
    ``data``: the store's SweepData where the caller has read it.
    """
    out_dir = Path(out_dir)
    cells, labels = summary_cells(store_path, by, data)
    with naming(out_dir / SUMMARY_CSV):
        write_csv(cells, out_dir / SUMMARY_CSV)
    setting = setting_line(store_path)
    table = (f"{setting}\n\n" if setting else "") + markdown_table(cells, labels)
    with naming(out_dir / SUMMARY_MD):
        (out_dir / SUMMARY_MD).write_text(table)
    return table


def team_markdown(data: SweepData) -> str:
    """Team figures per cell of the default setting (teams only; '' otherwise).

    A pair closer than r_thresh at some step counts as a close run; communication
    rounds are the joint replans (every agent's plan changes at once).
    """
    runs = data.default_frame()
    if runs.empty or not runs["communication_rounds"].notna().any():
        return ""
    rows = []
    order = {name: k for k, name in enumerate(data.algorithms)}
    for (algorithm, epsilon), cell in sorted(
            runs.groupby(["algorithm", "epsilon"]),
            key=lambda item: (item[0][1], order.get(item[0][0], len(order)))):
        rounds = estimate(cell["communication_rounds"].astype(float))
        distance = estimate(cell["min_interagent_distance"].astype(float))
        close = cell["close_steps"].astype(float)
        rows.append([algorithm_label(algorithm, data.num_agents), f"{epsilon:g}", len(cell),
                     _ci(rounds, 1), _ci(distance, 3), int((close > 0).sum()),
                     f"{close.mean():.2f}"])
    return to_markdown(pd.DataFrame(rows, columns=[
        "algorithm", "eps", "runs", "communication rounds [95% CI]",
        "min distance m [95% CI]", "runs with a pair < r_thresh", "close steps mean"]))


def frontier_section(frame: pd.DataFrame, num_agents: int) -> list[str]:
    """The report's trigger section: the cheapest MPC-equivalent setting, then every setting."""
    points = frontier(frame, num_agents)
    return [
        "## Triggers: the cheapest MPC-equivalent setting", "",
        f"Per ε, the trigger setting with the fewest {points.cost_column} whose paired "
        f"difference to MPC has a 95% upper bound within +{MARGIN:.0%} of MPC's J/J̄ "
        f"(every rule of the store, {points.settings()} settings).", "",
        cheapest_markdown(points), "### Every setting", "", frontier_markdown(points)]


def _ci(e, digits: int) -> str:
    return f"{e.mean:.{digits}f} [{e.ci_low:.{digits}f}, {e.ci_high:.{digits}f}]"


def report_markdown(store_path: Path | str, page_dir: Path | str,
                    figures: Sequence[Path] = (), report_spec: ReportSpec | None = None,
                    header: Sequence[str] = (), by: str | None = None,
                    data: SweepData | None = None) -> str:
    """The report page as text; figure links are relative to ``page_dir``.

    Args:
        store_path: the results file.
        page_dir: the folder the page will be written to.
        figures: PNGs to show.
        report_spec: the scenario's claims (None: no claims section).
        header: lines put above the title (a results page's provenance).
        by: a varied field the summary is grouped by.
        data: the store's SweepData where the caller has read it.
    """
    with ResultsStore(store_path, readonly=True) as store:
        data = data if data is not None else load_sweep_data(store, by)
        # data holds the scenario's own trigger; a trigger study stores others too.
        frame = read_runs(store.path, data.manifest["scenario_hash"])
        rows = store.runs(data.manifest["scenario_hash"])
    manifest = data.manifest
    setting = run_setting(manifest)
    statuses = frame["status"].value_counts()
    cells, labels = data.summaries, {a: algorithm_label(a, data.num_agents)
                                     for a in data.algorithms}
    grid = manifest["grid"]
    lines = [*header, f"# Sweep report: {manifest['scenario_name']}", "",
             f"- scenario hash `{manifest['scenario_hash'][:16]}`, "
             f"tlqr-drake {manifest['package_version']}, drake {manifest['drake_version']}",
             f"- algorithms {', '.join(grid['algorithms'])}; epsilons "
             f"{', '.join(f'{e:g}' for e in grid['epsilons'])}; {grid['runs']} runs each; "
             f"base seed {manifest['base_seed']}",
             f"- runs stored: {len(frame)} ({statuses.get('ok', 0)} ok, "
             f"{statuses.get('failed', 0)} failed, {statuses.get('diverged', 0)} diverged)",
             *[f"- {line}" for line in (nominal_solver_line(rows), went_wrong_summary(rows))
               if line],
             *([f"- **Partial: {grid['runs']} runs a cell (fewer than 100): read the "
                 "intervals, not the digits.**"] if int(grid["runs"]) < 100 else []),
             f"- sweep command: `{manifest['command']}`",
             *([f"- {setting.markdown()}"] if setting is not None else []),
             *_varied_line(frame, by), "",
             f"## Summary (95% bootstrap intervals of the mean; differences paired with "
             f"{algorithm_label(REFERENCE_ALGORITHM, data.num_agents)} by run)", "",
             markdown_table(cells, labels)]
    warning = solver_failure_warning(frame.to_dict("records"))
    if warning:
        lines[-1:-1] = [warning, ""]
    team = team_markdown(data)
    if team:
        lines += ["## Team figures (default J_thresh and H_c)", "", team]
    if report_spec is not None and report_spec.claims:
        results = evaluate(report_spec, data.default_frame(), _scenario_horizon(manifest),
                           data.num_agents)
        lines += ["## The paper's findings: reproduced, not reproduced or inconclusive "
                  "(from the scenario's .report.yaml)", "",
                  claims_markdown(results)]
    lines += theory_markdown(data, labels)
    if is_frontier_study(frame):
        lines += frontier_section(frame, data.num_agents)
    lines += ["## Figures", ""]
    for path in figures:
        relative = os.path.relpath(path, page_dir)
        lines += [f"![{path.stem}]({relative})", "", _FIGURE_CAPTIONS.get(path.name, ""), ""]
    return "\n".join(lines)


def _varied_line(frame: pd.DataFrame, by: str | None) -> list[str]:
    """Which fields the stored sweeps varied and what the summary shows of them."""
    fields = varied_fields(frame)
    if not fields:
        return []
    shown = f"grouped by `{by}`" if by else "at the scenario's own values (`--by FIELD` groups)"
    return [f"- varied fields: {', '.join(f'`{f}`' for f in fields)}; the summary is {shown}"]


def theory_markdown(data: SweepData, labels: Mapping[str, str]) -> list[str]:
    """The measured noise regimes and the excess cost's log-log slopes ([] without them)."""
    lines: list[str] = []
    regimes = measure_regimes(data.default_cells, steppable(stored_scenario(data.manifest)))
    if regimes is not None:
        lines += ["## Noise regimes, measured", "", regimes.markdown()]
    for cap in (MAX_FIT_EPSILON, SMALL_NOISE_EPSILON):
        fits = scaling_fits(data.default_frame(), labels, max_epsilon=cap)
        if any(np.isfinite(f.slope) for f in fits):
            lines += [f"## Excess cost against ε (log-log slopes, ε ≤ {cap:g})", "",
                      scaling_markdown(fits)]
    return lines


def stored_scenario(manifest: Mapping[str, Any]) -> Scenario | None:
    """The sweep's scenario as stored, read without importing its robot; None if its
    text no longer parses (``robot_description.stored_scenario``).

    One object per stored text and robot: the nominal plan is cached per
    scenario object (``closed_loop.nominal_plan``), so a report's figures and
    its tables solve it once, not once per reading.
    """
    robot = manifest.get("robot")
    return _read_once(manifest["scenario_text"], manifest["scenario_name"],
                      None if robot is None else json.dumps(robot, sort_keys=True))


@lru_cache(maxsize=8)
def _read_once(text: str, name: str, robot_json: str | None) -> Scenario | None:
    try:
        return read_stored_scenario(text, name,
                                    None if robot_json is None else json.loads(robot_json))
    except ScenarioError:
        return None


def steppable(scenario: Scenario | None) -> Scenario | None:
    """The scenario if its robot can be stepped (a shipped robot): predictions need it."""
    return scenario if scenario is not None and has_dynamics(scenario) else None


def write_report(store_path: Path | str, out_dir: Path | str,
                 figures: Sequence[Path] = (), report_spec: ReportSpec | None = None,
                 by: str | None = None, data: SweepData | None = None) -> Path:
    """Write summary.csv/md and DIR/report.md (table, claims, figures); returns its path
    (``data``: the store's SweepData where the caller has read it)."""
    out_dir = Path(out_dir)
    data = data if data is not None else sweep_data(store_path, by)
    write_summary(store_path, out_dir, by, data)
    report = out_dir / REPORT_MD
    text = report_markdown(store_path, out_dir, figures, report_spec, by=by, data=data)
    with naming(report):
        report.write_text(text)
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


def write_results_page(store_path: Path | str, page: Path | str, figures: Sequence[Path],
                       report_spec: ReportSpec | None, command: str,
                       note: str | None = None, by: str | None = None,
                       data: SweepData | None = None) -> Path:
    """The report as a page of its own (e.g. docs/results/car.md), figures copied beside it.

    The figures go to ``<page folder>/img/<page name>/`` so that the page
    works wherever it is committed; its first line names ``command``.
    ``data``: the store's SweepData where the caller has read it.
    """
    page = Path(page)
    folder = page_figures_folder(page)
    folder.mkdir(parents=True, exist_ok=True)
    copies = []
    for path in figures:
        copies.append(folder / path.name)
        with naming(copies[-1]):
            shutil.copyfile(path, copies[-1])
    header = [f"*Generated by `{command}` from the store it names; regenerate, "
              "do not edit.*", ""] + ([f"**{note}**", ""] if note else [])
    text = report_markdown(store_path, page.parent, copies, report_spec, header, by, data)
    with naming(page):
        page.write_text(text)
    return page


def page_figures_folder(page: Path | str) -> Path:
    """Where a results page's figures are copied: ``<page folder>/img/<page name>/``."""
    page = Path(page)
    return page.parent / "img" / page.stem


def _scenario_horizon(manifest: Mapping[str, Any]) -> int:
    """T of the sweep's scenario: recorded in the grid, else parsed from its text."""
    if "horizon" in manifest["grid"]:
        return int(manifest["grid"]["horizon"])
    scenario = stored_scenario(manifest)
    if scenario is None:
        raise StoreError("sweeps.scenario_text: the stored scenario does not parse and the "
                         "grid records no horizon")
    return int(scenario.horizon)
