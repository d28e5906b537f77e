"""Export the stored runs as a flat table (CSV, and Parquet with pyarrow).

One row a run, for analysis outside this package (pandas, R, a spreadsheet);
the per-step series stay in the store.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Sequence

from tlqr_drake.montecarlo.store import ResultsStore

BASE_COLUMNS = (
    "algorithm", "epsilon", "run", "seed", "J", "Jbar", "cost_ratio", "replans",
    "planning_time_s", "status", "threshold", "control_horizon", "wall_time_s",
    "final_goal_error", "solver_failures", "error", "scenario_hash", "noise_sha256",
)
#: Columns only multi-agent scenarios fill; exported when any run has them.
TEAM_COLUMNS = ("min_interagent_distance", "close_steps", "communication_rounds")


def export_rows(store_path: Path | str) -> tuple[list[str], list[dict[str, Any]]]:
    """Columns and rows of every stored run (all scenarios), ordered by id."""
    with ResultsStore(store_path, readonly=True) as store:
        rows = store.runs()
    columns = list(BASE_COLUMNS) + [c for c in TEAM_COLUMNS
                                    if any(r[c] is not None for r in rows)]
    return columns, [{c: r[c] for c in columns} for r in rows]


def parquet_available() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def write_csv(path: Path | str, columns: Sequence[str], rows: Sequence[dict]) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns))
        writer.writeheader()
        writer.writerows(rows)


def write_parquet(path: Path | str, columns: Sequence[str], rows: Sequence[dict]) -> None:
    """Write with pyarrow (an optional dependency: ``tlqr-drake[parquet]``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({c: [r[c] for r in rows] for c in columns})
    pq.write_table(table, path)
