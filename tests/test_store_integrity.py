"""Damaged and edited stores: SQLite's check on open, `check-store`, and one line
naming the store and the field instead of a traceback."""

import json
import shutil
from contextlib import closing
import sqlite3

import numpy as np
import pytest

from tlqr_drake.cli import main
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep


@pytest.fixture(scope="module")
def good(tmp_path_factory, car):
    folder = tmp_path_factory.mktemp("good")
    run_sweep(car, SweepRequest(["tlqr2", "tlqr"], [0.3], 3), folder / "results.sqlite",
              InlineExecutor(), progress=False)
    return folder


def _copy(good, tmp_path):
    folder = tmp_path / "store"
    folder.mkdir()
    shutil.copy(good / "results.sqlite", folder / "results.sqlite")
    return folder


def _line(capsys, argv):
    status = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return status, err[0]


def test_a_good_store_passes_check_store(good, capsys):
    assert main(["check-store", str(good)]) == 0
    out = capsys.readouterr().out.strip()
    assert out == (f"{good / 'results.sqlite'}: ok (6 run(s); latest sweep of 'car'; SQLite "
                   "integrity_check passed, every field decodes)")


def test_damage_past_the_first_page_is_named_by_every_reader_and_by_a_resume(
        good, tmp_path, capsys):
    """Item 7: 4 KB overwritten past page 1 used to be read with exit 0."""
    folder = _copy(good, tmp_path)
    store = folder / "results.sqlite"
    with closing(sqlite3.connect(store)) as db:
        page_size = db.execute("PRAGMA page_size").fetchone()[0]
        pages = db.execute("PRAGMA page_count").fetchone()[0]
    assert pages >= 8
    offset = page_size * (pages // 2)             # a page in the middle, far past page 1
    with store.open("r+b") as handle:
        handle.seek(offset)
        handle.write(np.random.default_rng(0).bytes(4096))
    damaged = store.read_bytes()
    for argv in (["report", str(folder)], ["plot", str(folder)],
                 ["export", str(folder), "--csv", str(tmp_path / "r.csv")],
                 ["animate", str(folder), "--epsilon", "0.3", "--run", "0",
                  "--out", str(tmp_path / "a.html")],
                 ["sweep", "--scenario", "car", "--algorithms", "tlqr", "--epsilons", "0.3",
                  "--runs", "3", "--workers", "0", "--no-progress", "--out", str(folder)]):
        status, line = _line(capsys, argv)
        where = "--out: " if argv[0] == "sweep" else ""
        # (SQLite's own words depend on which page the bytes hit)
        assert status == 2 and line.startswith(
            f"tlqr-drake {argv[0]}: error: {where}{store} is damaged (SQLite quick_check: "
            ), line
        assert line.endswith(f"refusing to read it (`tlqr-drake check-store {folder}` for "
                             "the full check)")
    status, line = _line(capsys, ["check-store", str(folder)])
    assert status == 2 and "is damaged (SQLite integrity_check: " in line
    assert store.read_bytes() == damaged
    assert sorted(p.name for p in folder.iterdir()) == ["results.sqlite"]
    assert not (tmp_path / "r.csv").exists() and not (tmp_path / "a.html").exists()


@pytest.mark.parametrize("edit, command, field", [
    ("UPDATE sweeps SET grid = '{not json'", "report", "field sweeps.grid is damaged: not JSON"),
    ("UPDATE sweeps SET solver_options = '[1, 2'", "plot",
     "field sweeps.solver_options is damaged: not JSON"),
    ("UPDATE sweeps SET grid = '[1, 2]'", "report",
     "field sweeps.grid is damaged: expected a JSON dict, got list"),
    ("UPDATE runs SET cost_ratio = 'cheap' WHERE id = 2", "export",
     "field runs.cost_ratio (run id 2) is damaged: expected a number, got 'cheap'"),
    ("UPDATE runs SET cost_ratio = 'cheap' WHERE id = 2", "report",
     "field runs.cost_ratio (run id 2) is damaged: expected a number, got 'cheap'"),
    ("UPDATE robots SET description = 'x'", "animate",
     "field robots.description is damaged: not JSON"),
    ("DELETE FROM robots; DELETE FROM runs; DELETE FROM series; DELETE FROM sweeps", "report",
     "no sweep recorded (the sweeps table is empty)"),
])
def test_a_tampered_field_is_one_line_naming_the_store_and_the_field(
        good, tmp_path, capsys, edit, command, field):
    """Item 8: these were JSONDecodeError, ValueError and StoreError tracebacks."""
    folder = _copy(good, tmp_path)
    with closing(sqlite3.connect(folder / "results.sqlite")) as db:
        db.executescript(edit)
    extra = {"export": ["--csv", str(tmp_path / "r.csv")],
             "animate": ["--epsilon", "0.3", "--run", "0", "--out", str(tmp_path / "a.html")]}
    status, line = _line(capsys, [command, str(folder), *extra.get(command, [])])
    assert status == 2
    assert line.startswith(f"tlqr-drake {command}: error: {folder / 'results.sqlite'}: ")
    assert field in line
    status, line = _line(capsys, ["check-store", str(folder)])
    assert status == 2 and field.split(" is damaged")[0] in line


def test_reading_leaves_no_journal_files_beside_the_store(good, tmp_path, capsys):
    """Read-only readers open with immutable=1 when there is no -wal: nothing is
    created beside the store, so a read-only folder reads too."""
    folder = _copy(good, tmp_path)
    assert main(["export", str(folder), "--csv", str(tmp_path / "r.csv")]) == 0
    assert main(["check-store", str(folder)]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in folder.iterdir()) == ["results.sqlite"]
    rows = (tmp_path / "r.csv").read_text().splitlines()
    assert len(rows) == 7 and json.dumps(rows[0])
