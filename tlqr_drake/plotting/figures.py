"""The paper's figures from a results store (matplotlib, headless, PNG).

Figures are built on ``matplotlib.figure.Figure`` with the Agg canvas, never
through pyplot, so they work without a display and leave no global state; each
builder returns the Figure so tests can inspect its lines and labels.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tlqr_drake.analysis.aggregate import CellSummary
from tlqr_drake.analysis.cells import DefaultCell, nearest_value, same_value
from tlqr_drake.analysis.regimes import (PAPER_LEVELS, REGIME_NAMES, Regimes,
                                         inside_interval, measure_regimes)
from tlqr_drake.analysis.report import steppable, stored_scenario
from tlqr_drake.analysis.scaling import PowerLaw, scaling_fits
from tlqr_drake.analysis.claims import FigureSpec
from tlqr_drake.analysis.frontier import frontier, is_frontier_study
from tlqr_drake.analysis.run_setting import run_setting
from tlqr_drake.analysis.sweep_data import (STUDY_FIELDS, SweepData, algorithm_label,
                                            load_sweep_data, read_runs)
from tlqr_drake.core.algorithms import ALGORITHMS, REFERENCE_ALGORITHM, Replan
from tlqr_drake.core.file_errors import naming
from tlqr_drake.core.predict import TRACKING_ALGORITHMS, Prediction, predict
from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.plotting.error_bars import interval_bars
from tlqr_drake.plotting.frontier import frontier_figure
from tlqr_drake.plotting.paths import draw_obstacles, plane_labels
from tlqr_drake.plotting.time_series import QUANTILES, stored_time_series, time_series_figure
from tlqr_drake.montecarlo.store import ResultsStore

EPSILON_LABEL = "noise level ε"
COST_LABEL = "J / J̄"

def _new_figure(columns: int = 1, rows: int = 1, width: float = 5.0, height: float = 3.6):
    figure = Figure(figsize=(width * columns, height * rows), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, columns, squeeze=False)
    return figure, axes


def _by_algorithm(summaries: Sequence[CellSummary]) -> dict[str, list[CellSummary]]:
    """Cells per line: an algorithm, or an algorithm at one value of the grouping field."""
    groups: dict[str, list[CellSummary]] = {}
    for cell in summaries:
        entry = ALGORITHMS.get(cell.algorithm)
        key = cell.algorithm + "".join(f"{SETTING_MARK}{path}={_value_text(value)}"
                                       for path, value in cell.setting.items()
                                       if entry is None or not entry.ignores(path))
        groups.setdefault(key, []).append(cell)
    return {a: sorted(cells, key=lambda c: c.epsilon) for a, cells in groups.items()}


#: Separates the algorithm from the grouping field's value in a line's key.
SETTING_MARK = "|"


def _line_label(key: str, num_agents: int) -> str:
    """A line's legend: the algorithm's name, then the grouping field's value."""
    algorithm, *setting = key.split(SETTING_MARK)
    return ", ".join([algorithm_label(algorithm, num_agents), *setting])


def _value_text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _mean_band(ax, cells: Sequence[CellSummary], metric: str, label: str) -> None:
    """The mean with its 95% interval as a band, the median dotted.

    Never mean +- std: with heavy tails that band runs below 0 for a cost.
    """
    eps = np.array([c.epsilon for c in cells])
    estimates = [c.metrics[metric] for c in cells]
    mean = np.array([e.mean for e in estimates])
    low = np.array([e.ci_low for e in estimates])
    high = np.array([e.ci_high for e in estimates])
    defined = np.isfinite(low) & np.isfinite(high)
    (line,) = ax.plot(eps, mean, marker="o", markersize=3, label=label)
    ax.plot(eps, [e.median for e in estimates], ":", color=line.get_color(), linewidth=1)
    ax.fill_between(eps[defined], low[defined], high[defined], color=line.get_color(),
                    alpha=0.2, linewidth=0)


