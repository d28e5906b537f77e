"""The car-like robot among ellipsoidal obstacles (supplement) at one noise level
under all four algorithms, one figure of paths with the ellipses drawn.

Every algorithm sees the same noise sequence (same seed), so the paths differ
only by how each algorithm reacts to it. With --noise-paths it also draws the
supplement's figure: a panel per algorithm, a path per noise level.
"""

import argparse
import sys
from pathlib import Path

from tlqr_drake.compare import compare_algorithms, print_comparison
from tlqr_drake.noise_paths_figure import save_noise_paths_figure
from tlqr_drake.scenario import load_scenario


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--epsilon", type=float, default=0.4, help="noise level")
    parser.add_argument("--seed", type=int, default=0, help="noise seed")
    parser.add_argument("--out", type=Path,
                        default=Path("results/examples/car_obstacles-paths.png"))
    parser.add_argument("--noise-paths", type=Path, default=None,
                        help="also write the per-algorithm figure over eps = 0, 0.3, 0.7, 1")
    args = parser.parse_args()
    results = compare_algorithms(scenario="car_obstacles", epsilon=args.epsilon, seed=args.seed,
                                 figure=args.out)
    print_comparison(results)
    print(f"figure: {args.out}")
    if args.noise_paths is not None:
        save_noise_paths_figure(args.noise_paths, load_scenario("car_obstacles"),
                                [0.0, 0.3, 0.7, 1.0], args.seed)
        print(f"figure: {args.noise_paths}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
