"""One Diagram per (scenario, algorithm) per worker thread: the numbers of a fresh build."""

import threading

import numpy as np
import pytest
from pydrake.systems.primitives import Gain

from tlqr_drake.core.scenario import load_scenario, with_solvers
from tlqr_drake.diagrams.closed_loop import build_closed_loop, shared_planner
from tlqr_drake.diagrams.simulate import LOOPS, run_closed_loop, simulate
from tlqr_drake.montecarlo.executors import make_executor
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep
from tlqr_drake.systems.noise_scale import NoiseScale


@pytest.mark.parametrize("algorithm", ["tlqr2", "mpc-sh"])
def test_a_reused_diagram_gives_the_numbers_of_a_fresh_build(car, algorithm):
    runs = [(0.2, 4), (0.9, 17), (0.0, 4), (0.5, 99)]  # eps and seed change between runs
    reused = [simulate(car, algorithm, e, s) for e, s in runs]
    assert LOOPS.get(car, algorithm) is LOOPS.get(car, algorithm)
    for (epsilon, seed), result in zip(runs, reused):
        fresh = run_closed_loop(build_closed_loop(car, algorithm), epsilon, seed)
        assert (result.epsilon, result.seed) == (epsilon, seed)
        np.testing.assert_array_equal(result.states, fresh.states)
        np.testing.assert_array_equal(result.noise, fresh.noise)
        assert result.J == fresh.J and result.replan_steps == fresh.replan_steps
    # eps really is applied per run: the noise scales with it.
    assert np.abs(reused[1].noise).max() > 3 * np.abs(reused[0].noise).max()
    assert np.abs(reused[2].noise).max() == 0.0


def test_threads_get_planners_of_their_own(car):
    found = {}

    def record(name):
        found[name] = shared_planner(car)

    threads = [threading.Thread(target=record, args=(k,)) for k in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert found[0] is not found[1]
    assert shared_planner(car) is shared_planner(car)
    assert shared_planner(car) not in (found[0], found[1])


def _stored(path):
    with ResultsStore(path, readonly=True) as store:
        return {(r["algorithm"], r["epsilon"], r["run"]): (r["J"], r["replans"],
                                                           r["noise_sha256"])
                for r in store.runs()}


@pytest.mark.slow
def test_dask_with_two_threads_per_worker_stores_the_pool_numbers(car, tmp_path):
    from distributed import LocalCluster

    scenario = with_solvers(car, replan="rti")
    request = SweepRequest(algorithms=["tlqr2", "mpc"], epsilons=[0.8], runs=3,
                           base_seed=2)
    with make_executor(workers=1) as (executor, _):
        run_sweep(scenario, request, tmp_path / "pool.sqlite", executor, progress=False)
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        with make_executor(scheduler=cluster.scheduler_address) as (executor, _):
            outcome = run_sweep(scenario, request, tmp_path / "dask.sqlite", executor,
                                progress=False)
    assert outcome.statuses == {"ok": 6}
    pool, dask = _stored(tmp_path / "pool.sqlite"), _stored(tmp_path / "dask.sqlite")
    assert len(pool) == 6 and pool == dask


def test_the_noise_gain_gives_drakes_gain_bit_for_bit(car):
    rng = np.random.default_rng(0)
    scale = NoiseScale(car.noise_scale)
    context = scale.CreateDefaultContext()
    for epsilon in (0.05, 0.1, 0.7, 1.0):
        gain = Gain(epsilon * car.noise_scale)
        gain_context = gain.CreateDefaultContext()
        scale.get_epsilon_input_port().FixValue(context, [epsilon])
        for _ in range(50):
            nu = rng.standard_normal(len(car.noise_scale))
            gain.get_input_port().FixValue(gain_context, nu)
            scale.get_standard_noise_input_port().FixValue(context, nu)
            np.testing.assert_array_equal(
                scale.get_actuator_noise_output_port().Eval(context),
                gain.get_output_port().Eval(gain_context))


def test_eps_is_one_parameter_of_the_loop_that_every_noise_gain_and_the_trigger_read():
    loop = build_closed_loop(load_scenario("three_cars"), "tlqr2")
    context = loop.new_context(0.35, 1)
    gains = [loop.diagram.GetSubsystemByName(f"noise_gain_{j}") for j in range(3)]

    def seen():
        return [g.get_epsilon_input_port().Eval(g.GetMyContextFromRoot(context))[0]
                for g in [*gains, loop.trigger]]

    assert seen() == [0.35] * 4
    # One parameter: changing the source's value changes what every reader sees.
    loop.noise_level.get_mutable_source_value(
        loop.noise_level.GetMyMutableContextFromRoot(context)).SetAtIndex(0, 0.8)
    assert seen() == [0.8] * 4
    with pytest.raises(ValueError, match="epsilon"):
        loop.new_context(-0.1, 1)
