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

from proc_tools import alive, children, kill, stored_runs, wait_for

pytestmark = pytest.mark.slow

GRID = ["--scenario", "car", "--algorithms", "tlqr,tlqr2", "--epsilons", "0.3,0.6",
        "--runs", "5", "--no-figures", "--no-progress"]
TOTAL = 2 * 2 * 5
SWEEP = [sys.executable, "-m", "tlqr_drake.cli.sweep", "sweep", *GRID]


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
        workers = [p for p in children(process.pid) if alive(p)]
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


def test_the_parent_sigkilled_at_random_points_then_resumed_keeps_every_run_once(tmp_path):
    out = tmp_path / "out"
    rng = random.Random(9)
    finished = []
    for delay in (0.0, 0.3, *(rng.uniform(1, 12) for _ in range(4))):
        process = _start(out, "--workers", "2")
        try:
            wait_for(lambda: process.poll() is not None, delay)
        finally:
            kill(-process.pid, signal.SIGKILL)
            process.wait()
        rows = stored_runs(out / "results.sqlite")
        assert rows[:len(finished)] == finished       # finished runs are never touched
        finished = rows
    status, err = _finish(_start(out, "--workers", "2"))
    assert status == 0, err
    rows = _check_complete(out / "results.sqlite")
    assert rows[:len(finished)] == finished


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
