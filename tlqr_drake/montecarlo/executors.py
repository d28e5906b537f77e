"""Where runs execute: in-process, a local process pool, or a Dask cluster.

The sweep only sees a ``concurrent.futures.Executor``; this module makes one.
Local pools use the 'forkserver' start method by default: workers are forked
from a fresh server process, never from the parent (which has imported Drake
and may hold solver threads), and the server has imported Drake and built the
sweep's closed loops once before the first fork (``warm_start``), so no
worker pays that start-up again. 'spawn' starts each worker from nothing.

Executors made here also tell the sweep how many runs to keep in flight
(``capacity``, ``prefetch``) and how to survive their faults (``recover``,
``is_culprit``): a process pool whose worker died is replaced by a fresh
one, a Dask client that lost its scheduler is reported as gone, and a task
Dask gave up on after it killed several workers is named as the culprit.
"""

from __future__ import annotations

import atexit
import concurrent.futures
import concurrent.futures.process
import contextlib
import math
import multiprocessing
import multiprocessing.connection
import multiprocessing.forkserver
import multiprocessing.resource_tracker
import os
import signal
import sys
import tempfile
import threading
import weakref
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from tlqr_drake.montecarlo import warm_start

START_METHODS = ("forkserver", "spawn", "fork")
#: What the fork server imports before its first fork.
FORKSERVER_PRELOAD = ("tlqr_drake.montecarlo.worker", "tlqr_drake.montecarlo.warm_start")
#: Exit status of a worker that noticed its parent is gone.
ORPHAN_EXIT_STATUS = 70
#: How long a pool's shutdown waits for each idle worker before killing it.
SHUTDOWN_GRACE_S = 10.0


class SchedulerUnreachable(ConnectionError):
    """The Dask scheduler given by --scheduler did not answer in time."""


#: Dask address schemes whose addresses are HOST:PORT.
_HOST_PORT_SCHEMES = ("tcp", "tls", "ws", "wss")


def check_scheduler_address(address: str) -> None:
    """Refuse an address Dask would spend the whole timeout on (no port, bad port).

    Raises:
        SchedulerUnreachable: naming the address and the expected form.
    """
    scheme, _, rest = address.rpartition("://")
    if scheme and scheme not in _HOST_PORT_SCHEMES:
        # inproc:// and ucx:// would fail inside Client(), whose __del__ then prints
        # a traceback after our one line.
        raise SchedulerUnreachable(
            f"--scheduler {address}: scheme {scheme!r} is not supported; expected "
            f"{' or '.join(s + '://HOST:PORT' for s in _HOST_PORT_SCHEMES)}")
    host, _, port = rest.rpartition(":")
    if (scheme or "tcp") in _HOST_PORT_SCHEMES and not (
            host and port.isdigit() and 0 < int(port) < 65536):
        raise SchedulerUnreachable(
            f"--scheduler {address}: not a scheduler address; expected "
            "tcp://HOST:PORT (or HOST:PORT)")


def future_error(future: concurrent.futures.Future) -> BaseException | None:
    """The exception a finished future holds (a CancelledError if cancelled)."""
    if future.cancelled():
        return concurrent.futures.CancelledError()
    return future.exception()


def _worker_initializer() -> None:
    """Run in every local worker: ignore Ctrl-C, exit with the parent, keep stdout quiet.

    Ctrl-C reaches every process of the terminal's group; a worker importing
    Drake would print a KeyboardInterrupt traceback. Workers ignore it; the
    parent stops the sweep (one line, status 130) and shuts the pool down.

    A worker whose parent was SIGKILLed would otherwise live on (ppid 1,
    ~125 MB each, and the resource tracker with it). The parent's sentinel
    becomes readable when it dies; a daemon thread waits on it and exits.
    Solvers write progress to file descriptor 1 from C and Fortran; workers
    send it to /dev/null so that it never reaches the sweep's terminal.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None and parent.sentinel is not None:
        sentinel = parent.sentinel

        def watch() -> None:
            multiprocessing.connection.wait([sentinel])
            os._exit(ORPHAN_EXIT_STATUS)
    else:
        parent_pid = os.getppid()

        def watch() -> None:
            while os.getppid() == parent_pid:
                threading.Event().wait(0.5)
            os._exit(ORPHAN_EXIT_STATUS)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
    with open(os.devnull, "wb") as null:
        os.dup2(null.fileno(), 1)


@contextlib.contextmanager
def _children_ignore_interrupts() -> Iterator[None]:
    """Processes started inside ignore SIGINT (an ignored signal survives fork and exec).

    Workers so started ignore Ctrl-C from their first instruction (before the
    initializer, while they import); the fork server, started so, gives its
    forked workers the same. The parent ignores it only while it starts them,
    with SIGINT blocked meanwhile: Linux keeps a blocked signal pending even
    where it is ignored, so a Ctrl-C in that moment reaches the parent's own
    handler once it is back, instead of being lost (the sweep command starts
    its fork server in its first tenth of a second). The children inherit the
    block too, which for a signal they ignore changes nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # The resource tracker unblocks SIGINT after starting (inside the window that
    # would drop a pending Ctrl-C): start it first, outside.
    multiprocessing.resource_tracker.ensure_running()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _quiet_resource_tracker() -> None:
    """The resource tracker, started with the first pool, inherits this -W filter.

    When the parent is SIGKILLed, the tracker unlinks the pool's semaphores
    (that is its job) and warns "There appear to be N leaked semaphore
    objects" on the terminal; the clean-up is right and the warning noise.
    """
    rule = "ignore:resource_tracker:UserWarning"
    if rule not in sys.warnoptions:
        sys.warnoptions.append(rule)


