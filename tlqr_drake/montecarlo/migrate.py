"""Migrate a schema-4 results store (runs keyed by loose settings) to runs keyed by variant.

Schema 4 keyed a run by (scenario hash, algorithm, epsilon, run, threshold,
H_c, trigger rule, scope). Schema 5 keys it by the hash of its scenario
variant: the sweep's scenario with those four values written in. The
migration rebuilds each stored setting's variant from the sweep's scenario
text (``core.fields.with_fields``: the scenario's own value gives the
scenario itself), records it in the ``variants`` table and rewrites the
runs table with the same ids, so the series and every number stay as they
were. It works on the file in place after copying it to a backup beside it,
all in one transaction: a failure leaves the store as it was.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from tlqr_drake.core.fields import field_value, with_fields
from tlqr_drake.core.scenario import parse_scenario
from tlqr_drake.montecarlo.store import (
    FORMAT_NAME, MIGRATABLE_SCHEMA, SCHEMA_VERSION, SETTING_COLUMNS, StoreError, _SCHEMA, _dumps)

#: The schema-4 columns a variant replaces, and the scenario field each held
#: (the columns a run row still shows, read from its variant).
OLD_SETTING_FIELDS = SETTING_COLUMNS
#: The schema-4 manifest's grid lists, as axes.
OLD_GRID_AXES = {"thresholds": "trigger.threshold", "control_horizons": "control_horizon",
                 "triggers": "trigger.rule"}


def backup_path(store_path: Path | str) -> Path:
    """Where the migration keeps the store as it was: ``results.sqlite.schema-4.bak``."""
    path = Path(store_path)
    return path.with_name(f"{path.name}.schema-{MIGRATABLE_SCHEMA}.bak")


def migrate_store(store_path: Path | str) -> Path:
    """Migrate a schema-4 store in place; returns the backup's path.

    Raises:
        StoreError: the file is not a schema-4 store of this program, or the
            backup file already exists (a migration already ran: nothing is
            overwritten).
    """
    path = Path(store_path)
    if not path.is_file():
        raise StoreError(f"{path}: no results file")
    backup = backup_path(path)
    if backup.exists():
        raise StoreError(f"{backup} exists: move it away before migrating again")
    db = sqlite3.connect(path, isolation_level=None)  # one explicit transaction below
    try:
        meta = _meta(db, path)
        if meta.get("schema_version") == str(SCHEMA_VERSION):
            raise StoreError(f"{path} already has schema version {SCHEMA_VERSION}")
        if meta.get("schema_version") != str(MIGRATABLE_SCHEMA):
            raise StoreError(f"{path} has schema version {meta.get('schema_version')}; "
                             f"only version {MIGRATABLE_SCHEMA} can be migrated")
        # A consistent copy, WAL included, before anything changes.
        with sqlite3.connect(backup) as copy:
            db.backup(copy)
        copy.close()
        db.execute("BEGIN IMMEDIATE")
        try:
            _migrate(db)
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")
    finally:
        db.close()
    return backup


def _meta(db: sqlite3.Connection, path: Path) -> dict[str, str]:
    try:
        meta = dict(db.execute("SELECT key, value FROM meta"))
    except sqlite3.DatabaseError as error:
        raise StoreError(f"{path} is not a tlqr-drake results store ({error})") from None
    if meta.get("format") != FORMAT_NAME:
        raise StoreError(f"{path} is not a tlqr-drake results store")
    return meta


def _migrate(db: sqlite3.Connection) -> None:
    db.row_factory = sqlite3.Row
    texts = {row["scenario_hash"]: (row["scenario_name"], row["scenario_text"])
             for row in db.execute("SELECT scenario_hash, scenario_name, scenario_text "
                                   "FROM sweeps ORDER BY id")}
    old_columns = [row[1] for row in db.execute("PRAGMA table_info(runs)")]
    settings = db.execute(
        f"SELECT DISTINCT scenario_hash, {', '.join(OLD_SETTING_FIELDS)} FROM runs").fetchall()
    variant_of = {}
    variants = {}
    for row in settings:
        name, text = texts[row["scenario_hash"]]
        base = parse_scenario(text, name=name)
        values = {field: row[column] for column, field in OLD_SETTING_FIELDS.items()}
        variant = with_fields(base, values)
        variant_of[tuple(row)] = variant.hash
        # The axes a variant records: the fields its sweep set away from the scenario's.
        axes = {f: v for f, v in values.items() if field_value(base, f) != v}
        variants.setdefault(variant.hash, (row["scenario_hash"], variant.text, axes))
    for statement in _SCHEMA.split(";"):
        if "CREATE TABLE variants" in statement:
            db.execute(statement)
        if "CREATE TABLE runs" in statement:
            db.execute(statement.replace("CREATE TABLE runs", "CREATE TABLE runs_new"))
    db.executemany("INSERT INTO variants VALUES (?, ?, ?, ?)",
                   [(h, base_hash, text, _dumps(axes))
                    for h, (base_hash, text, axes) in variants.items()])
    new_columns = [row[1] for row in db.execute("PRAGMA table_info(runs_new)")]
    kept = [c for c in new_columns if c in old_columns]
    rows = db.execute(f"SELECT {', '.join(kept)}, {', '.join(OLD_SETTING_FIELDS)} "
                      "FROM runs ORDER BY id").fetchall()
    db.executemany(
        f"INSERT INTO runs_new ({', '.join(kept)}, variant_hash) "
        f"VALUES ({', '.join('?' * (len(kept) + 1))})",
        [(*row[:len(kept)], variant_of[(row["scenario_hash"],
                                        *(row[c] for c in OLD_SETTING_FIELDS))])
         for row in rows])
    db.execute("DROP TABLE runs")
    db.execute("ALTER TABLE runs_new RENAME TO runs")
    for sweep_id, grid_text in db.execute("SELECT id, grid FROM sweeps").fetchall():
        grid = json.loads(grid_text)
        grid["axes"] = [{"path": field, "values": grid[key]}
                        for key, field in OLD_GRID_AXES.items() if len(grid.get(key, [])) > 1]
        db.execute("UPDATE sweeps SET grid = ? WHERE id = ?", (_dumps(grid), sweep_id))
    db.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),))
