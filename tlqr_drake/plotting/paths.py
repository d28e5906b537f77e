"""Figures of single runs: the paths the robots took against the nominal."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from tlqr_drake.core.scenario import Scenario


def new_figure(**kwargs) -> Figure:
    """A Figure on the Agg canvas: headless, and the global backend is left alone."""
    figure = Figure(**kwargs)
    FigureCanvasAgg(figure)
    return figure


def draw_obstacles(ax, scenario: Scenario) -> None:
    """Draw each ellipse (p - o)' E (p - o) = 1 of the scenario."""
    for obstacle in scenario.obstacles:
        values, vectors = np.linalg.eigh(obstacle.matrix)
        angle = np.degrees(np.arctan2(vectors[1, 0], vectors[0, 0]))
        ax.add_patch(Ellipse(obstacle.center, 2 / np.sqrt(values[0]), 2 / np.sqrt(values[1]),
                             angle=angle, color="0.6", alpha=0.6, label="_obstacle"))


def draw_endpoints(ax, scenario: Scenario) -> None:
    """Each agent's start (circle) and goal (star), numbered for a team."""
    ix, iy = scenario.model.position_indices[:2]
    team = scenario.num_agents > 1
    for j in range(scenario.num_agents):
        ax.plot(*scenario.starts[j, [ix, iy]], "o", color="k", ms=5,
                label="start" if j == 0 else "_start")
        ax.plot(*scenario.goals[j, [ix, iy]], "*", color="k", ms=10,
                label="goal" if j == 0 else "_goal")
        if team:
            ax.annotate(str(j), scenario.starts[j, [ix, iy]], textcoords="offset points",
                        xytext=(4, 4), fontsize=8)


def draw_run(ax, scenario: Scenario, states: np.ndarray, label: str, color=None,
             nominal: np.ndarray | None = None) -> None:
    """Every agent's path (states (T + 1, M, n)) in one colour, one legend entry.

    The nominal, if given, is drawn dashed black, also with one legend entry.
    """
    ix, iy = scenario.model.position_indices[:2]
    for j in range(states.shape[1]):
        ax.plot(states[:, j, ix], states[:, j, iy], color=color, lw=1.6,
                label=label if j == 0 else "_" + label)
        if nominal is not None:
            ax.plot(nominal[:, j, ix], nominal[:, j, iy], "--", color="k", lw=1,
                    label="nominal" if j == 0 else "_nominal")


def save_paths_figure(path: Path, scenario: Scenario,
                      runs: Sequence[tuple[str, np.ndarray]], nominal: np.ndarray,
                      title: str) -> Path:
    """One axes with several labelled runs over the nominal; writes a PNG."""
    fig = new_figure(figsize=(5.5, 5.5))
    ax = fig.subplots()
    draw_obstacles(ax, scenario)
    for k, (label, states) in enumerate(runs):
        draw_run(ax, scenario, states, label, color=f"C{k}",
                 nominal=nominal if k == 0 else None)
    draw_endpoints(ax, scenario)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path
