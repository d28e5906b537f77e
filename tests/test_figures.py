"""Figures from a small store of synthetic runs: lines, bands, labels, files."""

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from tlqr_drake.plotting.figures import (
    cost_ratio_figure, paths_figure, planning_time_figure, replans_figure,
    threshold_study_figure, write_figures)
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.montecarlo.grid import RunSpec, run_seed
from tlqr_drake.plotting.time_series import stored_time_series
from scipy import stats

from tlqr_drake.analysis.aggregate import CellSummary, estimate
from tlqr_drake.analysis.claims import load_report_spec, shipped_report_spec
from tlqr_drake.analysis.report import write_report
from tlqr_drake.analysis.sweep_data import load_sweep_data
from tlqr_drake.montecarlo.store import Manifest, ResultsStore, RunRecord

from store_rows import setting_variant

ALGORITHMS = ["tlqr2", "mpc"]
EPSILONS = [0.0, 0.2, 0.4, 0.7, 1.0]
T = 5


def fill_store(path, *, thresholds=(0.02,), control_horizons=(7,), algorithms=ALGORITHMS,
               scenario_text="robot: car\n"):
    manifest = Manifest(
        scenario_name="car", scenario_hash="c" * 64, scenario_text=scenario_text,
        default_threshold=0.02, default_control_horizon=7, package_version="0", drake_version="0",
        solver_options={}, base_seed=0,
        grid={"algorithms": list(algorithms), "epsilons": EPSILONS, "runs": 2, "horizon": T},
        command="test")
    with ResultsStore(path) as store:
        sweep = store.add_manifest(manifest)
        for algorithm in algorithms:
            triggered = algorithm.startswith("tlqr2")
            for threshold in (thresholds if triggered else (0.02,)):
                for control_horizon in control_horizons:
                    for epsilon in EPSILONS:
                        for run in range(2):
                            variant = setting_variant(store, "c" * 64, threshold=threshold,
                                                      control_horizon=control_horizon)
                            spec = RunSpec(algorithm, epsilon, run, run_seed(0, epsilon, run),
                                           variant)
                            ratio = 1 + epsilon * (1.2 if triggered else 1) + 0.01 * run
                            path_xy = np.stack([np.linspace(3, 3.5 + epsilon, T + 1),
                                                np.linspace(1, 7, T + 1)], axis=-1)[:, None, :]
                            store.add_run(sweep, "c" * 64, RunRecord(
                                spec=spec, status="ok",
                                metrics={"J": ratio, "Jbar": 1.0, "cost_ratio": ratio,
                                         "replans": run if triggered else T,
                                         "planning_time_s": 0.1 * T + threshold},
                                series={"planning_time_per_step": [0.01] * T,
                                        "replan_steps": [], "path": path_xy.tolist(),
                                        "nominal_path": path_xy.tolist()},
                                wall_time_s=0.2))


@pytest.fixture
def store_path(tmp_path):
    path = tmp_path / "results.sqlite"
    fill_store(path)
    return path


