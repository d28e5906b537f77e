"""A Monte Carlo sweep: plan the grid, skip what is stored, run the rest.

The parent process is the only one that touches the results file: workers
return a RunRecord and the parent commits it as soon as its future completes.
That is what makes a sweep resumable after SIGKILL (every commit is a whole
run) and independent of the executor (workers never see the store).
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import hashlib
import importlib.metadata
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from tqdm import tqdm

from tlqr_drake import diagrams, systems
from tlqr_drake.core.algorithms import get_algorithm
from tlqr_drake.montecarlo.grid import RunSpec, build_grid, canonical
from tlqr_drake.montecarlo.store import Manifest, ResultsStore, RunRecord
from tlqr_drake.montecarlo.worker import ScenarioSource, run_task

RESULTS_FILE = "results.sqlite"


@dataclass(frozen=True)
class SweepRequest:
    """What the user asked for. None thresholds / control_horizons mean the scenario's.

    Args:
        algorithms: registry names, e.g. ("tlqr", "tlqr2", "mpc", "mpc-sh").
        epsilons: noise levels, >= 0.
        runs: Monte Carlo runs per (algorithm, epsilon, threshold, control_horizon).
        base_seed: the seed every run's seed derives from.
        thresholds: J_thresh values (relative) for a threshold study.
        control_horizons: H_c values (steps) for an H_c study.
    """

    algorithms: Sequence[str]
    epsilons: Sequence[float]
    runs: int
    base_seed: int = 0
    thresholds: Sequence[float] | None = None
    control_horizons: Sequence[int] | None = None

    def grid(self, scenario: Any) -> list[RunSpec]:
        """Every run of the sweep, with the scenario's defaults filled in.

        Algorithms that ignore a knob (per the registry) run once, at the
        scenario's J_thresh or H_c.
        """
        return build_grid(
            algorithms=self.algorithms, epsilons=self.epsilons, runs=self.runs,
            base_seed=self.base_seed,
            thresholds=self.thresholds or [scenario.trigger.threshold],
            control_horizons=self.control_horizons or [scenario.control_horizon],
            default_threshold=scenario.trigger.threshold,
            default_control_horizon=scenario.control_horizon,
            uses_threshold=_uses_threshold, uses_control_horizon=_uses_control_horizon)


def _uses_threshold(algorithm: str) -> bool:
    return get_algorithm(algorithm).replan == "threshold"


def _uses_control_horizon(algorithm: str) -> bool:
    return bool(get_algorithm(algorithm).short_horizon)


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
        "thresholds": list(request.thresholds or [scenario.trigger.threshold]),
        "control_horizons": list(request.control_horizons or [scenario.control_horizon]),
        "seed_rule": "SeedSequence([base_seed, round(epsilon*1e6), run]) -> uint32",
    }
    return Manifest(
        scenario_name=scenario.name, scenario_hash=scenario.hash,
        scenario_text=scenario.text,
        default_threshold=float(scenario.trigger.threshold),
        default_control_horizon=int(scenario.control_horizon),
        package_version=_version("tlqr-drake"), drake_version=_version("drake"),
        solver_options=solver_options, base_seed=request.base_seed, grid=grid,
        command=command, code_digest=code_digest())


def code_digest() -> str:
    """sha256 over the package's Python sources (tlqr_drake, its systems and diagrams).

    Recorded with every sweep, so that resuming a sweep with changed code is
    noticed instead of silently mixing runs of two versions.
    """
    package_root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for root in (package_root, Path(systems.__file__).parent, Path(diagrams.__file__).parent):
        for path in sorted(root.rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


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
) -> SweepOutcome:
    """Run every run of ``request`` not yet in the store, storing each as it ends.

    Args:
        scenario: a loaded Scenario (its text and hash travel to the workers).
        request: the grid.
        store_path: the SQLite results file (created when absent).
        executor: where runs execute (see ``tlqr_drake.montecarlo.executors``).
        command: the command line, recorded in the manifest.
        executor_description: recorded in the outcome, for the summary line.
        progress: show a tqdm bar with an ETA on stderr.
        retry_failed: rerun runs stored as 'failed' instead of skipping them.
    """
    grid = request.grid(scenario)
    source = ScenarioSource.from_scenario(scenario)
    start = time.perf_counter()
    with ResultsStore(store_path) as store:
        manifest = build_manifest(scenario, request, command)
        sweep_id = store.add_manifest(manifest)
        if retry_failed:
            store.delete_failed(scenario.hash)
        stored = store.finished_keys(scenario.hash)
        pending = [spec for spec in grid if spec.key not in stored]
        by_code = store.runs_by_code_digest(scenario.hash)
        outcome = SweepOutcome(total=len(grid), skipped=len(grid) - len(pending),
                               executor=executor_description,
                               reused_from_other_code=sum(
                                   n for d, n in by_code.items() if d != manifest.code_digest))
        futures = {executor.submit(run_task, source, spec): spec for spec in pending}
        with tqdm(total=len(pending), unit="run", disable=not progress,
                  desc=f"{scenario.name} sweep", dynamic_ncols=True) as bar:
            for future in concurrent.futures.as_completed(futures):
                record = _record_of(future, futures[future])
                store.add_run(sweep_id, scenario.hash, record)
                outcome.statuses[record.status] += 1
                bar.update(1)
                if record.status != "ok":
                    bar.set_postfix(not_ok=outcome.completed - outcome.statuses["ok"])
    outcome.wall_time_s = time.perf_counter() - start
    return outcome


def _record_of(future: concurrent.futures.Future, spec: RunSpec) -> RunRecord:
    """The worker's record, or a 'failed' one when the executor itself failed
    (a worker process died, a Dask worker was lost)."""
    try:
        return future.result()
    except Exception as error:  # noqa: BLE001 - stored, the sweep goes on
        return RunRecord(spec=spec, status="failed", metrics={}, series={},
                         wall_time_s=float("nan"),
                         error=f"executor: {type(error).__name__}: {error}")


def _version(distribution: str) -> str:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"
