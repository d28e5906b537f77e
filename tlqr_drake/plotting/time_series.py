"""States and controls against time: one panel per state and per input.

Units and labels come from the robot model, the bounds (state box, control
bounds) are drawn as dashed lines, the nominal as a thin black line. One run
is drawn as a line; several runs of one algorithm as their median and the
band between the 10% and 90% quantiles, per agent.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

#: The band drawn around the median of several runs.
QUANTILES = (0.1, 0.9)
#: Panels per row.
COLUMNS = 4


def time_series_figure(scenario, runs: Mapping[str, tuple[np.ndarray, np.ndarray]],
                       nominal: tuple[np.ndarray, np.ndarray] | None = None,
                       title: str = "") -> Figure:
    """The figure of ``runs``: label -> (states (R, T + 1, M, n), controls (R, T, M, m)).

    Args:
        scenario: gives the model (labels, units), dt and the bounds.
        runs: per algorithm (or label), R runs of it.
        nominal: (states (T + 1, M, n), controls (T, M, m)) of the nominal plan.
        title: the figure's title.
    """
    model = scenario.model
    n, m = model.num_states, model.num_inputs
    columns = min(COLUMNS, n + m)
    rows = math.ceil((n + m) / columns)
    figure = Figure(figsize=(3.2 * columns, 2.4 * rows), layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    panels = [(model.state_label(i), 0, i, scenario.state_lower[i], scenario.state_upper[i])
              for i in range(n)]
    panels += [(model.input_label(i), 1, i, scenario.control_lower[i],
                scenario.control_upper[i]) for i in range(m)]
    cycle = [f"C{k}" for k in range(10)]
    for ax, (label, kind, i, low, high) in zip(axes, panels):
        for k, (name, series) in enumerate(runs.items()):
            values = np.asarray(series[kind], dtype=float)[..., i]      # (R, steps, M)
            time = scenario.dt * np.arange(values.shape[1])
            for j in range(values.shape[2]):
                _draw(ax, time, values[:, :, j], cycle[k % len(cycle)],
                      name if (i == 0 and kind == 0 and j == 0) else None)
        if nominal is not None:
            values = np.asarray(nominal[kind], dtype=float)[..., i]
            time = scenario.dt * np.arange(values.shape[0])
            ax.plot(time, values, color="black", linewidth=0.8,
                    label="nominal" if (i == 0 and kind == 0) else None)
        for bound in (low, high):
            if np.isfinite(bound):
                ax.axhline(bound, color="0.4", linestyle="--", linewidth=0.8)
        ax.set_ylabel(label)
        ax.set_xlabel("t [s]")
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    axes[0].legend(fontsize="small")
    if title:
        figure.suptitle(title)
    return figure


def _draw(ax, time: np.ndarray, values: np.ndarray, color: str, label: str | None) -> None:
    """One run as a line; several as the median and the quantile band."""
    if len(values) == 1:
        ax.plot(time, values[0], color=color, linewidth=1.2, label=label)
        return
    with np.errstate(invalid="ignore"):
        low, median, high = np.nanquantile(values, (QUANTILES[0], 0.5, QUANTILES[1]), axis=0)
    ax.fill_between(time, low, high, color=color, alpha=0.25, linewidth=0)
    ax.plot(time, median, color=color, linewidth=1.2, label=label)


def save_time_series_figure(path: Path | str, scenario,
                            runs: Mapping[str, tuple[np.ndarray, np.ndarray]],
                            nominal: tuple[np.ndarray, np.ndarray] | None = None,
                            title: str = "") -> Path:
    """Write ``time_series_figure`` to ``path``; returns it."""
    path = Path(path)
    time_series_figure(scenario, runs, nominal, title).savefig(path, dpi=120)
    return path


#: Runs per algorithm a report's time-series figure draws (the first ones).
STORED_RUNS = 20


def stored_time_series(store, rows, algorithms, epsilon: float,
                       labels: Mapping[str, str]) -> tuple[dict, tuple | None]:
    """(runs, nominal) for ``time_series_figure`` from a store's ``ok`` rows at ``epsilon``.

    Up to ``STORED_RUNS`` runs per algorithm; runs stored without their
    controls (older stores) are left out.
    """
    runs, nominal = {}, None
    for algorithm in algorithms:
        states, controls = [], []
        for row in sorted(rows, key=lambda r: r["run"]):
            if (row["algorithm"] != algorithm or row["status"] != "ok"
                    or not math.isclose(row["epsilon"], epsilon)):
                continue
            series = store.series(row["id"])
            if series["states"] is None or series["controls"] is None:
                continue
            states.append(series["states"])
            controls.append(series["controls"])
            if nominal is None and series["nominal_controls"] is not None:
                nominal = (np.asarray(series["nominal_states"]),
                           np.asarray(series["nominal_controls"]))
            if len(states) == STORED_RUNS:
                break
        if states:
            runs[labels.get(algorithm, algorithm)] = (np.asarray(states), np.asarray(controls))
    return runs, nominal
