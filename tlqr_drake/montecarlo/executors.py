"""Where runs execute: in-process, a local process pool, or a Dask cluster.

The sweep only sees a ``concurrent.futures.Executor``; this module makes one.
Local pools use the 'spawn' start method by default: the parent has imported
Drake (and may hold solver threads), and forking such a process is not
something Drake promises to survive.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
from typing import Callable, Iterator

START_METHODS = ("spawn", "forkserver", "fork")


class SchedulerUnreachable(ConnectionError):
    """The Dask scheduler given by --scheduler did not answer in time."""


class InlineExecutor(concurrent.futures.Executor):
    """Runs each task at submit time in this process (``--workers 0``).

    For debuggers and profilers, and for tests that replace the simulation
    in-process; results are the same as a pool's.
    """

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
    start_method: str = "spawn",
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
    if scheduler:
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
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context)
    try:
        yield pool, f"process pool, {workers} worker(s), {start_method}"
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def _dask_executor(address: str, timeout_s: float):
    from distributed import Client

    try:
        client = Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise SchedulerUnreachable(
            f"--scheduler {address}: no Dask scheduler answered within "
            f"{timeout_s:g} s ({type(error).__name__}: {error})") from None
    try:
        threads = sum(client.nthreads().values())
        yield (client.get_executor(pure=False),
               f"Dask scheduler {address}, {threads} worker thread(s)")
    finally:
        client.close()
