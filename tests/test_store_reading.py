"""Reading a store runs no code: its robot is drawn from the stored description and
the claims file is never one a store field names."""

import os
import shutil
import sqlite3
import sys

import pytest

from tlqr_drake.analysis.claims import find_report_spec
from tlqr_drake.cli import main
from tlqr_drake.core.models.car import CAR
from tlqr_drake.core.robot_description import describe, described_model, stored_scenario
from tlqr_drake.core.scenario import ScenarioError
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep


@pytest.fixture(scope="module")
def car_store(tmp_path_factory, car):
    folder = tmp_path_factory.mktemp("car")
    run_sweep(car, SweepRequest(["tlqr2"], [0.3], 1), folder / "results.sqlite",
              InlineExecutor(), progress=False)
    return folder


def _with_robot(car_store, tmp_path, robot):
    """A copy of the store whose scenario text names ``robot``."""
    folder = tmp_path / "sent"
    folder.mkdir()
    shutil.copy(car_store / "results.sqlite", folder / "results.sqlite")
    with sqlite3.connect(folder / "results.sqlite") as db:
        db.execute("UPDATE sweeps SET scenario_text = replace(scenario_text, 'robot: car', ?)",
                   (f"robot: {robot}",))
    return folder


def test_the_sweep_stores_the_robot_description(car_store):
    with ResultsStore(car_store / "results.sqlite", readonly=True) as store:
        robot = store.latest_manifest()["robot"]
    assert robot == describe(CAR)
    assert robot["state_names"] == list(CAR.state_names)
    assert robot["position_indices"] == [0, 1]


@pytest.mark.parametrize("robot, module", [("this:x", "this"),
                                           ("recording_robot:MODEL", "recording_robot")])
def test_report_plot_export_animate_never_import_the_robot_a_store_names(
        car_store, tmp_path, capsys, monkeypatch, robot, module):
    monkeypatch.delitem(sys.modules, module, raising=False)
    monkeypatch.delenv("RECORDING_ROBOT_IMPORTED", raising=False)
    folder = _with_robot(car_store, tmp_path, robot)
    assert main(["report", str(folder)]) == 0
    assert main(["plot", str(folder)]) == 0
    assert main(["export", str(folder), "--csv", str(tmp_path / "runs.csv")]) == 0
    assert main(["animate", str(folder), "--epsilon", "0.3", "--run", "0",
                 "--out", str(tmp_path / "a.html")]) == 0
    out = capsys.readouterr()
    assert module not in sys.modules and "RECORDING_ROBOT_IMPORTED" not in os.environ
    assert "Beautiful is better than ugly" not in out.out + out.err
    assert (folder / "paths.png").read_bytes()[:4] == b"\x89PNG"
    assert not (folder / "prediction.png").exists()     # no dynamics: no predictions
    assert (tmp_path / "a.html").read_text().startswith("<!DOCTYPE html>")


def test_a_store_without_a_description_of_an_imported_robot_is_refused_in_one_line(
        car_store, tmp_path, capsys, monkeypatch):
    monkeypatch.delitem(sys.modules, "this", raising=False)
    folder = _with_robot(car_store, tmp_path, "this:x")
    with sqlite3.connect(folder / "results.sqlite") as db:
        db.execute("DELETE FROM robots")
    assert main(["animate", str(folder), "--epsilon", "0.3", "--run", "0",
                 "--out", str(tmp_path / "a.html")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tlqr-drake animate: error: {folder / 'results.sqlite'}: the stored "
                          "scenario: robot: 'this:x' is not a shipped robot and the store "
                          "holds no description of it")
    assert "this" not in sys.modules


def test_a_described_robot_has_the_names_but_refuses_to_step(car):
    model = described_model(describe(CAR))
    assert model.state_names == CAR.state_names and model.position_indices == (0, 1)
    with pytest.raises(RuntimeError, match="holds its description, not its dynamics"):
        model.step(None, None, None, 0.1)
    with pytest.raises(ScenarioError, match="robot: the stored description: position_indices"):
        stored_scenario(car.text.replace("robot: car", "robot: mine:X"), "car",
                        {**describe(CAR), "position_indices": [9]})


def test_the_claims_file_is_never_one_a_store_field_names(tmp_path):
    planted = tmp_path / "mine.report.yaml"
    planted.write_text("claims: [oops\n")          # would fail to load if it were read
    command = f"tlqr-drake sweep --scenario {tmp_path / 'mine.yaml'} --out x"
    assert find_report_spec({"scenario_name": "mine", "command": command}) is None
    shipped = find_report_spec({"scenario_name": "car", "command": command})
    assert shipped is not None and shipped.claims
    escape = str(tmp_path / "mine")                # a path as a name: not a shipped one
    assert find_report_spec({"scenario_name": escape, "command": ""}) is None


def test_a_stored_text_is_read_into_one_scenario_object(car):
    # The nominal plan is cached per scenario object: a report's figures and its
    # tables must see the same one, or each solves the nominal again.
    from tlqr_drake.analysis.report import stored_scenario as report_scenario
    manifest = {"scenario_text": car.text, "scenario_name": "car", "robot": describe(CAR)}
    first = report_scenario(manifest)
    assert first is report_scenario(dict(manifest, robot=dict(describe(CAR))))
    assert first.hash == car.hash
    other = report_scenario(dict(manifest, scenario_text=car.text + "\n# another text\n"))
    assert other is not first and other.horizon == first.horizon
