"""Sweep statistics against hand computations with numpy and scipy."""

import math

import numpy as np
import pytest
from scipy import stats

from tlqr_drake.analysis.aggregate import estimate, markdown_table, paired_difference, summarize


def _rows(algorithm, epsilon, values, *, status=None, threshold=0.02, control_horizon=7):
    status = status or {}
    return [{"algorithm": algorithm, "epsilon": epsilon, "threshold": threshold,
             "control_horizon": control_horizon, "run": k, "status": status.get(k, "ok"),
             "cost_ratio": v, "replans": k, "planning_time_s": 0.1 * v}
            for k, v in enumerate(values)]


def test_interval_is_the_t_interval_of_the_mean():
    sample = np.array([1.02, 1.10, 0.98, 1.25, 1.07, 1.01])
    result = estimate(sample)
    low, high = stats.t.interval(0.95, len(sample) - 1, loc=sample.mean(),
                                 scale=sample.std(ddof=1) / math.sqrt(len(sample)))
    assert result.n == 6
    assert result.mean == pytest.approx(sample.mean())
    assert result.std == pytest.approx(sample.std(ddof=1))
    assert (result.ci_low, result.ci_high) == pytest.approx((low, high))


def test_one_value_has_no_spread_rather_than_zero():
    result = estimate([1.5])
    assert result.mean == 1.5 and math.isnan(result.std) and math.isnan(result.ci_low)


def test_paired_difference_uses_only_common_runs_and_matches_a_paired_t_interval():
    tlqr = {0: 1.10, 1: 1.30, 2: 1.05, 3: 1.60, 4: 9.0}
    mpc = {0: 1.08, 1: 1.21, 2: 1.04, 3: 1.50}
    result = paired_difference(tlqr, mpc)
    d = np.array([tlqr[k] - mpc[k] for k in range(4)])
    half = stats.t.ppf(0.975, 3) * d.std(ddof=1) / 2
    assert result.n == 4
    assert (result.mean, result.ci_low, result.ci_high) == pytest.approx(
        (d.mean(), d.mean() - half, d.mean() + half))


def test_common_noise_makes_the_paired_interval_tighter_than_the_unpaired_one():
    rng = np.random.default_rng(0)
    noise = rng.gamma(2.0, 0.3, size=50)       # what each run's noise costs everyone
    mpc = 1 + noise
    tlqr = 1 + 1.05 * noise + rng.normal(0, 0.01, size=50)
    paired = paired_difference(dict(enumerate(tlqr)), dict(enumerate(mpc)))
    unpaired = stats.ttest_ind(tlqr, mpc).confidence_interval()
    assert paired.half_width < (unpaired.high - unpaired.low) / 2 / 5


def test_summary_cells_count_statuses_and_pair_each_cell_with_mpc():
    rows = (_rows("mpc", 0.4, [1.0, 1.2, 1.1, 1.3])
            + _rows("tlqr2", 0.4, [1.1, 1.5, 1.2, 1.4], status={3: "diverged"})
            + _rows("tlqr2", 0.1, [1.0, 1.01], status={1: "failed"}))
    cells = {(c.algorithm, c.epsilon): c for c in summarize(rows, algorithm_order=["tlqr2", "mpc"])}
    cell = cells[("tlqr2", 0.4)]
    assert (cell.n_ok, cell.n_failed, cell.n_diverged) == (3, 0, 1)
    assert cell.metrics["cost_ratio"].mean == pytest.approx(np.mean([1.1, 1.5, 1.2]))
    diff = cell.versus_reference["cost_ratio"]
    assert diff.n == 3 and diff.mean == pytest.approx(np.mean([0.1, 0.3, 0.1]))
    assert cells[("tlqr2", 0.1)].n_failed == 1
    assert cells[("tlqr2", 0.1)].versus_reference == {}        # no MPC at eps 0.1
    assert cells[("mpc", 0.4)].versus_reference == {}
    order = [(c.algorithm, c.epsilon) for c in summarize(rows, algorithm_order=["tlqr2", "mpc"])]
    assert order == [("tlqr2", 0.1), ("tlqr2", 0.4), ("mpc", 0.4)]


def test_a_threshold_study_pairs_with_mpc_run_once_at_that_epsilon():
    rows = (_rows("mpc", 0.7, [1.0, 1.2], threshold=0.02)
            + _rows("tlqr2", 0.7, [1.1, 1.4], threshold=0.1))
    (cell,) = [c for c in summarize(rows) if c.algorithm == "tlqr2"]
    assert cell.versus_reference["cost_ratio"].mean == pytest.approx(0.15)


def test_markdown_table_has_one_line_per_cell_with_labels():
    rows = _rows("mpc", 0.4, [1.0, 1.2, 1.1]) + _rows("tlqr", 0.4, [1.3, 1.5, 1.2])
    table = markdown_table(summarize(rows), labels={"mpc": "MPC", "tlqr": "T-LQR"})
    lines = table.strip().splitlines()
    assert len(lines) == 4
    assert lines[2].startswith("| MPC | 0.4 | 3 |") or lines[3].startswith("| MPC | 0.4 | 3 |")
    assert "J/Jbar − MPC" in lines[0]


def test_team_metrics_are_summarized_when_runs_have_them():
    from tlqr_drake.analysis.aggregate import markdown_table, summarize

    rows = [{"algorithm": "mpc", "epsilon": 0.4, "threshold": 0.02, "control_horizon": 7, "run": k,
             "status": "ok", "cost_ratio": 1.0 + k, "replans": 35, "planning_time_s": 0.5,
             "min_interagent_distance": 1.5 + k, "close_steps": k, "communication_rounds": 35,
             "messages": 105}
            for k in range(3)]
    (cell,) = summarize(rows)
    assert cell.metrics["min_interagent_distance"].mean == pytest.approx(2.5)
    assert cell.metrics["close_steps"].mean == pytest.approx(1.0)
    table = markdown_table([cell])
    assert "min distance m mean" in table.splitlines()[0]
    assert table.splitlines()[2].endswith("| 2.5 | 1 | 35 | 105 |")
    single = [dict(r, min_interagent_distance=None, close_steps=None,
                   communication_rounds=None, messages=None) for r in rows]
    assert "min distance" not in markdown_table(summarize(single))
