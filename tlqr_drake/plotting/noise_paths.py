"""The supplement's obstacle path figure: one panel per algorithm, paths as epsilon grows.

A sweep's stored paths carry no obstacles; this figure simulates the few runs
it shows (same seed at every noise level and for every algorithm, so each
panel differs only by the algorithm) and draws the scenario's ellipses under
them, as the supplement's car-with-obstacles figure does.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tlqr_drake.core.algorithms import ALGORITHMS, PAPER_ALGORITHMS
from tlqr_drake.core.scenario import Scenario
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.plotting.paths import (draw_endpoints, draw_obstacles, draw_run, new_figure,
                                       save_panels)


def save_noise_paths_figure(path: Path, scenario: Scenario, epsilons: Sequence[float],
                            seed: int, algorithms: Sequence[str] = PAPER_ALGORITHMS) -> Path:
    """Write a PNG: a panel per algorithm, a path per noise level, ellipses drawn.

    Args:
        path: PNG file to write.
        scenario: the validated scenario (its obstacles are drawn).
        epsilons: noise levels, one path each.
        seed: noise seed shared by every run.
        algorithms: registry names, one panel each.
    """
    fig = new_figure(figsize=(4.2 * len(algorithms), 4.4))
    axes = fig.subplots(1, len(algorithms), sharex=True, sharey=True, squeeze=False)[0]
    for ax, name in zip(axes, algorithms):
        draw_obstacles(ax, scenario)
        for k, epsilon in enumerate(epsilons):
            result = simulate(scenario, name, epsilon, seed)
            draw_run(ax, scenario, result.states, f"eps = {epsilon:g}", color=f"C{k}",
                     nominal=result.nominal_states if k == 0 else None)
        draw_endpoints(ax, scenario)
        ax.set_title(ALGORITHMS[name].display_name(scenario.num_agents))
    return save_panels(fig, axes, path, scenario)