def cost_ratio_figure(summaries: Sequence[CellSummary], num_agents: int = 1,
                      detail_max_epsilon: float | None = None,
                      regimes: Regimes | None = None) -> Figure:
    """J/Jbar against epsilon, mean with its 95% band, median dotted: full range and detail.

    Args:
        summaries: the default-setting cells (one threshold and control_horizon).
        num_agents: M, for the algorithms' names.
        detail_max_epsilon: the detail panel's largest epsilon (default: the median).
        regimes: if given, the measured low / medium / high noise regimes are
            shaded behind the curves.
    """
    if detail_max_epsilon is None:
        detail_max_epsilon = _quantile_value([c.epsilon for c in summaries], 0.5) or 0.0
    figure, axes = _new_figure(columns=2)
    for ax, detail in zip(axes[0], (False, True)):
        if regimes is not None:
            largest = max(c.epsilon for c in summaries)
            _shade_regimes(ax, regimes, min(largest, detail_max_epsilon) if detail else largest)
        for algorithm, cells in _by_algorithm(summaries).items():
            shown = [c for c in cells if not detail or c.epsilon <= detail_max_epsilon + 1e-9]
            if shown:
                _mean_band(ax, shown, "cost_ratio", _line_label(algorithm, num_agents))
        ax.set_xlabel(EPSILON_LABEL)
        ax.set_ylabel(COST_LABEL)
        ax.set_title(f"detail, ε ≤ {detail_max_epsilon:g}" if detail else "cost evolution")
        ax.grid(alpha=0.3)
        ax.legend()
    return figure


