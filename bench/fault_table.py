"""The reliability tables of docs/reliability.md, measured by injecting faults.

Each fault is made for real on a small car sweep (2 algorithms x 2 epsilons
x 5 runs): processes SIGKILLed from outside, a Dask scheduler and worker
killed, store creation killed at every SQLite call, a corrupted store, two
sweeps on one folder. After the fault (and the rerun that resumes, where
one is needed) the store is compared with the grid: runs lost (missing),
duplicated (a key twice) and wrongly stored failed (status 'failed' for a
run whose own computation did not raise). Then every bad input of
tests/bad_inputs.py is run and its one-line message printed.

Run: .venv/bin/python bench/fault_table.py > /tmp/tables.md   (about 5-15 min)
     .venv/bin/python bench/fault_table.py --bad-inputs   (the bad-input table only, ~1 min)
"""

from __future__ import annotations

import contextlib
import io
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path.insert(0, str(TESTS))

import fault_tasks  # noqa: E402
from bad_inputs import CATALOGUE  # noqa: E402
from proc_tools import alive, children, kill, stored_runs, wait_for  # noqa: E402

from tlqr_drake.cli import main as cli_main  # noqa: E402
from tlqr_drake.core.scenario import load_scenario  # noqa: E402
from tlqr_drake.montecarlo.executors import make_executor  # noqa: E402
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep  # noqa: E402

ALGORITHMS, EPSILONS, RUNS = ("tlqr", "tlqr2"), (0.3, 0.6), 5
TOTAL = len(ALGORITHMS) * len(EPSILONS) * RUNS
SWEEP = [sys.executable, "-m", "tlqr_drake.cli", "sweep", "--scenario", "car",
         "--algorithms", ",".join(ALGORITHMS), "--epsilons", ",".join(map(str, EPSILONS)),
         "--runs", str(RUNS), "--no-figures", "--no-progress"]


def start(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([*SWEEP, "--out", str(out), *extra], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def finish(process: subprocess.Popen) -> int:
    process.communicate(timeout=900)
    return process.returncode


def tally(store: Path, expected_failed: int = 0) -> tuple[int, int, int]:
    """(lost, duplicated, wrongly failed) of the store against the grid."""
    rows = stored_runs(store)
    keys = [r[:3] for r in rows]
    failed = sum(r[3] == "failed" for r in rows)
    return TOTAL - len(set(keys)), len(keys) - len(set(keys)), failed - expected_failed


def worker_killed_from_outside(tmp: Path) -> tuple:
    out = tmp / "worker"
    process = start(out, "--workers", "2")
    wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 2, 600)
    kill(max(p for p in children(process.pid) if alive(p)), signal.SIGKILL)
    status = finish(process)
    return (*tally(out / "results.sqlite"), str(status))


def worker_dies_on_every_try(tmp: Path) -> tuple:
    """Library call (a task that kills its worker): the victim stored failed, once."""
    os.environ[fault_tasks.VICTIM] = "tlqr2:0.3:1"
    os.environ[fault_tasks.ONCE_DIR] = str(tmp)
    request = SweepRequest(ALGORITHMS, EPSILONS, RUNS)
    store = tmp / "always" / "results.sqlite"
    with make_executor(workers=2) as (executor, _):
        run_sweep(load_scenario("car"), request, store, executor, progress=False,
                  task=fault_tasks.die_always)
    victim = [r for r in stored_runs(store) if r[:3] == ("tlqr2", 0.3, 1)]
    assert victim and victim[0][3] == "failed"
    return (*tally(store, expected_failed=1), "0 (library call; the victim: 1 failed)")


def parent_killed_at_random_points(tmp: Path) -> tuple:
    """Kills once the parent's imports are done: at the pool's start, while the
    workers import, and around the 1st-3rd commits of each restart."""
    out = tmp / "parent"
    rng = random.Random(9)
    stored = 0
    for extra_runs in (0, 0, 1, 2, 3, 3):
        process = start(out, "--workers", "2")
        for line in process.stderr:          # the parent's imports are done
            if " runs on " in line:
                break
        wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= stored + extra_runs
                 or process.poll() is not None, 600)
        wait_for(lambda: process.poll() is not None, rng.uniform(0, 1.5))
        kill(-process.pid, signal.SIGKILL)
        process.wait()
        stored = len(stored_runs(out / "results.sqlite"))
    status = finish(start(out, "--workers", "2"))
    return (*tally(out / "results.sqlite"), f"-9 six times, then {status} on the rerun")


def worker_stopped(tmp: Path) -> tuple:
    """A worker SIGSTOPped mid-sweep: the run it holds passes --run-timeout 60."""
    out = tmp / "stopped"
    process = start(out, "--workers", "2", "--run-timeout", "60")
    wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 2, 600)
    kill(max(p for p in children(process.pid) if alive(p)), signal.SIGSTOP)
    status = finish(process)
    return (*tally(out / "results.sqlite"), str(status))


def workers_killed_every_2_s(tmp: Path) -> tuple:
    """The newest worker SIGKILLed every 2 s for 40 s (issue 19, item 16), then rerun
    if the sweep gave up (status 3)."""
    out = tmp / "killer"
    process = start(out, "--workers", "2")
    wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 2, 600)
    for _ in range(20):
        helpers = [p for p in children(process.pid) if alive(p)]
        if process.poll() is not None or not helpers:
            break
        kill(max(helpers), signal.SIGKILL)
        wait_for(lambda: process.poll() is not None, 2)
    status = finish(process)
    statuses = str(status)
    if status == 3:
        statuses += f", then {finish(start(out, '--workers', '2'))} on the rerun"
    return (*tally(out / "results.sqlite"), statuses)


