"""Process helpers for the fault tests: children of a process, alive or not (Linux /proc)."""

import os
import sqlite3
import time
from pathlib import Path


def children(pid: int) -> list[int]:
    """Direct children of ``pid``."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def pool_workers(pid: int) -> list[int]:
    """The live worker processes of the sweep ``pid``: its children or, under the fork
    server (whose workers it forks), the fork server's; never the fork server itself nor
    the resource tracker, which run no runs."""
    found = []
    for child in children(pid):
        if not alive(child) or b"multiprocessing.resource_tracker import" in _cmdline(child):
            continue
        forked = [c for c in children(child) if alive(c)]
        found.extend(forked if b"multiprocessing.forkserver import" in _cmdline(child) else [child])
    return found


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def alive(pid: int) -> bool:
    """Running (a zombie waiting for a reaper counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def stored_runs(path: Path) -> list[tuple]:
    """(algorithm, epsilon, run, status, J, finished_at) of every stored run."""
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
            return db.execute("SELECT algorithm, epsilon, run, status, J, finished_at "
                              "FROM runs ORDER BY id").fetchall()
    except sqlite3.Error:
        return []


def wait_for(condition, timeout_s: float, poll_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(poll_s)
    return condition()


def kill(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass
