"""All algorithms on one scenario, one noise level, one seed: the examples' job."""

from __future__ import annotations

from pathlib import Path

from tlqr_drake.algorithms import ALGORITHMS, PAPER_ALGORITHMS
from tlqr_drake.diagrams.simulate import SimulationResult, simulate
from tlqr_drake.path_figure import save_paths_figure
from tlqr_drake.scenario import load_scenario


def compare_algorithms(*, scenario: str, epsilon: float, seed: int,
                       figure: Path) -> dict[str, SimulationResult]:
    """Simulate the paper's four algorithms with the same noise; draw their paths.

    Args:
        scenario: a shipped scenario name or a YAML path.
        epsilon: noise level.
        seed: noise seed, shared by all algorithms (common random numbers).
        figure: PNG path of the paths figure.
    """
    loaded = load_scenario(scenario)
    results = {name: simulate(loaded, name, epsilon, seed) for name in PAPER_ALGORITHMS}
    runs = [(ALGORITHMS[name].display_name(loaded.num_agents), r.states)
            for name, r in results.items()]
    nominal = next(iter(results.values())).nominal_states
    save_paths_figure(figure, loaded, runs, nominal,
                      f"{loaded.name}: eps = {epsilon:g}, seed {seed}")
    return results


def print_comparison(results: dict[str, SimulationResult]) -> None:
    """One line per algorithm: J/Jbar, replans, planning time."""
    print(f"{'algorithm':<9} {'J/Jbar':>8} {'replans':>8} {'planning [s]':>13}")
    for name, result in results.items():
        m = result.metrics()
        print(f"{name:<9} {m['cost_ratio']:>8.4f} {m['replans']:>8d} "
              f"{m['planning_time_s']:>13.3f}")
