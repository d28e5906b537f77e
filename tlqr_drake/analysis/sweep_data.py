"""The latest sweep of a store as a DataFrame and summaries: what tables and figures start from.

The store is read with ``pandas.read_sql`` into one frame of runs, typed by
the store's own column declarations, so INTEGER columns stay integers
(nullable) even where a failed run left them NULL.
"""

from __future__ import annotations

from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import pandas as pd

from tlqr_drake.analysis.aggregate import CellSummary, summarize
from tlqr_drake.analysis.cells import DefaultCell
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.montecarlo.store import ResultsStore, StoreError, check_store, connect_readonly


def algorithm_label(name: str, num_agents: int = 1) -> str:
    """The registry's display name (MT- prefix for teams); the name if unknown."""
    entry = ALGORITHMS.get(name)
    return entry.display_name(num_agents) if entry is not None else name


def read_runs(store_path: Path | str, scenario_hash: str | None = None) -> pd.DataFrame:
    """Every stored run (one row each, ordered by id), optionally of one scenario.

    Read-only; raises StoreError for a file that is not a tlqr-drake store.
    The ``metrics`` column stays the JSON text the store holds.
    """
    path = Path(store_path)
    check_store(path)
    query, params = "SELECT * FROM runs", ()
    if scenario_hash is not None:
        query, params = query + " WHERE scenario_hash = ?", (scenario_hash,)
    with closing(connect_readonly(path)) as connection:
        frame = pd.read_sql(query + " ORDER BY id", connection, params=params)
        declared = {row[1]: row[2] for row in connection.execute("PRAGMA table_info(runs)")}
    for column, kind in declared.items():
        if kind not in ("INTEGER", "REAL"):
            continue
        numbers = pd.to_numeric(frame[column], errors="coerce")
        bad = frame[column].notna() & numbers.isna()
        if bad.any():   # text where a number belongs: an edited store, not a traceback
            row = frame[bad].iloc[0]
            raise StoreError(f"{path}: field runs.{column} (run id {row['id']}) is damaged: "
                             f"expected a number, got {row[column]!r:.40}; the store was "
                             "edited or corrupted (`tlqr-drake check-store`)")
        frame[column] = numbers.astype("Int64" if kind == "INTEGER" else "float64")
    return frame


@dataclass(frozen=True)
class SweepData:
    """What the tables and figures need, read once from a store."""

    manifest: Mapping[str, Any]
    frame: pd.DataFrame
    summaries: list[CellSummary]
    default: DefaultCell
    algorithms: list[str]
    num_agents: int

    @property
    def default_cells(self) -> list[CellSummary]:
        """Summaries of the default (J_thresh, H_c) cell, one per algorithm and epsilon."""
        return [c for c in self.summaries if self.default.matches(c.threshold, c.control_horizon)]

    @property
    def study(self) -> bool:
        """Whether the sweep varied J_thresh or H_c (a threshold / H_c study)."""
        return len({(c.threshold, c.control_horizon) for c in self.summaries}) > 1

    @property
    def rows(self) -> list[dict[str, Any]]:
        """The runs as plain dicts (NULL as None), for code that walks them."""
        return records(self.frame)

    def default_frame(self, ok_only: bool = True) -> pd.DataFrame:
        """Runs of the default cell (by default only those that finished 'ok')."""
        mask = self.default.mask(self.frame)
        if ok_only:
            mask &= self.frame["status"] == "ok"
        return self.frame[mask]


def records(frame: pd.DataFrame) -> list[dict[str, Any]]:
    """Rows of a frame as dicts of plain Python values (missing values as None)."""
    plain = frame.astype(object).where(frame.notna(), None)
    return plain.to_dict("records")


def default_trigger_runs(frame: pd.DataFrame, manifest: Mapping[str, Any]) -> pd.DataFrame:
    """Runs made with the scenario's own trigger rule and scope.

    A trigger study stores other rules' runs beside them; the summary table and
    the per-epsilon figures show the scenario's rule, the frontier shows all.
    """
    grid = manifest["grid"]
    if "default_trigger" not in grid or "trigger" not in frame:
        return frame
    mask = (frame["trigger"] == grid["default_trigger"]) & (
        frame["trigger_scope"] == grid["default_trigger_scope"])
    return frame[mask].reset_index(drop=True)


def load_sweep_data(store: ResultsStore) -> SweepData:
    """Runs and summaries of the latest sweep's scenario (its own trigger rule)."""
    manifest = store.latest_manifest()
    frame = default_trigger_runs(read_runs(store.path, manifest["scenario_hash"]), manifest)
    algorithms = list(manifest["grid"]["algorithms"])
    order = algorithms + sorted(set(frame["algorithm"]) - set(algorithms))
    summaries = summarize(frame, algorithm_order=order)
    return SweepData(manifest, frame, summaries, DefaultCell.of(manifest), order,
                     int(manifest["grid"].get("num_agents", 1)))
