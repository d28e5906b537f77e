"""A schema-4 store (made by the code before variants, checked in) migrates with nothing lost.

The fixture tests/fixtures/schema4/ was written by the schema-4 code: a car
sweep (tlqr, tlqr2, mpc; eps 0.3, 0.6; 2 runs; --thresholds 0.02,0.05) and a
second sweep (tlqr2 --triggers initial) into one store, with that code's
export (export.csv) and summary table (summary.csv) beside it.
"""

import json
import shutil
import sqlite3

import pandas as pd
import pytest

from tlqr_drake.analysis.export import export_frame
from tlqr_drake.analysis.report import write_summary
from tlqr_drake.cli.sweep import main
from tlqr_drake.core.scenario import parse_scenario
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.grid import Axis
from tlqr_drake.montecarlo.migrate import migrate_store
from tlqr_drake.montecarlo.store import ResultsStore, StoreError
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep

from pathlib import Path

FIXTURE = Path(__file__).parent / "fixtures" / "schema4"
OLD_EXPORT_COLUMNS = list(pd.read_csv(FIXTURE / "export.csv", nrows=0).columns)


def _dump(path):
    """Every table's schema and rows, as SQL text."""
    with sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True) as db:
        return list(db.iterdump())


@pytest.fixture
def migrated(tmp_path, capsys):
    folder = tmp_path / "old sweep"
    folder.mkdir()
    shutil.copy(FIXTURE / "results.sqlite", folder / "results.sqlite")
    with pytest.raises(StoreError, match=f"`tlqr-drake migrate '{folder}'`"):
        ResultsStore(folder / "results.sqlite", readonly=True)
    assert main(["migrate", str(folder)]) == 0
    assert "schema version 5" in capsys.readouterr().err
    assert _dump(folder / "results.sqlite.schema-4.bak") == _dump(FIXTURE / "results.sqlite")
    return folder


def test_a_migrated_store_exports_the_same_runs_as_before(migrated):
    before = pd.read_csv(FIXTURE / "export.csv")
    after = export_frame(migrated / "results.sqlite")
    assert len(after) == len(before) == 18
    pd.testing.assert_frame_equal(after[OLD_EXPORT_COLUMNS].astype(before.dtypes.to_dict()),
                                  before, check_exact=True)


def test_a_migrated_store_gives_the_same_summary_table(migrated, tmp_path):
    write_summary(migrated / "results.sqlite", tmp_path)
    before = pd.read_csv(FIXTURE / "summary.csv")
    after = pd.read_csv(tmp_path / "summary.csv")
    # Every cell, count, mean, std and pair count as the old code wrote them; the
    # intervals' method changed since (t -> bootstrap), so those columns are not compared.
    same = [c for c in before.columns if "_ci_" not in c]
    assert len(same) == len(before.columns) - 10 == 18 and len(after) == len(before) == 8
    pd.testing.assert_frame_equal(after[same], before[same], check_exact=True)


def test_every_series_stays_with_its_run(migrated):
    def series(path):
        with sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True) as db:
            return db.execute("SELECT runs.algorithm, runs.epsilon, runs.run, runs.noise_sha256, "
                              "series.path, series.states FROM runs JOIN series "
                              "ON series.run_id = runs.id ORDER BY runs.id").fetchall()

    assert series(migrated / "results.sqlite") == series(FIXTURE / "results.sqlite")


def _axes(store):
    with ResultsStore(store, readonly=True) as opened:
        return sorted(json.dumps(v["axes"], sort_keys=True) for v in opened.variants().values())


def test_the_migrated_runs_are_the_runs_the_new_grid_asks_for(migrated):
    store = migrated / "results.sqlite"
    with ResultsStore(store, readonly=True) as opened:   # the car as the fixture's sweep had it
        car = parse_scenario(opened.latest_manifest()["scenario_text"], name="car")
    # Each variant records the fields its sweep set away from the scenario's values.
    assert _axes(store) == ['{"trigger.rule": "initial"}', '{"trigger.threshold": 0.05}', "{}"]
    threshold_study = SweepRequest(["tlqr", "tlqr2", "mpc"], [0.3, 0.6], 2, base_seed=3,
                                   axes=[Axis("trigger.threshold", (0.02, 0.05))])
    outcome = run_sweep(car, threshold_study, store, InlineExecutor(), progress=False)
    assert (outcome.total, outcome.skipped, outcome.completed) == (16, 16, 0)
    rule_study = SweepRequest(["tlqr2"], [0.3], 2, base_seed=3,
                              axes=[Axis("trigger.rule", ("initial",))])
    assert run_sweep(car, rule_study, store, InlineExecutor(), progress=False).skipped == 2
    assert _axes(store) == ['{"trigger.rule": "initial"}', '{"trigger.threshold": 0.02}',
                            '{"trigger.threshold": 0.05}']


def test_a_second_migration_is_refused_and_changes_nothing(migrated):
    store = migrated / "results.sqlite"
    before = store.read_bytes()
    with pytest.raises(StoreError, match="schema-4.bak exists"):
        migrate_store(store)
    (migrated / "results.sqlite.schema-4.bak").unlink()
    with pytest.raises(StoreError, match="already has schema version 5"):
        migrate_store(store)
    assert store.read_bytes() == before
