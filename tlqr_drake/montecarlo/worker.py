"""What a worker process does with one run: rebuild, simulate, summarize.

Only plain data crosses process (and machine) boundaries: the scenario's YAML
text and hash, and a RunSpec of primitives. Each worker rebuilds the scenario
from the text (cached per process) and builds each closed-loop Diagram once
per (scenario, algorithm, overrides) and thread; a run sets eps and the noise
seed in a fresh context of it, which gives the numbers of a fresh build. No
Drake object is ever pickled and a remote Dask worker needs nothing but the
installed package.
"""

from __future__ import annotations

import functools
import hashlib
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tlqr_drake.core.run_status import judge_run
from tlqr_drake.core.scenario import parse_scenario
from tlqr_drake.diagrams.closed_loop import ClosedLoop, build_closed_loop, check_run_arguments
from tlqr_drake.diagrams.simulate import run_closed_loop
from tlqr_drake.montecarlo.grid import RunSpec
from tlqr_drake.montecarlo.store import RunRecord

#: Metrics that are per-step series; they go to the store's side table.
SERIES_METRICS = ("planning_time_per_step", "replan_steps")


@dataclass(frozen=True)
class ScenarioSource:
    """A scenario as it travels to workers: its YAML text, hash and name."""

    name: str
    text: str
    hash: str

    @classmethod
    def from_scenario(cls, scenario: Any) -> "ScenarioSource":
        return cls(name=scenario.name, text=scenario.text, hash=scenario.hash)


@functools.lru_cache(maxsize=8)
def rebuild_scenario(source: ScenarioSource) -> Any:
    """Parse the scenario from its text once per process and check its hash.

    The hash check makes sure a remote worker ran exactly the scenario
    recorded in the manifest.
    """
    scenario = parse_scenario(source.text, name=source.name)
    if scenario.hash != source.hash:
        raise RuntimeError(
            f"scenario {source.name!r} rebuilt with hash {scenario.hash[:12]}, "
            f"expected {source.hash[:12]}: worker and parent disagree")
    return scenario


def run_task(source: ScenarioSource, spec: RunSpec) -> RunRecord:
    """Run one simulation and summarize it; never raises for a failed run.

    A run that raises is returned with status 'failed' and its traceback's last
    line; a run that went wrong (``core.run_status.judge_run``: cost not
    finite, J/Jbar above the scenario's divergence_ratio, states far outside
    the state bounds) with status 'diverged' and the reason as its error.
    Either way the sweep goes on and the run is stored.

    Args:
        source: the scenario as shipped to workers.
        spec: which run.
    """
    start = time.perf_counter()
    try:
        scenario = rebuild_scenario(source)
        result = _simulate(scenario, spec.algorithm, spec.epsilon, spec.seed,
                          threshold=spec.threshold, control_horizon=spec.control_horizon,
                          trigger=spec.trigger, trigger_scope=spec.trigger_scope)
        metrics = dict(result.metrics())
        series = {name: metrics.pop(name, None) for name in SERIES_METRICS}
        series["path"] = _positions(result.states, result.position_indices)
        series["nominal_path"] = _positions(result.nominal_states, result.position_indices)
        series["states"] = _rounded(result.states)  # every state, for animations
        series["nominal_states"] = _rounded(result.nominal_states)
        series["controls"] = _rounded(result.controls)  # for the time-series figures
        series["nominal_controls"] = _rounded(result.nominal_controls)
        noise_sha256 = noise_digest(result.noise)
    except Exception as error:  # noqa: BLE001 - any failure is a result here
        return RunRecord(
            spec=spec, status="failed", metrics={}, series={},
            wall_time_s=time.perf_counter() - start,
            error=_describe(error))
    status, reason = judge_run(metrics, scenario)
    return RunRecord(spec=spec, status=status, metrics=metrics, series=series,
                     wall_time_s=time.perf_counter() - start,
                     noise_sha256=noise_sha256, error=reason)


class ClosedLoopCache:
    """Built closed loops per (thread, scenario, algorithm, overrides).

    eps and the seed are not part of the key: they are set per run in a fresh
    context. Each thread builds its own (the planner inside a Diagram is not
    shared across threads).
    """

    def __init__(self):
        self._local = threading.local()

    def get(self, scenario: Any, algorithm: str, epsilon: float, seed: int,
            **overrides: Any) -> ClosedLoop:
        loops = self._local.__dict__.setdefault("loops", {})
        key = (scenario, algorithm, tuple(sorted(overrides.items())))
        if key not in loops:
            loops[key] = build_closed_loop(scenario, algorithm, epsilon, seed, **overrides)
        return loops[key]


#: This process's built closed loops.
LOOPS = ClosedLoopCache()


def simulate(scenario: Any, algorithm: str, epsilon: float, seed: int, **overrides: Any):
    """One closed-loop run on this thread's cached Diagram (the numbers of a fresh build)."""
    check_run_arguments(epsilon, seed)
    loop = LOOPS.get(scenario, algorithm, epsilon, seed, **overrides)
    return run_closed_loop(loop, epsilon, seed)


def _simulate(scenario: Any, algorithm: str, epsilon: float, seed: int, **overrides: Any):
    """The run the worker makes, through the module's ``simulate`` (a seam tests replace)."""
    return simulate(scenario, algorithm, epsilon, seed, **overrides)


def noise_digest(noise: np.ndarray) -> str:
    """sha256 of the actuator noise a run received (float64, C order)."""
    array = np.ascontiguousarray(np.asarray(noise, dtype=np.float64))
    return hashlib.sha256(array.tobytes()).hexdigest()


def _positions(states: np.ndarray | None, indices: tuple[int, ...]) -> list | None:
    """The model's position states (``RobotModel.position_indices``) of each agent."""
    if states is None:
        return None
    return np.round(np.asarray(states, dtype=float)[..., list(indices)], 6).tolist()


def _rounded(states: np.ndarray | None) -> list | None:
    if states is None:
        return None
    return np.round(np.asarray(states, dtype=float), 9).tolist()


def _describe(error: BaseException) -> str:
    frames = traceback.extract_tb(error.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(error).__name__}: {error}{where}"