def _died_first(processes: dict, manager: threading.Thread | None) -> dict[int, int]:
    """{pid: exit status} of the processes that died on their own (not the pool's SIGTERM).

    A broken pool's manager thread reaps every worker itself. It is waited on
    first: a second thread reaping the same child at the same moment gets no
    exit status (waitpid's ECHILD), and the dead worker would go unnamed.
    """
    if manager is not None:
        manager.join(timeout=SHUTDOWN_GRACE_S)
    for process in processes.values():
        process.join(timeout=SHUTDOWN_GRACE_S)
    return {pid: process.exitcode for pid, process in processes.items()
            if process.exitcode not in (None, 0, -signal.SIGTERM)}


class RestartingProcessPool(concurrent.futures.Executor):
    """A local process pool that a dead worker does not end.

    When one worker dies, ``ProcessPoolExecutor`` fails every pending future
    with ``BrokenProcessPool`` and refuses new work; ``recover`` replaces it
    with a fresh pool (once per breakage, however many futures report it).

    Args:
        workers: worker processes, >= 1.
        context: the multiprocessing context (start method).
    """

    def __init__(self, workers: int, context: multiprocessing.context.BaseContext) -> None:
        self.capacity = workers
        #: runs the sweep queues beyond the busy workers (one behind each)
        self.prefetch = workers
        self.restarts = 0
        self._context = context
        self._lock = threading.Lock()
        self._generation = 0
        self._generation_of: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._plan: Path | None = None
        self._died: dict[int, dict[int, int]] = {}
        _quiet_resource_tracker()
        self._pool = self._new_pool()

    def _new_pool(self) -> concurrent.futures.ProcessPoolExecutor:
        return concurrent.futures.ProcessPoolExecutor(
            max_workers=self.capacity, mp_context=self._context,
            initializer=_worker_initializer)

    def prepare(self, sources: Mapping[str, Any], specs: Sequence[Any]) -> None:
        """Before the first submit: hand the fork server these runs to warm up on
        (``sources``: the runs' variants by hash), starting it if none waits.

        The server runs one spec of each kind (``warm_start.warm_up_specs``)
        with its output silenced; workers forked later find everything built.
        Other start methods have no server: nothing to do.
        """
        global _waiting_plan
        if self._context.get_start_method() != "forkserver":
            return
        if self._plan is not None:   # prepared before: that server is stopped for this one
            remove_plan(self._plan)
        self._plan = start_server()
        warm_start.write_plan(self._plan, sources, warm_start.warm_up_specs(specs))
        _waiting_plan = None   # the server now holds this pool's runs

    def submit(self, fn: Callable, /, *args, **kwargs) -> concurrent.futures.Future:
        spawns = self._context.get_start_method() != "forkserver"  # its server ignores it
        if not spawns and _waiting_plan is not None:
            self.prepare({}, [])   # no runs to warm up on: the waiting server forks cold
        with self._lock, (_children_ignore_interrupts() if spawns else contextlib.nullcontext()):
            try:
                future = self._pool.submit(fn, *args, **kwargs)
            except concurrent.futures.process.BrokenProcessPool:
                # A worker died after the last result was read: the futures it broke
                # are still to be settled, but the pool already refuses new work.
                self._replace_pool()
                future = self._pool.submit(fn, *args, **kwargs)
            self._generation_of[future] = self._generation
        return future

    def recover(self, future: concurrent.futures.Future) -> bool:
        """Replace the pool if ``future`` failed because it broke; True if usable."""
        if not isinstance(future_error(future), concurrent.futures.process.BrokenProcessPool):
            return False
        with self._lock:
            if self._generation_of.get(future) == self._generation:
                self._replace_pool()
        return True

    def _replace_pool(self) -> None:
        """A fresh pool for a broken one, noting who died (the caller holds the lock)."""
        processes = dict(self._pool._processes or {})
        manager = self._pool._executor_manager_thread   # shutdown() forgets it
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._died[self._generation] = _died_first(processes, manager)
        self._pool = self._new_pool()
        self._generation += 1
        self.restarts += 1

    def died(self, future: concurrent.futures.Future) -> dict[int, int]:
        """{pid: exit status} of the workers whose death broke ``future``'s pool.

        The pool SIGTERMs its other workers when one dies; those are not listed.
        """
        return self._died.get(self._generation_of.get(future, -1), {})

    def is_culprit(self, future: concurrent.futures.Future) -> bool:
        """True if the run's own task raised; a broken pool does not say which
        run killed it (the sweep asks ``died`` and charges the run the dead worker held)."""
        return not isinstance(future_error(future), concurrent.futures.process.BrokenProcessPool)

    def stop_workers(self) -> None:
        """SIGKILL the current pool's workers (a run past --run-timeout, a worker
        stopped with SIGSTOP, which SIGKILL still ends); their futures then fail
        with BrokenProcessPool and ``recover`` replaces the pool."""
        with self._lock:
            for process in list((self._pool._processes or {}).values()):
                process.kill()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Shut down; a worker that does not exit (stopped, hung) is killed, not waited on."""
        processes = list((self._pool._processes or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=cancel_futures)
        for process in processes:
            process.join(timeout=SHUTDOWN_GRACE_S if wait else 0)
            if process.is_alive():
                process.kill()
                process.join()
        if self._plan is not None:
            _stop_forkserver()
            remove_plan(self._plan)
            self._plan = None


def _stop_forkserver() -> None:
    """Stop this process's fork server, if one runs (the next pool starts its own)."""
    stop = getattr(multiprocessing.forkserver._forkserver, "_stop", None)
    if stop is not None:
        stop()


