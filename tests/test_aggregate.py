"""Sweep statistics against hand computations with numpy and scipy."""

import math

import numpy as np
import pytest
from scipy import stats

from tlqr_drake.analysis.aggregate import (estimate, markdown_table, mean_interval,
                                           paired_difference, summarize)


def _rows(algorithm, epsilon, values, *, status=None, threshold=0.02, control_horizon=7):
    status = status or {}
    return [{"algorithm": algorithm, "epsilon": epsilon, "threshold": threshold,
             "control_horizon": control_horizon, "run": k, "status": status.get(k, "ok"),
             "cost_ratio": v, "replans": k, "planning_time_s": 0.1 * v}
            for k, v in enumerate(values)]


def test_on_a_normal_sample_the_interval_is_the_t_interval_of_the_mean():
    sample = np.random.default_rng(3).normal(1.05, 0.1, size=400)
    result = estimate(sample)
    low, high = stats.t.interval(0.95, len(sample) - 1, loc=sample.mean(),
                                 scale=sample.std(ddof=1) / math.sqrt(len(sample)))
    assert result.n == 400
    assert result.mean == pytest.approx(sample.mean())
    assert result.std == pytest.approx(sample.std(ddof=1))
    assert (result.ci_low, result.ci_high) == pytest.approx((low, high), abs=0.05 * (high - low))
    assert (result.median, result.quantile_low, result.quantile_high) == pytest.approx(
        tuple(np.quantile(sample, [0.5, 0.05, 0.95])))


def test_the_interval_is_the_same_at_every_call():
    sample = np.random.default_rng(4).lognormal(0.0, 1.0, size=60)
    assert mean_interval(sample) == mean_interval(sample.copy())


def test_a_heavy_tailed_cost_gets_no_interval_below_zero_where_t_would():
    sample = np.array([1e-3] * 19 + [50.0])
    t_low = sample.mean() - stats.t.ppf(0.975, 19) * sample.std(ddof=1) / math.sqrt(20)
    assert t_low < 0
    result = estimate(sample)
    assert result.ci_low >= 0 and result.ci_high > sample.mean()
    # A difference may be negative: only never-negative samples are cut at 0.
    assert estimate(sample - 1.0).ci_low < 0


def _lognormal_coverage(repetitions: int, runs: int, sigma: float = 0.5) -> float:
    rng = np.random.default_rng(2026)
    true_mean = math.exp(sigma ** 2 / 2)
    hits = 0
    for _ in range(repetitions):
        low, high = mean_interval(rng.lognormal(0.0, sigma, runs))
        hits += low <= true_mean <= high
    return hits / repetitions


@pytest.mark.slow
def test_the_interval_covers_a_lognormal_mean_95_percent_of_the_time():
    # Student's t covers 92-93% here (skew); the studentized bootstrap 95%.
    assert _lognormal_coverage(2000, 100) == pytest.approx(0.95, abs=0.02)


def test_one_value_has_no_spread_rather_than_zero():
    result = estimate([1.5])
    assert result.mean == 1.5 and math.isnan(result.std) and math.isnan(result.ci_low)


def test_paired_difference_uses_only_common_runs_and_is_the_estimate_of_the_differences():
    tlqr = {0: 1.10, 1: 1.30, 2: 1.05, 3: 1.60, 4: 9.0}
    mpc = {0: 1.08, 1: 1.21, 2: 1.04, 3: 1.50}
    result = paired_difference(tlqr, mpc)
    d = np.array([tlqr[k] - mpc[k] for k in range(4)])
    assert result == estimate(d)
    assert result.n == 4 and result.mean == pytest.approx(d.mean())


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


@pytest.mark.parametrize("n, nonzero", [(100, [6, 2]), (100, [1, 1]), (50, [5, 4, 1]),
                                        (200, [6, 2, 1]), (30, [3])])
def test_a_count_that_is_almost_always_zero_gets_an_interval_inside_its_range(n, nonzero):
    # Replans of a trigger that seldom fires: most resamples draw only zeros. Their
    # standard error is exactly zero; rounding left in it once made the upper end 3e7.
    sample = np.zeros(n)
    sample[:len(nonzero)] = nonzero
    low, high = mean_interval(sample)
    assert low == 0.0
    assert sample.mean() < high <= max(nonzero)


def test_the_summary_does_not_depend_on_the_order_the_runs_were_stored_in():
    # A pool stores runs as they finish; the bootstrap resamples by position, so the
    # cells' intervals must come from the runs in run order whatever the store's order.
    rng = np.random.default_rng(7)
    rows = (_rows("mpc", 0.4, list(rng.lognormal(0.0, 0.3, 40)))
            + _rows("tlqr2", 0.4, list(rng.lognormal(0.1, 0.5, 40))))
    shuffled = [rows[k] for k in rng.permutation(len(rows))]
    assert shuffled != rows

    def intervals(summary):
        return {(c.algorithm, c.epsilon): (c.metrics["cost_ratio"].ci_low,
                                           c.metrics["cost_ratio"].ci_high)
                for c in summary}
    assert intervals(summarize(shuffled)) == intervals(summarize(rows))


@pytest.mark.parametrize("n", [2, 3, 7])
def test_below_the_bootstrap_size_the_interval_is_students_t(n):
    sample = np.random.default_rng(n).normal(0.1, 0.3, size=n)
    sample[0] = -abs(sample[0])    # a signed sample: its interval is not floored at 0
    half = stats.t.ppf(0.975, n - 1) * sample.std(ddof=1) / math.sqrt(n)
    assert mean_interval(sample) == pytest.approx(
        (sample.mean() - half, sample.mean() + half), rel=1e-14)
