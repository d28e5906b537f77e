"""Tasks for the fault-injection tests: the real run, with a worker that dies.

They run in spawned pool workers, so they must be importable top-level
functions; what to kill is told through environment variables, which the
workers inherit. A worker dies by SIGKILL, as under the OOM killer.
"""

import os
import signal
import time
from pathlib import Path

from tlqr_drake.montecarlo.worker import run_task

#: "algorithm:epsilon:run" of the run whose worker dies.
VICTIM = "TLQR_FAULT_VICTIM"
#: A folder: the worker dies only on the first try (a marker file remembers it).
ONCE_DIR = "TLQR_FAULT_ONCE_DIR"


def _is_victim(spec) -> bool:
    return os.environ.get(VICTIM) == f"{spec.algorithm}:{spec.epsilon:g}:{spec.run}"


def _first_try(name: str) -> bool:
    """True once per marker name in ONCE_DIR (the first try of the victim run)."""
    try:
        (Path(os.environ[ONCE_DIR]) / name).touch(exist_ok=False)
    except FileExistsError:
        return False
    return True


def die_once(source, spec):
    """The victim's worker is SIGKILLed on its first try; every other try runs."""
    if _is_victim(spec) and _first_try("died"):
        os.kill(os.getpid(), signal.SIGKILL)
    return run_task(source, spec)


def die_always(source, spec):
    """The victim's worker is SIGKILLed on every try."""
    if _is_victim(spec):
        os.kill(os.getpid(), signal.SIGKILL)
    return run_task(source, spec)


def stop_once(source, spec):
    """The victim's worker stops itself (SIGSTOP) on its first try: only a time limit
    ends it. Later tries run."""
    if _is_victim(spec) and _first_try("stopped"):
        os.kill(os.getpid(), signal.SIGSTOP)
    return run_task(source, spec)


def stop_always(source, spec):
    """The victim's worker stops itself (SIGSTOP) on every try."""
    if _is_victim(spec):
        os.kill(os.getpid(), signal.SIGSTOP)
    return run_task(source, spec)


def die_on_every_run(source, spec):
    """Every worker is SIGKILLed by every run: a broken installation, not a bad run."""
    os.kill(os.getpid(), signal.SIGKILL)


def kill_own_worker():
    """SIGKILL the worker that runs this (an executor-level fault)."""
    os.kill(os.getpid(), signal.SIGKILL)


#: "algorithm:epsilon:run,..." of runs that first sleep SLOW_S seconds (a slow solve).
SLOW = "TLQR_FAULT_SLOW"
SLOW_S = 1.2


def slow_runs(source, spec):
    """The runs named in SLOW take SLOW_S seconds longer; every run is the real one."""
    if f"{spec.algorithm}:{spec.epsilon:g}:{spec.run}" in os.environ.get(SLOW, "").split(","):
        time.sleep(SLOW_S)
    return run_task(source, spec)
