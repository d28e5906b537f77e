"""SQLite results store: one row a run, per-step series, a manifest per sweep.

Why SQLite: one file a user can copy, query and version, with atomic commits.
The parent process is the only writer and commits each run (its row and its
series together) in one transaction as it finishes, so a sweep killed at any
instant leaves only whole runs behind; the unique key (variant hash,
algorithm, epsilon, run) lets a rerun skip them and makes a second insert of
the same run a no-op, never a duplicate. A variant is the sweep's scenario
with its study axes' values written in: its text is stored once, in the
``variants`` table, with the axis values as JSON.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import os
import shlex
import sqlite3
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator, Mapping
from urllib.parse import quote

from tlqr_drake.core.fields import text_field_value
from tlqr_drake.montecarlo.grid import RunSpec, value_key

FORMAT_NAME = "tlqr-drake-results"
SCHEMA_VERSION = 5
#: The schema ``tlqr-drake migrate`` turns into this one (montecarlo/migrate.py).
MIGRATABLE_SCHEMA = 4
STATUSES = ("ok", "failed", "diverged")

#: Scalar metric columns of the runs table, in export order.
METRIC_COLUMNS = (
    "J", "Jbar", "cost_ratio", "replans", "planning_time_s", "wall_time_s",
    "final_goal_error", "solver_failures",
    "min_interagent_distance", "close_steps", "communication_rounds", "messages",
    "state_bound_violations", "replan_fallbacks", "rejected_replans",
)
_INTEGER_METRICS = ("replans", "solver_failures", "close_steps", "communication_rounds",
                    "messages", "state_bound_violations", "replan_fallbacks",
                    "rejected_replans")
#: Added to schema 4 later (guarded replans, state bounds); older files get them on open.
_LATER_METRIC_COLUMNS = ("state_bound_violations", "replan_fallbacks", "rejected_replans")
#: Per-step series kept in the side table (JSON arrays).
SERIES_COLUMNS = ("planning_time_per_step", "replan_steps", "path", "nominal_path",
                  "states", "nominal_states", "controls", "nominal_controls")
#: Added to schema 3 later (full states, for animations); older files get them on open.
_LATER_SERIES_COLUMNS = ("states", "nominal_states", "controls", "nominal_controls")

#: The robot each sweep described (``core/robot_description.py``), so that reading a
#: store never imports its robot; created on open where missing (no schema bump).
_ROBOTS_TABLE = ("CREATE TABLE IF NOT EXISTS robots (sweep_id INTEGER PRIMARY KEY "
                 "REFERENCES sweeps(id), description TEXT NOT NULL)")

_SCHEMA = f"""
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE sweeps (
    id INTEGER PRIMARY KEY,
    created_at TEXT NOT NULL,
    scenario_name TEXT NOT NULL,
    scenario_hash TEXT NOT NULL,
    scenario_text TEXT NOT NULL,
    default_threshold REAL NOT NULL,
    default_control_horizon INTEGER NOT NULL,
    package_version TEXT NOT NULL,
    drake_version TEXT NOT NULL,
    code_digest TEXT NOT NULL,
    solver_options TEXT NOT NULL,
    base_seed INTEGER NOT NULL,
    grid TEXT NOT NULL,
    command TEXT NOT NULL
);
CREATE TABLE variants (
    hash TEXT PRIMARY KEY,
    scenario_hash TEXT NOT NULL,
    text TEXT NOT NULL,
    axes TEXT NOT NULL
);
CREATE TABLE runs (
    id INTEGER PRIMARY KEY,
    sweep_id INTEGER NOT NULL REFERENCES sweeps(id),
    scenario_hash TEXT NOT NULL,
    variant_hash TEXT NOT NULL REFERENCES variants(hash),
    algorithm TEXT NOT NULL,
    epsilon REAL NOT NULL,
    epsilon_key INTEGER NOT NULL,
    run INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN {STATUSES!r}),
    {", ".join(f"{c} {'INTEGER' if c in _INTEGER_METRICS else 'REAL'}" for c in METRIC_COLUMNS)},
    noise_sha256 TEXT,
    metrics TEXT,
    error TEXT,
    finished_at TEXT NOT NULL,
    UNIQUE (variant_hash, algorithm, epsilon_key, run)
);
CREATE TABLE series (
    run_id INTEGER PRIMARY KEY REFERENCES runs(id),
    {", ".join(f"{c} TEXT" for c in SERIES_COLUMNS)}
);
"""


class StoreError(ValueError):
    """The results file is not a tlqr-drake store (or of another version)."""


class StoreConflict(StoreError):
    """The store holds another scenario or another base seed than the sweep's."""


