"""Claims as data: a .report.yaml's tests applied to paired intervals, by hand numbers."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from tlqr_drake.analysis.aggregate import mean_interval
from tlqr_drake.analysis.claims import (
    ClaimsError, ClaimSpec, ReportSpec, claims_markdown, evaluate, load_report_spec,
    shipped_report_spec)
from tlqr_drake.core.scenario import list_scenarios


def _runs(algorithm, epsilon, ratios, replans=0, time_s=1.0, control_horizon=7):
    return [{"algorithm": algorithm, "epsilon": epsilon, "run": k, "status": "ok",
             "control_horizon": control_horizon, "cost_ratio": v, "replans": replans,
             "planning_time_s": time_s} for k, v in enumerate(ratios)]


def _lines(results):
    table = claims_markdown(results)
    return {line.split(" | ")[1]: line for line in table.splitlines()[2:]}


def test_claims_use_paired_intervals_and_say_when_a_claim_fails():
    rng = np.random.default_rng(1)
    base = 1 + rng.gamma(2, 0.05, size=20)
    tlqr_low = base * 1.002
    runs = pd.DataFrame(_runs("mpc", 0.05, base) + _runs("tlqr", 0.05, tlqr_low)
                        + _runs("mpc", 1.0, base) + _runs("mpc-sh", 1.0, base * 1.10))
    spec = load_report_spec(shipped_report_spec("car"))
    lines = _lines(evaluate(spec, runs, steps=35))
    d = (tlqr_low - base) / base.mean() * 100
    low, high = mean_interval(d)  # the bootstrap is scale-equivariant
    within = lines["T-LQR's J/J̄ within 1% of MPC's"]
    assert f"{d.mean():+.4g}% [{low:+.4g}, {high:+.4g}]%" in within
    assert within.endswith("| CI inside ±1% | reproduced | the measurement meets the criterion |")
    # MPC-SH costs 10% more run by run: its relative difference is 10% with no spread.
    sh = lines["MPC-SH close to full-horizon MPC"]
    assert "(MPC-SH (H_c = 7) − MPC) / MPC: +10%" in sh
    assert "| CI below 5% | not reproduced | the 95% interval lies wholly outside" in sh
    # No T-LQR2 in these runs: its claims are listed, not measured.
    assert lines["no replanning needed (T-LQR2's trigger)"].endswith(
        "| 0.05 | not in this sweep | mean < 1 | not measured | the sweep lacks these cells |")


def test_ratio_and_per_step_bounds():
    runs = pd.DataFrame(_runs("mpc", 0.4, [1.0, 1.1, 1.2], replans=35, time_s=2.0)
                        + _runs("tlqr2", 0.4, [1.0, 1.1, 1.3], replans=4, time_s=0.5))
    spec = ReportSpec(claims=[
        ClaimSpec(claim="fewer", epsilon=0.4, algorithm="tlqr2", metric="replans",
                  test="below", bound=0.5, per_step=True),
        ClaimSpec(claim="cheaper", epsilon=0.4, algorithm="tlqr2", versus="mpc",
                  metric="planning_time_s", test="ratio_below", bound=0.3)])
    fewer, cheaper = evaluate(spec, runs, steps=35)
    assert fewer.holds is True and fewer.criterion == "CI below 17.5 (0.5 T)"
    assert cheaper.holds is True and "(ratio 0.25)" in cheaper.measured
    tight = ReportSpec(claims=[ClaimSpec(claim="x", epsilon=0.4, algorithm="tlqr2",
                                         versus="mpc", metric="planning_time_s",
                                         test="ratio_below", bound=0.25)])
    assert evaluate(tight, runs, steps=35)[0].holds is False     # 0.25 is not < 0.25


def test_a_claim_takes_the_nearest_stored_epsilon_within_the_files_tolerance():
    runs = pd.DataFrame(_runs("tlqr2", 0.06, [1.0, 1.1], replans=0))
    claim = ClaimSpec(claim="c", epsilon=0.05, algorithm="tlqr2", metric="replans",
                      test="mean_below", bound=1)
    (near,) = evaluate(ReportSpec(epsilon_tolerance=0.026, claims=[claim]), runs, steps=35)
    (exact,) = evaluate(ReportSpec(claims=[claim]), runs, steps=35)
    assert near.epsilon == 0.06 and near.holds is True
    assert exact.epsilon is None and exact.holds is None


def test_every_shipped_scenario_has_a_claims_file_that_loads():
    for name in list_scenarios():
        spec = load_report_spec(shipped_report_spec(name))
        assert spec.claims, name


@pytest.mark.parametrize("entry, message", [
    ("{claim: c, epsilon: 0.1, algorithm: lqg, test: below}", r"claims\[0\]\.algorithm"),
    ("{claim: c, epsilon: 0.1, algorithm: tlqr, metric: cost, test: below}",
     r"claims\[0\]\.metric: 'cost' not in"),
    ("{claim: c, epsilon: 0.1, algorithm: tlqr, test: less}", r"claims\[0\]\.test: 'less'"),
    ("{claim: c, epsilon: 0.1, algorithm: tlqr, test: within}",
     r"claims\[0\]\.versus: test 'within' compares two algorithms"),
    ("{claim: c, epsilon: 0.1, algorithm: tlqr, test: below, bound_x: 1}", "bound_x"),
])
def test_a_bad_claims_file_is_one_error_naming_the_entry(tmp_path, entry, message):
    path = tmp_path / "x.report.yaml"
    path.write_text(f"claims:\n  - {entry}\n")
    with pytest.raises(ClaimsError, match=message):
        load_report_spec(path)


def test_a_claim_whose_interval_straddles_the_bound_is_inconclusive():
    rng = np.random.default_rng(4)
    base = 1 + rng.gamma(2, 0.05, size=10)
    # MPC-SH 5% above MPC on average with a spread: the interval holds 5%.
    sh = base * (1.05 + rng.normal(0, 0.03, size=10))
    runs = pd.DataFrame(_runs("mpc", 1.0, base) + _runs("mpc-sh", 1.0, sh))
    spec = ReportSpec(claims=[ClaimSpec(claim="close", quote="on a par", epsilon=1.0,
                                        algorithm="mpc-sh", versus="mpc", relative=True,
                                        test="below", bound=0.05)])
    (result,) = evaluate(spec, runs, steps=35)
    difference = (sh - base) / base.mean()
    half = stats.t.ppf(0.975, 9) * difference.std(ddof=1) / np.sqrt(10)
    assert difference.mean() - half < 0.05 < difference.mean() + half
    assert (result.holds, result.refuted, result.verdict) == (False, False, "inconclusive")
    assert claims_markdown([result]).splitlines()[2].startswith("| “on a par” | close | 1 |")
