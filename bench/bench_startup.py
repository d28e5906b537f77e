"""Start-up of the command line: quick commands and one short run, each a fresh process.

Per command: the median and range over repeats of the whole process's wall
time (interpreter start, imports, the command), the median CPU time (user +
system, which other load on a shared machine inflates less than wall time),
and the heavy modules it loaded. The baseline in the same run is
``python -c pass`` (the interpreter alone); with ``--baseline DIR`` (a source
tree with ``tlqr_drake/`` in it, e.g. an older commit exported with
``git archive``) each command also runs from that tree, and the CPU ratio
baseline / this tree is printed. The load average before and after is
printed beside the figures.

Every command runs as ``python -c 'tlqr_drake.cli.main(ARGV)'`` in the tree,
with the tree first on PYTHONPATH, so both trees are measured the same way. With
a baseline the two trees alternate repeat by repeat (and which goes first), so
that a change of the machine's speed hits both alike. ``report`` reads one store
made at the start (a 16-run car sweep by this tree); ``--only WORD`` keeps the
commands whose first word is WORD.

Run: .venv/bin/python bench/bench_startup.py [--repeats N] [--baseline DIR] [--only sweep]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Where the one run below writes its figures: a folder of this invocation's own (outside
#: both trees), so --force only overwrites what the repeats before wrote.
FIGURE = Path(tempfile.mkdtemp(prefix="tlqr-drake-startup-")) / "run.png"
COMMANDS: tuple[tuple[str, ...], ...] = (
    ("--help",), ("scenarios",), ("triggers",), ("simulate", "--help"), ("sweep", "--help"),
    # One T-LQR run of the car: Drake, the compiled kernels, the nominal and the figures.
    ("simulate", "--scenario", "car", "--algorithm", "tlqr", "--epsilon", "0.4", "--seed", "1",
     "--plot", str(FIGURE), "--force"),
    # A four-run sweep on two workers with its table and figures, into a fresh folder
    # each time (FRESH): start-up, the fork server, the writers. Its CPU time misses the
    # workers' (the fork server's children), so read its wall time.
    ("sweep", "--scenario", "car", "--algorithms", "tlqr,tlqr2", "--epsilons", "0.4",
     "--runs", "2", "--workers", "2", "--no-progress", "--out", "FRESH"),
    # The report of a stored 16-run sweep (STORE): its figures, tables and regimes.
    ("report", "STORE", "--force"))
#: Replaced by a new empty folder's path on every repeat.
FRESH = "FRESH"
#: Replaced by the folder of the store made once at the start (``make_store``).
STORE = "STORE"
#: Modules whose presence after a command says what it paid for.
HEAVY = ("pydrake", "pydrake.systems", "scipy", "pandas", "matplotlib")
RUNNER = """
import sys
from tlqr_drake.cli.main import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(",".join(m for m in {heavy!r} if m in sys.modules) or "none", file=sys.stderr)
"""


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timings(argv: list[str], env: dict[str, str], repeats: int, cwd: Path = ROOT,
            store: Path | None = None) -> tuple[list[float], list[float], str]:
    """(wall, CPU) seconds of each of ``repeats`` runs, and the heavy modules loaded."""
    wall, cpu, loaded = [], [], ""
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="tlqr-drake-startup-") as folder:
            words = [str(Path(folder) / "out") if word == FRESH
                     else str(store) if word == STORE else word for word in argv]
            start, start_cpu = time.perf_counter(), _children_cpu()
            done = subprocess.run(words, env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True, check=True)
            wall.append(time.perf_counter() - start)
            cpu.append(_children_cpu() - start_cpu)
        loaded = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ""
    return wall, cpu, loaded


def command_line(tree: Path, words: tuple[str, ...]) -> tuple[list[str], dict[str, str]]:
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    return [sys.executable, "-c", RUNNER.format(heavy=HEAVY), *words], env


def make_store(folder: Path) -> Path:
    """A 16-run car sweep (4 algorithms x 2 eps x 2 runs) stored in ``folder``, for ``report``."""
    command, env = command_line(ROOT, ("sweep", "--scenario", "car", "--epsilons", "0.1,0.4",
                                       "--runs", "2", "--no-progress", "--no-figures",
                                       "--out", str(folder)))
    subprocess.run(command, env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=True)
    return folder


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="runs per command")
    parser.add_argument("--baseline", type=Path, default=None,
                        help="a source tree to compare with (holds tlqr_drake/)")
    parser.add_argument("--only", action="append", default=None, metavar="WORD",
                        help="only the commands whose first word is WORD (repeatable)")
    args = parser.parse_args(argv)
    trees = {"this tree": ROOT}
    if args.baseline is not None:
        trees["baseline"] = args.baseline.resolve()
    commands = [w for w in COMMANDS if args.only is None or w[0] in args.only]
    store = make_store(Path(tempfile.mkdtemp(prefix="tlqr-drake-startup-store-")))
    load_before = os.getloadavg()[0]
    print("| command | tree | wall, median [s] | wall, min-max [s] | CPU, median [s] | "
          "heavy modules loaded |")
    print("|---|---|---|---|---|---|")
    wall, cpu, _ = timings([sys.executable, "-c", "pass"], dict(os.environ), args.repeats)
    print(f"| `python -c pass` | - | {statistics.median(wall):.3f} | {min(wall):.3f}-"
          f"{max(wall):.3f} | {statistics.median(cpu):.3f} | - |")
    ratios = []
    for words in commands:
        lines = {name: command_line(tree, words) for name, tree in trees.items()}
        runs: dict[str, tuple[list[float], list[float], str]] = {
            name: ([], [], "") for name in trees}
        for name, tree in trees.items():
            timings(*lines[name], 1, tree, store)  # the file cache warm
        names = list(trees)
        for repeat in range(args.repeats):
            for name in names[repeat % len(names):] + names[:repeat % len(names)]:
                wall, cpu, loaded = timings(*lines[name], 1, trees[name], store)
                runs[name] = (runs[name][0] + wall, runs[name][1] + cpu, loaded)
        medians = {}
        for name, (wall, cpu, loaded) in runs.items():
            medians[name] = statistics.median(cpu)
            print(f"| `tlqr-drake {' '.join(words)}` | {name} | {statistics.median(wall):.3f} "
                  f"| {min(wall):.3f}-{max(wall):.3f} | {medians[name]:.3f} | {loaded} |")
        if "baseline" in medians:
            ratios.append(f"{' '.join(words)} {medians['baseline'] / medians['this tree']:.1f}x")
    shutil.rmtree(store, ignore_errors=True)
    if ratios:
        print(f"\nCPU time, baseline / this tree: {', '.join(ratios)}")
    print(f"\nmedians of {args.repeats} fresh processes; load average {load_before:.2f} -> "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
