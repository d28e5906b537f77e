"""Fault injection on the results store: killed creation, corruption, refusals.

Quick cases of the fault-injection suite (the slow ones, with real process
pools and Dask clusters, are in test_faults_slow.py).
"""

import os
import signal
import sqlite3
import types
from pathlib import Path

import pytest

from tlqr_drake.cli.sweep import main
from tlqr_drake.montecarlo import store as store_module
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.store import (
    ResultsStore, StoreBusy, StoreConflict, StoreError, check_store, store_lock)
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep

class _DyingConnection:
    """An sqlite3 connection that SIGKILLs its process at the K-th call into it."""

    def __init__(self, connection, counter, kill_at):
        self._connection, self._counter, self._kill_at = connection, counter, kill_at

    def __getattr__(self, name):
        attribute = getattr(self._connection, name)
        if not callable(attribute):
            return attribute

        def call(*args, **kwargs):
            self._counter[0] += 1
            if self._counter[0] == self._kill_at:
                os.kill(os.getpid(), signal.SIGKILL)
            return attribute(*args, **kwargs)
        return call

    def __enter__(self):
        self.__getattr__("__enter__")()
        return self

    def __exit__(self, *exc):
        return self.__getattr__("__exit__")(*exc)


def kill_store_creation_at_every_call(folder):
    """For K = 1, 2, ...: a forked child creates folder/kK/results.sqlite and is
    SIGKILLed at its K-th call into SQLite, until a child gets through.

    Returns:
        [(K, wait status)], the last one 0 (the creation that completed).
    """
    outcomes = []
    for kill_at in range(1, 100):
        path = Path(folder) / f"k{kill_at}" / "results.sqlite"
        path.parent.mkdir(parents=True)
        pid = os.fork()
        if pid == 0:   # the child: only SQLite work, then SIGKILL or _exit
            counter = [0]
            real = sqlite3.connect
            store_module.sqlite3 = types.SimpleNamespace(
                connect=lambda *a, **k: _DyingConnection(real(*a, **k), counter, kill_at),
                Error=sqlite3.Error, DatabaseError=sqlite3.DatabaseError,
                Connection=sqlite3.Connection, Row=sqlite3.Row)
            try:
                ResultsStore(path).close()
            finally:
                os._exit(0)
        _, status = os.waitpid(pid, 0)
        outcomes.append((kill_at, status))
        if status == 0:
            return outcomes
    raise AssertionError("store creation never completed")


def test_store_creation_killed_at_every_step_leaves_no_store_or_a_whole_one(tmp_path):
    """Item 3: before the fix a kill after CREATE TABLE left a store without its
    format record, which every later command refused."""
    outcomes = kill_store_creation_at_every_call(tmp_path)
    assert len(outcomes) >= 5                          # some kills, then a whole run
    for kill_at, status in outcomes[:-1]:
        assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
    for kill_at, _ in outcomes:
        path = tmp_path / f"k{kill_at}" / "results.sqlite"
        if path.exists():
            check_store(path)          # a whole store, or none at all
        with ResultsStore(path) as store:   # and the next sweep can use it
            assert store.runs() == []
        # dotfiles included: the next open removes the killed creator's temporary files
        assert sorted(p.name for p in path.parent.iterdir()) == ["results.sqlite"]


