"""Reading a store by any varied field: frames, summaries, report/plot --by, the frontier.

The store is made by hand with known J/Jbar per run, so every mean and
paired difference has a closed-form value to compare with.
"""

import json

import numpy as np
import pytest

from tlqr_drake.analysis.frontier import cheapest_equivalent, frontier, is_frontier_study
from tlqr_drake.analysis.sweep_data import load_sweep_data, read_runs
from tlqr_drake.cli.sweep import main
from tlqr_drake.core.fields import with_fields
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.montecarlo.grid import RunSpec, run_seed
from tlqr_drake.montecarlo.store import Manifest, ResultsStore, RunRecord

CAR = load_scenario("car")
BASE_R, SMALL_R = [1000, 10000], [100, 1000]
EPSILONS, RUNS = (0.2, 0.6), 3


def ratio(algorithm, R, threshold, epsilon, run):
    """The stored J/Jbar of a run: the smaller R brings T-LQR2 to MPC's cost at eps 0.2."""
    base = 1 + epsilon * (1.0 if algorithm == "mpc" else 1.3 + 5 * threshold)
    return base - (0.11 if R == SMALL_R and algorithm != "mpc" else 0.0) + 0.01 * run


def replans(algorithm, threshold):
    return 35 if algorithm == "mpc" else int(round(2 / threshold))


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    folder = tmp_path_factory.mktemp("by_axis")
    path = folder / "results.sqlite"
    manifest = Manifest(
        scenario_name="car", scenario_hash=CAR.hash, scenario_text=CAR.text,
        default_threshold=0.02, default_control_horizon=7, package_version="0",
        drake_version="0", solver_options={}, base_seed=0,
        grid={"algorithms": ["tlqr2", "mpc"], "epsilons": list(EPSILONS), "runs": RUNS,
              "axes": [{"path": "lqr.R", "values": [BASE_R, SMALL_R]},
                       {"path": "trigger.threshold", "values": [0.02, 0.05]}]},
        command="test")
    with ResultsStore(path) as opened:
        sweep = opened.add_manifest(manifest)
        # As a sweep stores them: MPC ignores the trigger and the LQR weights, so
        # it has one run a (eps, run), at the scenario's R and J_thresh.
        for algorithm, thresholds, weights in (("tlqr2", (0.02, 0.05), (BASE_R, SMALL_R)),
                                               ("mpc", (0.02,), (BASE_R,))):
            for R in weights:
                for threshold in thresholds:
                    values = {"lqr.R": R, "trigger.threshold": threshold}
                    variant = with_fields(CAR, values)
                    opened.add_variants(CAR.hash, [(variant.hash, variant.text, values)])
                    for epsilon in EPSILONS:
                        for run in range(RUNS):
                            r = ratio(algorithm, R, threshold, epsilon, run)
                            opened.add_run(sweep, CAR.hash, RunRecord(
                                spec=RunSpec(algorithm, epsilon, run,
                                             run_seed(0, epsilon, run), variant.hash),
                                status="ok", metrics={
                                    "J": 10 * r, "Jbar": 10.0, "cost_ratio": r,
                                    "replans": replans(algorithm, threshold),
                                    "planning_time_s": 0.1},
                                series={}, wall_time_s=0.1))
    return path


def test_the_runs_frame_has_a_column_per_varied_field_named_by_its_path(store):
    frame = read_runs(store)
    assert frame.attrs["axes"] == ["lqr.R", "trigger.threshold"]
    assert set(frame["lqr.R"]) == {json.dumps([1000.0, 10000.0]), json.dumps([100.0, 1000.0])}
    assert set(frame["trigger.threshold"]) == {0.02, 0.05}
    assert len(frame) == 2 * RUNS * (2 * 2 + 1)


def test_without_by_the_summary_is_at_the_scenarios_own_value_of_the_other_fields(store):
    with ResultsStore(store, readonly=True) as opened:
        data = load_sweep_data(opened)
    assert set(data.frame["lqr.R"]) == {json.dumps([1000.0, 10000.0])}
    cells = {(c.algorithm, c.epsilon, c.threshold): c for c in data.summaries}
    assert len(cells) == 2 * 3 and all(not c.setting for c in cells.values())
    expected = np.mean([ratio("tlqr2", BASE_R, 0.05, 0.6, k) for k in range(RUNS)])
    assert cells[("tlqr2", 0.6, 0.05)].metrics["cost_ratio"].mean == pytest.approx(expected)


