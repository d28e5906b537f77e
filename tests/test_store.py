"""The SQLite results store: schema, one row a run, no duplicates, foreign files refused."""

import hashlib
import math
import sqlite3

import pytest

from tlqr_drake.montecarlo.grid import RunSpec
from tlqr_drake.montecarlo.store import Manifest, ResultsStore, RunRecord, StoreError, check_store


def _manifest():
    return Manifest(
        scenario_name="car", scenario_hash="h" * 64, scenario_text="robot: car\n",
        default_threshold=0.02, default_control_horizon=7, package_version="0.1.0",
        drake_version="1.51.1", solver_options={"initial": {"name": "ipopt"}},
        base_seed=3, grid={"runs": 2}, command="tlqr-drake sweep ...")


VARIANT_TEXT = "robot: car\n"
VARIANT = hashlib.sha256(VARIANT_TEXT.encode()).hexdigest()


def _record(run=0, status="ok", J=2.0, epsilon=0.4):
    spec = RunSpec("tlqr2", epsilon, run, 1234 + run, VARIANT)
    return RunRecord(
        spec=spec, status=status,
        metrics={"J": J, "Jbar": 1.0, "cost_ratio": J, "replans": 3,
                 "planning_time_s": 0.5, "final_goal_error": 0.01, "solver_failures": 0},
        series={"planning_time_per_step": [0.2, 0.0, 0.3], "replan_steps": [2],
                "path": [[[0.0, 1.0]], [[0.5, 1.5]]]},
        wall_time_s=0.7, noise_sha256="ab" * 32)


