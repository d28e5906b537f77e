"""The 12-state quadrotor (supplement; gravity off, as in the reference code) at one
noise level under all four algorithms, one figure of the x-y paths.

Every algorithm sees the same noise sequence (same seed), so the paths differ
only by how each algorithm reacts to it.
"""

import argparse
import sys
from pathlib import Path

from tlqr_drake.compare import compare_algorithms, print_comparison


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--epsilon", type=float, default=0.4, help="noise level")
    parser.add_argument("--seed", type=int, default=0, help="noise seed")
    parser.add_argument("--out", type=Path,
                        default=Path("results/examples/quadrotor-paths.png"))
    args = parser.parse_args()
    results = compare_algorithms(scenario="quadrotor", epsilon=args.epsilon, seed=args.seed,
                                 figure=args.out)
    print_comparison(results)
    print(f"figure: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
