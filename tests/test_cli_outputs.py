"""Where commands write: simulate --plot into a folder, exports that never
overwrite the store, and an unwritable target reported in one line."""

import csv
import json

from tlqr_drake.cli import main
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep


def test_simulate_plot_into_a_folder_writes_inside_it_and_prints_that_path(tmp_path, capsys):
    """Item 13: before, --plot DIR wrote DIR.png next to DIR and printed DIR."""
    assert main(["simulate", "--algorithm", "tlqr", "--epsilon", "0.2", "--seed", "4",
                 "--plot", str(tmp_path), "--json"]) == 0
    figure = tmp_path / "car-tlqr-eps0.2-seed4.png"
    series = tmp_path / "car-tlqr-eps0.2-seed4-time_series.png"   # states, controls
    printed = json.loads(capsys.readouterr().out)
    assert (printed["figure"], printed["time_series_figure"]) == (str(figure), str(series))
    assert figure.read_bytes()[:8] == series.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [".tlqr-drake-outputs.json", figure.name, series.name])
    assert not tmp_path.with_suffix(".png").exists()


def test_export_overwrites_its_own_previous_export_but_nothing_else(car, tmp_path, capsys):
    out = tmp_path / "out"
    run_sweep(car, SweepRequest(["tlqr"], [0.2], 2), out / "results.sqlite", InlineExecutor(),
              progress=False)
    target = tmp_path / "runs.csv"
    for _ in range(2):          # the second export replaces the first
        assert main(["export", str(out), "--csv", str(target)]) == 0
    with open(target) as handle:
        assert [r["run"] for r in csv.DictReader(handle)] == ["0", "1"]
    notes = tmp_path / "notes.csv"
    notes.write_text("my notes\n")
    assert main(["export", str(out), "--csv", str(notes)]) == 2
    assert notes.read_text() == "my notes\n"
    assert main(["export", str(out), "--csv", str(notes), "--force"]) == 0
    assert notes.read_text().startswith("algorithm,epsilon,run,seed,")
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        ".tlqr-drake-outputs.json", "notes.csv", "out", "runs.csv"]
    capsys.readouterr()


def test_a_report_that_cannot_be_written_is_one_line_naming_the_file(car, tmp_path, capsys):
    out = tmp_path / "out"
    run_sweep(car, SweepRequest(["tlqr"], [0.2], 1), out / "results.sqlite", InlineExecutor(),
              progress=False)
    (out / "report.md").mkdir()       # something in the way that cannot be written over
    assert main(["report", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"tlqr-drake report: error: DIR: {out / 'report.md'} is a folder\n"
    assert sorted(p.name for p in out.iterdir()) == ["report.md", "results.sqlite",
                                                     "results.sqlite.lock"]


def test_a_raised_limit_lets_the_same_input_through(tmp_path, capsys):
    argv = ["sweep", "--scenario", "car", "--algorithms", "tlqr", "--runs", "1",
            "--epsilons", "0:0.2:0.1", "--workers", "0", "--no-figures", "--no-progress",
            "--out", str(tmp_path / "out")]
    try:
        main([*argv, "--limit", "grid-values=2"])
    except SystemExit as stop:      # argparse's usage error, like every bad --epsilons
        assert stop.code == 2
    assert "--epsilons: 3 values exceeds the limit 2" in capsys.readouterr().err
    assert main([*argv, "--limit", "grid-values=3"]) == 0


def test_report_and_plot_read_the_stores_sweep_data_once_for_everything_they_write(
        car, tmp_path, capsys, monkeypatch):
    """The figures, the summary, report.md and the results page come from one read
    (a 4400-run report read and summarized the store three times, four with
    --markdown); the files equal those of each writer reading it for itself."""
    from tlqr_drake.analysis import report, sweep_data
    from tlqr_drake.plotting import figures
    out = tmp_path / "out"
    run_sweep(car, SweepRequest(["tlqr", "tlqr2"], [0.2, 0.5], 2), out / "results.sqlite",
              InlineExecutor(), progress=False)
    reads = []

    def counted(store, by=None):
        reads.append(by)
        return sweep_data.load_sweep_data(store, by)
    for module in (report, figures):
        monkeypatch.setattr(module, "load_sweep_data", counted)
    page = tmp_path / "page" / "car.md"
    assert main(["report", str(out), "--markdown", str(page)]) == 0
    assert reads == [None]
    assert main(["plot", str(out), "--force"]) == 0
    assert reads == [None, None]
    alone = tmp_path / "alone"
    alone.mkdir()
    report.write_summary(out / "results.sqlite", alone)
    from tlqr_drake.analysis.claims import find_report_spec
    from tlqr_drake.montecarlo.store import ResultsStore
    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        spec = find_report_spec(store.latest_manifest(), None)   # the car's claims
    text = report.report_markdown(out / "results.sqlite", out, report_spec=spec)
    assert (alone / "summary.md").read_text() == (out / "summary.md").read_text()
    assert (alone / "summary.csv").read_text() == (out / "summary.csv").read_text()
    assert text.split("## Figures")[0] == (out / "report.md").read_text().split("## Figures")[0]
    assert len(reads) == 4
