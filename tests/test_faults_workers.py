"""Fault injection on the workers: a worker SIGKILLed once, or on every try.

Quick cases, with the 'fork' start method (a forked worker needs no second
Drake import); the same protocol under 'spawn', from outside the process and
with Dask, is in test_faults_slow.py.
"""

import json
import os

import pytest

import fault_tasks
from tlqr_drake.montecarlo.executors import InlineExecutor, make_executor
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import (
    HELD_LOSSES, TIMEOUT_TRIES, ExecutorLost, HeldRun, SweepRequest, run_sweep)

GRID = SweepRequest(algorithms=["tlqr", "tlqr2"], epsilons=[0.4], runs=3, base_seed=11)
NUMBERS = ("seed", "status", "J", "Jbar", "cost_ratio", "replans", "noise_sha256")


def _rows(path):
    with ResultsStore(path, readonly=True) as store:
        return {(r["algorithm"], r["epsilon"], r["run"]): r for r in store.runs()}


@pytest.fixture(scope="module")
def clean(car, tmp_path_factory):
    """The grid's numbers, in-process and without faults (the oracle)."""
    path = tmp_path_factory.mktemp("clean") / "r.sqlite"
    run_sweep(car, GRID, path, InlineExecutor(), progress=False)
    return {k: tuple(r[c] for c in NUMBERS) for k, r in _rows(path).items()}


def _victim(monkeypatch, tmp_path, spec):
    monkeypatch.setenv(fault_tasks.VICTIM, spec)
    monkeypatch.setenv(fault_tasks.ONCE_DIR, str(tmp_path))


def test_a_worker_killed_once_loses_nothing_and_stores_nothing_failed(
        car, tmp_path, monkeypatch, clean):
    """Item 1: before, every run pending when the worker died was stored
    'failed' (BrokenProcessPool) and the sweep reported success."""
    _victim(monkeypatch, tmp_path, "tlqr2:0.4:0")
    with make_executor(workers=2, start_method="fork") as (executor, _):
        outcome = run_sweep(car, GRID, tmp_path / "r.sqlite", executor, progress=False,
                            task=fault_tasks.die_once)
        assert executor.restarts == 1
    assert (tmp_path / "died").exists()                # the fault did happen
    # retried: the victim, the run on the other worker, the runs queued behind both
    assert outcome.statuses == {"ok": 6} and 1 <= outcome.retried <= 4
    rows = _rows(tmp_path / "r.sqlite")
    assert {k: tuple(r[c] for c in NUMBERS) for k, r in rows.items()} == clean


def test_a_worker_that_dies_on_every_try_is_stored_failed_once_with_its_cause(
        car, tmp_path, monkeypatch, clean):
    _victim(monkeypatch, tmp_path, "tlqr:0.4:1")
    with make_executor(workers=2, start_method="fork") as (executor, _):
        outcome = run_sweep(car, GRID, tmp_path / "r.sqlite", executor, progress=False,
                            task=fault_tasks.die_always)
    assert outcome.statuses == {"ok": 5, "failed": 1}
    rows = _rows(tmp_path / "r.sqlite")
    failed = rows[("tlqr", 0.4, 1)]
    assert failed["status"] == "failed"
    assert failed["error"].startswith(
        f"executor: the worker running it died on each of {HELD_LOSSES} tries (exit status -9): "
        "BrokenProcessPool")
    # the runs that shared the pool with it are ok, with the clean numbers
    assert {k: tuple(r[c] for c in NUMBERS) for k, r in rows.items()
            if k != ("tlqr", 0.4, 1)} == {k: v for k, v in clean.items()
                                           if k != ("tlqr", 0.4, 1)}
    # a rerun skips it (it is a real failure); --retry-failed tries it again
    with make_executor(workers=1, start_method="fork") as (executor, _):
        again = run_sweep(car, GRID, tmp_path / "r.sqlite", executor, progress=False)
    assert (again.skipped, again.completed) == (6, 0)


def test_workers_send_solver_console_output_to_dev_null(car, tmp_path):
    """SNOPT and Ipopt write to file descriptor 1 from C/Fortran; in a worker
    that is /dev/null, so a sweep's terminal shows only the progress bar."""
    with make_executor(workers=1, start_method="fork") as (executor, _):
        target = executor.submit(os.readlink, "/proc/self/fd/1").result()
    assert target == "/dev/null"


def test_a_stopped_worker_is_killed_at_the_run_timeout_and_its_run_retried(
        car, tmp_path, monkeypatch, clean):
    """Item 4: a worker stopped with SIGSTOP used to hang the sweep forever."""
    _victim(monkeypatch, tmp_path, "tlqr2:0.4:1")
    with make_executor(workers=2, start_method="fork") as (executor, _):
        outcome = run_sweep(car, GRID, tmp_path / "r.sqlite", executor, progress=False,
                            task=fault_tasks.stop_once, run_timeout_s=8)
        assert executor.restarts == 1
    assert (tmp_path / "stopped").exists()
    assert outcome.statuses == {"ok": 6} and outcome.retried >= 1
    rows = _rows(tmp_path / "r.sqlite")
    assert {k: tuple(r[c] for c in NUMBERS) for k, r in rows.items()} == clean


