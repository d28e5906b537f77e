"""Wall time of the penalties' batched values and derivatives at one horizon's configurations.

Times ``batched_penalties.penalty_values`` and ``penalty_derivatives`` (the
SQP's calls) on N team configurations of a scenario, near its obstacles or with
agents close, and, as the baseline in the same process, ``costs.penalties``
called once per configuration on floats. Medians over repeats; the load
average beside them. (Until 4489863 the two functions lived in
``core/jacobians.py``, as a complex-step gradient and a central-difference
Hessian: the figures in docs/performance.md were taken with that import.)

Run: .venv/bin/python bench/bench_penalties.py [--scenario three_cars] [--configurations 35]
         [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import timeit

import numpy as np

from tlqr_drake.core import costs
from tlqr_drake.core.batched_penalties import penalty_derivatives, penalty_values
from tlqr_drake.core.scenario import load_scenario


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="three_cars")
    parser.add_argument("--configurations", type=int, default=35)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    if not costs.has_penalties(scenario):
        parser.error(f"--scenario: {args.scenario} has no penalties")
    N, M, n = args.configurations, scenario.num_agents, scenario.model.num_states
    rng = np.random.default_rng(0)
    team = scenario.starts + rng.normal(0, 0.5, (N, M, n))
    at = list(scenario.model.position_indices)
    if scenario.obstacles:
        team[:, 0, at] = scenario.obstacles[0].center + rng.normal(0, 0.7, (N, len(at)))
    else:
        team[:, 1, at] = team[:, 0, at] + rng.normal(0, 0.7, (N, len(at)))
    calls = {
        "penalty_values": lambda: penalty_values(scenario, team),
        "penalty_derivatives": lambda: penalty_derivatives(scenario, team),
        "costs_penalties_loop": lambda: [float(costs.penalties(X, scenario)) for X in team],
    }
    load = os.getloadavg()[0]
    us = {}
    for name, call in calls.items():
        number = 50
        us[name] = 1e6 * statistics.median(
            timeit.repeat(call, number=number, repeat=args.repeats)) / number
    print(json.dumps({"scenario": scenario.name, "configurations": N,
                      "median_us_per_call": {k: round(v, 1) for k, v in us.items()},
                      "load_1min": [load, os.getloadavg()[0]]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
