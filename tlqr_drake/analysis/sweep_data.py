"""The latest sweep of a store as a DataFrame and summaries: what tables and figures start from.

The store is read with ``pandas.read_sql`` into one frame of runs, typed by
the store's own column declarations, so INTEGER columns stay integers
(nullable) even where a failed run left them NULL.
"""

from __future__ import annotations

import json
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import pandas as pd

from tlqr_drake.analysis.aggregate import CellSummary, summarize
from tlqr_drake.analysis.cells import DefaultCell
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.montecarlo.store import (
    SETTING_COLUMNS, ResultsStore, StoreError, check_store, connect_readonly, variant_columns)


def algorithm_label(name: str, num_agents: int = 1) -> str:
    """The registry's display name (MT- prefix for teams); the name if unknown."""
    entry = ALGORITHMS.get(name)
    return entry.display_name(num_agents) if entry is not None else name


def read_runs(store_path: Path | str, scenario_hash: str | None = None) -> pd.DataFrame:
    """Every stored run (one row each, ordered by id), optionally of one scenario.

    Besides the runs table's columns, each row has its variant's value of
    every field a stored sweep varied, in a column named by the field's path
    (``parameters.wheelbase``; list values as JSON text), and the store's
    ``SETTING_COLUMNS`` (threshold, control_horizon, trigger, trigger_scope);
    ``frame.attrs["axes"]`` lists the varied paths.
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
        variants = {h: (text, json.loads(axes)) for h, text, axes in
                    connection.execute("SELECT hash, text, axes FROM variants")}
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
    used = list(dict.fromkeys(frame["variant_hash"]))
    axes = list(dict.fromkeys(p for h in used for p in variants[h][1]))
    columns = variant_columns({h: variants[h][0] for h in used}, axes)
    for column in [*SETTING_COLUMNS, *axes]:
        frame[column] = frame["variant_hash"].map({h: columns[h][column] for h in used})
    frame["control_horizon"] = frame["control_horizon"].astype("int64")
    frame["threshold"] = frame["threshold"].astype("float64")
    frame.attrs["axes"] = axes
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
    #: the field the cells are grouped by (``load_sweep_data(by=...)``), or None
    by: str | None = None

    @property
    def default_cells(self) -> list[CellSummary]:
        """Summaries of the default (J_thresh, H_c) cell, one per algorithm and epsilon
        (and value of the ``by`` field: a threshold or H_c grouping keeps all of them)."""
        return [c for c in self.summaries if self.default.matches(
            self.default.threshold if self.by == "trigger.threshold" else c.threshold,
            self.default.control_horizon if self.by == "control_horizon" else c.control_horizon)]

    @property
    def study(self) -> bool:
        """Whether the sweep varied J_thresh or H_c (a threshold / H_c study)."""
        return len({(c.threshold, c.control_horizon) for c in self.summaries}) > 1

    @property
    def rows(self) -> list[dict[str, Any]]:
        """The runs as plain dicts (NULL as None), for code that walks them."""
        return records(self.frame)

    def at_base(self, row: Mapping[str, Any]) -> bool:
        """Whether a run is at the scenario's own value of the ``by`` field (always without one)."""
        if self.by is None:
            return True
        base = variant_columns({"": self.manifest["scenario_text"]}, [self.by])[""][self.by]
        return row[self.by] == base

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


#: Fields the tables show as columns of their own (J_thresh, H_c) whatever is varied.
STUDY_FIELDS = ("trigger.threshold", "control_horizon")


def varied_fields(frame: pd.DataFrame) -> list[str]:
    """The scenario fields (paths) the stored sweeps varied, as ``read_runs`` found them."""
    return list(frame.attrs.get("axes", []))


def base_variant_runs(frame: pd.DataFrame, manifest: Mapping[str, Any],
                      keep: Sequence[str] = ()) -> pd.DataFrame:
    """Runs at the scenario's own value of every varied field but ``keep`` and J_thresh, H_c.

    What tables and figures describe unless told to group by a field: a
    wheelbase study's summary is at the scenario's wheelbase, the trigger
    study's at its own rule and scope (``--by FIELD`` keeps FIELD's values).
    """
    fields = [f for f in varied_fields(frame) if f not in (*STUDY_FIELDS, *keep)]
    if "trigger.rule" not in keep and "trigger.scope" not in keep:
        frame = default_trigger_runs(frame, manifest)
    if not fields:
        return frame
    base = variant_columns({"": manifest["scenario_text"]}, fields)[""]
    mask = pd.Series(True, index=frame.index)
    for path in fields:
        mask &= frame[path] == base[path]
    kept = frame[mask].reset_index(drop=True)
    kept.attrs = dict(frame.attrs)
    return kept


def load_sweep_data(store: ResultsStore, by: str | None = None) -> SweepData:
    """Runs and summaries of the latest sweep's scenario (its own trigger rule).

    Args:
        store: the open store.
        by: a varied field (path) to group the cells by; without it the
            runs are those at the scenario's own value of each varied field
            (``base_variant_runs``).

    Raises:
        ValueError: ``by`` is not a field the store's sweeps varied.
    """
    manifest = store.latest_manifest()
    every = read_runs(store.path, manifest["scenario_hash"])
    if by is not None and by not in varied_fields(every):
        raise ValueError(f"--by {by}: not a field the stored sweeps varied; they varied "
                         f"{varied_fields(every) or 'none'}")
    frame = base_variant_runs(every, manifest, keep=[by] if by else [])
    algorithms = list(manifest["grid"]["algorithms"])
    order = algorithms + sorted(set(frame["algorithm"]) - set(algorithms))
    summaries = summarize(frame, algorithm_order=order, by=by)
    return SweepData(manifest, frame, summaries, DefaultCell.of(manifest), order,
                     int(manifest["grid"].get("num_agents", 1)), by)