@pytest.mark.slow
def test_a_run_past_the_timeout_on_both_tries_is_stored_failed_with_the_cause(
        car, tmp_path, monkeypatch, clean):
    _victim(monkeypatch, tmp_path, "tlqr:0.4:2")
    with make_executor(workers=2, start_method="fork") as (executor, _):
        outcome = run_sweep(car, GRID, tmp_path / "r.sqlite", executor, progress=False,
                            task=fault_tasks.stop_always, run_timeout_s=8)
    assert outcome.statuses == {"ok": 5, "failed": 1}
    rows = _rows(tmp_path / "r.sqlite")
    assert rows[("tlqr", 0.4, 2)]["error"] == (
        f"timeout: still running 8 s after it started, on each of {TIMEOUT_TRIES} tries "
        "(--run-timeout); its worker was killed")
    assert {k: tuple(r[c] for c in NUMBERS) for k, r in rows.items()
            if k != ("tlqr", 0.4, 2)} == {k: v for k, v in clean.items()
                                           if k != ("tlqr", 0.4, 2)}


def test_workers_that_die_on_every_run_stop_the_sweep_without_storing_failures(
        car, tmp_path):
    with make_executor(workers=2, start_method="fork") as (executor, _):
        with pytest.raises(ExecutorLost, match="every worker died before finishing a run"):
            run_sweep(car, GRID, tmp_path / "r.sqlite", executor, progress=False,
                      task=fault_tasks.die_on_every_run)
    assert _rows(tmp_path / "r.sqlite") == {}


def test_a_pool_broken_before_its_failure_is_read_still_takes_new_work():
    """The race behind a failed CI run: a worker dies just after another run's
    result was read, so the sweep submits its next run before it has settled
    the broken futures. The pool then refuses work; it is replaced at submit,
    once, and the dead worker is still charged to the future it broke.

    Repeated: the pool's manager thread reaps the dead worker while the
    replacement reads its exit status, and a second reaper at the same moment
    got none (about one try in eight, before ``_died_first`` waited for it)."""
    for _ in range(24):
        with make_executor(workers=1, start_method="fork") as (executor, _):
            assert executor.submit(os.getpid).result() > 0   # a result read, then the death
            broken = executor.submit(fault_tasks.kill_own_worker)
            assert type(broken.exception()).__name__ == "BrokenProcessPool"
            after = executor.submit(os.getpid)       # before anything called recover()
            assert after.result() > 0 and executor.restarts == 1
            assert executor.recover(broken) and executor.restarts == 1
            assert list(executor.died(broken).values()) == [-9]
            assert executor.died(after) == {}


def test_a_run_queued_behind_a_slow_one_is_timed_from_its_own_start(
        car, tmp_path, monkeypatch, clean):
    """With one worker, the second run waits in the queue while the first takes
    1.2 s, then takes 1.2 s itself: 2.4 s after it was sent, 1.2 s after it
    started. A 2 s limit counted from the send would kill both workers' runs."""
    monkeypatch.setenv(fault_tasks.SLOW, "tlqr:0.4:0,tlqr2:0.4:0")   # the first two sent
    with make_executor(workers=1, start_method="fork") as (executor, _):
        outcome = run_sweep(car, GRID, tmp_path / "r.sqlite", executor, progress=False,
                            task=fault_tasks.slow_runs, run_timeout_s=2.0)
        assert executor.restarts == 0
    assert outcome.statuses == {"ok": 6} and outcome.retried == 0
    rows = _rows(tmp_path / "r.sqlite")
    assert {k: tuple(r[c] for c in NUMBERS) for k, r in rows.items()} == clean


def test_a_killed_workers_note_is_forgotten_so_its_retry_is_timed_afresh(tmp_path):
    """The note of a SIGKILLed worker stays behind; the retry of its run, on another
    worker, must not inherit its start time."""
    key = ["v", "tlqr", 0.4, 0]
    (tmp_path / "101.json").write_text(json.dumps(key))
    (tmp_path / "102.json").write_text(json.dumps(["v", "mpc", 0.4, 3]))
    os.utime(tmp_path / "101.json", (1000.0, 1000.0))
    assert HeldRun.started(tmp_path)[tuple(key)] == 1000.0
    HeldRun.forget(tmp_path, tuple(key))
    assert HeldRun.started(tmp_path).keys() == {("v", "mpc", 0.4, 3)}
    (tmp_path / "103.json").write_text("[\"v\", \"tl")   # being written: not yet started
    assert HeldRun.started(tmp_path).keys() == {("v", "mpc", 0.4, 3)}