class StoreBusy(StoreError):
    """Another sweep is writing to this store."""


@dataclass(frozen=True)
class RunRecord:
    """What a worker sends back for one run: the spec, status, numbers, series."""

    spec: RunSpec
    status: str
    metrics: Mapping[str, Any]
    series: Mapping[str, Any]
    wall_time_s: float
    noise_sha256: str | None = None
    error: str | None = None


@dataclass(frozen=True)
class Manifest:
    """How a sweep was made: enough to rerun it and to trust its numbers."""

    scenario_name: str
    scenario_hash: str
    scenario_text: str
    default_threshold: float
    default_control_horizon: int
    package_version: str
    drake_version: str
    solver_options: Mapping[str, Any]
    base_seed: int
    grid: Mapping[str, Any]
    command: str
    #: sha256 of the package's source files: runs made by other code are flagged.
    code_digest: str = "unknown"
    #: the robot's description (``robot_description.describe``), for the readers.
    robot: Mapping[str, Any] | None = None


def check_store(path: Path) -> None:
    """Raise StoreError unless ``path`` is absent or a store of ours; reads only.

    Lets the command line refuse a foreign file before anything is created.
    """
    path = Path(path)
    if not path.exists():
        return
    if path.is_dir():
        raise StoreError(f"{path} is a directory, not a results file")
    with path.open("rb") as handle:
        header = handle.read(16)
    if header and header != b"SQLite format 3\x00":
        raise StoreError(f"{path} is not an SQLite file; refusing to touch it")
    if not header:
        raise StoreError(f"{path} is empty and not a tlqr-drake results file")
    connection = connect_readonly(path)
    try:
        _check_meta(connection, path)
    finally:
        connection.close()


def integrity_problems(path: Path, *, quick: bool = True) -> list[str]:
    """What SQLite's quick_check (or full integrity_check) finds wrong; [] if nothing.

    The quick check reads every page of the b-trees (not the index contents),
    so damage anywhere in the file, not only the first page's header, is found.
    """
    connection = connect_readonly(Path(path))
    try:
        pragma = "quick_check" if quick else "integrity_check"
        rows = [row[0] for row in connection.execute(f"PRAGMA {pragma}(20)")]
    except sqlite3.DatabaseError as error:
        return [str(error)]
    finally:
        connection.close()
    return [] if rows == ["ok"] else rows


def check_integrity(path: Path, *, quick: bool = True) -> None:
    """StoreError naming the damage unless SQLite's check passes."""
    problems = integrity_problems(path, quick=quick)
    if problems:
        shown = "; ".join(problems[:3]) + (f"; ... {len(problems) - 3} more"
                                           if len(problems) > 3 else "")
        raise StoreError(f"{path} is damaged (SQLite {'quick_check' if quick else 'integrity_check'}: "
                         f"{shown}); refusing to read it (`tlqr-drake check-store "
                         f"{Path(path).parent}` for the full check)")


def connect_readonly(path: Path) -> sqlite3.Connection:
    """Open without writing anything beside the file.

    Plain ``mode=ro`` on a WAL database still creates -wal and -shm files,
    which would litter a file that is then refused. Without a -wal file
    there is nothing uncommitted to read, so ``immutable=1`` (no journal at
    all) sees everything; with one, ``mode=ro`` reads it (the files exist).
    A read-only folder with a -wal but no -shm cannot be read at all by
    SQLite: that is reported as an error naming the file.
    """
    wal = Path(f"{path}-wal")
    mode = "mode=ro" if wal.exists() else "mode=ro&immutable=1"
    return sqlite3.connect(f"file:{_uri_path(path)}?{mode}", uri=True)


def _uri_path(path: Path) -> str:
    return quote(str(Path(path).resolve()))


