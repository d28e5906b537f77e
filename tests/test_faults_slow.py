"""Fault injection with real processes: workers and parents SIGKILLed from
outside, a Dask scheduler and a Dask worker lost. Slow (pools spawn, each
worker imports Drake): ``pytest -m slow tests/test_faults_slow.py``.
"""

import os
import random
import shutil
import signal
import subprocess
import sys

import pytest

from proc_tools import alive, children, kill, pool_workers, stored_runs, wait_for

pytestmark = pytest.mark.slow

#: Runs a cell: enough that the kills below land mid-sweep (a T-LQR or T-LQR2 run of
#: the car takes 5-30 ms; with 5 runs a cell the sweep could end before the last kill).
RUNS = 25
GRID = ["--scenario", "car", "--algorithms", "tlqr,tlqr2", "--epsilons", "0.3,0.6",
        "--runs", str(RUNS), "--no-figures", "--no-progress"]
TOTAL = 2 * 2 * RUNS
SWEEP = [sys.executable, "-m", "tlqr_drake.cli", "sweep", *GRID]


def _start(out, *extra):
    return subprocess.Popen([*SWEEP, "--out", str(out), *extra], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _finish(process, timeout=600):
    _, err = process.communicate(timeout=timeout)
    return process.returncode, err


def _check_complete(store):
    rows = stored_runs(store)
    keys = [r[:3] for r in rows]
    assert len(rows) == TOTAL and len(set(keys)) == TOTAL      # none lost, none twice
    assert {r[3] for r in rows} == {"ok"}                      # none wrongly failed
    return rows


def test_a_worker_sigkilled_from_outside_costs_nothing(tmp_path):
    out = tmp_path / "out"
    process = _start(out, "--workers", "2")
    try:
        assert wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 2, 300)
        workers = pool_workers(process.pid)
        assert workers
        kill(max(workers), signal.SIGKILL)
        status, err = _finish(process)
    finally:
        kill(-process.pid, signal.SIGKILL) if process.poll() is None else None
    assert status == 0, err
    _check_complete(out / "results.sqlite")
    assert "lost with their worker and run again" in err


def test_workers_exit_when_the_parent_is_sigkilled(tmp_path):
    """Item 4: before, both workers and the resource tracker lived on (ppid 1)."""
    out = tmp_path / "out"
    process = _start(out, "--workers", "2")
    try:
        assert wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 1, 300)
        helpers = [p for p in children(process.pid) if alive(p)]
        assert len(helpers) >= 2
        os.kill(process.pid, signal.SIGKILL)         # the parent only
        process.wait()
        assert wait_for(lambda: not any(alive(p) for p in helpers), 60, 0.2), \
            [p for p in helpers if alive(p)]
    finally:
        kill(-process.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def uninterrupted():
    """The grid's numbers from one in-process sweep with no fault (the oracle)."""
    from tlqr_drake.core.scenario import load_scenario
    from tlqr_drake.montecarlo.executors import InlineExecutor
    from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "results.sqlite"
        run_sweep(load_scenario("car"), SweepRequest(["tlqr", "tlqr2"], [0.3, 0.6], RUNS), path,
                  InlineExecutor(), progress=False)
        return {r[:3]: r[3:5] for r in stored_runs(path)}


def _started(process):
    """Wait for the parent's first line (its imports are done, the pool starts)."""
    line = process.stderr.readline()
    assert " runs on process pool" in line, line


def test_the_parent_sigkilled_at_random_points_then_resumed_keeps_every_run_once(
        tmp_path, uninterrupted):
    """Item 17: kills land after Drake imported (at the pool's start, while workers
    import, and around commits), and the resumed store has the uninterrupted numbers."""
    out = tmp_path / "out"
    rng = random.Random(9)
    finished = []
    for extra_runs in (0, 0, 1, 2, 3):
        process = _start(out, "--workers", "2")
        try:
            _started(process)
            target = len(finished) + extra_runs
            wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= target
                     or process.poll() is not None, 300)
            # within a few runs' time of the target (a run takes 5-30 ms here)
            wait_for(lambda: process.poll() is not None, rng.uniform(0, 0.1))
        finally:
            kill(-process.pid, signal.SIGKILL)
            err = process.communicate()[1]
        assert "leaked semaphore" not in err, err
        rows = stored_runs(out / "results.sqlite")
        assert rows[:len(finished)] == finished       # finished runs are never touched
        finished = rows
    assert 0 < len(finished) < TOTAL                  # kills landed mid-sweep
    status, err = _finish(_start(out, "--workers", "2"))
    assert status == 0, err
    assert "leaked semaphore" not in err, err
    rows = _check_complete(out / "results.sqlite")
    assert rows[:len(finished)] == finished
    assert {r[:3]: r[3:5] for r in rows} == uninterrupted


