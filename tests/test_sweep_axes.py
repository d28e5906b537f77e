"""Study axes over scenario fields: a --vary sweep is the sweeps of its variants, run by run."""

import csv
import json
import re

import pytest

from tlqr_drake.cli.sweep import main
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep

THRESHOLDS = (0.02, 0.05)
WEIGHTS = ([1000, 10000], [100, 1000])
VARY = ["--vary", "trigger.threshold=0.02,0.05", "--vary", "lqr.R=[1000,10000];[100,1000]"]
COMMON = ["--scenario", "car", "--algorithms", "tlqr,tlqr2", "--epsilons", "0.2,0.6",
          "--runs", "2", "--seed", "4", "--workers", "0", "--no-figures", "--no-progress"]
NUMBERS = ("seed", "status", "J", "Jbar", "replans", "noise_sha256")


def _runs(store_path):
    """(variant hash, algorithm, eps, run) -> the run's numbers."""
    with ResultsStore(store_path, readonly=True) as store:
        return {(r["variant_hash"], r["algorithm"], r["epsilon"], r["run"]):
                tuple(r[c] for c in NUMBERS) for r in store.runs()}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    assert main(["sweep", *COMMON, *VARY, "--out", str(out)]) == 0
    return out


def test_a_vary_sweep_equals_the_sweeps_of_its_variants_made_separately(study, tmp_path):
    car = load_scenario("car")
    together = _runs(study / "results.sqlite")
    separately = {}
    for R in WEIGHTS:
        # T-LQR ignores the trigger: it runs at the scenario's threshold only.
        for algorithm, thresholds in (("tlqr", (0.02,)), ("tlqr2", THRESHOLDS)):
            for threshold in thresholds:
                # The scenario's own values give the scenario itself (its own text).
                changes = {**({"lqr": {"R": R}} if R != WEIGHTS[0] else {}),
                           **({"trigger": {"threshold": threshold}} if threshold != 0.02
                              else {})}
                variant = car.replace(**changes) if changes else car
                path = tmp_path / f"{algorithm}-{R[0]}-{threshold}.sqlite"
                run_sweep(variant, SweepRequest([algorithm], [0.2, 0.6], 2, base_seed=4),
                          path, InlineExecutor(), progress=False)
                separately.update(_runs(path))
    assert len(together) == 2 * 2 * (2 + 4)   # eps x runs x (tlqr over R, tlqr2 over both)
    assert together == separately
    # Common random numbers: run k at eps sees one noise in every variant and algorithm.
    noise = {}
    for (_, _, epsilon, run), numbers in together.items():
        noise.setdefault((epsilon, run), set()).add(numbers[-1])
    assert all(len(digests) == 1 for digests in noise.values()) and len(noise) == 4


def test_an_ignored_axis_does_not_rerun_an_algorithm(study):
    with ResultsStore(study / "results.sqlite", readonly=True) as store:
        rows = store.runs()
        variants = store.variants()
    tlqr = [r for r in rows if r["algorithm"] == "tlqr"]
    assert len(tlqr) == 2 * 2 * len(WEIGHTS)
    assert {r["threshold"] for r in tlqr} == {0.02}
    assert len(variants) == 4   # (R x threshold); T-LQR's two are among them
    assert {v["axes"]["trigger.threshold"] for v in variants.values()} == set(THRESHOLDS)


def test_the_manifest_records_the_axes(study):
    with ResultsStore(study / "results.sqlite", readonly=True) as store:
        grid = store.latest_manifest()["grid"]
    assert grid["axes"] == [{"path": "trigger.threshold", "values": [0.02, 0.05]},
                            {"path": "lqr.R", "values": [[1000, 10000], [100, 1000]]}]


def test_export_has_one_column_per_varied_field_named_by_its_path(study, tmp_path):
    assert main(["export", str(study), "--csv", str(tmp_path / "runs.csv")]) == 0
    with open(tmp_path / "runs.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {"trigger.threshold", "lqr.R", "variant_hash"} <= set(rows[0])
    settings = {(r["algorithm"], r["trigger.threshold"], r["lqr.R"]) for r in rows}
    assert settings == {
        ("tlqr", "0.02", "[1000.0, 10000.0]"), ("tlqr", "0.02", "[100.0, 1000.0]"),
        *{("tlqr2", f"{t}", json.dumps([float(v) for v in R]))
          for t in THRESHOLDS for R in WEIGHTS}}


def test_a_rerun_of_the_study_finds_every_run_stored(study, capsys):
    assert main(["sweep", *COMMON, *VARY, "--out", str(study)]) == 0
    err = capsys.readouterr().err
    assert "0 run(s) done, 24 already stored" in err
    assert "the first stored after" not in err   # it stored none


def test_the_sweep_line_says_when_its_first_run_was_stored(tmp_path, capsys):
    assert main(["sweep", "--scenario", "car", "--algorithms", "tlqr", "--epsilons", "0.2",
                 "--runs", "2", "--workers", "0", "--no-figures", "--no-progress",
                 "--out", str(tmp_path)]) == 0
    line = re.search(r"2 run\(s\) done, 0 already stored, \{'ok': 2\}; ([0-9.]+) s "
                     r"\(the first stored after ([0-9.]+) s\)", capsys.readouterr().err)
    assert line is not None
    assert float(line.group(2)) <= float(line.group(1))   # printed to 0.1 s


def test_the_short_options_are_the_same_axes_as_vary(study, capsys):
    # --thresholds is trigger.threshold's axis: its runs at the scenario's R are stored.
    assert main(["sweep", *COMMON, "--thresholds", "0.02,0.05", "--out", str(study)]) == 0
    assert "0 run(s) done, 12 already stored" in capsys.readouterr().err
    with ResultsStore(study / "results.sqlite", readonly=True) as store:
        grid = store.latest_manifest()["grid"]
    assert grid["axes"] == [{"path": "trigger.threshold", "values": [0.02, 0.05]}]


@pytest.mark.parametrize("argv, message", [
    (["--vary", "lqr.R=[1000,10000];[0,1000]"],
     "lqr.R: must be positive definite, smallest eigenvalue 0"),
    (["--vary", "parameters.wheelbase=0.5,-1"], "parameters.wheelbase: must be > 0"),
    (["--vary", "parameters.wheel=0.5"], "parameters.wheel: parameters has no 'wheel'"),
    (["--vary", "trigger.rule=spliced,often"], "trigger.rule: unknown 'often'"),
    (["--vary", "dt=fast"], "dt: expected a number, got 'fast'"),
    (["--vary", "control_horizon=3,3"], "control_horizon: repeated value"),
    (["--vary", "lqr.R=[1,2],[3,4]"], "lqr.R: '[1,2],[3,4]' is not a JSON list"),
    (["--vary", "horizon"], "expected FIELD=V1,V2,..."),
    (["--vary", "trigger.threshold=0.1", "--thresholds", "0.2"],
     "trigger.threshold is also given with --vary"),
])
def test_a_bad_vary_is_refused_naming_the_field_before_anything_is_written(
        tmp_path, capsys, argv, message):
    try:
        status = main(["sweep", *COMMON, *argv, "--out", str(tmp_path / "o")])
    except SystemExit as stop:
        status = stop.code
    err = capsys.readouterr().err
    assert status == 2 and message in err.splitlines()[-1], err
    assert not (tmp_path / "o").exists()
