"""The sweep commands' input checks: one clear error, nothing written, no run started."""

import csv

import pytest

from tlqr_drake.analysis import export
from tlqr_drake.cli.sweep import main
from test_figures import fill_store


def _error(capsys, argv):
    """(exit status, stderr) of a command that must fail with one line."""
    try:
        status = main(argv)
    except SystemExit as stop:  # argparse
        status = stop.code
    err = capsys.readouterr().err
    assert status != 0, err
    return status, err


@pytest.mark.parametrize("epsilons, message", [
    ("0:1", "a range is start:stop:step"),
    ("1:0:0.1", "stop < start"),
    ("a,b", "'a' is not a number"),
    ("0:1:-0.1", "step must be > 0"),
])
def test_malformed_epsilons_stop_argparse_naming_the_option(tmp_path, capsys, epsilons, message):
    code, err = _error(capsys, ["sweep", "--scenario", "car", "--epsilons", epsilons,
                                "--out", str(tmp_path / "out")])
    assert code == 2
    assert "argument --epsilons" in err and message in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, message", [
    (["--runs", "0"], "argument --runs: must be >= 1 (got 0)"),
    (["--runs", "ten"], "argument --runs: 'ten' is not an integer"),
    (["--algorithms", "tlqr,lqg"], "argument --algorithms: algorithm: unknown 'lqg'"),
    (["--horizons", "0"], "argument --control-horizons/--horizons: 0 is below the minimum 1"),
    (["--triggers", "spliced,sometimes"], "argument --triggers: trigger.rule: unknown 'sometimes'"),
])
def test_bad_counts_and_names_stop_argparse(tmp_path, capsys, argv, message):
    code, err = _error(capsys, ["sweep", "--scenario", "car", "--out", str(tmp_path / "o"),
                                *argv])
    assert code == 2 and message in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, message", [
    (["--triggers", "mahalanobis", "--thresholds", "0.9,2"],
     "rule 'mahalanobis' takes a chi-square level in (0, 1), e.g. 0.99, got 2.0"),
    (["--triggers", "cost-to-go", "--trigger-scope", "agent"],
     "trigger.scope: rule 'cost-to-go' has no per-agent form"),
])
def test_a_trigger_threshold_or_scope_the_rule_lacks_stops_before_any_file(
        tmp_path, capsys, argv, message):
    code, err = _error(capsys, ["sweep", "--scenario", "car", "--out", str(tmp_path / "o"),
                                *argv])
    assert code != 0 and "tlqr-drake sweep: error: " in err
    assert message in err
    assert not (tmp_path / "o").exists()


def test_an_unknown_scenario_names_the_option(tmp_path, capsys):
    code, err = _error(capsys, ["sweep", "--scenario", "no-such-robot", "--runs", "1",
                                "--out", str(tmp_path / "o")])
    assert code == 2 and "--scenario no-such-robot" in err
    assert not (tmp_path / "o").exists()


def test_a_results_file_that_is_not_ours_is_refused_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.sqlite").write_text("algorithm,epsilon\nmpc,0.1\n")
    code, err = _error(capsys, ["sweep", "--scenario", "car", "--runs", "1", "--epsilons", "0",
                                "--out", str(out), "--workers", "0"])
    assert code == 2 and "--out" in err and "not an SQLite file" in err
    assert (out / "results.sqlite").read_text() == "algorithm,epsilon\nmpc,0.1\n"
    assert sorted(p.name for p in out.iterdir()) == ["results.sqlite"]
    for command in (["plot", str(out)], ["report", str(out)],
                    ["export", str(out), "--csv", str(tmp_path / "x.csv")]):
        code, err = _error(capsys, command)
        assert code == 2 and "not an SQLite file" in err
    assert not (tmp_path / "x.csv").exists()


def test_an_unreachable_scheduler_fails_fast_before_any_file(tmp_path, capsys):
    code, err = _error(capsys, ["sweep", "--scenario", "car", "--runs", "1", "--epsilons", "0",
                                "--out", str(tmp_path / "o"), "--scheduler",
                                "tcp://127.0.0.1:9", "--scheduler-timeout", "1"])
    assert "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered within 1 s" in err
    assert not (tmp_path / "o").exists()


def test_export_writes_one_row_a_run_with_the_documented_columns(tmp_path, capsys):
    fill_store(tmp_path / "results.sqlite")
    assert main(["export", str(tmp_path), "--csv", str(tmp_path / "runs.csv")]) == 0
    with open(tmp_path / "runs.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * 5 * 2
    assert list(rows[0])[:10] == ["algorithm", "epsilon", "run", "seed", "J", "Jbar",
                                  "cost_ratio", "replans", "planning_time_s", "status"]
    assert {r["status"] for r in rows} == {"ok"}
    assert "min_interagent_distance" not in rows[0]


def test_export_without_a_target_or_without_pyarrow_says_so(tmp_path, capsys, monkeypatch):
    fill_store(tmp_path / "results.sqlite")
    code, err = _error(capsys, ["export", str(tmp_path)])
    assert "--csv FILE and/or --parquet FILE" in err
    monkeypatch.setattr(export, "parquet_available", lambda: False)   # as without pyarrow
    code, err = _error(capsys, ["export", str(tmp_path), "--parquet", str(tmp_path / "r.pq"),
                                "--csv", str(tmp_path / "r.csv")])
    assert "--parquet needs pyarrow" in err
    assert not (tmp_path / "r.csv").exists()


def test_plot_on_a_folder_without_results_says_so(tmp_path, capsys):
    code, err = _error(capsys, ["plot", str(tmp_path)])
    assert "no results.sqlite" in err


def test_report_writes_a_results_page_that_names_its_command_and_carries_its_figures(
        tmp_path, capsys):
    fill_store(tmp_path / "results.sqlite")
    page = tmp_path / "docs" / "results" / "car.md"
    assert main(["report", str(tmp_path), "--markdown", str(page)]) == 0
    lines = page.read_text().splitlines()
    assert lines[0] == (f"*Generated by `tlqr-drake report {tmp_path} --markdown {page}` "
                        "from the store it names; regenerate, do not edit.*")
    assert "![cost_ratio](img/car/cost_ratio.png)" in lines
    assert (page.parent / "img" / "car" / "cost_ratio.png").read_bytes()[:4] == b"\x89PNG"
    assert ("## The paper's findings: reproduced, not reproduced or inconclusive "
            "(from the scenario's .report.yaml)") in lines   # car's, shipped


def test_report_with_a_bad_claims_file_names_it(tmp_path, capsys):
    fill_store(tmp_path / "results.sqlite")
    (tmp_path / "bad.yaml").write_text("claims:\n  - {claim: c, algorithm: tlqr, test: less}\n")
    code, err = _error(capsys, ["report", str(tmp_path), "--claims", str(tmp_path / "bad.yaml")])
    assert code == 2 and "--claims" in err and "claims[0].test: 'less'" in err
    assert not (tmp_path / "report.md").exists()