def scaling_figure(fits: Sequence[PowerLaw]) -> Figure:
    """Log-log: excess cost J/Jbar - 1 per algorithm (left), paired gap to MPC (right).

    Points are cell means with 95% bootstrap intervals (only those above zero can be
    drawn on a log axis; open markers did not enter the fit), lines the
    fitted power laws, labelled with their slopes and bootstrap intervals.
    """
    figure, axes = _new_figure(columns=2)
    panels = ([f for f in fits if "−" not in f.label], [f for f in fits if "−" in f.label])
    titles = ("excess cost J/J̄ − 1", "paired gap to MPC in J/J̄")
    for ax, panel, title in zip(axes[0], panels, titles):
        for k, fit in enumerate(panel):
            color = f"C{k}"
            shown = fit.ci_low > 0  # an interval reaching 0 has no place on a log axis
            low = np.where(shown, fit.ci_low, fit.means)
            high = np.where(shown, fit.ci_high, fit.means)
            positive = fit.means > 0
            ax.errorbar(fit.epsilons[positive], fit.means[positive],
                        yerr=interval_bars(fit.means[positive], low[positive], high[positive]),
                        fmt="none", color=color,
                        alpha=0.6)
            ax.plot(fit.epsilons[fit.used], fit.means[fit.used], "o", color=color,
                    label=None if np.isfinite(fit.slope) else f"{fit.label}: no fit")
            ax.plot(fit.epsilons[positive & ~fit.used], fit.means[positive & ~fit.used], "o",
                    mfc="none", color=color,
                    label=None if np.isfinite(fit.slope) or fit.used.any()
                    else f"{fit.label}: no fit (mean not > 0)")
            if np.isfinite(fit.slope):
                grid = np.geomspace(fit.epsilons[fit.used].min(), fit.epsilons[fit.used].max())
                ax.plot(grid, np.exp(fit.intercept) * grid ** fit.slope, color=color,
                        label=f"{fit.label}: slope {fit.slope_text()}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(EPSILON_LABEL)
        ax.set_title(title)
        ax.grid(alpha=0.3, which="both")
        if panel:
            ax.legend(fontsize="small")
    return figure


def prediction_figure(summaries: Sequence[CellSummary],
                      predictions: Mapping[str, Sequence[Prediction]],
                      num_agents: int = 1) -> Figure:
    """Predicted against Monte Carlo J/Jbar: mean (left) and std (right) against eps.

    Monte Carlo means carry 95% bootstrap intervals; a dotted line marks, per
    algorithm, the first eps where the prediction leaves that interval.
    """
    figure, axes = _new_figure(columns=2)
    cells = _by_algorithm(summaries)
    for k, (algorithm, predicted) in enumerate(predictions.items()):
        color, label = f"C{k}", algorithm_label(algorithm, num_agents)
        mc = {c.epsilon: c.metrics["cost_ratio"] for c in cells.get(algorithm, [])}
        eps = np.array([p.epsilon for p in predicted if p.epsilon in mc])
        if eps.size == 0:
            continue
        means = np.array([mc[e].mean for e in eps])
        low = np.array([mc[e].ci_low for e in eps])
        high = np.array([mc[e].ci_high for e in eps])
        stds = np.array([mc[e].std for e in eps])
        by_eps = {p.epsilon: p for p in predicted}
        mean_hat = np.array([by_eps[e].expected_cost_ratio for e in eps])
        std_hat = np.array([by_eps[e].cost_ratio_std for e in eps])
        axes[0, 0].errorbar(eps, means - 1, yerr=interval_bars(means, low, high), fmt="o",
                            color=color, label=f"{label}: Monte Carlo")
        axes[0, 0].plot(eps, mean_hat - 1, "--", color=color, label=f"{label}: predicted")
        axes[0, 1].plot(eps, stds, "o", color=color, label=f"{label}: Monte Carlo")
        axes[0, 1].plot(eps, std_hat, "--", color=color, label=f"{label}: predicted")
        outside = np.flatnonzero([not inside_interval(m, lo, hi)
                                  for m, lo, hi in zip(mean_hat, low, high)])
        if outside.size:
            for ax in axes[0]:
                ax.axvline(eps[outside[0]], color=color, ls=":", lw=1)
    axes[0, 0].set_yscale("symlog", linthresh=1e-4)
    axes[0, 1].set_yscale("log")
    for ax, title in zip(axes[0], ("mean of J/J̄ − 1", "standard deviation of J/J̄")):
        ax.set_xscale("log")
        ax.set_xlabel(EPSILON_LABEL)
        ax.set_title(title + " (dotted: prediction leaves the 95% interval)", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize="small")
    return figure


_REGIME_COLORS = {"low": "tab:green", "medium": "tab:olive", "high": "tab:red"}


def _shade_regimes(ax, regimes: Regimes, largest: float) -> None:
    """The measured regimes as bands, the paper's captioned levels as dashed lines."""
    shown = {name for name, _, _ in regimes.bands(largest)}
    for name, low, high in regimes.bands(largest):
        ax.axvspan(low, high, color=_REGIME_COLORS[name], alpha=0.08, lw=0,
                   label=f"{name} noise (measured)")
    for name in REGIME_NAMES:
        if name not in shown:
            ax.plot([], [], " ", label=f"{name} noise: no swept ε")
    for name, epsilon in PAPER_LEVELS.items():
        if epsilon <= largest:
            ax.axvline(epsilon, color=_REGIME_COLORS[name], ls="--", lw=1,
                       label=f"paper's caption: ε = {epsilon:g} {name}")


def replans_figure(summaries: Sequence[CellSummary], num_agents: int = 1) -> Figure:
    """Replanning operations per run against epsilon (mean with its 95% band, median dotted)."""
    figure, axes = _new_figure()
    ax = axes[0, 0]
    for algorithm, cells in _by_algorithm(summaries).items():
        _mean_band(ax, cells, "replans", _line_label(algorithm, num_agents))
    ax.set_xlabel(EPSILON_LABEL)
    ax.set_ylabel("replanning operations")
    ax.set_title("replanning against noise")
    ax.grid(alpha=0.3)
    ax.legend()
    return figure


def planning_time_figure(times: Mapping[str, Sequence[float]], epsilon: float,
                         num_agents: int = 1) -> Figure:
    """Planning time at each time step of one run, one line per algorithm (Fig. 1).

    Args:
        times: algorithm -> planning time per step, seconds.
        epsilon: the run's noise level (for the title).
    """
    figure, axes = _new_figure()
    ax = axes[0, 0]
    for algorithm, series in times.items():
        steps = np.arange(len(series))
        ax.step(steps, 1e3 * np.asarray(series, dtype=float), where="mid",
                label=algorithm_label(algorithm, num_agents))
    ax.set_xlabel("time step")
    ax.set_ylabel("planning time (ms)")
    ax.set_title(f"planning time per step, ε = {epsilon:g}")
    ax.grid(alpha=0.3)
    ax.legend()
    return figure


def paths_figure(paths: Mapping[str, Mapping[float, np.ndarray]],
                 nominal: np.ndarray | None = None, num_agents: int = 1,
                 scenario: Any = None) -> Figure:
    """Paths for several epsilons, one panel per algorithm (agents share a colour).

    Args:
        paths: algorithm -> epsilon -> positions, shape (T+1, M, P) (the model's
            ``position_indices``), metres; the first two are drawn.
        nominal: the initial nominal path (T+1, M, P), drawn dashed in every panel.
        scenario: if given, its obstacles are drawn under the paths.
    """
    figure, axes = _new_figure(columns=max(1, len(paths)), width=3.6, height=3.8)
    for ax, (algorithm, by_epsilon) in zip(axes[0], paths.items()):
        if scenario is not None:
            draw_obstacles(ax, scenario)
        if nominal is not None:
            nominal_xy = np.asarray(nominal, dtype=float)
            for agent in range(nominal_xy.shape[1]):
                ax.plot(nominal_xy[:, agent, 0], nominal_xy[:, agent, 1], "k--",
                        linewidth=1, label="nominal" if agent == 0 else None)
        for epsilon, path in sorted(by_epsilon.items()):
            path = np.asarray(path, dtype=float)
            color = None
            for agent in range(path.shape[1]):
                (line,) = ax.plot(path[:, agent, 0], path[:, agent, 1], color=color,
                                  label=f"ε = {epsilon:g}" if agent == 0 else None)
                color = line.get_color()
        ax.set_title(algorithm_label(algorithm, num_agents))
        xlabel, ylabel = plane_labels(scenario) if scenario is not None else ("x", "y")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    return figure


def threshold_study_figure(summaries: Sequence[CellSummary],
                           epsilons: Sequence[float], num_agents: int = 1) -> Figure:
    """J/Jbar and total compute time against J_thresh, one line per H_c.

    Algorithms run at several thresholds are lines; those run at one threshold
    (MPC, MPC-SH: they replan every step) are markers at J_thresh = 0, as in
    the paper.

    Args:
        summaries: every cell of a --thresholds / --control-horizons study.
        epsilons: the noise levels to show, one row each (paper: 0.1 and 0.7).
    """
    figure, axes = _new_figure(columns=2, rows=len(epsilons))
    for row, epsilon in zip(axes, epsilons):
        cells = [c for c in summaries if same_value(c.epsilon, epsilon)]
        groups: dict[tuple[str, int], list[CellSummary]] = {}
        for cell in cells:
            groups.setdefault((cell.algorithm, cell.control_horizon), []).append(cell)
        # One colour per H_c, shared by the line (thresholds) and the marker
        # (an every-step replanner at J_thresh = 0) of that control_horizon.
        colours = {h: f"C{k}" for k, h in enumerate(sorted({h for _, h in groups}))}
        for (algorithm, control_horizon), group in sorted(groups.items()):
            group.sort(key=lambda c: c.threshold)
            # A full-horizon algorithm ignores H_c: its plans reach the end.
            uses_control_horizon = algorithm in ALGORITHMS and ALGORITHMS[algorithm].short_horizon
            label = (f"{algorithm_label(algorithm, num_agents)}, "
                     + (f"H_c = {control_horizon}" if uses_control_horizon else "H_c = T - t"))
            for ax, metric in zip(row, ("cost_ratio", "planning_time_s")):
                means = [c.metrics[metric].mean for c in group]
                if len(group) > 1:
                    ax.plot([100 * c.threshold for c in group], means, marker="o",
                            markersize=3, label=label, color=colours[control_horizon])
                else:
                    ax.plot([0.0], means, linestyle="none", marker="s", label=label,
                            color=colours[control_horizon])
        for ax, ylabel in zip(row, (COST_LABEL, "total planning time (s)")):
            ax.set_xlabel("J_thresh (%)")
            ax.set_ylabel(ylabel)
            ax.set_title(f"ε = {epsilon:g}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="small")
    return figure


def timing_algorithms(algorithms: Sequence[str]) -> list[str]:
    """Who the planning-time figure compares: the reference and the first triggered one."""
    triggered = [a for a in algorithms
                 if a in ALGORITHMS and ALGORITHMS[a].replan == Replan.EVENT][:1]
    return [a for a in (REFERENCE_ALGORITHM, *triggered) if a in algorithms] or list(algorithms[:1])


def _quantile_value(values: Sequence[float], q: float) -> float | None:
    values = sorted(set(values))
    return values[int(round(q * (len(values) - 1)))] if values else None


def write_figures(store_path: Path | str, out_dir: Path | str, *,
                  settings: FigureSpec | None = None, run: int = 0,
                  path_epsilons: int = 4, by: str | None = None,
                  data: SweepData | None = None) -> list[Path]:
    """Write every figure the stored sweep supports; returns the PNG paths.

    Args:
        store_path: the results file.
        out_dir: where the PNGs go.
        settings: the noise levels to show (a scenario's ``.report.yaml``);
            what it leaves unset is chosen from the stored epsilons (the
            median for the timing figure and the detail panel, the quartiles
            for the threshold study).
        run: which run index the paths figure shows.
        path_epsilons: how many noise levels the paths figure shows.
        by: a varied field: J/J̄ and replans get one line per algorithm and
            value of it (the prediction figure and the regimes, which are
            the scenario's own, are left out).
        data: the store's ``load_sweep_data(store, by)`` where the caller has
            it (a report reads it once for its figures, tables and pages).
    """
    settings = settings or FigureSpec()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def save(figure: Figure, name: str) -> None:
        path = out_dir / name
        if setting is not None and setting.legend_title():
            for ax in figure.axes:  # an approximate MPC is named beside its lines
                if ax.get_legend() is not None:
                    ax.get_legend().set_title(setting.legend_title())
        with naming(path):
            figure.savefig(path, dpi=120)
        written.append(path)

    with ResultsStore(store_path, readonly=True) as store:
        inputs = data if data is not None else load_sweep_data(store, by)
        m = inputs.num_agents
        manifest = store.latest_manifest()
        setting = run_setting(manifest)
        rows = [r for r in inputs.rows if inputs.at_base(r)]
        default_rows = [r for r in rows
                        if inputs.default.matches(r["threshold"], r["control_horizon"])
                        and r["run"] == run and r["status"] == "ok"]
        stored = [c.epsilon for c in inputs.default_cells]
        median = _quantile_value(stored, 0.5)
        if inputs.default_cells:
            detail = settings.detail_max_epsilon
            scenario = steppable(stored_scenario(manifest))
            save(cost_ratio_figure(inputs.default_cells, m,
                                   median if math.isnan(detail) else detail,
                                   None if by else measure_regimes(inputs.default_cells,
                                                                   scenario)),
                 "cost_ratio.png")
            predicted = {} if by else _predictions(inputs.default_cells, scenario)
            if predicted:
                save(prediction_figure(inputs.default_cells, predicted, m), "prediction.png")
            fits = scaling_fits(inputs.default_frame(), _labels(inputs.algorithms, m))
            if any(np.isfinite(f.slope) for f in fits):
                save(scaling_figure(fits), "scaling.png")
            save(replans_figure(inputs.default_cells, m), "replans.png")
        wanted = settings.timing_epsilon
        epsilon = nearest_value([r["epsilon"] for r in default_rows],
                                median if math.isnan(wanted) and median is not None else wanted)
        compared = timing_algorithms(inputs.algorithms)
        timing_run = _median_replans_run(rows, manifest, compared[-1], epsilon)
        times = {}
        for algorithm in compared:
            match = [r for r in rows
                     if r["algorithm"] == algorithm and same_value(r["epsilon"], epsilon)
                     and r["run"] == timing_run and r["status"] == "ok"
                     and inputs.default.matches(r["threshold"], r["control_horizon"])]
            series = store.series(match[0]["id"])["planning_time_per_step"] if match else None
            if series:
                times[algorithm] = series
        if times:
            save(planning_time_figure(times, epsilon, m), "planning_time.png")
        paths, nominal = _paths(store, default_rows, inputs.algorithms, path_epsilons)
        if paths:
            save(paths_figure(paths, nominal, m, stored_scenario(manifest)), "paths.png")
        described = stored_scenario(manifest)
        if described is not None and epsilon is not None:
            at_default = [r for r in rows
                          if inputs.default.matches(r["threshold"], r["control_horizon"])]
            runs, nominal_series = stored_time_series(
                store, at_default, inputs.algorithms, epsilon, _labels(inputs.algorithms, m))
            if runs:
                count = max(len(s[0]) for s in runs.values())
                save(time_series_figure(
                    described, runs, nominal_series,
                    f"eps = {epsilon:g}: median and {QUANTILES[0]:.0%}-{QUANTILES[1]:.0%} "
                    f"band of {count} run(s) per algorithm"), "time_series.png")
        if inputs.study and by in (None, *STUDY_FIELDS):
            available = [c.epsilon for c in inputs.summaries]
            targets = settings.study_epsilons or [
                _quantile_value(available, 0.25), _quantile_value(available, 0.75)]
            shown = sorted({nearest_value(available, e) for e in targets})
            save(threshold_study_figure(inputs.summaries, shown, m),
                 "threshold_study.png")
        # Every trigger's runs, not only the scenario's own rule.
        every_trigger = read_runs(store.path, manifest["scenario_hash"])
        if is_frontier_study(every_trigger):
            save(frontier_figure(frontier(every_trigger, m), m), "frontier.png")
    return written


def _median_replans_run(rows: Sequence[Mapping[str, Any]], manifest: Mapping[str, Any],
                        algorithm: str, epsilon: float) -> int:
    """The run whose replan count is the cell's median: a typical run to show."""
    default = DefaultCell.of(manifest)
    cell = sorted(((r["replans"], r["run"]) for r in rows
                   if r["algorithm"] == algorithm and epsilon is not None
                   and same_value(r["epsilon"], epsilon) and r["status"] == "ok"
                   and default.matches(r["threshold"], r["control_horizon"])))
    return cell[len(cell) // 2][1] if cell else 0


def _predictions(summaries: Sequence[CellSummary],
                 scenario: Any) -> dict[str, list[Prediction]]:
    """``predict`` at the swept eps of every tracking algorithm the sweep ran."""
    if scenario is None:
        return {}
    swept = {c.algorithm: sorted({d.epsilon for d in summaries if d.algorithm == c.algorithm})
             for c in summaries if c.algorithm in TRACKING_ALGORITHMS}
    return {a: predict(scenario, a, eps, nominal_plan(scenario)) for a, eps in swept.items()}


def _labels(algorithms: Sequence[str], num_agents: int) -> dict[str, str]:
    return {a: algorithm_label(a, num_agents) for a in algorithms}


def _paths(store: ResultsStore, rows: Sequence[Mapping[str, Any]],
           algorithms: Sequence[str], count: int):
    epsilons = sorted({r["epsilon"] for r in rows})
    if len(epsilons) > count:
        picks = np.linspace(0, len(epsilons) - 1, count).round().astype(int)
        epsilons = [epsilons[i] for i in sorted(set(picks))]
    paths: dict[str, dict[float, np.ndarray]] = {}
    nominal = None
    for algorithm in algorithms:
        for row in sorted(rows, key=lambda r: r["epsilon"]):
            if row["algorithm"] == algorithm and row["epsilon"] in epsilons:
                series = store.series(row["id"])
                if series["path"] is None:
                    continue
                paths.setdefault(algorithm, {})[row["epsilon"]] = np.asarray(series["path"])
                if nominal is None and series["nominal_path"] is not None:
                    nominal = np.asarray(series["nominal_path"])
    return paths, nominal
