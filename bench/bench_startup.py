"""Start-up of the command line: wall time of quick commands, each a fresh process.

Prints, per command, the median and the range over repeats of the whole
process's wall time (interpreter start, imports, the command), the median CPU
time (user + system, which other load on the machine inflates less than wall
time), the heavy modules the command loaded, and the load average before and
after. The baseline in the
same run is ``python -c pass`` (the interpreter alone), so a figure can be
read as "interpreter + ours".
Run: .venv/bin/python bench/bench_startup.py [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

BIN = Path(sys.executable).parent
COMMANDS: dict[str, list[str]] = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "tlqr-drake --help": [str(BIN / "tlqr-drake"), "--help"],
    "tlqr-drake scenarios": [str(BIN / "tlqr-drake"), "scenarios"],
    "tlqr-drake triggers": [str(BIN / "tlqr-drake"), "triggers"],
    "tlqr-drake simulate --help": [str(BIN / "tlqr-drake"), "simulate", "--help"],
}
#: Modules whose presence after a command says what it paid for.
HEAVY = ("pydrake", "pydrake.systems", "scipy", "pandas", "matplotlib")

PROBE = """
import sys
from tlqr_drake.cli.main import main
sys.argv = ["tlqr-drake", *sys.argv[1:]]
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(",".join(m for m in {heavy!r} if m in sys.modules), file=sys.stderr)
"""


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timings(argv: list[str], repeats: int) -> tuple[list[float], list[float]]:
    """(wall, CPU) seconds of each of ``repeats`` runs of ``argv`` (output discarded)."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), _children_cpu()
        subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        wall.append(time.perf_counter() - start)
        cpu.append(_children_cpu() - start_cpu)
    return wall, cpu


def loaded_modules(argv: list[str]) -> str:
    """The heavy modules a tlqr-drake command has loaded when it ends."""
    if argv[0] == sys.executable:
        return "-"
    probe = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), *argv[1:]],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           check=True)
    return probe.stderr.strip().splitlines()[-1] if probe.stderr.strip() else "none"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="runs per command")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    for argv_ in COMMANDS.values():  # warm the file cache once
        timings(argv_, 1)
    print("| command | wall, median [s] | wall, min-max [s] | CPU, median [s] | "
          "heavy modules loaded |")
    print("|---|---|---|---|---|")
    for name, command in COMMANDS.items():
        wall, cpu = timings(command, args.repeats)
        print(f"| `{name}` | {statistics.median(wall):.3f} | {min(wall):.3f}-{max(wall):.3f} "
              f"| {statistics.median(cpu):.3f} | {loaded_modules(command)} |")
    print(f"\nmedians of {args.repeats} fresh processes; load average {load_before:.2f} -> "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
