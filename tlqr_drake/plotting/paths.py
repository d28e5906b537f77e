"""Figures of single runs: the paths the robots took against the nominal."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from tlqr_drake.core.predict import Prediction
from tlqr_drake.core.scenario import Scenario


def new_figure(**kwargs) -> Figure:
    """A Figure on the Agg canvas: headless, and the global backend is left alone."""
    figure = Figure(**kwargs)
    FigureCanvasAgg(figure)
    return figure


def plane_indices(scenario: Scenario) -> tuple[int, int]:
    """The two states an x-y panel draws: the first two position coordinates (a robot
    with one, such as a pendulum's angle: it and the next state, its rate)."""
    model = scenario.model
    if len(model.position_indices) >= 2:
        return model.position_indices[0], model.position_indices[1]
    p = model.position_indices[0]
    return p, p + 1 if p + 1 < model.num_states else p - 1


def plane_labels(scenario: Scenario) -> tuple[str, str]:
    """The x-y panels' axis labels, names and units from the robot model."""
    ix, iy = plane_indices(scenario)
    return scenario.model.state_label(ix), scenario.model.state_label(iy)


def save_panels(fig: Figure, axes, path: Path, scenario: Scenario) -> Path:
    """Equal-aspect x-y panels with one legend and y label, written as a PNG."""
    xlabel, ylabel = plane_labels(scenario)
    for ax in axes:
        ax.set_xlabel(xlabel)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(ylabel)
    axes[0].legend(fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def draw_obstacles(ax, scenario: Scenario) -> None:
    """Draw each ellipse (p - o)' E (p - o) = 1 of the scenario."""
    for obstacle in scenario.obstacles:
        values, vectors = np.linalg.eigh(obstacle.matrix)
        angle = np.degrees(np.arctan2(vectors[1, 0], vectors[0, 0]))
        ax.add_patch(Ellipse(obstacle.center, 2 / np.sqrt(values[0]), 2 / np.sqrt(values[1]),
                             angle=angle, color="0.6", alpha=0.6, label="_obstacle"))


def draw_endpoints(ax, scenario: Scenario) -> None:
    """Each agent's start (circle) and goal (star), numbered for a team."""
    ix, iy = plane_indices(scenario)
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
    ix, iy = plane_indices(scenario)
    for j in range(states.shape[1]):
        ax.plot(states[:, j, ix], states[:, j, iy], color=color, lw=1.6,
                label=label if j == 0 else "_" + label)
        if nominal is not None:
            ax.plot(nominal[:, j, ix], nominal[:, j, iy], "--", color="k", lw=1,
                    label="nominal" if j == 0 else "_nominal")


def draw_covariance_tube(ax, scenario: Scenario, prediction: Prediction, color=None,
                         sigmas: float = 2.0, label: str | None = None) -> None:
    """The predicted ``sigmas``-sigma position ellipse of every agent at every step.

    Centred on the predicted mean position (the nominal plus its mean shift),
    from the predicted covariance of the planar position (the first two
    position states).
    """
    index = list(plane_indices(scenario))
    for j in range(prediction.mean_states.shape[1]):
        covariances = prediction.agent_covariances(j, index)
        for t, covariance in enumerate(covariances[1:], start=1):
            values, vectors = np.linalg.eigh(covariance)
            values = np.maximum(values, 0.0)
            angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
            ax.add_patch(Ellipse(
                prediction.mean_states[t, j, index], 2 * sigmas * np.sqrt(values[1]),
                2 * sigmas * np.sqrt(values[0]), angle=angle, fill=False, color=color,
                lw=0.7, alpha=0.8,
                label=label if (j == 0 and t == 1 and label) else "_tube"))


def save_paths_figure(path: Path, scenario: Scenario,
                      runs: Sequence[tuple[str, np.ndarray]], nominal: np.ndarray,
                      title: str, tubes: Sequence[Prediction | None] = ()) -> Path:
    """One axes with several labelled runs over the nominal; writes a PNG.

    ``tubes[k]``, where given, is run k's predicted covariance, drawn as
    2-sigma position ellipses in the run's colour.
    """
    fig = new_figure(figsize=(5.5, 5.5))
    ax = fig.subplots()
    draw_obstacles(ax, scenario)
    for k, (label, states) in enumerate(runs):
        draw_run(ax, scenario, states, label, color=f"C{k}",
                 nominal=nominal if k == 0 else None)
        if k < len(tubes) and tubes[k] is not None:
            draw_covariance_tube(ax, scenario, tubes[k], color=f"C{k}",
                                 label=f"{label}: predicted 2σ")
    draw_endpoints(ax, scenario)
    ax.set_xlabel(plane_labels(scenario)[0])
    ax.set_ylabel(plane_labels(scenario)[1])
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def save_tube_figure(path: Path, scenario: Scenario, label: str,
                     panels: Sequence[tuple[Prediction, Sequence[np.ndarray]]],
                     nominal: np.ndarray) -> Path:
    """A panel per noise level: Monte Carlo paths and the predicted 2-sigma ellipses.

    Args:
        panels: (prediction, [states (T + 1, M, n) of each Monte Carlo run]) per eps.
        nominal: (T + 1, M, n), drawn dashed.
    """
    fig = new_figure(figsize=(4.4 * len(panels), 4.6))
    axes = fig.subplots(1, len(panels), sharex=True, sharey=True, squeeze=False)[0]
    for ax, (prediction, runs) in zip(axes, panels):
        draw_obstacles(ax, scenario)
        for k, states in enumerate(runs):
            draw_run(ax, scenario, states, "Monte Carlo runs" if k == 0 else "_run",
                     color="C0", nominal=nominal if k == 0 else None)
        for line in ax.lines:
            if line.get_color() == "C0":
                line.set_linewidth(0.6)
                line.set_alpha(0.5)
        draw_covariance_tube(ax, scenario, prediction, color="C3", label="predicted 2σ")
        draw_endpoints(ax, scenario)
        ax.set_title(f"{label}, ε = {prediction.epsilon:g}: E[J/Jbar] "
                     f"{prediction.expected_cost_ratio:.3f} (predicted)", fontsize=9)
    return save_panels(fig, axes, path, scenario)