def _check_meta(connection: sqlite3.Connection, path: Path) -> None:
    try:
        meta = dict(connection.execute("SELECT key, value FROM meta"))
    except sqlite3.DatabaseError as error:
        if "no such table" in str(error):
            raise StoreError(
                f"{path} is an SQLite file but not a tlqr-drake results store "
                "(no meta table); refusing to touch it") from None
        raise StoreError(f"{path} is corrupted or unreadable (SQLite: {error}); "
                         "refusing to touch it") from None
    if meta.get("format") != FORMAT_NAME:
        raise StoreError(f"{path} is not a tlqr-drake results store "
                         f"(format {meta.get('format')!r})")
    if meta.get("schema_version") == str(MIGRATABLE_SCHEMA):
        raise StoreError(f"{path} has schema version {MIGRATABLE_SCHEMA}, this version reads "
                         f"{SCHEMA_VERSION}: migrate it in place (a backup is kept beside "
                         f"it) with `tlqr-drake migrate {shlex.quote(str(path.parent))}`")
    if meta.get("schema_version") != str(SCHEMA_VERSION):
        raise StoreError(f"{path} has schema version {meta.get('schema_version')}, "
                         f"this version reads {SCHEMA_VERSION}")


class ResultsStore:
    """The results file of one output folder. Use as a context manager.

    Args:
        path: the SQLite file; created (with its schema) when absent.
        readonly: open without creating or writing (plot, report, export).
    """

    def __init__(self, path: Path | str, *, readonly: bool = False) -> None:
        self.path = Path(path)
        check_store(self.path)
        if readonly:
            if not self.path.exists():
                raise StoreError(f"{self.path}: no results file")
            self._db = connect_readonly(self.path)
        else:
            fresh = not self.path.exists()
            if fresh:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            _remove_stray_temporaries(self.path)
            if fresh:
                _create(self.path)
            self._db = sqlite3.connect(self.path)
            self._db.execute("PRAGMA synchronous=NORMAL")
            if not fresh:
                self._add_later_series_columns()
            with self._db:
                self._db.execute(_ROBOTS_TABLE)
        self._db.row_factory = sqlite3.Row

    def _add_later_series_columns(self) -> None:
        """Give a store made before the full-state series their (empty) columns."""
        present = {row[1] for row in self._db.execute("PRAGMA table_info(series)")}
        in_runs = {row[1] for row in self._db.execute("PRAGMA table_info(runs)")}
        with self._db:
            for column in _LATER_SERIES_COLUMNS:
                if column not in present:
                    self._db.execute(f"ALTER TABLE series ADD COLUMN {column} TEXT")
            for column in _LATER_METRIC_COLUMNS:
                if column not in in_runs:
                    self._db.execute(f"ALTER TABLE runs ADD COLUMN {column} INTEGER")

    def __enter__(self) -> "ResultsStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    # -- writing ---------------------------------------------------------------

    def check_compatible(self, scenario_name: str, scenario_hash: str, base_seed: int) -> None:
        """Refuse a sweep whose scenario or base seed differs from the stored runs'.

        One store holds one scenario and one base seed: the summary, report
        and figures describe the whole store, and a run's key does not name
        the seed, so a second seed would be silently skipped as "done".

        Raises:
            StoreConflict: naming what the store holds and how to go on.
        """
        held = self._db.execute(
            "SELECT DISTINCT sweeps.scenario_name, sweeps.scenario_hash, sweeps.base_seed "
            "FROM sweeps JOIN runs ON runs.sweep_id = sweeps.id").fetchall()
        for name, stored_hash, seed in held:
            if stored_hash != scenario_hash:
                raise StoreConflict(
                    f"{self.path} holds runs of scenario {name!r} ({stored_hash[:12]}), "
                    f"not of {scenario_name!r} ({scenario_hash[:12]}); one scenario a "
                    "store: use another --out")
            if seed != base_seed:
                raise StoreConflict(
                    f"{self.path} holds runs of --seed {seed}, not --seed {base_seed}; "
                    f"resume with --seed {seed} or use another --out for the new seed")

    def add_manifest(self, manifest: Manifest) -> int:
        """Record a sweep's manifest; returns its id (runs refer to it)."""
        with self._db:
            cursor = self._db.execute(
                "INSERT INTO sweeps (created_at, scenario_name, scenario_hash, "
                "scenario_text, default_threshold, default_control_horizon, package_version, "
                "drake_version, code_digest, solver_options, base_seed, grid, command) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (_now(), manifest.scenario_name, manifest.scenario_hash,
                 manifest.scenario_text, float(manifest.default_threshold),
                 int(manifest.default_control_horizon), manifest.package_version,
                 manifest.drake_version, manifest.code_digest,
                 _dumps(manifest.solver_options),
                 int(manifest.base_seed), _dumps(manifest.grid), manifest.command))
            if manifest.robot is not None:
                self._db.execute("INSERT INTO robots VALUES (?, ?)",
                                 (cursor.lastrowid, _dumps(manifest.robot)))
        return int(cursor.lastrowid)

    def runs_by_code_digest(self, scenario_hash: str) -> dict[str, int]:
        """How many stored runs of a scenario each version of the code made."""
        rows = self._db.execute(
            "SELECT sweeps.code_digest, COUNT(*) FROM runs JOIN sweeps "
            "ON runs.sweep_id = sweeps.id WHERE runs.scenario_hash = ? "
            "GROUP BY sweeps.code_digest", (scenario_hash,)).fetchall()
        return {digest: int(count) for digest, count in rows}

    def add_variants(self, scenario_hash: str,
                     variants: Sequence[tuple[str, str, Mapping[str, Any]]]) -> None:
        """Record (hash, text, axis values) of a sweep's variants of scenario ``scenario_hash``.

        A variant already stored keeps its text; axis values of a later study
        are added to its record (a variant can be on several sweeps' axes).
        """
        with self._db:
            for variant_hash, text, axes in variants:
                row = self._db.execute("SELECT axes FROM variants WHERE hash = ?",
                                       (variant_hash,)).fetchone()
                if row is None:
                    self._db.execute("INSERT INTO variants VALUES (?, ?, ?, ?)",
                                     (variant_hash, scenario_hash, text,
                                      _dumps(_jsonable(dict(axes)))))
                else:
                    merged = {**json.loads(row[0]), **_jsonable(dict(axes))}
                    self._db.execute("UPDATE variants SET axes = ? WHERE hash = ?",
                                     (_dumps(merged), variant_hash))

    def variants(self, scenario_hash: str | None = None) -> dict[str, dict[str, Any]]:
        """hash -> {"text", "axes"} of the stored variants (optionally of one scenario).

        A text whose sha256 is not its hash (an edited variant: its runs would
        be read as another scenario's) is a StoreError naming it.
        """
        query, args = "SELECT hash, text, axes FROM variants", ()
        if scenario_hash is not None:
            query, args = query + " WHERE scenario_hash = ?", (scenario_hash,)
        out = {}
        for variant_hash, text, axes in self._db.execute(query, args):
            field = f"variants.text (variant {str(variant_hash)[:12]})"
            if not isinstance(text, str) or \
                    hashlib.sha256(text.encode()).hexdigest() != variant_hash:
                raise self._tampered(field, "its sha256 is not the variant's hash")
            out[variant_hash] = {"text": text, "axes": self._decoded(
                f"variants.axes (variant {variant_hash[:12]})", axes, dict)}
        return out

    def add_run(self, sweep_id: int, scenario_hash: str, record: RunRecord) -> bool:
        """Store one finished run and its series atomically.

        Returns:
            True if stored, False if the run was already there (left untouched).
        """
        if record.status not in STATUSES:
            raise ValueError(f"unknown status {record.status!r}")
        spec = record.spec
        metrics = dict(record.metrics)
        metrics["wall_time_s"] = record.wall_time_s
        values = [_scalar(metrics.get(c)) for c in METRIC_COLUMNS]
        with self._db:
            cursor = self._db.execute(
                "INSERT INTO runs (sweep_id, scenario_hash, variant_hash, algorithm, epsilon, "
                "epsilon_key, run, seed, status, "
                f"{', '.join(METRIC_COLUMNS)}, noise_sha256, metrics, error, finished_at) "
                f"VALUES ({', '.join('?' * (13 + len(METRIC_COLUMNS)))}) "
                "ON CONFLICT DO NOTHING",
                (sweep_id, scenario_hash, spec.variant, spec.algorithm, spec.epsilon,
                 value_key(spec.epsilon), spec.run, spec.seed, record.status,
                 *values, record.noise_sha256, _dumps(_jsonable(record.metrics)),
                 record.error, _now()))
            if cursor.rowcount != 1:
                return False
            run_id = cursor.lastrowid
            self._db.execute(
                f"INSERT INTO series (run_id, {', '.join(SERIES_COLUMNS)}) "
                f"VALUES (?, {', '.join('?' * len(SERIES_COLUMNS))})",
                (run_id, *(_series_json(record.series.get(c)) for c in SERIES_COLUMNS)))
        return True

    def delete_failed(self, scenario_hash: str) -> int:
        """Drop failed runs of a scenario so that a rerun retries them."""
        with self._db:
            self._db.execute(
                "DELETE FROM series WHERE run_id IN (SELECT id FROM runs "
                "WHERE scenario_hash = ? AND status = 'failed')", (scenario_hash,))
            cursor = self._db.execute(
                "DELETE FROM runs WHERE scenario_hash = ? AND status = 'failed'",
                (scenario_hash,))
        return cursor.rowcount

    # -- reading ---------------------------------------------------------------

    def finished_keys(self, scenario_hash: str) -> set[tuple[str, str, int, int]]:
        """Keys (as RunSpec.key) of every stored run of a scenario's variants."""
        rows = self._db.execute(
            "SELECT variant_hash, algorithm, epsilon_key, run FROM runs "
            "WHERE scenario_hash = ?", (scenario_hash,))
        return {tuple(row) for row in rows}

    def latest_manifest(self) -> dict[str, Any]:
        """The most recent sweep's manifest (solver options and grid decoded)."""
        row = self._db.execute("SELECT * FROM sweeps ORDER BY id DESC LIMIT 1").fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no sweep recorded (the sweeps table is empty)")
        manifest = dict(row)
        for column in ("scenario_name", "scenario_hash", "scenario_text", "command"):
            if not isinstance(manifest[column], str):
                raise self._tampered(f"sweeps.{column}", "expected text")
        for column, kind in (("default_threshold", (int, float)),
                             ("default_control_horizon", int), ("base_seed", int)):
            if not isinstance(manifest[column], kind) or isinstance(manifest[column], bool):
                raise self._tampered(f"sweeps.{column}", f"expected a number, got "
                                                          f"{manifest[column]!r:.40}")
        for column in ("solver_options", "grid"):
            manifest[column] = self._decoded(f"sweeps.{column}", manifest[column], dict)
        manifest["robot"] = self._robot_description(int(manifest["id"]))
        return manifest

    def _robot_description(self, sweep_id: int) -> dict[str, Any] | None:
        """The robot the sweep described; None for stores made before descriptions."""
        try:
            row = self._db.execute("SELECT description FROM robots WHERE sweep_id = ?",
                                   (sweep_id,)).fetchone()
        except sqlite3.OperationalError as error:
            if "no such table" in str(error):
                return None
            raise
        return None if row is None else self._decoded("robots.description", row[0], dict)

    def _decoded(self, field: str, text: Any, kind: type) -> Any:
        """JSON ``text`` of a store field as ``kind``; StoreError naming the field."""
        try:
            value = json.loads(text)
        except (TypeError, ValueError) as error:
            raise self._tampered(field, f"not JSON ({error})") from None
        if not isinstance(value, kind):
            raise self._tampered(field, f"expected a JSON {kind.__name__}, got "
                                        f"{type(value).__name__}")
        return value

    def _tampered(self, field: str, detail: str) -> StoreError:
        return StoreError(f"{self.path}: field {field} is damaged: {detail}; the store was "
                          "edited or corrupted (`tlqr-drake check-store`)")

    def runs(self, scenario_hash: str | None = None) -> list[dict[str, Any]]:
        """Every run row (as dicts, ordered by id), optionally of one scenario.

        Each row also has its variant's ``SETTING_COLUMNS`` (threshold, H_c,
        trigger rule and scope, read from the variant's text).
        """
        query = "SELECT * FROM runs"
        args: tuple = ()
        if scenario_hash is not None:
            query += " WHERE scenario_hash = ?"
            args = (scenario_hash,)
        rows = [dict(r) for r in self._db.execute(query + " ORDER BY id", args)]
        settings = variant_columns({h: v["text"] for h, v in self.variants().items()})
        for row in rows:
            row["metrics"] = (self._decoded(f"runs.metrics (run id {row['id']})",
                                            row["metrics"], dict) if row["metrics"] else {})
            for column in METRIC_COLUMNS:
                if isinstance(row[column], (str, bytes)):
                    raise self._tampered(f"runs.{column} (run id {row['id']})",
                                         f"expected a number, got {row[column]!r:.40}")
            if row["variant_hash"] not in settings:
                raise self._tampered(f"runs.variant_hash (run id {row['id']})",
                                     "no such variant in the variants table")
            row.update(settings[row["variant_hash"]])
        return rows

    def series(self, run_id: int) -> dict[str, Any]:
        """The per-step series of one run (decoded JSON)."""
        row = self._db.execute("SELECT * FROM series WHERE run_id = ?", (run_id,)).fetchone()
        if row is None:
            return {c: None for c in SERIES_COLUMNS}
        present = row.keys()  # a read-only older store may lack the later columns
        return {c: self._decoded(f"series.{c} (run id {run_id})", row[c], object)
                if c in present and row[c] is not None else None for c in SERIES_COLUMNS}


