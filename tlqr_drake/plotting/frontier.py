"""The frontier figure: what each trigger buys in J/Jbar for its replans (messages).

One panel per epsilon; x = mean replans per run (messages for a team), y =
mean J/Jbar with its 95% interval; one line per rule and scope through its
thresholds; MPC (and T-LQR) as single points.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tlqr_drake.analysis.frontier import MARGIN, Frontier
from tlqr_drake.analysis.sweep_data import algorithm_label
from tlqr_drake.core.algorithms import REFERENCE_ALGORITHM
from tlqr_drake.plotting.error_bars import interval_bars

#: Single points (settings without a trigger): the reference as a star, others in turn.
_MARKERS = ("s", "P", "D", "X", "v")


def frontier_figure(result: Frontier, num_agents: int = 1, margin: float = MARGIN) -> Figure:
    """The figure of ``result`` (see the module docstring); the band is MPC + margin."""
    points = result.points
    epsilons = sorted(points["epsilon"].unique())
    columns = min(len(epsilons), 4)
    rows = math.ceil(len(epsilons) / columns)
    figure = Figure(figsize=(4.2 * columns, 3.6 * rows), layout="constrained")
    FigureCanvasAgg(figure)
    axes = np.atleast_1d(figure.subplots(rows, columns, squeeze=False)).ravel()
    cost = result.cost_column
    line_keys = ["trigger", "trigger_scope", "other"]
    settings = points[points["uses_trigger"]][line_keys].drop_duplicates()
    colors = {tuple(s): f"C{i % 10}" for i, s in enumerate(settings.itertuples(index=False))}
    for ax, epsilon in zip(axes, epsilons):
        at = points[points["epsilon"] == epsilon]
        for (trigger, scope, other), line in at[at["uses_trigger"]].groupby(
                line_keys, sort=False):
            line = line.sort_values(cost)
            label = (trigger if scope == "team" else f"{trigger} ({scope})") + (
                f", {other}" if other else "")
            ax.errorbar(line[cost], line["cost_ratio"],
                        yerr=interval_bars(line["cost_ratio"], line["cost_low"],
                                           line["cost_high"]),
                        marker="o", markersize=3.5, capsize=2, linewidth=1.2,
                        color=colors[(trigger, scope, other)], label=label)
        singles = sorted(points.loc[~points["uses_trigger"], "algorithm"].unique())
        others = [a for a in singles if a != REFERENCE_ALGORITHM]
        markers = {a: _MARKERS[k % len(_MARKERS)] for k, a in enumerate(others)}
        markers[REFERENCE_ALGORITHM] = "*"
        shades = {o: f"{0.55 * k / max(1, points['other'].nunique() - 1):.2f}"
                  for k, o in enumerate(sorted(points["other"].unique()))}
        for _, p in at[~at["uses_trigger"]].iterrows():
            ax.errorbar([p[cost]], [p["cost_ratio"]],
                        yerr=interval_bars([p["cost_ratio"]], [p["cost_low"]],
                                           [p["cost_high"]]),
                        marker=markers[p["algorithm"]], markersize=9, color=shades[p["other"]],
                        capsize=2, linestyle="none",
                        label=algorithm_label(p["algorithm"], num_agents) + (
                            f", {p['other']}" if p["other"] else ""))
            if p["algorithm"] == REFERENCE_ALGORITHM:
                ax.axhspan(p["cost_ratio"], p["cost_ratio"] * (1 + margin), color="0.85",
                           zorder=0)
        ax.set_title(f"ε = {epsilon:g}")
        ax.set_xlabel("messages per run" if result.team else "replans per run")
        ax.set_ylabel("J/J̄ (mean, 95% CI)")
        ax.grid(alpha=0.3)
    for ax in axes[len(epsilons):]:
        ax.set_visible(False)
    legend: dict = {}  # every panel's entries once (a panel may lack some settings)
    for ax in axes[:len(epsilons)]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    figure.legend(list(legend.values()), list(legend), loc="outside right upper", fontsize=8)
    n = int(points["n"].min()) if len(points) else 0
    figure.suptitle(f"Replans against cost, every trigger (≥ {n} runs a point; grey: "
                    f"MPC to +{margin:.0%})", fontsize=10)
    return figure