def _legend(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_cost_ratio_figure_has_a_line_and_a_band_per_algorithm_in_both_panels(store_path):
    with ResultsStore(store_path, readonly=True) as store:
        figure = cost_ratio_figure(load_sweep_data(store).default_cells)
    full, detail = figure.axes
    for ax in (full, detail):
        assert len(ax.get_lines()) == 4  # per algorithm: the mean, the median dotted
        assert [line.get_linestyle() for line in ax.get_lines()] == ["-", ":", "-", ":"]
        assert sum(isinstance(c, PolyCollection) for c in ax.collections) == 2
        assert _legend(ax) == ["T-LQR2", "MPC"]
        assert ax.get_xlabel() == "noise level ε" and ax.get_ylabel() == "J / J̄"
    assert list(full.get_lines()[2].get_xdata()) == EPSILONS
    assert max(detail.get_lines()[0].get_xdata()) == pytest.approx(0.4)
    assert list(full.get_lines()[2].get_ydata()) == pytest.approx([1.005 + e for e in EPSILONS])


def test_bands_are_the_means_interval_and_never_run_below_zero():
    # Heavy tail: 19 runs near 0, one at 50; mean +- std would reach -10.
    runs = np.array([1e-3] * 19 + [50.0])
    cells = [CellSummary("tlqr", e, 0.02, 7, 20, 0, 0,
                         {"cost_ratio": estimate(runs * e), "replans": estimate(runs)}, {})
             for e in (0.1, 0.5, 1.0)]
    assert (runs.mean() - runs.std(ddof=1)) < 0
    for ax in (cost_ratio_figure(cells).axes[0], replans_figure(cells).axes[0]):
        (band,) = [c for c in ax.collections if isinstance(c, PolyCollection)]
        y = band.get_paths()[0].vertices[:, 1]
        assert y.min() >= 0.0
        assert y.max() == pytest.approx(max(c.metrics["cost_ratio" if ax.get_ylabel() == "J / J̄"
                                                      else "replans"].ci_high for c in cells))


def test_replans_figure_shows_mean_replans(store_path):
    with ResultsStore(store_path, readonly=True) as store:
        (ax,) = replans_figure(load_sweep_data(store).default_cells).axes
    assert ax.get_ylabel() == "replanning operations"
    assert list(ax.get_lines()[2].get_ydata()) == [T] * len(EPSILONS)
    assert list(ax.get_lines()[0].get_ydata()) == [0.5] * len(EPSILONS)


def test_planning_time_figure_is_one_step_line_per_algorithm_in_milliseconds():
    (ax,) = planning_time_figure({"mpc": [0.2, 0.1, 0.05], "tlqr2": [0.2, 0.0, 0.0]}, 0.4).axes
    assert _legend(ax) == ["MPC", "T-LQR2"]
    assert list(ax.get_lines()[0].get_ydata()) == pytest.approx([200, 100, 50])
    assert ax.get_ylabel() == "planning time (ms)" and "0.4" in ax.get_title()


def test_paths_figure_has_a_panel_per_algorithm_and_a_line_per_epsilon():
    path = np.zeros((T + 1, 3, 2))  # three agents share one colour and label
    figure = paths_figure({"tlqr": {0.1: path, 1.0: path}, "mpc": {0.1: path}}, nominal=path,
                          scenario=load_scenario("car"))
    first, second = figure.axes
    assert first.get_title() == "T-LQR" and second.get_title() == "MPC"
    assert len(first.get_lines()) == 3 * 3 and _legend(first) == ["nominal", "ε = 0.1", "ε = 1"]
    # the labels and units are the robot model's
    assert first.get_xlabel() == "x [m]" and first.get_ylabel() == "y [m]"


def test_threshold_study_draws_lines_for_triggered_algorithms_and_mpc_as_markers(tmp_path):
    path = tmp_path / "study.sqlite"
    fill_store(path, thresholds=(0.0, 0.02, 0.1), control_horizons=(7, 35),
          algorithms=("tlqr2-sh", "mpc-sh"))
    with ResultsStore(path, readonly=True) as store:
        inputs = load_sweep_data(store)
    assert inputs.study
    figure = threshold_study_figure(inputs.summaries, [0.2, 0.7])
    assert len(figure.axes) == 4
    cost_ax = figure.axes[0]
    assert _legend(cost_ax) == ["MPC-SH, H_c = 7", "MPC-SH, H_c = 35",
                                "T-LQR2-SH, H_c = 7", "T-LQR2-SH, H_c = 35"]
    lines = {line.get_label(): line for line in cost_ax.get_lines()}
    assert list(lines["T-LQR2-SH, H_c = 7"].get_xdata()) == [0.0, 2.0, 10.0]
    assert list(lines["MPC-SH, H_c = 7"].get_xdata()) == [0.0]
    # One colour per H_c, shared by the line and the marker.
    assert lines["T-LQR2-SH, H_c = 7"].get_color() == lines["MPC-SH, H_c = 7"].get_color()
    assert lines["T-LQR2-SH, H_c = 35"].get_color() != lines["MPC-SH, H_c = 7"].get_color()
    assert cost_ax.get_xlabel() == "J_thresh (%)"


def test_plot_and_report_write_pngs_and_a_page_that_links_them(store_path, tmp_path):
    written = write_figures(store_path, tmp_path / "figs")
    assert sorted(p.name for p in written) == [
        "cost_ratio.png", "paths.png", "planning_time.png", "replans.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in written)
    car_claims = load_report_spec(shipped_report_spec("car"))
    report = write_report(store_path, tmp_path, write_figures(store_path, tmp_path),
                          car_claims).read_text()
    assert "![cost_ratio](cost_ratio.png)" in report
    assert report.count("| T-LQR2 |") == len(EPSILONS)
    assert (tmp_path / "summary.csv").read_text().startswith("algorithm,epsilon,threshold")
    # The synthetic T-LQR2 replans 0 and 1 times of T = 5 at eps 0.4: mean 0.5, and
    # with two runs the t interval is 0.5 +- t(0.975, 1) * std / sqrt(2), far above T / 2
    # (under 10 runs a cell gets the t interval; a count's interval stops at 0).
    half = stats.t.ppf(0.975, 1) * np.std([0, 1], ddof=1) / np.sqrt(2)
    assert (f"| far fewer replans than MPC's one per step | 0.4 | T-LQR2 replans: 0.5 "
            f"[0, {0.5 + half:.4g}] (max 1) | CI below 2.5 (0.5 T) | inconclusive |") in report
    # No T-LQR or MPC-SH in this store: those claims are listed as not measured.
    assert ("| T-LQR's J/J̄ within 1% of MPC's | — | not in this sweep | CI inside ±1% "
            "| not measured |") in report


def test_figures_from_a_real_tiny_sweep_show_every_algorithm_and_the_whole_horizon(tmp_path):
    from tlqr_drake.montecarlo.executors import InlineExecutor
    from tlqr_drake.core.scenario import load_scenario
    from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep

    car = load_scenario("car")
    request = SweepRequest(algorithms=["tlqr2", "mpc"], epsilons=[0.1, 0.4], runs=2)
    run_sweep(car, request, tmp_path / "results.sqlite", InlineExecutor(), progress=False)
    written = write_figures(tmp_path / "results.sqlite", tmp_path)
    assert sorted(p.name for p in written) == [
        "cost_ratio.png", "paths.png", "planning_time.png", "replans.png", "time_series.png"]
    with ResultsStore(tmp_path / "results.sqlite", readonly=True) as store:
        inputs = load_sweep_data(store)
        rows = [r for r in store.runs() if r["epsilon"] == 0.4 and r["run"] == 0]
        times = {r["algorithm"]: store.series(r["id"])["planning_time_per_step"] for r in rows}
        # the time-series figure's runs: each cell's stored states and controls
        runs, nominal = stored_time_series(store, store.runs(), ["tlqr2", "mpc"], 0.4, {})
        for algorithm in ("tlqr2", "mpc"):
            stored = [store.series(r["id"]) for r in sorted(store.runs(), key=lambda r: r["run"])
                      if r["algorithm"] == algorithm and r["epsilon"] == 0.4]
            np.testing.assert_array_equal(runs[algorithm][0], [s["states"] for s in stored])
            np.testing.assert_array_equal(runs[algorithm][1], [s["controls"] for s in stored])
            assert runs[algorithm][1].shape == (2, car.horizon, 1, 2)
        assert nominal[1].shape == (car.horizon, 1, 2)
    full, detail = cost_ratio_figure(inputs.default_cells).axes
    assert _legend(full) == _legend(detail) == ["T-LQR2", "MPC"]
    assert [list(line.get_xdata()) for line in full.get_lines()] == [[0.1, 0.4]] * 4
    (replans,) = replans_figure(inputs.default_cells).axes
    assert list(replans.get_lines()[2].get_ydata()) == [car.horizon] * 2  # MPC: every step
    (timing,) = planning_time_figure(times, 0.4).axes
    assert [len(line.get_xdata()) for line in timing.get_lines()] == [car.horizon] * 2


def test_paths_figure_draws_the_scenarios_obstacles():
    from tlqr_drake.core.scenario import load_scenario

    path = np.zeros((T + 1, 1, 2))
    obstacles = load_scenario("car_obstacles")
    figure = paths_figure({"tlqr": {0.1: path}}, nominal=path, scenario=obstacles)
    assert len(figure.axes[0].patches) == len(obstacles.obstacles) == 2
    assert len(paths_figure({"tlqr": {0.1: path}}, nominal=path).axes[0].patches) == 0


def test_interval_bars_of_a_point_beside_its_interval_are_clipped_at_zero():
    from tlqr_drake.plotting.error_bars import interval_bars
    # The second point lies below its interval; the third's upper end is a rounding short.
    below, above = interval_bars([1.0, 2.0, 3.0], [0.5, 2.25, 2.75],
                                 [1.5, 2.5, np.nextafter(3.0, 0.0)])
    np.testing.assert_array_equal(below, [0.5, 0.0, 0.25])
    np.testing.assert_array_equal(above, [0.5, 0.5, 0.0])