#: Columns a run row gets from its variant: name -> the scenario field it shows.
SETTING_COLUMNS = {"threshold": "trigger.threshold", "control_horizon": "control_horizon",
                   "trigger": "trigger.rule", "trigger_scope": "trigger.scope"}


def variant_columns(texts: Mapping[str, str], fields: Sequence[str] = ()
                    ) -> dict[str, dict[str, Any]]:
    """hash -> {column: value} of each variant text: the SETTING_COLUMNS and ``fields``.

    A field's column is named by its path; a list value is JSON text (so
    that it can be compared and grouped by).
    """
    columns = [*SETTING_COLUMNS.items(), *((f, f) for f in fields if f not in SETTING_COLUMNS)]
    out = {}
    for variant_hash, text in texts.items():
        values = {}
        for column, field in columns:
            value = text_field_value(text, field)
            values[column] = json.dumps(value) if isinstance(value, (list, dict)) else value
        out[variant_hash] = values
    return out
def _remove_stray_temporaries(path: Path) -> None:
    """Delete what a creation killed half-way left (``.results.sqlite.PID.tmp``, its
    journal files) when process PID is gone; a live creator's file is left alone."""
    for stray in path.parent.glob(f".{path.name}.*.tmp*"):
        pid = stray.name[len(path.name) + 2:].split(".", 1)[0]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            stray.unlink(missing_ok=True)
        except PermissionError:
            pass   # another user's live process


