"""A Monte Carlo sweep: plan the grid, skip what is stored, run the rest.

The parent process is the only one that touches the results file: workers
return a RunRecord and the parent commits it as soon as its future completes.
That is what makes a sweep resumable after SIGKILL (every commit is a whole
run) and independent of the executor (workers never see the store).

A run is stored 'failed' when its own computation raised, or when the
worker process holding it died on each of HELD_LOSSES tries. Each worker
notes which run it holds (a file named by its pid, removed when the run
ends), and the pool reports which worker died (not the ones it stopped
because of that death): a run whose own worker lived is retried and never
charged, however often the pool breaks around it. A death that holds no run
(a worker killed while starting or idle) charges nobody. An executor that
cannot be recovered (a lost Dask scheduler) stops the sweep with
ExecutorLost; what finished is stored and a rerun resumes.
"""

from __future__ import annotations

import collections
import contextlib
import concurrent.futures
import dataclasses
import hashlib
import importlib.metadata
import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from tqdm import tqdm

from tlqr_drake.core.robot_description import describe
from tlqr_drake.core.size_limits import SizeLimits
from tlqr_drake.montecarlo.executors import future_error
from tlqr_drake.montecarlo.grid import Axis, Grid, RunSpec, build_grid, canonical
from tlqr_drake.montecarlo.store import Manifest, ResultsStore, RunRecord, store_lock
from tlqr_drake.montecarlo.worker import ScenarioSource, run_task

RESULTS_FILE = "results.sqlite"
#: Deaths of the worker that held a run, before the run is stored failed.
HELD_LOSSES = 3
#: Tries of a run that ran past ``--run-timeout``, before it is stored failed.
TIMEOUT_TRIES = 2
#: How often (s) the sweep looks for the start of a queued run while a time limit is set.
START_POLL_S = 0.25


class ExecutorLost(RuntimeError):
    """The executor failed and cannot be used again; finished runs are stored."""


@dataclass(frozen=True)
class SweepRequest:
    """What the user asked for: algorithms x epsilons x runs over the study's axes.

    Args:
        algorithms: registry names, e.g. ("tlqr", "tlqr2", "mpc", "mpc-sh").
        epsilons: noise levels, >= 0.
        runs: Monte Carlo runs per (variant, algorithm, epsilon).
        base_seed: the seed every run's seed derives from.
        axes: scenario fields and their values (``Axis("trigger.threshold",
            (0.02, 0.05))``); the variants are their product. None: the
            scenario alone.
        max_runs: refuse a grid with more runs (``--limit runs=N``).
        limits: size limits every variant is checked against.
    """

    algorithms: Sequence[str]
    epsilons: Sequence[float]
    runs: int
    base_seed: int = 0
    axes: Sequence[Axis] = ()
    max_runs: int | None = SizeLimits().runs
    limits: SizeLimits | None = None

    def check(self, scenario: Any) -> None:
        """One error naming the field unless every run of the grid can be made."""
        self.grid(scenario)

    def grid(self, scenario: Any) -> Grid:
        """Every run of the sweep and its variants (``build_grid``)."""
        return build_grid(scenario, algorithms=self.algorithms, epsilons=self.epsilons,
                          runs=self.runs, base_seed=self.base_seed, axes=self.axes,
                          max_runs=self.max_runs, limits=self.limits)


@dataclass
class SweepOutcome:
    """What a sweep did: how many runs it found stored, ran, and how they ended."""

    total: int
    skipped: int
    statuses: collections.Counter = field(default_factory=collections.Counter)
    wall_time_s: float = 0.0
    executor: str = ""
    #: stored runs that other code made (a resumed sweep mixes them in)
    reused_from_other_code: int = 0
    #: runs lost with their worker and submitted again
    retried: int = 0
    #: seconds from the sweep's start to its first stored run (the workers'
    #: start-up and one run); None when it stored none
    first_result_s: float | None = None

    @property
    def completed(self) -> int:
        return sum(self.statuses.values())


