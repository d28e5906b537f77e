"""All algorithms on one scenario, one noise level, one seed: the examples' job."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tlqr_drake.cli import options
from tlqr_drake.core.algorithms import ALGORITHMS, PAPER_ALGORITHMS
from tlqr_drake.diagrams.simulate import SimulationResult, simulate
from tlqr_drake.plotting.noise_paths import save_noise_paths_figure
from tlqr_drake.plotting.paths import save_paths_figure
from tlqr_drake.core.scenario import load_scenario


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
    """One line per algorithm: J/Jbar, replans, planning time (and team metrics)."""
    team = next(iter(results.values())).num_agents > 1
    header = f"{'algorithm':<9} {'J/Jbar':>8} {'replans':>8} {'planning [s]':>13}"
    if team:
        header += f" {'min dist [m]':>13} {'close steps':>12} {'comm rounds':>12}"
    print(header)
    for name, result in results.items():
        m = result.metrics()
        line = (f"{name:<9} {m['cost_ratio']:>8.4f} {m['replans']:>8d} "
                f"{m['planning_time_s']:>13.3f}")
        if team:
            line += (f" {m['min_interagent_distance']:>13.3f} {m['close_steps']:>12d} "
                     f"{m['communication_rounds']:>12d}")
        print(line)


def run_example(scenario: str, description: str, argv: Sequence[str] | None = None) -> int:
    """The examples' command line: compare the algorithms, print, draw.

    Args:
        scenario: the shipped scenario the example is about.
        description: the example's docstring, for --help.
        argv: arguments (default: sys.argv).
    """
    parser = options.Parser(description=description)
    parser.add_argument("--epsilon", type=options.non_negative_float, default=0.4,
                        help="noise level")
    options.add_seed_option(parser, "noise seed")
    parser.add_argument("--out", type=Path,
                        default=Path(f"results/examples/{Path(scenario).stem}-paths.png"),
                        help="PNG of the paths of all algorithms at --epsilon")
    parser.add_argument("--noise-paths", type=Path, default=None,
                        help="also write a panel per algorithm, a path per eps in 0, 0.3, "
                             "0.7, 1 (the paper's path figure)")
    args = parser.parse_args(argv)
    results = compare_algorithms(scenario=scenario, epsilon=args.epsilon, seed=args.seed,
                                 figure=args.out)
    print_comparison(results)
    print(f"figure: {args.out}")
    if args.noise_paths is not None:
        save_noise_paths_figure(args.noise_paths, load_scenario(scenario),
                                [0.0, 0.3, 0.7, 1.0], args.seed)
        print(f"figure: {args.noise_paths}")
    return 0
