"""Worker start-up paid once: a fork server that has imported Drake and built the sweep's loops.

A spawned worker imports Drake, parses the scenario, solves its nominal and
builds its programs and Diagrams before its first run; with two workers on
two cores both pay it at once, which made a short sweep slower on two
workers than on one. A local pool with the 'forkserver' start method instead
forks its workers from one server process, and multiprocessing imports the
server's preload modules once before the first fork. This module is that
preload: at import it runs one run of each kind the sweep holds (one per
algorithm and overrides), so the server's caches hold the built scenario,
planners and closed loops, and every worker forked from it starts warm.

What the server runs is handed over in a file named by an environment
variable that is set only while the server starts. The server may start
before that file exists (the sweep command starts it before importing Drake
itself, so both import at once): it imports, then waits for the file, and
leaves if the sweep that started it dies first. Warming up changes no
numbers: a built Diagram reruns with a fresh context per run (tested
bit-identical against a fresh worker).
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import pickle
import sys
import time
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

#: Names the file of (sources, specs) the fork server runs at start.
ENVIRONMENT = "TLQR_DRAKE_WARM_START"
#: The process id of the sweep that started the server (it alone writes the plan).
PARENT_ENVIRONMENT = "TLQR_DRAKE_WARM_START_PARENT"
#: RunSpec fields that differ between runs of one built closed loop.
PER_RUN_FIELDS = ("epsilon", "run", "seed")


def warm_up_specs(specs: Iterable[Any]) -> list[Any]:
    """The first spec of each kind: one per distinct value of the fields a Diagram is built for."""
    kinds: dict[tuple, Any] = {}
    for spec in specs:
        kind = tuple((f.name, getattr(spec, f.name)) for f in dataclasses.fields(spec)
                     if f.name not in PER_RUN_FIELDS)
        kinds.setdefault(kind, spec)
    return list(kinds.values())


def write_plan(path: Path, sources: Mapping[str, Any], specs: Sequence[Any]) -> None:
    """Store what the server runs at start: the worker's run of each spec, on its
    variant (``sources``: variant hash -> ScenarioSource). Written beside, then
    renamed: a server waiting for the file never reads half of it."""
    partial = Path(f"{path}.partial")
    with open(partial, "wb") as out:
        pickle.dump((dict(sources), list(specs)), out)
    os.replace(partial, path)


#: How often a server waiting for its plan looks for it, seconds.
PLAN_POLL_S = 0.005


def wait_for_plan(path: Path, parent_pid: int) -> bool:
    """Wait until the plan file exists; False if the parent died first (the server
    then leaves: nobody will write it)."""
    while not path.exists():
        if os.getppid() != parent_pid:
            return False
        time.sleep(PLAN_POLL_S)
    return True


def run_plan(path: Path) -> int:
    """Run a stored plan here (results are dropped); returns how many runs it made."""
    from tlqr_drake.core.solver_options import stdout_silenced
    from tlqr_drake.montecarlo.worker import run_task

    with open(path, "rb") as stored:
        sources, specs = pickle.load(stored)
    with stdout_silenced():
        for spec in specs:
            run_task(sources[spec.variant], spec)
    return len(specs)


#: Errors of a worker forked for a pool that no longer exists: the sweep was
#: interrupted while the pool was starting, and the pool's semaphores and pipes
#: are gone before the worker reads its process object.
ORPHAN_ERRORS = (FileNotFoundError, EOFError, ConnectionError)


def _quiet_orphan_workers(kind, value, traceback) -> None:
    """The fork server's excepthook: a worker that finds its pool gone while it
    starts exits without a traceback (the interrupted sweep says so in one line);
    any other error is printed as usual."""
    frames, entry = [], traceback
    while entry is not None:
        frames.append(entry.tb_frame.f_code)
        entry = entry.tb_next
    starting = any(code.co_name == "_main" and code.co_filename.endswith("spawn.py")
                   for code in frames)
    if not (issubclass(kind, ORPHAN_ERRORS) and starting):
        sys.__excepthook__(kind, value, traceback)


def _exit_without_teardown() -> None:
    """The fork server's exit: leave at once, skipping the rest of the teardown.

    Registered after the modules' own exit handlers, it runs before them and
    they never run. The server stops when the pool shuts down; tearing down
    an interpreter that holds Drake and the warm-up's planners and Diagrams
    took 0.5 s on the car, which every sweep waited for. Nothing of the
    server's needs finalizing (its workers are separate processes and exit
    on their own).
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _warm_up_from_environment() -> None:
    path = os.environ.pop(ENVIRONMENT, None)   # the workers forked from here do not inherit it
    parent = os.environ.pop(PARENT_ENVIRONMENT, None)
    if not path:
        return
    sys.excepthook = _quiet_orphan_workers  # this process is the fork server
    atexit.register(_exit_without_teardown)
    if not wait_for_plan(Path(path), int(parent) if parent else os.getppid()):
        os._exit(0)
    try:
        run_plan(Path(path))
    except Exception as error:  # noqa: BLE001 - workers then build for themselves
        print(f"tlqr-drake: fork server warm-up skipped ({type(error).__name__}: {error})",
              file=sys.stderr)


_warm_up_from_environment()