def _create(path: Path) -> None:
    """Create a complete store (schema and format record) at ``path`` atomically.

    Built in a temporary file beside it, then hard-linked into place: a kill
    at any instant leaves either no store or a complete one (at worst a
    stray ``.results.sqlite.*.tmp``), and of two sweeps racing to create it
    one wins and the other opens the winner's.
    """
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.unlink(missing_ok=True)
    try:
        db = sqlite3.connect(temporary)
        try:
            db.execute("PRAGMA journal_mode=WAL")
            with db:
                for statement in _SCHEMA.split(";"):
                    if statement.strip():
                        db.execute(statement)
                db.executemany(
                    "INSERT INTO meta VALUES (?, ?)",
                    [("format", FORMAT_NAME), ("schema_version", str(SCHEMA_VERSION))])
        finally:
            db.close()
        try:
            os.link(temporary, path)
        except FileExistsError:
            pass
    finally:
        temporary.unlink(missing_ok=True)


@contextlib.contextmanager
def store_lock(path: Path | str) -> Iterator[None]:
    """Hold ``<store>.lock`` for a sweep's lifetime; refuse if another sweep holds it.

    An advisory ``flock``: the kernel drops it when the holder dies, even by
    SIGKILL, so a killed sweep never leaves a stale lock behind.

    Raises:
        StoreBusy: another process holds the lock.
    """
    lock_path = Path(f"{path}.lock")
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    handle = open(lock_path, "a+")
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise StoreBusy(
                f"{path} is being written by another sweep ({holder}); wait for it to "
                "finish (then rerun to add what is missing) or use another --out") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}")
        handle.flush()
        yield
    finally:
        handle.close()


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _scalar(value: Any) -> Any:
    """A metric as SQLite stores it: NaN becomes NULL, +-inf stays."""
    if value is None:
        return None
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int):
        return value
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(value) else value


def _jsonable(value: Any) -> Any:
    """Convert numpy arrays and scalars, and non-finite floats, to plain JSON."""
    if value is None:
        return None
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def _series_json(value: Any) -> str:
    """``_dumps(_jsonable(value))`` of a per-step series (nested lists of numbers), without
    the walk over every element where JSON takes the list as it is (plain finite floats,
    the usual case): a few thousand values a run, stored by the sweep's one parent."""
    if isinstance(value, list):
        try:
            return _dumps(value)
        except (TypeError, ValueError):  # numpy values, or a float that is not finite
            pass
    return _dumps(_jsonable(value))


def _dumps(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"), allow_nan=False)
