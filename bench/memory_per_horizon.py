"""Peak memory and time of one car run per (algorithm, horizon), against the estimate.

What ``core/size_limits.py``'s memory estimate was fitted to and is checked
against (docs/reliability.md, "Bounded inputs"). Each row runs in a fresh
process, so its peak resident set (``getrusage``) is that run's alone.

Run: .venv/bin/python bench/memory_per_horizon.py   (about 8 min on a loaded 2-core machine)
"""

from __future__ import annotations

import os
import subprocess
import sys

ROWS = [("mpc", 35), ("mpc", 70), ("mpc", 140), ("mpc", 280), ("tlqr2", 280), ("tlqr", 140)]

ONE_RUN = """
import resource, sys, time
import tlqr_drake as td
from tlqr_drake.core.size_limits import run_memory_bytes
algorithm, horizon = sys.argv[1], int(sys.argv[2])
scenario = td.load_scenario("car").replace(horizon=horizon)
start = time.perf_counter()
td.simulate(scenario, algorithm, 0.3, 0)
seconds = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
model = scenario.model
estimate = run_memory_bytes(algorithm, horizon, scenario.control_horizon, model.num_states,
                            model.num_inputs, scenario.num_agents) / 2**20
print(f"| {algorithm} | {horizon} | {peak:,.0f} MB | {estimate:,.0f} MB | {seconds:.1f} s |")
"""


def main() -> int:
    print(f"load average before: {os.getloadavg()}")
    print("| algorithm | T | peak memory | estimate | time |\n|---|---|---|---|---|")
    for algorithm, horizon in ROWS:
        row = subprocess.run([sys.executable, "-c", ONE_RUN, algorithm, str(horizon)],
                             capture_output=True, text=True, check=True)
        print(row.stdout.strip(), flush=True)
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