#: The plan file the fork server started by ``start_server`` waits for, until a
#: pool's ``prepare`` writes it; None when no server waits.
_waiting_plan: Path | None = None


def start_server() -> Path:
    """Start the local pools' fork server, unless one already waits; returns the plan
    file it waits for.

    The server imports Drake and the package (``FORKSERVER_PRELOAD``, 0.7-0.9 s
    here), then waits until a pool's ``prepare`` writes its runs to the plan,
    warms up on them, and only then forks workers. The sweep command starts it
    before its own imports, so the two processes import side by side; a pool
    starts it when it prepares. ``stop_waiting_server`` (also run at exit)
    stops one whose runs never came.
    """
    global _waiting_plan
    if _waiting_plan is not None:
        return _waiting_plan
    _quiet_resource_tracker()   # the server starts the tracker, which inherits the filter
    _stop_forkserver()  # one started earlier in this process knows other runs
    # In a folder only this user can write to: the server unpickles what appears there.
    plan = Path(tempfile.mkdtemp(prefix="tlqr-drake-warm-")) / "plan.pickle"
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(FORKSERVER_PRELOAD))
    # The server reads the variable once, when it starts; OpenMP (Ipopt's
    # linear solver) with one thread keeps the forked workers safe.
    saved = {key: os.environ.get(key) for key in (
        warm_start.ENVIRONMENT, warm_start.PARENT_ENVIRONMENT, "OMP_NUM_THREADS")}
    os.environ[warm_start.ENVIRONMENT] = str(plan)
    os.environ[warm_start.PARENT_ENVIRONMENT] = str(os.getpid())
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    # Noted first: a Ctrl-C held while the server starts is raised as the window
    # closes, and stop_waiting_server must still find the server.
    _waiting_plan = plan
    try:
        with _children_ignore_interrupts():   # the server and the workers it forks
            multiprocessing.forkserver.ensure_running()
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    return plan


def stop_waiting_server() -> None:
    """Stop a fork server that still waits for its runs (none came: nothing to run,
    bad input, another executor); a no-op otherwise.

    It is killed, not asked to stop: it listens for that only once it has its
    plan, and it has forked nothing yet.
    """
    global _waiting_plan
    if _waiting_plan is None:
        return
    plan, _waiting_plan = _waiting_plan, None
    pid = getattr(multiprocessing.forkserver._forkserver, "_forkserver_pid", None)
    if pid is not None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    _stop_forkserver()
    remove_plan(plan)


def remove_plan(plan: Path) -> None:
    """Delete a plan file and the private folder ``start_server`` made for it."""
    for path in (plan, Path(f"{plan}.partial")):
        path.unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        plan.parent.rmdir()


