"""The latest sweep of a store as summaries: what tables and figures start from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tlqr_drake.analysis.aggregate import CellSummary, summarize
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.montecarlo.store import ResultsStore


def algorithm_label(name: str, num_agents: int = 1) -> str:
    """The registry's display name (MT- prefix for teams); the name if unknown."""
    entry = ALGORITHMS.get(name)
    return entry.display_name(num_agents) if entry is not None else name


@dataclass(frozen=True)
class SweepData:
    """What the tables and figures need, read once from a store."""

    summaries: list[CellSummary]
    default_cells: list[CellSummary]
    study: bool
    rows: list[dict[str, Any]]
    algorithms: list[str]
    num_agents: int


def load_sweep_data(store: ResultsStore) -> SweepData:
    """Rows and summaries of the latest sweep's scenario."""
    manifest = store.latest_manifest()
    rows = store.runs(manifest["scenario_hash"])
    algorithms = manifest["grid"]["algorithms"]
    order = algorithms + sorted({r["algorithm"] for r in rows} - set(algorithms))
    summaries = summarize(rows, algorithm_order=order)
    default = [c for c in summaries
               if abs(c.threshold - manifest["default_threshold"]) < 1e-9
               and c.control_horizon == manifest["default_control_horizon"]]
    study = len({(c.threshold, c.control_horizon) for c in summaries}) > 1
    return SweepData(summaries, default, study, rows, order,
                        int(manifest["grid"].get("num_agents", 1)))
