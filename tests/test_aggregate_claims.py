"""The paper's claims table: criteria applied to paired intervals, by hand numbers."""

import numpy as np
from scipy import stats

from tlqr_drake.analysis.report import claims_markdown


def _rows(algorithm, epsilon, ratios, replans=0, time_s=1.0):
    return [{"algorithm": algorithm, "epsilon": epsilon, "run": k, "status": "ok",
             "control_horizon": 7, "cost_ratio": v, "replans": replans, "planning_time_s": time_s}
            for k, v in enumerate(ratios)]


def test_claims_use_paired_intervals_and_say_when_a_claim_fails():
    rng = np.random.default_rng(1)
    base = 1 + rng.gamma(2, 0.05, size=20)
    tlqr_low = base * 1.002
    rows = (_rows("mpc", 0.05, base) + _rows("tlqr", 0.05, tlqr_low)
            + _rows("tlqr2", 0.05, base, replans=0)
            + _rows("mpc", 1.0, base) + _rows("mpc-sh", 1.0, base * 1.10))
    table = claims_markdown(rows, steps=35)
    lines = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines()[2:]}
    assert set(lines) == {"T-LQR's J/J̄ within 1% of MPC's",
                          "no replanning needed (T-LQR2's trigger)",
                          "MPC-SH (H_c = 7) close to full-horizon MPC"}
    d = (tlqr_low - base) / base.mean() * 100
    half = stats.t.ppf(0.975, 19) * d.std(ddof=1) / np.sqrt(20)
    assert f"{d.mean():+.4g}% [{d.mean() - half:+.4g}, {d.mean() + half:+.4g}]%" in \
        lines["T-LQR's J/J̄ within 1% of MPC's"]
    assert lines["T-LQR's J/J̄ within 1% of MPC's"].endswith("| yes |")
    assert lines["MPC-SH (H_c = 7) close to full-horizon MPC"].endswith("| no |")
