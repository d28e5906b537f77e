"""The frontier: points, the cheapest MPC-equivalent setting, the figure and the CLI."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from tlqr_drake.analysis.frontier import (cheapest_equivalent, cheapest_markdown, frontier,
                                          is_frontier_study)
from tlqr_drake.cli import main
from tlqr_drake.plotting.frontier import frontier_figure

MPC = np.array([1.0, 1.1, 1.2, 1.3, 1.4])
WIGGLE = np.array([-0.001, 0.001, -0.001, 0.001, 0.0])


def _rows(epsilon, algorithm, trigger, threshold, cost, replans, messages=None):
    return [dict(algorithm=algorithm, epsilon=epsilon, threshold=threshold, run=k,
                 status="ok", cost_ratio=float(c), replans=replans,
                 messages=messages, trigger=trigger, trigger_scope="team",
                 control_horizon=7) for k, c in enumerate(cost)]


@pytest.fixture
def study():
    rows = []
    for eps, offset in ((0.4, 0.0), (1.0, 0.2)):
        rows += _rows(eps, "mpc", "spliced", 0.02, MPC, 35)
        rows += _rows(eps, "tlqr", "spliced", 0.02, MPC + 0.3, 0)
        rows += _rows(eps, "tlqr2", "spliced", 0.02, MPC + 0.005 + WIGGLE + offset, 10)
        rows += _rows(eps, "tlqr2", "spliced", 0.1, MPC + 0.1 + WIGGLE + offset, 3)
        rows += _rows(eps, "tlqr2", "initial", 0.02, MPC + 0.001 + WIGGLE + offset, 20)
    return pd.DataFrame(rows)


def test_points_carry_means_and_paired_differences(study):
    points = frontier(study, 1).points
    spliced = points[(points["epsilon"] == 0.4) & (points["trigger"] == "spliced")
                     & (points["threshold"] == 0.02)].iloc[0]
    diffs = 0.005 + WIGGLE
    half = stats.t.ppf(0.975, 4) * diffs.std(ddof=1) / np.sqrt(5)
    assert spliced["cost_ratio"] == pytest.approx(MPC.mean() + 0.005)
    assert spliced["diff"] == pytest.approx(0.005)
    assert spliced["diff_high"] == pytest.approx(0.005 + half)
    assert spliced["replans"] == 10 and spliced["n"] == 5
    # Trigger-blind algorithms are one point an epsilon, without a threshold.
    mpc = points[(points["epsilon"] == 0.4) & (points["algorithm"] == "mpc")]
    assert len(mpc) == 1 and np.isnan(mpc["threshold"].iloc[0])
    assert is_frontier_study(study)
    assert not is_frontier_study(study[(study["threshold"] == 0.02)
                                       & (study["trigger"] == "spliced")])


def test_cheapest_is_the_fewest_replans_within_two_percent_or_none(study):
    table = cheapest_equivalent(frontier(study, 1)).set_index("epsilon")
    # 0.1 above MPC is out; of the two within 2%, spliced replans half as often.
    assert table.loc[0.4, "trigger"] == "spliced" and table.loc[0.4, "threshold"] == 0.02
    assert table.loc[0.4, "qualifying"] == 2 and table.loc[0.4, "mpc_cost"] == 35
    assert table.loc[1.0, "qualifying"] == 0
    text = cheapest_markdown(frontier(study, 1))
    assert "| 0.4 | spliced | 0.02 | 10.00 | 35.0 | 29% |" in text
    assert "| 1 | none qualifies |" in text and "0 of 3" in text


def test_team_frontier_counts_messages(study):
    team = study.copy()
    team["messages"] = team["replans"] * 3 + np.where(team["algorithm"] == "tlqr2", 102, 0)
    result = frontier(team, 3)
    assert result.cost_column == "messages"
    table = cheapest_equivalent(result).set_index("epsilon")
    assert table.loc[0.4, "messages"] == 10 * 3 + 102


def test_figure_has_a_line_per_rule_through_its_thresholds_and_mpc_as_a_point(study):
    figure = frontier_figure(frontier(study, 1))
    axes = [ax for ax in figure.axes if ax.get_visible() and ax.get_title()]
    assert [ax.get_title() for ax in axes] == ["ε = 0.4", "ε = 1"]
    lines = {container.get_label(): container.lines[0] for container in axes[0].containers}
    assert set(lines) == {"spliced", "initial", "MPC", "T-LQR"}
    np.testing.assert_array_equal(lines["spliced"].get_xdata(), [3, 10])
    assert lines["MPC"].get_xdata()[0] == 35
    # One legend for the figure, with every setting of every panel.
    (legend,) = figure.legends
    assert {t.get_text() for t in legend.get_texts()} == {"spliced", "initial", "MPC", "T-LQR"}


def test_legend_lists_settings_that_only_some_panels_have(study):
    partial = study[~((study["epsilon"] == 0.4) & (study["trigger"] == "initial")
                      & (study["algorithm"] == "tlqr2"))]
    figure = frontier_figure(frontier(partial, 1))
    assert "initial" in {t.get_text() for t in figure.legends[0].get_texts()}


@pytest.mark.slow
def test_a_real_trigger_study_writes_frontier_png_and_the_table(tmp_path, capsys):
    out = tmp_path / "study"
    common = ["sweep", "--scenario", "car", "--epsilons", "0.4", "--runs", "2",
              "--workers", "0", "--no-progress", "--out", str(out)]
    assert main([*common, "--algorithms", "mpc"]) == 0
    assert main([*common, "--algorithms", "tlqr2", "--triggers", "spliced,state",
                 "--thresholds", "0.05,0.3"]) == 0
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert (out / "frontier.png").stat().st_size > 20_000
    assert "## Triggers: the cheapest MPC-equivalent setting" in report
    assert "(every rule of the store, 4 settings)" in report
