"""Workers forked from the warm fork server: built once, and the runs of a fresh worker."""

import dataclasses
import multiprocessing.forkserver
import os
import subprocess
import sys
import time

import pytest

from proc_tools import alive
from tlqr_drake.cli import main
from tlqr_drake.diagrams import simulate
from tlqr_drake.montecarlo import executors, warm_start
from tlqr_drake.montecarlo.executors import make_executor, start_server, stop_waiting_server
from tlqr_drake.montecarlo.sweep import SweepRequest
from tlqr_drake.montecarlo.worker import ScenarioSource, run_task


def cached_loop_count() -> int:
    """How many closed loops this worker process holds before running anything."""
    return len(simulate.LOOPS._local.__dict__.get("loops", {}))


def environment_variable(name: str) -> str | None:
    """The worker's value of an environment variable."""
    return os.environ.get(name)


def untimed(values: dict) -> dict:
    """Everything but wall-clock figures (which no two runs share)."""
    return {k: v for k, v in values.items() if "time" not in k}


def records(start_method, source, specs):
    with make_executor(workers=1, start_method=start_method) as (executor, _):
        executor.prepare({source.hash: source}, specs)
        built = executor.submit(cached_loop_count).result()
        return built, [executor.submit(run_task, source, spec).result() for spec in specs]


def test_warm_up_takes_one_run_of_each_kind(car):
    specs = SweepRequest(algorithms=["tlqr2", "mpc"], runs=3, epsilons=[0.1, 0.4]).grid(car).specs
    chosen = warm_start.warm_up_specs(specs)
    assert sorted(s.algorithm for s in chosen) == ["mpc", "tlqr2"]
    assert chosen == [s for s in specs if (s.epsilon, s.run) == (specs[0].epsilon, 0)]


@pytest.mark.slow
def test_a_worker_forked_from_the_warm_server_gives_a_fresh_workers_runs(car):
    specs = SweepRequest(algorithms=["tlqr2", "mpc"], runs=2, epsilons=[0.4]).grid(car).specs
    source = ScenarioSource.from_scenario(car)
    warm_built, warm = records("forkserver", source, specs)
    fresh_built, fresh = records("spawn", source, specs)
    assert (warm_built, fresh_built) == (2, 0)  # the server built both loops; spawn nothing
    for a, b in zip(warm, fresh):
        assert a.status == b.status == "ok"
        assert a.noise_sha256 == b.noise_sha256
        assert untimed(a.metrics) == untimed(b.metrics) and untimed(a.series) == untimed(b.series)
    assert len({r.metrics["J"] for r in warm}) == len(specs)  # distinct runs, not one repeated


def test_the_plan_file_is_removed_and_the_server_stopped_on_shutdown(car):
    spec = SweepRequest(algorithms=["tlqr"], runs=1, epsilons=[0.0]).grid(car).specs
    with make_executor(workers=1, start_method="forkserver") as (executor, _):
        executor.prepare({car.hash: ScenarioSource.from_scenario(car)}, spec)
        plan = executor._plan
        assert plan.exists()
        assert executor.submit(cached_loop_count).result() == 1
        # The server read the plan's name and dropped it: its workers do not inherit it.
        assert executor.submit(environment_variable, warm_start.ENVIRONMENT).result() is None
        assert oct(plan.parent.stat().st_mode & 0o777) == "0o700"   # nobody else writes there
    assert not plan.exists() and not plan.parent.exists()


def test_per_run_fields_are_the_run_spec_fields_that_vary_by_run(car):
    names = {f.name for f in dataclasses.fields(
        SweepRequest(algorithms=["tlqr"], runs=1, epsilons=[0.0]).grid(car).specs[0])}
    assert set(warm_start.PER_RUN_FIELDS) <= names