def build_manifest(scenario: Any, request: SweepRequest, command: str) -> Manifest:
    """The manifest stored with a sweep (scenario, versions, solvers, seeds, grid)."""
    solvers = scenario.solvers
    solver_options = (dataclasses.asdict(solvers) if dataclasses.is_dataclass(solvers)
                      else {"repr": repr(solvers)})
    grid = {
        "algorithms": list(request.algorithms),
        "epsilons": [canonical(e) for e in request.epsilons],
        "runs": request.runs,
        "num_agents": int(scenario.num_agents),
        "horizon": int(scenario.horizon),
        "axes": [axis.as_dict() for axis in request.axes],
        "default_trigger": scenario.trigger.rule,
        "default_trigger_scope": scenario.trigger.scope,
        "seed_rule": "SeedSequence([base_seed, round(epsilon*1e6), run]) -> uint32",
    }
    return Manifest(
        scenario_name=scenario.name, scenario_hash=scenario.hash,
        scenario_text=scenario.text,
        default_threshold=float(scenario.trigger.threshold),
        default_control_horizon=int(scenario.control_horizon),
        package_version=_version("tlqr-drake"), drake_version=_version("drake"),
        solver_options=solver_options, base_seed=request.base_seed, grid=grid,
        command=command, code_digest=code_digest(), robot=describe(scenario.model))


