"""Regime boundaries from paired comparisons, and their bands in the cost figure."""

import numpy as np
import pytest

from tlqr_drake.analysis.aggregate import CellSummary, Estimate
from tlqr_drake.analysis.regimes import at_most, inside_interval, measure_regimes
from tlqr_drake.core.predict import predict
from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.plotting.figures import cost_ratio_figure, prediction_figure


def _cell(algorithm, epsilon, mean, upper):
    metric = Estimate(50, mean, 0.01, mean - 0.001, mean + 0.001)
    paired = Estimate(50, upper - 0.001, 0.01, upper - 0.002, upper)
    return CellSummary(algorithm, epsilon, 0.02, 7, 50, 0, 0,
                       {"cost_ratio": metric}, {"cost_ratio": paired} if algorithm != "mpc" else {})


def _summaries():
    # T-LQR's paired upper bound crosses 1% after eps = 0.1; T-LQR2's crosses 2%
    # after 0.3 (a lucky cell at 0.7 must not extend the medium regime).
    tlqr = {0.05: 0.002, 0.1: 0.009, 0.3: 0.04, 0.5: 0.1, 0.7: 0.2}
    tlqr2 = {0.05: 0.002, 0.1: 0.005, 0.3: 0.019, 0.5: 0.03, 0.7: 0.01}
    cells = [_cell("tlqr", e, 1 + u, u) for e, u in tlqr.items()]
    cells += [_cell("tlqr2", e, 1 + u, u) for e, u in tlqr2.items()]
    cells += [_cell("mpc", e, 1.0, 0.0) for e in (0.05, 0.1, 0.3, 0.5, 0.7, 1.0)]
    return cells


def test_boundaries_are_the_last_epsilon_before_the_first_failure():
    regimes = measure_regimes(_summaries())
    # Only eps with all three algorithms count: 1.0 has MPC alone.
    assert [r.epsilon for r in regimes.rows] == [0.05, 0.1, 0.3, 0.5, 0.7]
    assert regimes.low == 0.1
    assert regimes.medium == 0.3
    assert regimes.linearization is None  # no scenario, no prediction
    text = regimes.markdown()
    assert "ε ≤ 0.1" in text and "ε ≤ 0.3" in text
    assert "interval: fails already at the smallest ε > 0 swept (0.05)\n" in text
    assert text.endswith("the paper's figure captions: ε = 0.1 low, ε = 0.7 medium noise "
                         "(levels, not measured boundaries)\n")


def test_a_regime_that_holds_only_without_noise_fails_at_the_smallest_noisy_epsilon():
    # At eps = 0 every algorithm is the nominal; a regime holding only there has
    # no noisy cell that passes, and the page says so instead of "ε ≤ 0".
    cells = [_cell(a, 0.0, 1.0, 0.0) for a in ("tlqr", "tlqr2", "mpc")]
    cells += [_cell("tlqr", e, 1.1, 0.1) for e in (0.1, 0.2)]
    cells += [_cell("tlqr2", e, 1.1, 0.1) for e in (0.1, 0.2)]
    cells += [_cell("mpc", e, 1.0, 0.0) for e in (0.1, 0.2)]
    regimes = measure_regimes(cells)
    assert regimes.low == 0.0 and regimes.medium == 0.0
    text = regimes.markdown()
    assert "ε ≤ 0\n" not in text
    assert text.count("fails already at the smallest ε > 0 swept (0.1)") == 3


def test_no_regimes_without_the_three_algorithms():
    assert measure_regimes([c for c in _summaries() if c.algorithm != "tlqr2"]) is None


def _spans(figure):
    ax = figure.axes[0]
    return {p.get_label(): round(p.get_x(), 9) for p in ax.patches
            if "(measured)" in p.get_label()}, {
        p.get_label(): round(p.get_x() + p.get_width(), 9) for p in ax.patches
        if "(measured)" in p.get_label()}