def test_the_fork_server_leaves_without_tearing_down_but_flushes_its_output(tmp_path):
    """The server's interpreter teardown (Drake, the warm caches) cost every sweep
    0.5 s; its last exit handler skips it. An exit handler registered before the
    warm-up (so it would run after it) never runs, output is not lost, status is 0."""
    plan, marker = tmp_path / "plan.pickle", tmp_path / "teardown-ran"
    warm_start.write_plan(plan, {}, [])
    code = (f"import atexit, pathlib; atexit.register(pathlib.Path({str(marker)!r}).touch); "
            "import tlqr_drake.montecarlo.warm_start; print('unflushed', end='')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, warm_start.ENVIRONMENT: str(plan)}, timeout=60)
    assert (done.returncode, done.stdout, done.stderr) == (0, "unflushed", "")
    assert not marker.exists()
    # Without the variable (any process but the server) exit handlers all run.
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={k: v for k, v in os.environ.items()
                               if k != warm_start.ENVIRONMENT}, timeout=60)
    assert (done.returncode, done.stdout) == (0, "unflushed") and marker.exists()


def server_pid() -> int | None:
    """This process's fork server, if one runs."""
    return multiprocessing.forkserver._forkserver._forkserver_pid


def test_a_server_started_ahead_waits_for_the_pools_runs_and_warms_up_on_them(car):
    spec = SweepRequest(algorithms=["tlqr2"], runs=1, epsilons=[0.1]).grid(car).specs
    plan = start_server()
    pid = server_pid()
    assert not plan.exists() and start_server() == plan   # one server waits, for one plan
    with make_executor(workers=1, start_method="forkserver") as (executor, _):
        executor.prepare({car.hash: ScenarioSource.from_scenario(car)}, spec)
        assert (executor._plan, server_pid()) == (plan, pid)   # the same server, not a new one
        assert executor.submit(cached_loop_count).result(timeout=120) == 1
    assert server_pid() is None and not plan.parent.exists()


def test_a_waiting_server_whose_runs_never_come_is_stopped():
    plan = start_server()
    pid = server_pid()
    assert alive(pid)
    stop_waiting_server()
    assert not alive(pid) and server_pid() is None and not plan.parent.exists()
    stop_waiting_server()   # nothing waits: nothing to do
    assert executors._waiting_plan is None


def test_a_pool_used_without_prepare_gets_a_cold_server_instead_of_waiting():
    start_server()
    with make_executor(workers=1, start_method="forkserver") as (executor, _):
        assert executor.submit(cached_loop_count).result(timeout=120) == 0
    assert server_pid() is None and executors._waiting_plan is None


@pytest.mark.parametrize("words", [["--workers", "0"], ["--start-method", "spawn"],
                                   ["--runs", "0"]])
def test_the_sweep_command_leaves_no_server_when_it_does_not_use_one(tmp_path, words):
    argv = ["sweep", "--scenario", "car", "--algorithms", "tlqr", "--epsilons", "0",
            "--runs", "1", "--out", str(tmp_path / "out"), "--no-figures", "--no-progress"]
    try:
        status = main(argv + words)
    except SystemExit as refused:   # a bad option, refused by the parser
        status = refused.code
    assert status == (2 if words == ["--runs", "0"] else 0)
    assert server_pid() is None and executors._waiting_plan is None


def test_a_server_whose_sweep_died_before_handing_it_runs_exits(tmp_path):
    code = ("import multiprocessing.forkserver as f, os, sys; "
            "from tlqr_drake.montecarlo.executors import start_server; start_server(); "
            "print(f._forkserver._forkserver_pid, flush=True); os._exit(0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    pid = int(done.stdout)
    deadline = time.monotonic() + 60    # it may still be importing Drake
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(pid)


def test_a_resumed_sweep_with_nothing_left_to_run_leaves_no_server(tmp_path):
    argv = ["sweep", "--scenario", "car", "--algorithms", "tlqr", "--epsilons", "0",
            "--runs", "1", "--out", str(tmp_path / "out"), "--no-figures", "--no-progress",
            "--workers", "1"]
    assert main(argv) == 0
    assert main(argv) == 0   # every run stored: the pool never prepares
    assert server_pid() is None and executors._waiting_plan is None
