"""Export the stored runs as a flat table (CSV, and Parquet with pyarrow).

One row a run, for analysis outside this package (pandas, R, a spreadsheet);
the per-step series stay in the store.
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from tlqr_drake.analysis.sweep_data import read_runs
from tlqr_drake.core.file_errors import naming

BASE_COLUMNS = (
    "algorithm", "epsilon", "run", "seed", "J", "Jbar", "cost_ratio", "replans",
    "planning_time_s", "status", "threshold", "control_horizon", "trigger", "trigger_scope",
    "wall_time_s",
    "final_goal_error", "solver_failures", "error", "scenario_hash", "noise_sha256",
)
#: Columns only multi-agent scenarios fill; exported when any run has them.
TEAM_COLUMNS = ("min_interagent_distance", "close_steps", "communication_rounds", "messages")


def export_frame(store_path: Path | str) -> pd.DataFrame:
    """Every stored run (all scenarios), ordered by id, in the export's columns.

    After the base columns: the run's variant (hash) and one column per
    scenario field a sweep varied, named by its path (``parameters.wheelbase``;
    a list value as JSON text), then the team columns.
    """
    frame = read_runs(store_path)
    axes = [c for c in frame.attrs["axes"] if c not in BASE_COLUMNS]
    columns = list(BASE_COLUMNS) + ["variant_hash", *axes] + [
        c for c in TEAM_COLUMNS if frame[c].notna().any()]
    return frame[columns].reset_index(drop=True)


def write_table(path: Path | str, kind: str, frame: pd.DataFrame) -> None:
    """Write CSV or Parquet through a temporary file renamed into place.

    An export interrupted half-way leaves the previous file intact.
    """
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with naming(path):
            (write_csv if kind == "csv" else write_parquet)(temporary, frame)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def parquet_available() -> bool:
    """Whether pyarrow (the optional ``tlqr-drake[parquet]``) is installed."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def write_csv(path: Path | str, frame: pd.DataFrame) -> None:
    """One row a run; missing values (a failed run's metrics) left empty."""
    frame.to_csv(path, index=False)


def write_parquet(path: Path | str, frame: pd.DataFrame) -> None:
    """Write with pyarrow (an optional dependency: ``tlqr-drake[parquet]``)."""
    frame.to_parquet(path, index=False, engine="pyarrow")