def test_cost_ratio_figure_shades_the_measured_bands_and_the_papers_levels():
    summaries = _summaries()
    figure = cost_ratio_figure(summaries, 1, regimes=measure_regimes(summaries))
    spans = _spans(figure)
    # Boundaries lie between swept eps: the bands change at the midpoints
    # (low holds at 0.1, not at 0.3; medium at 0.3, not at 0.5).
    assert spans == ({"low noise (measured)": 0.0, "medium noise (measured)": 0.2,
                      "high noise (measured)": 0.4},
                     {"low noise (measured)": 0.2, "medium noise (measured)": 0.4,
                      "high noise (measured)": 1.0})
    dashed = {line.get_label(): line.get_xdata()[0] for line in figure.axes[0].lines
              if line.get_linestyle() == "--"}
    assert dashed == {"paper's caption: ε = 0.1 low": 0.1,
                      "paper's caption: ε = 0.7 medium": 0.7}


def test_without_a_medium_regime_no_medium_band_and_zero_noise_is_not_high():
    # T-LQR and T-LQR2 both fail at the smallest noisy eps: eps = 0 stays low.
    cells = [_cell(a, 0.0, 1.0, 0.0) for a in ("tlqr", "tlqr2", "mpc")]
    cells += [_cell(a, e, 1.1, 0.1) for a in ("tlqr", "tlqr2") for e in (0.1, 0.2)]
    cells += [_cell("mpc", e, 1.0, 0.0) for e in (0.1, 0.2)]
    figure = cost_ratio_figure(cells, 1, regimes=measure_regimes(cells))
    assert _spans(figure) == ({"low noise (measured)": 0.0, "high noise (measured)": 0.05},
                              {"low noise (measured)": 0.05, "high noise (measured)": 0.2})
    labels = figure.axes[0].get_legend_handles_labels()[1]
    assert "medium noise: no swept ε" in labels


def test_a_prediction_equal_to_an_interval_up_to_rounding_is_inside(car):
    assert inside_interval(1.0, 1 - 3e-16, 1 - 1e-16)
    assert not inside_interval(1.0, 1 - 3e-6, 1 - 1e-6)
    assert at_most(0.01 + 1e-17, 0.01) and not at_most(0.0101, 0.01)
    # T-LQR's prediction at eps = 0 is exactly 1.0; the runs' interval is 1.0 up to rounding.
    predicted = predict(car, "tlqr", [0.0, 0.01], nominal_plan(car))[1].expected_cost_ratio
    cells = []
    for e, low, high in ((0.0, 1 - 3e-16, 1 - 1e-16), (0.01, predicted - 1e-4, predicted + 1e-4)):
        mc = Estimate(50, (low + high) / 2, 0.0, low, high)
        cells += [CellSummary("tlqr", e, 0.02, 7, 50, 0, 0, {"cost_ratio": mc},
                              {"cost_ratio": Estimate(50, 0.0, 0.0, 0.0, 0.0)}),
                  _cell("tlqr2", e, 1.0, 0.0), _cell("mpc", e, 1.0, 0.0)]
    regimes = measure_regimes(cells, car)
    assert regimes.linearization == 0.01
    assert "interval: holds at every ε swept (up to 0.01)" in regimes.markdown()


def test_prediction_figure_marks_where_the_prediction_leaves_the_interval(car):
    predicted = predict(car, "tpfc", [0.01, 0.1], nominal_plan(car))
    # Monte Carlo cells: the first agrees with the prediction, the second does not.
    cells = [_cell("tpfc", 0.01, predicted[0].expected_cost_ratio, 0.0),
             _cell("tpfc", 0.1, predicted[1].expected_cost_ratio + 0.05, 0.0)]
    figure = prediction_figure(cells, {"tpfc": predicted})
    marks = [line.get_xdata()[0] for line in figure.axes[0].lines if line.get_linestyle() == ":"]
    assert marks == [0.1]
