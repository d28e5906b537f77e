"""``tlqr-drake animate`` and ``simulate --animate``: pages of simulated and stored runs.

A stored run's page must show what the sweep computed, which is also what a
fresh simulation with the run's seed gives (same seed, same run). Bad input
stops with one line, before any simulation.
"""

import shutil
import sqlite3

import numpy as np
import pytest
from PIL import Image

import tlqr_drake.cli.animate as animate_module
from meshcat_page import tracks
from tlqr_drake.cli import main
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep
from tlqr_drake.plotting import animation


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory, car):
    folder = tmp_path_factory.mktemp("sweep")
    run_sweep(car, SweepRequest(algorithms=["tlqr2", "tlqr"], epsilons=[0.4], runs=2,
                                base_seed=0), folder / "results.sqlite", InlineExecutor(),
              progress=False)
    return folder


def _error(capsys, argv):
    """(exit status, the one stderr line) of a refused command: status 2, as every command."""
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's, in the same one-line form
        code = stop.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, (code, err)
    return code, err


def _root_positions(page, path, frames):
    _, recorded = tracks(page)
    return np.array([value for _, value in recorded[path][".position"]])[:frames]


def test_a_stored_run_shows_the_sweeps_states_which_its_seed_reproduces(sweep_dir, car, capsys,
                                                                        tmp_path):
    out = tmp_path / "stored.html"
    assert main(["animate", str(sweep_dir), "--algorithms", "tlqr2,tlqr", "--epsilon", "0.4",
                 "--run", "1", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    page = out.read_text()
    with ResultsStore(sweep_dir / "results.sqlite", readonly=True) as store:
        rows = {r["algorithm"]: r for r in store.runs() if r["run"] == 1}
        for name in ("tlqr2", "tlqr"):
            stored = np.array(store.series(rows[name]["id"])["states"])
            fresh = simulate(car, name, 0.4, rows[name]["seed"]).states
            np.testing.assert_allclose(stored, fresh, atol=1e-9)
            shown = _root_positions(page, f"/tlqr/{name}/agent0", car.horizon + 1)
            np.testing.assert_allclose(shown[:, :2], fresh[:, 0, :2], atol=1e-8)
            assert f"{rows[name]['replans']} replans" in page


def test_animate_simulates_the_same_noise_for_each_algorithm(car, tmp_path, capsys):
    out = tmp_path / "page.html"
    assert main(["animate", "--scenario", "car", "--algorithms", "tlqr,mpc-sh", "--epsilon",
                 "0.3", "--seed", "5", "--out", str(out)]) == 0
    page = out.read_text()
    for name in ("tlqr", "mpc-sh"):
        expected = simulate(car, name, 0.3, 5)
        shown = _root_positions(page, f"/tlqr/{name}/agent0", car.horizon + 1)
        np.testing.assert_allclose(shown[:, :2], expected.states[:, 0, :2], atol=1e-9)


def test_simulate_animate_writes_the_page_of_that_run(car, tmp_path, capsys):
    out = tmp_path / "sim" / "run.html"
    assert main(["simulate", "--algorithm", "tlqr2", "--epsilon", "0.2", "--seed", "2",
                 "--plot", str(tmp_path / "p.png"), "--animate", str(out)]) == 0
    assert f"animation         {out}" in capsys.readouterr().out
    shown = _root_positions(out.read_text(), "/tlqr/tlqr2/agent0", car.horizon + 1)
    np.testing.assert_allclose(shown[:, :2], simulate(car, "tlqr2", 0.2, 2).states[:, 0, :2],
                               atol=1e-9)


def test_gif_has_a_frame_per_step_and_the_robot_moves(tmp_path, car, capsys):
    gif = tmp_path / "car.gif"
    assert main(["animate", "--algorithms", "tlqr2,tlqr", "--epsilon", "0.4", "--seed", "0",
                 "--gif", str(gif)]) == 0
    with Image.open(gif) as image:
        assert image.n_frames == car.horizon + 1
        first = np.asarray(image.convert("RGB"), dtype=int)
        image.seek(image.n_frames - 1)
        last = np.asarray(image.convert("RGB"), dtype=int)
    assert first.shape[1] > first.shape[0]  # two panels side by side
    assert (np.abs(first - last).sum(-1) > 60).mean() > 0.002


def test_unknown_run_names_the_stored_range(sweep_dir, capsys, tmp_path):
    code, err = _error(capsys, ["animate", str(sweep_dir), "--algorithm", "tlqr2",
                                "--epsilon", "0.4", "--run", "7", "--out", str(tmp_path / "a.html")])
    assert err == ("tlqr-drake animate: error: --run 7: no such run of tlqr2 at eps 0.4; "
                   "stored runs 0..1")
    assert not (tmp_path / "a.html").exists()


def test_algorithm_not_in_the_store_lists_the_stored_ones(sweep_dir, capsys, tmp_path):
    code, err = _error(capsys, ["animate", str(sweep_dir), "--algorithms", "tlqr,mpc",
                                "--epsilon", "0.4", "--out", str(tmp_path / "a.html")])
    assert err == (f"tlqr-drake animate: error: --algorithm mpc: not in "
                   f"{sweep_dir / 'results.sqlite'}; stored: tlqr, tlqr2")


def test_epsilon_not_in_the_store_lists_the_stored_ones(sweep_dir, capsys, tmp_path):
    code, err = _error(capsys, ["animate", str(sweep_dir), "--epsilon", "0.5",
                                "--out", str(tmp_path / "a.html")])
    assert err == "tlqr-drake animate: error: --epsilon 0.5: tlqr2 has no runs at it; stored: 0.4"


def test_unwritable_output_stops_before_any_simulation(tmp_path, capsys, monkeypatch):
    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated before checking the output")

    monkeypatch.setattr(animate_module, "simulate", no_simulation)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, err = _error(capsys, ["animate", "--out", str(blocker / "page.html")])
    assert err == (f"tlqr-drake animate: error: --out {blocker / 'page.html'}: "
                   f"{blocker} is a file, not a folder")
    code, err = _error(capsys, ["animate", "--gif", str(tmp_path)])
    assert err == f"tlqr-drake animate: error: --gif {tmp_path}: is a folder, give a file name"
    with pytest.raises(AssertionError, match="simulated"):
        main(["animate", "--out", str(tmp_path / "fine.html")])


def test_simulate_animate_unwritable_is_one_line_before_the_run(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["simulate", "--animate", str(blocker / "a.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"tlqr-drake simulate: error: --animate {blocker / 'a.html'}: "
                   f"{blocker} is a file, not a folder")
    assert not (tmp_path / "results").exists()


def test_no_output_or_a_missing_store_or_mixed_sources_say_so(tmp_path, capsys, sweep_dir):
    assert _error(capsys, ["animate"])[1] == \
        "tlqr-drake animate: error: give --out FILE.html and/or --gif FILE.gif"
    assert _error(capsys, ["animate", str(tmp_path), "--out", str(tmp_path / "a.html")])[1] == \
        (f"tlqr-drake animate: error: {tmp_path}: no results.sqlite (run `tlqr-drake sweep` "
         "first)")
    assert "not --scenario or --seed" in _error(
        capsys, ["animate", str(sweep_dir), "--seed", "3", "--out", str(tmp_path / "a.html")])[1]
    code, err = _error(capsys, ["animate", "--algorithms", "tlqr2,nope", "--out", "x.html"])
    assert code == 2 and "--algorithms: " in err and "'nope'" in err


def test_meshcat_that_cannot_start_is_one_line(tmp_path, capsys, monkeypatch):
    def refuse(*args, **kwargs):
        raise RuntimeError("Meshcat failed to open a websocket port.\nmore detail")

    monkeypatch.setattr(animation, "Meshcat", refuse)
    code, err = _error(capsys, ["animate", "--algorithm", "tlqr", "--epsilon", "0",
                                "--out", str(tmp_path / "a.html")])
    assert err == ("tlqr-drake animate: error: Meshcat could not start: Meshcat failed to "
                   "open a websocket port.")


def test_a_store_made_before_full_states_is_refused_then_upgraded_on_write(sweep_dir, tmp_path,
                                                                         capsys):
    old = tmp_path / "old"
    old.mkdir()
    shutil.copy(sweep_dir / "results.sqlite", old / "results.sqlite")
    with sqlite3.connect(old / "results.sqlite") as db:
        for column in ("states", "nominal_states"):
            db.execute(f"ALTER TABLE series DROP COLUMN {column}")
    code, err = _error(capsys, ["animate", str(old), "--epsilon", "0.4", "--run", "0",
                                "--out", str(tmp_path / "a.html")])
    assert err == (f"tlqr-drake animate: error: {old / 'results.sqlite'}: run 0 of tlqr2 was "
                   "stored without its states (a sweep made before animations); rerun the "
                   "sweep into a new folder")
    with ResultsStore(old / "results.sqlite") as store:  # writable: the columns come back
        pass
    with sqlite3.connect(old / "results.sqlite") as db:
        columns = [row[1] for row in db.execute("PRAGMA table_info(series)")]
    assert columns[-2:] == ["states", "nominal_states"]
