"""Same sweep, same numbers: 1 worker, 2 workers, a Dask LocalCluster, in-process.

Also: common random numbers (every algorithm sees run k's noise) and runs that
raise or diverge are stored with their status while the others complete.
"""

import concurrent.futures
import threading

import numpy as np
import pytest

from tlqr_drake.montecarlo import worker
from tlqr_drake.montecarlo.executors import InlineExecutor, make_executor
from tlqr_drake.montecarlo.grid import run_seed
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep

TINY = SweepRequest(algorithms=["tlqr", "tlqr2"], epsilons=[0.2, 0.7], runs=2, base_seed=5)
#: What must not depend on the executor (timings may).
DETERMINISTIC = ("seed", "status", "J", "Jbar", "cost_ratio", "replans",
                 "final_goal_error", "solver_failures", "noise_sha256")


@pytest.fixture(scope="module")
def car():
    return load_scenario("car")


def _stored(path):
    with ResultsStore(path, readonly=True) as store:
        rows = store.runs()
        paths = {r["id"]: store.series(r["id"])["path"] for r in rows}
    return {(r["algorithm"], r["epsilon"], r["run"], r["threshold"], r["control_horizon"]):
            tuple(r[c] for c in DETERMINISTIC) + (str(paths[r["id"]]),) for r in rows}


def _sweep(car, path, **executor_options):
    with make_executor(**executor_options) as (executor, _):
        outcome = run_sweep(car, TINY, path, executor, progress=False)
    assert outcome.statuses == {"ok": 8}
    return _stored(path)


def test_one_worker_and_two_workers_store_identical_numbers(car, tmp_path):
    one = _sweep(car, tmp_path / "one.sqlite", workers=1)
    two = _sweep(car, tmp_path / "two.sqlite", workers=2)
    assert len(one) == 8
    assert one == two
    # the seeds are the documented ones, whatever ran them
    assert {k[1:3]: v[0] for k, v in one.items()} == {
        (e, r): run_seed(5, e, r) for e in (0.2, 0.7) for r in range(2)}


@pytest.mark.slow
def test_a_dask_cluster_stores_the_numbers_of_the_process_pool(car, tmp_path):
    from distributed import LocalCluster

    one = _sweep(car, tmp_path / "one.sqlite", workers=1)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        dask = _sweep(car, tmp_path / "dask.sqlite", scheduler=cluster.scheduler_address)
    assert len(dask) == 8
    assert one == dask


def test_every_algorithm_sees_the_same_noise_for_the_same_epsilon_and_run(car):
    records = {(algorithm, run): worker.run_task(
                   worker.ScenarioSource.from_scenario(car), spec)
               for spec in SweepRequest(algorithms=["tlqr", "mpc-sh", "mpc"], epsilons=[0.4],
                                        runs=2).grid(car).specs
               for algorithm, run in [(spec.algorithm, spec.run)]}
    assert {r.status for r in records.values()} == {"ok"}
    for run in range(2):
        digests = {records[(a, run)].noise_sha256 for a in ("tlqr", "mpc-sh", "mpc")}
        assert len(digests) == 1
    assert records[("tlqr", 0)].noise_sha256 != records[("tlqr", 1)].noise_sha256
    # and the digest is the noise itself: same seed, same array from simulate
    spec = next(s for s in TINY.grid(car).specs if s.epsilon == 0.7 and s.run == 1)
    from tlqr_drake.diagrams.simulate import simulate
    first = simulate(car, "tlqr", 0.7, spec.seed).noise
    second = simulate(car, "tlqr2", 0.7, spec.seed).noise
    np.testing.assert_array_equal(first, second)
    assert np.std(first) > 0