def test_a_corrupted_store_is_named_corrupted_and_left_untouched(tmp_path, car, capsys):
    out = tmp_path / "out"
    run_sweep(car, SweepRequest(["tlqr"], [0.2], 1), out / "results.sqlite",
              InlineExecutor(), progress=False)
    path = out / "results.sqlite"
    data = bytearray(path.read_bytes())
    data[100:4096] = b"\xff" * (4096 - 100)       # the schema page, overwritten
    path.write_bytes(bytes(data))
    with pytest.raises(StoreError, match="is corrupted or unreadable"):
        check_store(path)
    status = main(["report", str(out)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1
    assert "is corrupted or unreadable (SQLite: " in err
    assert path.read_bytes() == bytes(data)


def test_a_refused_sqlite_file_gets_no_wal_or_shm_beside_it(tmp_path, capsys):
    """Item 14: check_store used to open refused WAL files with mode=ro, which
    creates -wal and -shm files."""
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("CREATE TABLE notes (x)")
    db.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.sqlite"]
    before = path.read_bytes()
    with pytest.raises(StoreError, match="not a tlqr-drake results store"):
        check_store(path)
    assert main(["sweep", "--scenario", "car", "--runs", "1", "--epsilons", "0",
                 "--out", str(tmp_path), "--workers", "0"]) == 2
    assert "no meta table" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.sqlite"]
    assert path.read_bytes() == before


def test_a_sweep_with_another_seed_is_refused_and_the_store_unchanged(tmp_path, car, capsys):
    """Item 2: one base seed a store; before, --seed 1 reran nothing and the
    report named seed 1 over seed 0's numbers."""
    out = tmp_path / "out"
    first = run_sweep(car, SweepRequest(["tlqr"], [0.2], 2, base_seed=0),
                      out / "results.sqlite", InlineExecutor(), progress=False)
    assert first.statuses == {"ok": 2}
    with pytest.raises(StoreConflict, match=r"holds runs of --seed 0, not --seed 1; "
                                            r"resume with --seed 0"):
        run_sweep(car, SweepRequest(["tlqr"], [0.2], 2, base_seed=1),
                  out / "results.sqlite", InlineExecutor(), progress=False)
    status = main(["sweep", "--scenario", "car", "--algorithms", "tlqr", "--epsilons", "0.2",
                   "--runs", "2", "--seed", "1", "--out", str(out), "--workers", "0"])
    err = capsys.readouterr().err
    assert status == 2 and "use another --out for the new seed" in err
    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        assert len(store.runs()) == 2
        assert store.latest_manifest()["base_seed"] == 0    # no manifest for the refused one


def test_a_sweep_of_another_scenario_is_refused(tmp_path, car, capsys):
    """Item 10: one scenario a store; before, a second scenario's summary
    overwrote the first's and export mixed both."""
    out = tmp_path / "out"
    run_sweep(car, SweepRequest(["tlqr"], [0.2], 1), out / "results.sqlite",
              InlineExecutor(), progress=False)
    edited = tmp_path / "car_slow.yaml"
    edited.write_text(car.text.replace("horizon: 35", "horizon: 30"))
    status = main(["sweep", "--scenario", str(edited), "--algorithms", "tlqr",
                   "--epsilons", "0.2", "--runs", "1", "--out", str(out), "--workers", "0"])
    err = capsys.readouterr().err
    assert status == 2
    assert f"holds runs of scenario 'car' ({car.hash[:12]}), not of 'car_slow'" in err
    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        assert {r["scenario_hash"] for r in store.runs()} == {car.hash}


def test_a_second_sweep_on_a_busy_store_exits_4_and_computes_nothing(tmp_path, car, capsys):
    """Item 11: before, the second sweep recomputed the first one's runs."""
    out = tmp_path / "out"
    out.mkdir()
    store_path = out / "results.sqlite"
    with store_lock(store_path):
        with pytest.raises(StoreBusy):
            run_sweep(car, SweepRequest(["tlqr"], [0.2], 1), store_path, InlineExecutor(),
                      progress=False)
        status = main(["sweep", "--scenario", "car", "--algorithms", "tlqr", "--epsilons",
                       "0.2", "--runs", "1", "--out", str(out), "--workers", "0"])
    err = capsys.readouterr().err
    assert status == 4
    assert f"is being written by another sweep (pid {os.getpid()})" in err
    assert not store_path.exists()
    # the lock goes with its holder: now the same command runs
    assert main(["sweep", "--scenario", "car", "--algorithms", "tlqr", "--epsilons", "0.2",
                 "--runs", "1", "--out", str(out), "--workers", "0", "--no-figures",
                 "--no-progress"]) == 0