def test_by_a_field_every_value_is_a_cell_paired_with_mpc_at_that_value_or_its_only_one(
        store):
    with ResultsStore(store, readonly=True) as opened:
        data = load_sweep_data(opened, by="lqr.R")
    small = json.dumps([100.0, 1000.0])
    cells = {(c.algorithm, c.epsilon, c.threshold, c.setting["lqr.R"]): c for c in data.summaries}
    assert len(cells) == 2 * (2 * 2 + 1)
    cell = cells[("tlqr2", 0.2, 0.02, small)]
    ours = [ratio("tlqr2", SMALL_R, 0.02, 0.2, k) for k in range(RUNS)]
    theirs = [ratio("mpc", BASE_R, 0.02, 0.2, k) for k in range(RUNS)]  # MPC ignores R
    assert cell.metrics["cost_ratio"].mean == pytest.approx(np.mean(ours))
    assert cell.versus_reference["cost_ratio"].mean == pytest.approx(
        np.mean(np.subtract(ours, theirs)))
    assert cell.flat()["lqr.R"] == small
    with ResultsStore(store, readonly=True) as opened:
        with pytest.raises(ValueError, match="--by parameters.wheelbase: not a field"):
            load_sweep_data(opened, by="parameters.wheelbase")


def test_report_and_plot_by_a_field(store, capsys):
    folder = store.parent
    assert main(["report", str(folder), "--by", "lqr.R"]) == 0
    page = (folder / "report.md").read_text()
    header = next(line for line in page.splitlines() if line.startswith("| algorithm"))
    assert header.split(" | ")[:3] == ["| algorithm", "eps", "lqr.R"]
    assert "| [100.0, 1000.0] |" in page
    assert "varied fields: `lqr.R`, `trigger.threshold`; the summary is grouped by `lqr.R`" \
        in page
    capsys.readouterr()
    assert main(["plot", str(folder), "--by", "lqr.R"]) == 0
    assert str(folder / "cost_ratio.png") in capsys.readouterr().out.split()
    assert main(["plot", str(folder), "--by", "dt"]) == 2
    assert "--by dt: not a field the stored sweeps varied" in capsys.readouterr().err


def test_the_frontier_and_the_cheapest_setting_work_over_any_field(store):
    frame = read_runs(store)
    single_threshold = frame[frame["threshold"] == 0.02]
    single_threshold.attrs = frame.attrs
    assert is_frontier_study(single_threshold)   # one threshold, two R: still a study
    points = frontier(frame, 1).points
    small = "lqr.R=[100.0, 1000.0]"
    point = points[(points["algorithm"] == "tlqr2") & (points["other"] == small)
                   & (points["threshold"] == 0.05) & (points["epsilon"] == 0.6)].iloc[0]
    ours = [ratio("tlqr2", SMALL_R, 0.05, 0.6, k) for k in range(RUNS)]
    theirs = [ratio("mpc", BASE_R, 0.02, 0.6, k) for k in range(RUNS)]
    assert point["diff"] == pytest.approx(np.mean(np.subtract(ours, theirs)))
    assert point["mpc_cost_ratio"] == pytest.approx(np.mean(theirs))
    # MPC does not read R: one point an epsilon, no R in its setting.
    assert list(points.loc[points["algorithm"] == "mpc", "other"]) == ["", ""]
    # At eps 0.2 both small-R settings are within 2% of MPC (paired differences -0.03
    # and 0, exactly, every run); the cheaper is J_thresh 0.05 (40 replans, not 100).
    # At eps 0.6 none is.
    table = cheapest_equivalent(frontier(frame, 1)).set_index("epsilon")
    assert list(table["settings"]) == [4, 4] and list(table["qualifying"]) == [2, 0]
    best = table.loc[0.2]
    assert (best["algorithm"], best["other"], best["threshold"], best["replans"]) == (
        "tlqr2", small, 0.05, 40)