def test_a_raising_run_and_a_diverging_run_are_stored_and_the_others_complete(
        car, tmp_path, monkeypatch):
    real = worker.simulate           # the name the worker calls; replaced below

    class Diverged:
        """A real result whose cost is reported as infinite."""

        def __init__(self, result):
            self._result = result
            self.states, self.noise = result.states, result.noise
            self.nominal_states = result.nominal_states
            self.position_indices = result.position_indices
            self.controls, self.nominal_controls = result.controls, result.nominal_controls

        def metrics(self):
            return {**self._result.metrics(), "J": float("inf"), "cost_ratio": float("inf")}

    def flaky(scenario, algorithm, epsilon, seed):
        if algorithm == "tlqr2" and epsilon == 0.7 and seed == run_seed(5, 0.7, 1):
            raise RuntimeError("planner exploded (forced)")
        result = real(scenario, algorithm, epsilon, seed)
        if algorithm == "tlqr" and epsilon == 0.2 and seed == run_seed(5, 0.2, 0):
            return Diverged(result)
        return result

    monkeypatch.setattr(worker, "simulate", flaky)
    outcome = run_sweep(car, TINY, tmp_path / "r.sqlite", InlineExecutor(), progress=False)
    assert outcome.statuses == {"ok": 6, "failed": 1, "diverged": 1}
    with ResultsStore(tmp_path / "r.sqlite", readonly=True) as store:
        rows = {(r["algorithm"], r["epsilon"], r["run"]): r for r in store.runs()}
    failed = rows[("tlqr2", 0.7, 1)]
    assert failed["status"] == "failed" and failed["J"] is None
    assert failed["error"].startswith("RuntimeError: planner exploded (forced)")
    diverged = rows[("tlqr", 0.2, 0)]
    assert diverged["status"] == "diverged" and diverged["J"] == float("inf")
    assert diverged["Jbar"] > 0
    # a rerun skips all of them; --retry-failed reruns only the failed one
    monkeypatch.setattr(worker, "simulate", real)
    again = run_sweep(car, TINY, tmp_path / "r.sqlite", InlineExecutor(), progress=False)
    assert (again.skipped, again.completed) == (8, 0)
    retry = run_sweep(car, TINY, tmp_path / "r.sqlite", InlineExecutor(), progress=False,
                      retry_failed=True)
    assert retry.statuses == {"ok": 1}


def test_resuming_with_changed_code_counts_the_runs_other_code_made(car, tmp_path, monkeypatch):
    from tlqr_drake.montecarlo import sweep as sweep_module

    real = sweep_module.code_digest()
    assert len(real) == 64 and real == sweep_module.code_digest()
    store = tmp_path / "r.sqlite"
    one = SweepRequest(algorithms=["tlqr"], epsilons=[0.2], runs=2, base_seed=5)
    first = run_sweep(car, one, store, InlineExecutor(), progress=False)
    assert first.reused_from_other_code == 0
    # Same code, wider sweep: nothing flagged.
    two = SweepRequest(algorithms=["tlqr"], epsilons=[0.2], runs=3, base_seed=5)
    assert run_sweep(car, two, store, InlineExecutor(), progress=False).reused_from_other_code == 0
    monkeypatch.setattr(sweep_module, "code_digest", lambda: "edited")
    three = SweepRequest(algorithms=["tlqr"], epsilons=[0.2], runs=4, base_seed=5)
    outcome = run_sweep(car, three, store, InlineExecutor(), progress=False)
    assert (outcome.skipped, outcome.completed, outcome.reused_from_other_code) == (3, 1, 3)
    with ResultsStore(store, readonly=True) as results:
        assert results.runs_by_code_digest(car.hash) == {real: 3, "edited": 1}


class _Recording(InlineExecutor):
    """In-process, noting when the sweep prepares workers and sends runs."""

    def __init__(self, events):
        self.events = events

    def prepare(self, sources, specs):
        self.events.append(("prepare", len(specs)))

    def submit(self, fn, /, *args, **kwargs):
        self.events.append("submit")
        return super().submit(fn, *args, **kwargs)


def test_the_callers_start_up_runs_once_after_the_workers_are_prepared_and_before_any_run(
        car, tmp_path):
    events = []
    outcome = run_sweep(car, TINY, tmp_path / "r.sqlite", _Recording(events), progress=False,
                        while_workers_start=lambda: events.append("hook"))
    assert outcome.statuses == {"ok": 8}
    assert events == [("prepare", 8), "hook"] + ["submit"] * 8