atexit.register(stop_waiting_server)


class InlineExecutor(concurrent.futures.Executor):
    """Runs each task at submit time in this process (``--workers 0``).

    For debuggers and profilers, and for tests that replace the simulation
    in-process; results are the same as a pool's. One run at a time, so each
    is stored as it ends (an interrupted sweep keeps what it finished).
    """

    capacity = 1

    def submit(self, fn: Callable, /, *args, **kwargs) -> concurrent.futures.Future:
        future: concurrent.futures.Future = concurrent.futures.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # noqa: BLE001 - handed to the caller
            future.set_exception(error)
        return future


def default_workers() -> int:
    """One worker per core (what ``--workers`` defaults to)."""
    return os.cpu_count() or 1


@contextlib.contextmanager
def make_executor(
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    start_method: str = "forkserver",
    scheduler_timeout_s: float = 5.0,
) -> Iterator[tuple[concurrent.futures.Executor, str]]:
    """Yield an executor and a one-line description of it; shut it down after.

    Args:
        workers: local worker processes; 0 runs in this process; None means
            one per core. Ignored when ``scheduler`` is given.
        scheduler: a Dask scheduler address such as ``tcp://host:8786``.
        start_method: multiprocessing start method of the local pool.
        scheduler_timeout_s: how long to wait for the scheduler, seconds.

    Raises:
        SchedulerUnreachable: the scheduler did not answer in time.
        ValueError: bad worker count or start method.
    """
    if scheduler or workers == 0 or start_method != "forkserver":
        stop_waiting_server()   # a server started ahead (the sweep command) has no use here
    if scheduler:
        check_scheduler_address(scheduler)
        if not (isinstance(scheduler_timeout_s, (int, float))
                and 0 < scheduler_timeout_s < math.inf):
            raise ValueError(f"--scheduler-timeout: must be > 0 seconds and finite "
                             f"(got {scheduler_timeout_s})")
        with _dask_executor(scheduler, scheduler_timeout_s) as pair:
            yield pair
        return
    workers = default_workers() if workers is None else workers
    if workers < 0:
        raise ValueError(f"workers must be >= 0 (got {workers})")
    if workers == 0:
        yield InlineExecutor(), "in-process (no workers)"
        return
    if start_method not in START_METHODS:
        raise ValueError(f"start method must be one of {START_METHODS}")
    context = multiprocessing.get_context(start_method)
    pool = RestartingProcessPool(workers, context)
    try:
        yield pool, f"process pool, {workers} worker(s), {start_method}"
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        stop_waiting_server()   # started ahead for runs that never came


class DaskExecutor(concurrent.futures.Executor):
    """A Dask client's executor with the sweep's fault protocol.

    Dask reschedules the tasks of a lost worker itself; a task that took
    ``distributed.scheduler.allowed-failures`` workers down with it comes back
    as ``KilledWorker`` (the culprit). A lost scheduler cancels every future;
    there is nothing to resubmit to, so ``recover`` says no.
    """

    def __init__(self, client) -> None:
        self._client = client
        self._executor = client.get_executor(pure=False)
        self.capacity = max(1, sum(client.nthreads().values()))
        self.prefetch = self.capacity  # one queued behind each thread hides the round trip

    def submit(self, fn: Callable, /, *args, **kwargs) -> concurrent.futures.Future:
        return self._executor.submit(fn, *args, **kwargs)

    def recover(self, future: concurrent.futures.Future) -> bool:
        """Usable again unless the client lost its scheduler (futures cancelled)."""
        return self._client.status == "running" and not future.cancelled()

    def is_culprit(self, future: concurrent.futures.Future) -> bool:
        """The task took workers down on every try, or its own code raised."""
        error = future_error(future)
        return error is not None and not isinstance(
            error, (concurrent.futures.CancelledError, OSError, TimeoutError))

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._executor.shutdown(wait=wait)


@contextlib.contextmanager
def _dask_executor(address: str, timeout_s: float):
    from distributed import Client

    try:
        client = Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise SchedulerUnreachable(
            f"--scheduler {address}: no Dask scheduler answered within "
            f"{timeout_s:g} s ({type(error).__name__}: {error})") from None
    except (ValueError, TypeError) as error:
        raise SchedulerUnreachable(
            f"--scheduler {address}: not a scheduler address such as "
            f"tcp://HOST:PORT ({' '.join(str(error).split())})") from None
    try:
        executor = DaskExecutor(client)
        yield executor, f"Dask scheduler {address}, {executor.capacity} worker thread(s)"
    finally:
        client.close()
