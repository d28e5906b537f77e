"""The store read as a DataFrame, cells keyed by grid value, exports that read back."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from tlqr_drake.analysis.aggregate import summarize
from tlqr_drake.analysis.cells import DefaultCell, nearest_value, same_value, value_mask
from tlqr_drake.analysis.export import export_frame, write_csv, write_parquet
from tlqr_drake.analysis.sweep_data import load_sweep_data, read_runs
from tlqr_drake.montecarlo.grid import RunSpec
from tlqr_drake.montecarlo.store import Manifest, ResultsStore, RunRecord, StoreError

from store_rows import setting_variant

HASH = "f" * 64


def _store(path, runs):
    """A store of (algorithm, epsilon, run, threshold, status, cost_ratio) runs."""
    manifest = Manifest(
        scenario_name="car", scenario_hash=HASH, scenario_text="robot: car\n",
        default_threshold=0.02, default_control_horizon=7, package_version="0",
        drake_version="0", solver_options={}, base_seed=0,
        grid={"algorithms": ["tlqr2", "mpc"], "epsilons": [0.3], "runs": 3}, command="test")
    with ResultsStore(path) as store:
        sweep = store.add_manifest(manifest)
        for algorithm, epsilon, run, threshold, status, ratio in runs:
            metrics = {} if status == "failed" else {
                "J": 10 * ratio, "Jbar": 10.0, "cost_ratio": ratio, "replans": run + 1,
                "planning_time_s": 0.25}
            variant = setting_variant(store, HASH, threshold=threshold)
            store.add_run(sweep, HASH, RunRecord(
                spec=RunSpec(algorithm, epsilon, run, 100 + run, variant), status=status,
                metrics=metrics, series={}, wall_time_s=1.0,
                error="PlanningError: x" if status == "failed" else None))
    return path


def test_the_frame_keeps_integers_integers_and_a_failed_runs_metrics_missing(tmp_path):
    path = _store(tmp_path / "r.sqlite", [("mpc", 0.3, 0, 0.02, "ok", 1.5),
                                          ("mpc", 0.3, 1, 0.02, "failed", 0.0)])
    frame = read_runs(path)
    assert list(frame["run"]) == [0, 1]
    assert str(frame["replans"].dtype) == "Int64" and frame["replans"].iloc[0] == 1
    assert frame["replans"].isna().tolist() == [False, True]
    assert frame["cost_ratio"].dtype == np.float64 and np.isnan(frame["cost_ratio"].iloc[1])
    assert frame["error"].iloc[1] == "PlanningError: x"
    assert read_runs(path, "0" * 64).empty


def test_a_file_that_is_not_a_store_is_refused(tmp_path):
    (tmp_path / "x.sqlite").write_text("a,b\n")
    with pytest.raises(StoreError, match="not an SQLite file"):
        read_runs(tmp_path / "x.sqlite")


def test_grid_values_match_by_key_not_by_float_equality():
    assert 0.1 + 0.2 != 0.3 and same_value(0.1 + 0.2, 0.3)
    assert not same_value(0.3, 0.300001)
    column = pd.Series([0.1 + 0.2, 0.3, 0.4])
    assert value_mask(column, 0.3).tolist() == [True, True, False]
    assert nearest_value([0.1, 0.4, 0.7], 0.5) == 0.4
    assert nearest_value([0.1, 0.4], 1.0, tolerance=0.05) is None


def test_runs_pair_by_run_index_whatever_order_they_were_stored_in(tmp_path):
    ours = {2: 1.30, 0: 1.10, 1: 1.25}
    mpc = {1: 1.20, 0: 1.00, 2: 1.21}
    runs = ([("tlqr2", 0.3, k, 0.02, "ok", v) for k, v in ours.items()]
            + [("mpc", 0.1 + 0.2, k, 0.02, "ok", v) for k, v in mpc.items()])
    path = _store(tmp_path / "r.sqlite", runs)
    with ResultsStore(path, readonly=True) as store:
        data = load_sweep_data(store)
    (cell,) = [c for c in data.summaries if c.algorithm == "tlqr2"]
    d = np.array([ours[k] - mpc[k] for k in range(3)])       # 0.10, 0.05, 0.09
    half = stats.t.ppf(0.975, 2) * d.std(ddof=1) / np.sqrt(3)
    diff = cell.versus_reference["cost_ratio"]
    assert diff.n == 3
    assert (diff.mean, diff.ci_low, diff.ci_high) == pytest.approx(
        (0.08, 0.08 - half, 0.08 + half))
    assert cell.epsilon == 0.3 and len(data.summaries) == 2   # 0.1 + 0.2 is the 0.3 cell


def test_the_default_cell_is_the_manifests_threshold_and_control_horizon(tmp_path):
    path = _store(tmp_path / "r.sqlite", [("tlqr2", 0.3, 0, 0.02, "ok", 1.1),
                                          ("tlqr2", 0.3, 0, 0.05, "ok", 1.4),
                                          ("mpc", 0.3, 0, 0.02, "ok", 1.0)])
    with ResultsStore(path, readonly=True) as store:
        data = load_sweep_data(store)
    assert data.default == DefaultCell(0.02, 7) and data.study
    assert [(c.algorithm, c.threshold) for c in data.default_cells] == [
        ("tlqr2", 0.02), ("mpc", 0.02)]
    assert sorted(data.default_frame()["cost_ratio"]) == [1.0, 1.1]
    frame_cells = summarize(data.frame)
    dict_cells = summarize(data.rows)
    assert [c.flat() for c in frame_cells] == [c.flat() for c in dict_cells]


def test_csv_and_parquet_exports_read_back_to_the_stored_runs(tmp_path):
    pytest.importorskip("pyarrow")
    path = _store(tmp_path / "r.sqlite", [("mpc", 0.3, 0, 0.02, "ok", 1.5),
                                          ("mpc", 0.3, 1, 0.02, "failed", 0.0)])
    frame = export_frame(path)
    write_csv(tmp_path / "runs.csv", frame)
    write_parquet(tmp_path / "runs.parquet", frame)
    from_csv = pd.read_csv(tmp_path / "runs.csv")
    from_parquet = pd.read_parquet(tmp_path / "runs.parquet")
    assert list(from_parquet.columns) == list(from_csv.columns) == list(frame.columns)
    assert from_parquet["cost_ratio"].iloc[0] == from_csv["cost_ratio"].iloc[0] == 1.5
    assert from_parquet["replans"].isna().tolist() == [False, True]
    assert str(from_parquet["replans"].dtype) == "Int64"
    assert from_csv["status"].tolist() == ["ok", "failed"]
