"""Three car-like robots (the paper's Table 2) under MT-LQR, MT-LQR2, MPC and MPC-SH.

The team plans one joint nominal with the inter-agent penalty; under MT-LQR
each car then tracks its own slice with its own LQR and the team never
communicates, MT-LQR2 communicates only when the joint trigger fires, MPC and
MPC-SH replan (communicate) every step. Every algorithm sees the same noise.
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
                        default=Path("results/examples/three_cars-paths.png"))
    args = parser.parse_args()
    results = compare_algorithms(scenario="three_cars", epsilon=args.epsilon,
                                 seed=args.seed, figure=args.out)
    print_comparison(results)
    print(f"{'algorithm':<9} {'min dist [m]':>13} {'close steps':>12} {'comm rounds':>12}")
    for name, result in results.items():
        m = result.metrics()
        print(f"{name:<9} {m['min_interagent_distance']:>13.3f} {m['close_steps']:>12d} "
              f"{m['communication_rounds']:>12d}")
    print(f"figure: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
