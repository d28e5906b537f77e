"""A sweep killed with SIGKILL mid-way resumes: every run once, finished ones untouched."""

import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

COMMAND = [sys.executable, "-m", "tlqr_drake.cli.sweep", "sweep", "--scenario", "car",
           "--algorithms", "tlqr,tlqr2", "--epsilons", "0.3,0.6", "--runs", "6",
           "--workers", "2", "--no-figures", "--no-progress"]
TOTAL = 2 * 2 * 6


def _rows(path):
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
        return db.execute(
            "SELECT id, algorithm, epsilon, run, seed, J, cost_ratio, replans, finished_at, "
            "status FROM runs ORDER BY id").fetchall()


def _count(path):
    try:
        return len(_rows(path))
    except sqlite3.Error:
        return 0


@pytest.mark.slow      # a subprocess sweep with a pool: about 15 s
def test_sigkill_then_rerun_completes_with_every_run_exactly_once(tmp_path):
    out = tmp_path / "out"
    store = out / "results.sqlite"
    process = subprocess.Popen([*COMMAND, "--out", str(out)], start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    try:
        while _count(store) < 4 and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert process.poll() is None, process.stderr.read().decode()
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the sweep and its pool: our own group
        process.wait()
    before = _rows(store)
    assert 4 <= len(before) < TOTAL

    rerun = subprocess.run([*COMMAND, "--out", str(out)], capture_output=True, text=True,
                           timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    after = _rows(store)
    assert len(after) == TOTAL
    keys = [row[1:4] for row in after]
    assert len(set(keys)) == TOTAL
    assert {row[9] for row in after} == {"ok"}
    assert after[:len(before)] == before          # same ids, same numbers, same timestamps
    assert f"{TOTAL - len(before)} run(s) done, {len(before)} already stored" in rerun.stderr
