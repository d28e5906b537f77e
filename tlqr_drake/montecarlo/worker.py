"""What a worker process does with one run: rebuild, simulate, summarize.

Only plain data crosses process (and machine) boundaries: the YAML text and
hash of the run's scenario variant, and a RunSpec of primitives. Each worker
rebuilds the variant from the text (cached per process) and ``simulate``
builds each closed-loop Diagram once per (variant, algorithm) and thread; a
run sets eps and the noise seed in a fresh context of it, which gives the
numbers of a fresh build. No
Drake object is ever pickled and a remote Dask worker needs nothing but the
installed package.
"""

from __future__ import annotations

import functools
import hashlib
import math
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tlqr_drake.core.scenario import parse_scenario
from tlqr_drake.diagrams.closed_loop import CACHED_SCENARIOS
from tlqr_drake.diagrams.simulate import simulate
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


@functools.lru_cache(maxsize=CACHED_SCENARIOS)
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
    line; a run whose cost is not finite with status 'diverged'. Either way the
    sweep goes on and the run is stored.

    Args:
        source: the run's scenario variant as shipped to workers.
        spec: which run.
    """
    start = time.perf_counter()
    try:
        scenario = rebuild_scenario(source)
        result = _simulate(scenario, spec.algorithm, spec.epsilon, spec.seed)
        metrics = dict(result.metrics())
        series = {name: metrics.pop(name, None) for name in SERIES_METRICS}
        series["path"] = _positions(result.states, result.position_indices)
        series["nominal_path"] = _positions(result.nominal_states, result.position_indices)
        series["states"] = _rounded(result.states)  # every state, for animations
        series["nominal_states"] = _rounded(result.nominal_states)
        noise_sha256 = noise_digest(result.noise)
    except Exception as error:  # noqa: BLE001 - any failure is a result here
        return RunRecord(
            spec=spec, status="failed", metrics={}, series={},
            wall_time_s=time.perf_counter() - start,
            error=_describe(error))
    status = "ok" if _finite(metrics.get("J")) and _finite(metrics.get("cost_ratio")) \
        else "diverged"
    return RunRecord(spec=spec, status=status, metrics=metrics, series=series,
                     wall_time_s=time.perf_counter() - start,
                     noise_sha256=noise_sha256)


def _simulate(scenario: Any, algorithm: str, epsilon: float, seed: int):
    """The run the worker makes, through the package's ``simulate`` (a seam tests replace)."""
    return simulate(scenario, algorithm, epsilon, seed)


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


def _finite(value: Any) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def _describe(error: BaseException) -> str:
    frames = traceback.extract_tb(error.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(error).__name__}: {error}{where}"