def test_a_run_and_its_series_read_back_with_the_manifest(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        sweep = store.add_manifest(_manifest())
        store.add_variants("h" * 64, [(VARIANT, VARIANT_TEXT, {})])
        assert store.add_run(sweep, "h" * 64, _record())
        (row,) = store.runs()
        manifest = store.latest_manifest()
        series = store.series(row["id"])
    assert (row["algorithm"], row["epsilon"], row["run"], row["seed"]) == ("tlqr2", 0.4, 0, 1234)
    assert (row["J"], row["cost_ratio"], row["replans"], row["wall_time_s"]) == (2.0, 2.0, 3, 0.7)
    assert row["status"] == "ok" and row["min_interagent_distance"] is None
    assert series["replan_steps"] == [2] and series["path"][1] == [[0.5, 1.5]]
    assert manifest["solver_options"] == {"initial": {"name": "ipopt"}}
    assert manifest["base_seed"] == 3 and manifest["scenario_text"] == "robot: car\n"


def test_the_journal_is_wal(tmp_path):
    ResultsStore(tmp_path / "r.sqlite").close()
    with sqlite3.connect(tmp_path / "r.sqlite") as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_second_insert_of_the_same_run_is_ignored_and_the_first_kept(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        sweep = store.add_manifest(_manifest())
        store.add_variants("h" * 64, [(VARIANT, VARIANT_TEXT, {})])
        assert store.add_run(sweep, "h" * 64, _record(J=2.0))
        assert not store.add_run(sweep, "h" * 64, _record(J=5.0))
        assert store.add_run(sweep, "h" * 64, _record(run=1))
        rows = store.runs()
        assert [r["J"] for r in rows] == [2.0, 2.0]
        assert store.finished_keys("h" * 64) == {
            (VARIANT, "tlqr2", 400_000, 0), (VARIANT, "tlqr2", 400_000, 1)}
        with sqlite3.connect(tmp_path / "r.sqlite") as db:
            assert db.execute("SELECT COUNT(*) FROM series").fetchone()[0] == 2


def test_non_finite_costs_are_kept_as_inf_or_null(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        sweep = store.add_manifest(_manifest())
        store.add_variants("h" * 64, [(VARIANT, VARIANT_TEXT, {})])
        store.add_run(sweep, "h" * 64, _record(run=0, status="diverged", J=math.inf))
        store.add_run(sweep, "h" * 64, _record(run=1, status="diverged", J=math.nan))
        first, second = store.runs()
    assert first["J"] == math.inf and first["status"] == "diverged"
    assert second["J"] is None


def test_failed_runs_can_be_dropped_for_a_retry(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        sweep = store.add_manifest(_manifest())
        store.add_variants("h" * 64, [(VARIANT, VARIANT_TEXT, {})])
        store.add_run(sweep, "h" * 64, _record(run=0))
        store.add_run(sweep, "h" * 64, _record(run=1, status="failed"))
        assert store.delete_failed("h" * 64) == 1
        assert [r["run"] for r in store.runs()] == [0]


def test_unknown_status_is_refused(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as store:
        with pytest.raises(ValueError, match="status"):
            store.add_run(store.add_manifest(_manifest()), "h" * 64, _record(status="meh"))


@pytest.mark.parametrize("content", [b"x,y\n1,2\n", b""])
def test_a_file_that_is_not_sqlite_is_refused_and_left_alone(tmp_path, content):
    path = tmp_path / "results.sqlite"
    path.write_bytes(content)
    with pytest.raises(StoreError, match="not"):
        ResultsStore(path)
    assert path.read_bytes() == content


def test_an_sqlite_file_of_another_program_is_refused_and_left_alone(tmp_path):
    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE runs (x)")
        db.execute("INSERT INTO runs VALUES (1)")
    before = path.read_bytes()
    with pytest.raises(StoreError, match="not a tlqr-drake results store"):
        check_store(path)
    with pytest.raises(StoreError):
        ResultsStore(path)
    assert path.read_bytes() == before


def test_a_store_of_another_schema_version_is_refused(tmp_path):
    path = tmp_path / "results.sqlite"
    ResultsStore(path).close()
    with sqlite3.connect(path) as db:
        db.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    with pytest.raises(StoreError, match="schema version 99"):
        ResultsStore(path, readonly=True)


def test_a_variant_is_stored_once_and_a_later_study_adds_its_axis_values(tmp_path):
    other_text = "robot: car\ndt: 0.2\n"
    other = hashlib.sha256(other_text.encode()).hexdigest()
    with ResultsStore(tmp_path / "r.sqlite") as store:
        store.add_variants("h" * 64, [(VARIANT, VARIANT_TEXT, {"trigger.threshold": 0.05})])
        store.add_variants("h" * 64, [(VARIANT, "ignored", {"dt": 0.1}),
                                      (other, other_text, {"dt": 0.2})])
        variants = store.variants("h" * 64)
    assert variants == {
        VARIANT: {"text": VARIANT_TEXT, "axes": {"trigger.threshold": 0.05, "dt": 0.1}},
        other: {"text": other_text, "axes": {"dt": 0.2}}}


def test_an_edited_variant_text_or_a_run_without_its_variant_is_named(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultsStore(path) as store:
        sweep = store.add_manifest(_manifest())
        store.add_variants("h" * 64, [(VARIANT, VARIANT_TEXT, {})])
        store.add_run(sweep, "h" * 64, _record())
    with sqlite3.connect(path) as db:
        db.execute("UPDATE variants SET text = 'robot: car\ndt: 9\n'")
    with ResultsStore(path, readonly=True) as store:
        with pytest.raises(StoreError, match=r"field variants.text \(variant "
                                             + VARIANT[:12] + r"\) is damaged: its sha256"):
            store.runs()
    with sqlite3.connect(path) as db:
        db.execute("DELETE FROM variants")
    with ResultsStore(path, readonly=True) as store:
        with pytest.raises(StoreError, match=r"runs.variant_hash \(run id 1\) is damaged: "
                                             "no such variant"):
            store.runs()


def test_a_schema_4_store_is_refused_with_the_command_that_migrates_it(tmp_path):
    path = tmp_path / "my results" / "results.sqlite"
    ResultsStore(path).close()
    with sqlite3.connect(path) as db:
        db.execute("UPDATE meta SET value = '4' WHERE key = 'schema_version'")
    with pytest.raises(StoreError) as refused:
        ResultsStore(path, readonly=True)
    assert f"`tlqr-drake migrate '{path.parent}'`" in str(refused.value)
