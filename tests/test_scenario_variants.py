"""Scenario variants made in Python: text and hash follow the fields, workers rebuild them."""

import dataclasses
import hashlib

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from tlqr_drake import ScenarioError, parse_scenario
from tlqr_drake.core.scenario import ScenarioSpec
from tlqr_drake.montecarlo.executors import make_executor
from tlqr_drake.montecarlo.grid import RunSpec, run_seed
from tlqr_drake.core.fields import with_fields
from tlqr_drake.montecarlo.worker import ScenarioSource, rebuild_scenario, run_task


@pytest.fixture(scope="module")
def variant(car):
    return car.replace(horizon=20, trigger={"threshold": 0.05}, lqr={"R": [500, 5000]})


def test_a_variants_text_says_what_its_fields_are(car, variant):
    spec = yaml_load_typed(schema=ScenarioSpec, data=variant.text)
    assert (spec.horizon, spec.trigger.threshold, list(spec.lqr.R)) == (20, 0.05, [500, 5000])
    assert variant.hash == hashlib.sha256(variant.text.encode()).hexdigest() != car.hash
    assert variant.horizon == 20 and variant.trigger.threshold == 0.05
    np.testing.assert_array_equal(variant.lqr_R, np.diag([500.0, 5000.0]))
    # Everything not named stays the car's.
    np.testing.assert_array_equal(variant.terminal_weight, car.terminal_weight)
    assert variant.control_horizon == car.control_horizon and variant.name == "car"
    assert parse_scenario(variant.text, "car") is variant


def test_dataclasses_replace_cannot_make_fields_disagree_with_the_text(car):
    with pytest.raises(ValueError, match="horizon is declared with init=False"):
        dataclasses.replace(car, horizon=50)
    with pytest.raises(ValueError, match="hash is declared with init=False"):
        dataclasses.replace(car, hash="0" * 64)
    other = dataclasses.replace(car, text=car.text.replace("horizon: 35", "horizon: 12"))
    assert other.horizon == 12 and other.hash != car.hash


def test_a_bad_change_is_refused_naming_the_field(car):
    with pytest.raises(ScenarioError, match=r"trigger\.thresh: not a scenario field"):
        car.replace(trigger={"thresh": 0.1})
    with pytest.raises(ScenarioError, match="horizon: must be >= 1 steps, got 0"):
        car.replace(horizon=0)
    with pytest.raises(ScenarioError, match=r"lqr\.R: expected 2 diagonal entries"):
        car.replace(lqr={"R": [1, 2, 3]})


def test_a_variants_runs_are_equal_in_process_and_in_a_worker_process(variant):
    source = ScenarioSource.from_scenario(variant)
    specs = [RunSpec("tlqr2", 0.4, k, run_seed(0, 0.4, k), variant.hash) for k in (0,)]
    here = [run_task(source, spec) for spec in specs]
    with make_executor(workers=1) as (executor, _):
        there = [f.result() for f in [executor.submit(run_task, source, s) for s in specs]]
    for a, b in zip(here, there):
        assert a.status == b.status == "ok"
        assert len(b.series["path"]) == variant.horizon + 1       # the worker ran T = 20
        assert (a.metrics["J"], a.metrics["cost_ratio"], a.metrics["replans"]) == \
            (b.metrics["J"], b.metrics["cost_ratio"], b.metrics["replans"])
        assert a.noise_sha256 == b.noise_sha256 and a.series["path"] == b.series["path"]


def rebuilt_identity(source):
    """What a worker process rebuilds from a variant's source (a top-level, picklable task)."""
    scenario = rebuild_scenario(source)
    return scenario.text, scenario.hash, scenario.lqr_R.tolist(), scenario.goals.tolist()


def test_a_variant_made_by_field_paths_is_rebuilt_in_a_worker_with_its_text_and_hash(car):
    variant = with_fields(car, {"lqr.R": [100, 1000], "agents[0].goal": [3.0, 6.5, 1.5, 0.0],
                                "trigger.threshold": 0.05})
    assert variant.hash != car.hash
    source = ScenarioSource.from_scenario(variant)
    with make_executor(workers=1) as (executor, _):
        text, digest, R, goals = executor.submit(rebuilt_identity, source).result()
    assert (text, digest) == (variant.text, variant.hash)
    assert R == [[100.0, 0.0], [0.0, 1000.0]] and goals == [[3.0, 6.5, 1.5, 0.0]]