def code_digest() -> str:
    """sha256 over the package's Python sources (every module under tlqr_drake/).

    Recorded with every sweep, so that resuming a sweep with changed code is
    noticed instead of silently mixing runs of two versions.
    """
    package_root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(package_root.rglob("*.py")):
        digest.update(path.relative_to(package_root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def check_resumable(scenario: Any, request: SweepRequest, store_path: Path | str) -> None:
    """Refuse, reading only, a store of another scenario or base seed.

    Raises:
        StoreConflict: naming what the store holds and how to go on.
        StoreError: the file is not a store of this program.
    """
    if Path(store_path).exists():
        with ResultsStore(store_path, readonly=True) as store:
            store.check_compatible(scenario.name, scenario.hash, request.base_seed)


def run_sweep(
    scenario: Any,
    request: SweepRequest,
    store_path: Path | str,
    executor: concurrent.futures.Executor,
    *,
    command: str = "",
    executor_description: str = "",
    progress: bool = True,
    retry_failed: bool = False,
    lock: bool = True,
    task: Callable[[ScenarioSource, RunSpec], RunRecord] = run_task,
    run_timeout_s: float | None = None,
    while_workers_start: Callable[[], None] | None = None,
) -> SweepOutcome:
    """Run every run of ``request`` not yet in the store, storing each as it ends.

    Holds the store's lock throughout, so a second sweep on the same store
    is refused (StoreBusy) instead of recomputing this one's runs.

    Args:
        scenario: a loaded Scenario (its text and hash travel to the workers).
        request: the grid.
        store_path: the SQLite results file (created when absent).
        executor: where runs execute (see ``tlqr_drake.montecarlo.executors``).
        command: the command line, recorded in the manifest.
        executor_description: recorded in the outcome, for the summary line.
        progress: show a tqdm bar with an ETA on stderr.
        retry_failed: rerun runs stored as 'failed' instead of skipping them.
        lock: take the store's lock (False: the caller holds it).
        task: what a worker runs for one run, given the run's variant (a
            ScenarioSource) and its spec: a picklable top-level function (the
            fault-injection tests wrap ``run_task`` with one that dies).
        run_timeout_s: a run still in flight this long after it was submitted is
            killed with the workers (executors that can stop them: local
            pools), tried once more, then stored failed with the cause; None:
            no limit.
        while_workers_start: called once the executor is preparing its workers
            and before the first run is sent (a local pool's fork server then
            imports Drake and warms up in its own process, about 1.5 s), for the
            caller's own start-up: the CLI imports its figure writers there.

    Raises:
        ExecutorLost: the executor failed for good (finished runs are stored).
        StoreBusy, StoreConflict: see ``store_lock``, ``check_compatible``.
    """
    grid = request.grid(scenario)
    sources = {h: ScenarioSource.from_scenario(v.scenario) for h, v in grid.variants.items()}
    start = time.perf_counter()
    with (store_lock(store_path) if lock else contextlib.nullcontext()), \
            ResultsStore(store_path) as store:
        store.check_compatible(scenario.name, scenario.hash, request.base_seed)
        manifest = build_manifest(scenario, request, command)
        sweep_id = store.add_manifest(manifest)
        store.add_variants(scenario.hash, [(h, v.scenario.text, v.values)
                                           for h, v in grid.variants.items()])
        if retry_failed:
            store.delete_failed(scenario.hash)
        stored = store.finished_keys(scenario.hash)
        pending = [spec for spec in grid.specs if spec.key not in stored]
        by_code = store.runs_by_code_digest(scenario.hash)
        outcome = SweepOutcome(total=len(grid.specs), skipped=len(grid.specs) - len(pending),
                               executor=executor_description,
                               reused_from_other_code=sum(
                                   n for d, n in by_code.items() if d != manifest.code_digest))
        with tqdm(total=len(pending), unit="run", disable=not progress,
                  desc=f"{scenario.name} sweep", dynamic_ncols=True) as bar:
            def store_record(record: RunRecord) -> None:
                store.add_run(sweep_id, scenario.hash, record)
                if outcome.first_result_s is None:
                    outcome.first_result_s = time.perf_counter() - start
                outcome.statuses[record.status] += 1
                bar.update(1)
                if record.status != "ok":
                    bar.set_postfix(not_ok=outcome.completed - outcome.statuses["ok"])

            prepare = getattr(executor, "prepare", None)  # a pool's warm fork server
            if prepare is not None and pending:
                prepare(sources, pending)
            if while_workers_start is not None:
                while_workers_start()
            with tempfile.TemporaryDirectory(prefix="tlqr-held-") as held:
                _Dispatcher(executor, task, sources, pending, store_record, outcome,
                            run_timeout_s, Path(held)).run()
    outcome.wall_time_s = time.perf_counter() - start
    return outcome


class _Dispatcher:
    """Keeps a bounded number of runs in flight and sorts out lost ones.

    In flight are at most the executor's ``capacity`` (its workers) plus its
    ``prefetch``: a run queued behind each busy worker starts the moment that
    worker's last one ends, instead of after the result came back to this
    process, was stored and the next run was sent (on the car, 1-2 ms of a
    35 ms run, and each worker idle for it). The bound keeps what a broken
    pool loses to the runs running and the few queued behind them.

    A lost worker is charged to the run it held (``HeldRun`` notes it by pid;
    the executor's ``died`` names the dead pids); runs whose workers lived
    are retried uncharged.

    A run in flight longer than ``run_timeout_s`` since it started (a hung
    solver, a worker stopped with SIGSTOP) is stopped with the pool's workers
    (``executor.stop_workers``). It is charged a timeout; the other runs
    stopped with it are not charged anything and go back to the queue. A run
    starts when its worker writes its ``HeldRun`` note; one still queued has
    the limit twice from when it was sent (its worker frees within one limit),
    which bounds the wait even for a worker that hangs between runs.
    """

    def __init__(self, executor: concurrent.futures.Executor, task: Callable,
                 sources: Mapping[str, ScenarioSource], pending: Sequence[RunSpec],
                 store_record, outcome: SweepOutcome, run_timeout_s: float | None = None,
                 held: Path | None = None) -> None:
        self._executor = executor
        self._died = getattr(executor, "died", None)
        self._held = held if self._died is not None else None
        self._task = task if self._held is None else HeldRun(task, str(held))
        self._sources = sources
        self._queue = collections.deque(pending)
        self._store = store_record
        self._outcome = outcome
        capacity = getattr(executor, "capacity", None) or max(1, len(pending))
        self._limit = capacity + getattr(executor, "prefetch", 0)  # runs in flight at most
        self._losses: collections.Counter = collections.Counter()
        #: losses charged to no run since the last finished one (dying start-ups)
        self._uncharged = 0
        self._in_flight: dict[concurrent.futures.Future, tuple[RunSpec, bool]] = {}
        self._completed = 0
        stoppable = getattr(executor, "stop_workers", None) is not None
        self._timeout = run_timeout_s if stoppable else None
        self._submitted: dict[concurrent.futures.Future, float] = {}
        self._timeouts: collections.Counter = collections.Counter()
        self._overdue: set[concurrent.futures.Future] = set()
        self._stopped_by_us: set[concurrent.futures.Future] = set()

    def run(self) -> None:
        try:
            while self._fill():
                done, _ = concurrent.futures.wait(
                    self._in_flight, timeout=self._until_deadline(),
                    return_when=concurrent.futures.FIRST_COMPLETED)
                if not done:
                    self._stop_overdue()
                    continue
                # Results first: a loss that stops the sweep must not discard them.
                for future in sorted(done, key=lambda f: future_error(f) is not None):
                    self._settle(future, self._in_flight.pop(future))
        finally:
            for future in self._in_flight:
                future.cancel()

    def _fill(self) -> bool:
        """Submit what may run now; False when nothing is left at all."""
        while self._queue and len(self._in_flight) < self._limit:
            self._submit(self._queue.popleft())
        return bool(self._in_flight)

    def _submit(self, spec: RunSpec) -> None:
        future = self._executor.submit(self._task, self._sources[spec.variant], spec)
        self._in_flight[future] = spec
        self._submitted[future] = time.monotonic()

    def _until_deadline(self) -> float | None:
        """Seconds until the first run in flight reaches its time limit (None: no limit)."""
        if self._timeout is None or not self._in_flight:
            return None
        deadlines, queued = self._deadlines()
        wait = max(0.0, min(deadlines.values()) - time.monotonic())
        return min(wait, START_POLL_S) if queued else wait  # a queued run may start meanwhile

    def _deadlines(self) -> tuple[dict[concurrent.futures.Future, float], bool]:
        """When each run in flight reaches its limit (time.monotonic): its start plus the
        limit, or, still queued, twice the limit from when it was sent; and whether any
        is still queued."""
        started = HeldRun.started(self._held) if self._held is not None else {}
        offset = time.monotonic() - time.time()  # the notes' clock to the monotonic one
        deadlines, queued = {}, False
        for future, spec in self._in_flight.items():
            start = started.get(tuple(spec.key))
            queued = queued or start is None
            deadlines[future] = (start + offset + self._timeout if start is not None
                                 else self._submitted[future] + 2 * self._timeout)
        return deadlines, queued

    def _stop_overdue(self) -> None:
        """Stop the workers when a run is past its time limit; charge that run only."""
        now = time.monotonic()
        overdue = {f for f, deadline in self._deadlines()[0].items() if now >= deadline}
        if not overdue:
            return
        self._overdue |= overdue
        self._stopped_by_us |= set(self._in_flight)
        self._executor.stop_workers()

    def _settle(self, future: concurrent.futures.Future, spec: RunSpec) -> None:
        self._submitted.pop(future, None)
        error = future_error(future)
        if error is None:
            self._store(future.result())
            self._completed += 1
            self._uncharged = 0
            return
        if future in self._stopped_by_us:
            self._settle_stopped(future, spec)
            return
        cause = _describe(error)
        is_culprit = getattr(self._executor, "is_culprit", None)
        recover = getattr(self._executor, "recover", None)
        if recover is None or (is_culprit is not None and is_culprit(future)):
            self._store(_failed(spec, f"executor: {cause}"))
            return
        if not recover(future):
            raise ExecutorLost(f"the executor was lost ({cause})")
        self._outcome.retried += 1
        status = self._own_worker_died(future, spec)
        self._forget(spec)
        if status is None:   # its worker lived: the pool broke around it
            self._uncharged += 1
            if self._uncharged > 4 * self._limit + 4:
                raise ExecutorLost(f"workers keep dying without finishing a run ({cause})")
            self._queue.appendleft(spec)
            return
        self._losses[spec.key] += 1
        if self._losses[spec.key] < HELD_LOSSES:
            self._queue.appendleft(spec)
            return
        if not self._completed:
            # No run finished at all: the workers, not this run, are broken.
            raise ExecutorLost(f"every worker died before finishing a run ({cause})")
        self._store(_failed(spec, f"executor: the worker running it died on each of "
                                  f"{HELD_LOSSES} tries (exit status {status}): {cause}"))

    def _own_worker_died(self, future: concurrent.futures.Future, spec: RunSpec) -> int | None:
        """The exit status of the worker that held ``spec`` if it died; None if it lived."""
        if self._died is None:
            return None
        for pid, status in self._died(future).items():
            if HeldRun.holding(self._held, pid) == tuple(spec.key):
                return status
        return None

    def _forget(self, spec: RunSpec) -> None:
        """Drop the note a killed worker left for ``spec``: its retry starts afresh."""
        if self._held is not None:
            HeldRun.forget(self._held, tuple(spec.key))

    def _settle_stopped(self, future: concurrent.futures.Future, spec: RunSpec) -> None:
        """A run whose workers this sweep stopped: retried, or failed by its own timeout."""
        self._stopped_by_us.discard(future)
        self._forget(spec)
        recover = getattr(self._executor, "recover", None)
        if recover is not None and not recover(future):
            raise ExecutorLost("the executor was lost after stopping a run past "
                               "--run-timeout")
        self._uncharged = 0
        if future in self._overdue:
            self._overdue.discard(future)
            self._timeouts[spec.key] += 1
            if self._timeouts[spec.key] >= TIMEOUT_TRIES:
                self._store(_failed(spec, f"timeout: still running {self._timeout:g} s after "
                                          f"it started, on each of {TIMEOUT_TRIES} tries "
                                          "(--run-timeout); its worker was killed"))
                return
        self._outcome.retried += 1
        self._queue.appendleft(spec)


class HeldRun:
    """A worker's task that notes, while it runs, which run its process holds.

    The note is ``FOLDER/<pid>.json`` (the run's key), removed when the run
    ends; a worker that dies leaves it behind, and the sweep charges the loss
    to that run only.
    """

    def __init__(self, task: Callable, folder: str) -> None:
        self.task, self.folder = task, folder

    def __call__(self, source: ScenarioSource, spec: RunSpec) -> RunRecord:
        note = Path(self.folder) / f"{os.getpid()}.json"
        note.write_text(json.dumps(list(spec.key)))
        try:
            return self.task(source, spec)
        finally:
            note.unlink(missing_ok=True)

    @staticmethod
    def started(folder: Path) -> dict[tuple, float]:
        """{run key: when its note was written (time.time())} of the runs held now."""
        found = {}
        for note in Path(folder).glob("*.json"):
            try:
                found[tuple(json.loads(note.read_text()))] = note.stat().st_mtime
            except (OSError, ValueError):  # removed or half-written meanwhile
                continue
        return found

    @staticmethod
    def forget(folder: Path, key: tuple) -> None:
        """Remove the notes of dead workers that held the run ``key``."""
        for note in Path(folder).glob("*.json"):
            try:
                if tuple(json.loads(note.read_text())) == key:
                    note.unlink(missing_ok=True)
            except (OSError, ValueError):
                continue

    @staticmethod
    def holding(folder: Path, pid: int) -> tuple | None:
        """The key of the run that process ``pid`` held when it died, if any."""
        try:
            return tuple(json.loads((Path(folder) / f"{pid}.json").read_text()))
        except (OSError, ValueError):
            return None


def _failed(spec: RunSpec, error: str) -> RunRecord:
    return RunRecord(spec=spec, status="failed", metrics={}, series={},
                     wall_time_s=float("nan"), error=error)


def _describe(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _version(distribution: str) -> str:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"
