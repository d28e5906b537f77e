"""Workers forked from the warm fork server: built once, and the runs of a fresh worker."""

import dataclasses
import os
import subprocess
import sys

import pytest

from tlqr_drake.diagrams import simulate
from tlqr_drake.montecarlo import warm_start
from tlqr_drake.montecarlo.executors import make_executor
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
    assert not plan.exists()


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
