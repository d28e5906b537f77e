"""The overwrite rule, command by command: never a store, never a file tlqr-drake did
not write (without --force), the suffix and the folder checked before any work."""

import hashlib

import importlib

import pytest

from tlqr_drake.cli import main
from tlqr_drake.cli.output_paths import RECORD_NAME, written_here
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep


@pytest.fixture(scope="module")
def store_dir(tmp_path_factory, car):
    folder = tmp_path_factory.mktemp("store")
    run_sweep(car, SweepRequest(["tlqr2"], [0.3], 1), folder / "results.sqlite",
              InlineExecutor(), progress=False)
    return folder


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _refused(capsys, argv):
    """Exit status 2 and exactly one line on stderr; returns that line."""
    try:
        code = main(argv)
    except SystemExit as stop:
        code = stop.code
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    return lines[0]


def _no_work(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("work started before the output was checked")

    # The commands import their writers where they write (cli/sweep.py).
    monkeypatch.setattr(importlib.import_module("tlqr_drake.plotting.figures"), "write_figures",
                        refuse)
    animate = importlib.import_module("tlqr_drake.cli.animate")
    monkeypatch.setattr(animate, "load_stored_runs", refuse)
    monkeypatch.setattr(animate, "simulate", refuse)
    monkeypatch.setattr(importlib.import_module("tlqr_drake.cli.simulate"), "simulate", refuse)


def test_animate_onto_the_store_or_its_companions_leaves_them_intact(store_dir, capsys,
                                                                     monkeypatch):
    _no_work(monkeypatch)
    store = store_dir / "results.sqlite"
    before = _sha(store)
    for target in (store, store_dir / "results.sqlite-wal", store_dir / "results.sqlite.lock"):
        for flag in ("--out", "--gif"):
            line = _refused(capsys, ["animate", str(store_dir), "--epsilon", "0.3", "--run",
                                     "0", flag, str(target), "--force"])
            assert line == (f"tlqr-drake animate: error: {flag} {target}: is a results store "
                            "(or one of its files); choose another file")
    assert _sha(store) == before
    assert not (store_dir / "results.sqlite-wal").exists()


def test_animate_suffixes_are_checked_before_reading_anything(store_dir, tmp_path, capsys,
                                                              monkeypatch):
    _no_work(monkeypatch)
    png = tmp_path / "x.png"
    assert _refused(capsys, ["animate", "--out", str(png)]) == (
        f"tlqr-drake animate: error: --out {png}: expected a file ending in .html, .htm "
        "(got '.png')")
    page = tmp_path / "x.html"
    assert _refused(capsys, ["animate", "--gif", str(page)]) == (
        f"tlqr-drake animate: error: --gif {page}: expected a file ending in .gif "
        "(got '.html')")
    assert _refused(capsys, ["animate", "--out", ""]) == (
        "tlqr-drake animate: error: --out .: an empty path or the current folder; give a "
        "file name")
    assert not png.exists() and not page.exists()


def test_animate_over_a_foreign_file_needs_force_and_then_its_own_file_does_not(
        store_dir, tmp_path, capsys):
    notes = tmp_path / "notes.html"
    notes.write_text("<p>mine</p>")
    argv = ["animate", str(store_dir), "--epsilon", "0.3", "--run", "0", "--out", str(notes)]
    assert _refused(capsys, argv) == (
        f"tlqr-drake animate: error: --out {notes}: exists and was not written by "
        "tlqr-drake; remove it or pass --force")
    assert notes.read_text() == "<p>mine</p>"
    assert main([*argv, "--force"]) == 0
    assert notes.read_text().startswith("<!DOCTYPE html>") and "<p>mine</p>" not in notes.read_text()
    assert written_here(notes)
    assert main(argv) == 0              # its own page: rewritten without --force
    capsys.readouterr()
    with notes.open("a") as handle:     # edited by hand: someone else's now
        handle.write("<!-- my edit -->")
    assert not written_here(notes)
    assert "was not written by tlqr-drake" in _refused(capsys, argv)
    capsys.readouterr()


def test_report_markdown_onto_a_foreign_file_writes_nothing(store_dir, tmp_path, capsys,
                                                            monkeypatch):
    _no_work(monkeypatch)
    page = tmp_path / "car.md"
    page.write_text("my notes\n")
    assert _refused(capsys, ["report", str(store_dir), "--markdown", str(page)]) == (
        f"tlqr-drake report: error: --markdown {page}: exists and was not written by "
        "tlqr-drake; remove it or pass --force")
    assert page.read_text() == "my notes\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["car.md"]
    assert not (store_dir / "report.md").exists()


def test_report_markdown_figures_folder_is_guarded_too(store_dir, tmp_path, capsys,
                                                       monkeypatch):
    _no_work(monkeypatch)
    figures = tmp_path / "img" / "car"
    figures.mkdir(parents=True)
    (figures / "replans.png").write_bytes(b"someone's figure")
    line = _refused(capsys, ["report", str(store_dir), "--markdown", str(tmp_path / "car.md")])
    assert line == (f"tlqr-drake report: error: --markdown: {figures / 'replans.png'} exists "
                    "and was not written by tlqr-drake; remove it or pass --force")
    assert (figures / "replans.png").read_bytes() == b"someone's figure"


def test_report_to_an_unwritable_place_fails_before_anything_is_written(store_dir, capsys,
                                                                        monkeypatch):
    _no_work(monkeypatch)
    before = sorted(p.name for p in store_dir.iterdir())
    assert _refused(capsys, ["report", str(store_dir), "--markdown", "/proc/car.md"]) == (
        "tlqr-drake report: error: --markdown /proc/car.md: /proc is not writable "
        "(No such file or directory)")
    assert _refused(capsys, ["report", str(store_dir), "--markdown",
                             str(store_dir / "page.txt")]).endswith(
        "expected a file ending in .md (got '.txt')")
    assert sorted(p.name for p in store_dir.iterdir()) == before


def test_plot_refuses_a_foreign_summary_then_rewrites_its_own(car, tmp_path, capsys):
    run_sweep(car, SweepRequest(["tlqr"], [0.2], 1), tmp_path / "results.sqlite",
              InlineExecutor(), progress=False)
    (tmp_path / "summary.csv").write_text("a,b\n1,2\n")
    assert _refused(capsys, ["plot", str(tmp_path)]) == (
        f"tlqr-drake plot: error: DIR: {tmp_path / 'summary.csv'} exists and was not "
        "written by tlqr-drake; remove it or pass --force")
    assert (tmp_path / "summary.csv").read_text() == "a,b\n1,2\n"
    assert main(["plot", str(tmp_path), "--force"]) == 0
    assert main(["plot", str(tmp_path)]) == 0       # everything there is now its own
    assert (tmp_path / RECORD_NAME).is_file() and written_here(tmp_path / "summary.csv")
    capsys.readouterr()


def test_simulate_and_export_follow_the_same_rule(store_dir, tmp_path, capsys, monkeypatch):
    _no_work(monkeypatch)
    store = store_dir / "results.sqlite"
    before = _sha(store)
    assert "is a results store" in _refused(capsys, ["simulate", "--plot", str(store)])
    assert "is a results store" in _refused(
        capsys, ["simulate", "--animate", str(store_dir / "results.sqlite-shm")])
    assert _refused(capsys, ["simulate", "--animate", str(tmp_path / "x.png")]).endswith(
        "expected a file ending in .html, .htm (got '.png')")
    mine = tmp_path / "figure.png"
    mine.write_bytes(b"not from tlqr-drake")
    assert "was not written by tlqr-drake" in _refused(capsys, ["simulate", "--plot",
                                                                str(mine)])
    assert _refused(capsys, ["export", str(store_dir), "--csv", str(tmp_path / "x.txt")]) \
        .endswith("expected a file ending in .csv (got '.txt')")
    assert _sha(store) == before and mine.read_bytes() == b"not from tlqr-drake"


def test_a_full_disk_is_one_line_naming_the_file(car, tmp_path, capsys):
    """Item 15: 'No space left on device' without the file. /dev/full is a real
    ENOSPC from the kernel on every write."""
    run_sweep(car, SweepRequest(["tlqr"], [0.2], 1), tmp_path / "results.sqlite",
              InlineExecutor(), progress=False)
    (tmp_path / "report.md").symlink_to("/dev/full")
    assert main(["report", str(tmp_path), "--force"]) == 1
    assert capsys.readouterr().err == (
        f"tlqr-drake report: error: {tmp_path / 'report.md'}: No space left on device\n")