def test_the_sweep_command_loads_no_figure_or_table_writer_until_it_writes():
    """pandas, scipy.stats and matplotlib cost about 2 s: a mistyped sweep command
    fails, and --help answers, without them."""
    import subprocess
    import sys
    code = ("import sys; import tlqr_drake.cli.main, tlqr_drake.cli.sweep; "
            "print(sorted(m for m in ('pandas', 'matplotlib', 'scipy.stats') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


class _CountingThreads(concurrent.futures.ThreadPoolExecutor):
    """One worker thread that notes how many runs were sent and not yet done."""

    def __init__(self, prefetch):
        super().__init__(max_workers=1)
        self.capacity, self.prefetch = 1, prefetch
        self.outstanding = self.most = 0
        self._lock = threading.Lock()

    def submit(self, fn, /, *args, **kwargs):
        with self._lock:
            self.outstanding += 1
            self.most = max(self.most, self.outstanding)
        future = super().submit(fn, *args, **kwargs)
        future.add_done_callback(lambda _: self._done())
        return future

    def _done(self):
        with self._lock:
            self.outstanding -= 1


@pytest.mark.parametrize("prefetch", [0, 1, 3])
def test_the_sweep_keeps_its_workers_plus_their_prefetch_in_flight_and_no_more(
        car, tmp_path, prefetch):
    with _CountingThreads(prefetch) as executor:
        outcome = run_sweep(car, TINY, tmp_path / "r.sqlite", executor, progress=False)
    assert outcome.statuses == {"ok": 8}
    assert executor.most == 1 + prefetch
    assert _stored(tmp_path / "r.sqlite") == _stored_inline(car, tmp_path)


def _stored_inline(car, tmp_path):
    path = tmp_path / "inline.sqlite"
    run_sweep(car, TINY, path, InlineExecutor(), progress=False)
    return _stored(path)


#: Seconds each run of the timed sweep below sleeps before it runs.
NAP_S = 0.25


def _napping_task(source, spec):
    import time

    time.sleep(NAP_S)
    return worker.run_task(source, spec)


def test_the_outcome_times_the_first_stored_run_and_a_resume_storing_none_has_none(
        car, tmp_path):
    one = SweepRequest(algorithms=["tlqr"], epsilons=[0.2], runs=3, base_seed=5)
    outcome = run_sweep(car, one, tmp_path / "r.sqlite", InlineExecutor(), progress=False,
                        task=_napping_task)
    # In process, runs end one after another: the first is stored after one nap,
    # and the other two naps come after it.
    assert outcome.completed == 3
    assert NAP_S <= outcome.first_result_s <= outcome.wall_time_s - 2 * NAP_S
    again = run_sweep(car, one, tmp_path / "r.sqlite", InlineExecutor(), progress=False)
    assert (again.completed, again.first_result_s) == (0, None)


def test_ctrl_c_while_workers_start_is_delayed_not_lost_and_they_ignore_it():
    """Processes started inside ignore SIGINT; the parent's Ctrl-C in that moment
    waits (blocked) and reaches its own handler after, even though the resource
    tracker unblocks SIGINT when it starts (it is started first, outside).

    The signal is sent to the main thread: a process-wide one may go to any other
    thread (the suite's earlier tests leave some), as it may in a sweep that
    runs; the sweep command starts its fork server before it has any."""
    import signal
    import subprocess
    import sys
    import time

    from tlqr_drake.montecarlo import executors
    child = ("import signal; print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN, "
             "signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []))")
    inside = after = None
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal's
    try:
        with pytest.raises(KeyboardInterrupt):
            with executors._children_ignore_interrupts():
                signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
                time.sleep(0.05)                 # not delivered while children start
                inside = subprocess.run([sys.executable, "-c", child], capture_output=True,
                                        text=True, check=True).stdout.split()
            after = "not reached"                # delivered as the window closes
        assert inside == ["True", "True"] and after is None
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    finally:
        signal.signal(signal.SIGINT, previous)
    # In a fresh process, whose first pool starts the resource tracker in that moment.
    fresh = ("import multiprocessing.resource_tracker as r, signal, threading, time\n"
             "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
             "from tlqr_drake.montecarlo import executors\n"
             "try:\n"
             "    with executors._children_ignore_interrupts():\n"
             "        signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)\n"
             "        r.ensure_running(); time.sleep(0.05)\n"
             "    print('lost')\n"
             "except KeyboardInterrupt:\n"
             "    print('delivered')\n")
    done = subprocess.run([sys.executable, "-c", fresh], capture_output=True, text=True,
                          timeout=60)
    assert done.stdout.strip() == "delivered", done.stderr