def test_ctrl_c_while_the_workers_import_is_one_line(tmp_path):
    """Item 13: every worker printed a KeyboardInterrupt traceback. (spawn: with the
    fork server, a Ctrl-C in its first second can still leave a worker's start-up
    traceback; docs/reliability.md.)"""
    process = _start(tmp_path / "out", "--workers", "2", "--start-method", "spawn")
    try:
        _started(process)
        wait_for(lambda: process.poll() is not None, 1.5)
        os.killpg(process.pid, signal.SIGINT)       # what Ctrl-C sends: the whole group
        status, err = _finish(process, timeout=120)
    finally:
        kill(-process.pid, signal.SIGKILL) if process.poll() is None else None
    assert status == 130
    assert err == (f"interrupted: finished runs are in {tmp_path / 'out' / 'results.sqlite'}; "
                   "rerun the same command to resume\n")


def _dask(*args):
    return subprocess.Popen([shutil.which("dask", path=os.path.dirname(sys.executable)),
                             *args], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _scheduler(tmp_path, port):
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port),
                      "--no-dashboard")
    worker = _dask("worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads", "1",
                   "--no-dashboard", "--local-directory", str(tmp_path / "dask"))
    return scheduler, worker


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_lost_dask_scheduler_stops_the_sweep_resumably_and_a_lost_worker_costs_nothing(
        tmp_path):
    out = tmp_path / "out"
    port = _free_port()
    scheduler, worker = _scheduler(tmp_path, port)
    address = f"tcp://127.0.0.1:{port}"
    try:
        process = _start(out, "--scheduler", address, "--scheduler-timeout", "60")
        assert wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= 2, 300)
        kill(scheduler.pid, signal.SIGKILL)
        status, err = _finish(process)
        assert status == 3, err
        assert "rerun the same command to resume" in err
        rows = stored_runs(out / "results.sqlite")
        assert rows and {r[3] for r in rows} == {"ok"}      # nothing stored failed
    finally:
        for p in (scheduler, worker):
            kill(-p.pid, signal.SIGKILL)
            p.wait()
    port = _free_port()
    scheduler, worker = _scheduler(tmp_path, port)
    try:
        process = _start(out, "--scheduler", f"tcp://127.0.0.1:{port}",
                         "--scheduler-timeout", "60")
        before = len(stored_runs(out / "results.sqlite"))
        assert wait_for(lambda: len(stored_runs(out / "results.sqlite")) >= before + 2, 300)
        nannies = children(worker.pid)
        grandchildren = [c for n in nannies for c in children(n) if alive(c)]
        kill(max(grandchildren or nannies), signal.SIGKILL)     # one worker process
        status, err = _finish(process)
        assert status == 0, err
        _check_complete(out / "results.sqlite")
    finally:
        for p in (scheduler, worker):
            kill(-p.pid, signal.SIGKILL)
            p.wait()


@pytest.mark.parametrize("delay", [0.5, 1.0, 2.0, 4.0])
def test_ctrl_c_while_the_command_still_imports_is_one_line(tmp_path, delay):
    """Item 13: Ctrl-C while Drake and the command's modules import gave a traceback.

    The later delays land in the runs. The grid has MPC runs (about 10 s on 2
    workers here) so that the sweep outlasts the last delay: the T-LQR grid of
    the other tests ended in 3 s once start-up got faster, before a 4 s Ctrl-C."""
    grid = [*GRID, "--algorithms", "tlqr2,mpc", "--runs", "50"]   # the later options win
    command = [os.path.join(os.path.dirname(sys.executable), "tlqr-drake"), "sweep", *grid,
               "--workers", "2", "--out", str(tmp_path / "out")]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: process.poll() is not None, delay)
        assert process.poll() is None, "the sweep ended before Ctrl-C: give it more runs"
        os.killpg(process.pid, signal.SIGINT)
        status, err = _finish(process, timeout=120)
    finally:
        kill(-process.pid, signal.SIGKILL) if process.poll() is None else None
    lines = [line for line in err.splitlines() if " runs on process pool" not in line]
    assert status == 130, err
    assert len(lines) == 1 and "interrupted" in lines[0], err