def orphans_after_parent_kill(tmp: Path) -> int:
    out = tmp / "orphans"
    process = start(out, "--workers", "2")
    wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 1, 600)
    helpers = [p for p in children(process.pid) if alive(p)]
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    wait_for(lambda: not any(alive(p) for p in helpers), 30, 0.2)
    left = sum(alive(p) for p in helpers)
    kill(-process.pid, signal.SIGKILL)
    return left


def _dask(*args) -> subprocess.Popen:
    return subprocess.Popen([shutil.which("dask", path=os.path.dirname(sys.executable)),
                             *args], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _cluster(tmp: Path) -> tuple[str, list[subprocess.Popen]]:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port),
                      "--no-dashboard")
    worker = _dask("worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads", "1",
                   "--no-dashboard", "--local-directory", str(tmp / "dask"))
    return f"tcp://127.0.0.1:{port}", [scheduler, worker]


def _stop(processes) -> None:
    for p in processes:
        kill(-p.pid, signal.SIGKILL)
        p.wait()


def dask_scheduler_killed(tmp: Path) -> tuple:
    out = tmp / "scheduler"
    address, processes = _cluster(tmp)
    try:
        process = start(out, "--scheduler", address, "--scheduler-timeout", "60")
        wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 2, 600)
        kill(processes[0].pid, signal.SIGKILL)
        first = finish(process)
    finally:
        _stop(processes)
    address, processes = _cluster(tmp)
    try:
        second = finish(start(out, "--scheduler", address, "--scheduler-timeout", "60"))
    finally:
        _stop(processes)
    return (*tally(out / "results.sqlite"), f"{first}, then {second} on the rerun")


def dask_worker_killed(tmp: Path) -> tuple:
    out = tmp / "daskworker"
    address, processes = _cluster(tmp)
    try:
        process = start(out, "--scheduler", address, "--scheduler-timeout", "60")
        wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 2, 600)
        nannies = children(processes[1].pid)
        workers = [c for n in nannies for c in children(n) if alive(c)]
        kill(max(workers or nannies), signal.SIGKILL)
        status = finish(process)
    finally:
        _stop(processes)
    return (*tally(out / "results.sqlite"), str(status))


def two_sweeps_on_one_folder(tmp: Path) -> tuple:
    out = tmp / "two"
    first = start(out, "--workers", "1")
    wait_for(lambda: (out / "results.sqlite").exists(), 600)
    second = finish(start(out, "--workers", "1"))
    status = finish(first)
    return (*tally(out / "results.sqlite"), f"{status} (first), {second} (second)")


def store_creation_killed(tmp: Path) -> str:
    from test_faults_store import kill_store_creation_at_every_call
    from tlqr_drake.montecarlo.store import ResultsStore, StoreError, check_store
    outcomes = kill_store_creation_at_every_call(tmp / "create")
    broken = 0
    for kill_at, _ in outcomes:
        path = tmp / "create" / f"k{kill_at}" / "results.sqlite"
        try:
            check_store(path)
            ResultsStore(path).close()
        except StoreError:
            broken += 1
    return f"{len(outcomes) - 1} kill points, {broken} unusable store(s) left"


def fault_table(tmp: Path) -> str:
    rows = [
        ("one pool worker SIGKILLed mid-sweep (spawn, 2 workers)",
         worker_killed_from_outside),
        ("a run that SIGKILLs its worker on every try", worker_dies_on_every_try),
        ("the parent SIGKILLed 6 times after its imports (at the pool's start, while "
         "workers import, around commits), then rerun", parent_killed_at_random_points),
        ("the Dask scheduler SIGKILLed mid-sweep, then rerun on a new cluster",
         dask_scheduler_killed),
        ("a Dask worker process SIGKILLed mid-sweep (nanny restarts it)", dask_worker_killed),
        ("a second sweep on the same --out while the first runs", two_sweeps_on_one_folder),
        ("a pool worker SIGSTOPped mid-sweep (--run-timeout 60)", worker_stopped),
        ("the newest worker SIGKILLed every 2 s for 40 s (then rerun if it gave up)",
         workers_killed_every_2_s),
    ]
    lines = ["| fault | runs lost | runs duplicated | runs wrongly stored failed | exit code |",
             "|---|---|---|---|---|"]
    for name, experiment in rows:
        lost, duplicated, wrong, status = experiment(tmp)
        lines.append(f"| {name} | {lost} | {duplicated} | {wrong} | {status} |")
    lines += ["", f"- store creation killed at each SQLite call: {store_creation_killed(tmp)}",
              f"- worker processes alive 30 s after the parent was SIGKILLed: "
              f"{orphans_after_parent_kill(tmp)}"]
    return "\n".join(lines)


def bad_input_table(tmp: Path) -> str:
    lines = ["| bad input | exit | the one line |", "|---|---|---|"]
    for number, case in enumerate(CATALOGUE):
        folder = tmp / f"bad{number}"
        folder.mkdir()
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                status = cli_main(case.argv(folder))
            except SystemExit as stop:
                status = stop.code
        line = [x for x in err.getvalue().splitlines()
                if x.startswith("tlqr-drake")][-1].replace(str(folder), "DIR")
        lines.append(f"| {case.kind} | {status} | `{line.replace('|', '/')}` |")
    return f"{len(CATALOGUE)} kinds of bad input, each refused before anything runs:\n\n" + \
        "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    only_bad_inputs = (sys.argv[1:] if argv is None else argv) == ["--bad-inputs"]
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        print(bad_input_table(tmp))
        if not only_bad_inputs:
            print()
            print(fault_table(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
