"""Power-law slopes of the excess cost, recovered from synthetic samples."""

import numpy as np
import pandas as pd
import pytest

from tlqr_drake.analysis.scaling import fit_power_law, scaling_fits


def test_slope_of_a_known_power_law_is_recovered_within_its_interval():
    rng = np.random.default_rng(0)
    epsilons = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5]
    samples = {e: 3.0 * e ** 2 * (1 + 0.2 * rng.standard_normal(400)) for e in epsilons}
    fit = fit_power_law(samples, "y")
    assert list(fit.epsilons) == epsilons[:-1]  # 0.5 is above the fitting cap
    assert fit.used.all()
    assert fit.slope_low < 2.0 < fit.slope_high
    assert fit.slope == pytest.approx(2.0, abs=0.05)
    assert np.exp(fit.intercept) == pytest.approx(3.0, rel=0.2)


def test_cells_without_a_positive_mean_stay_out_of_the_fit():
    rng = np.random.default_rng(1)
    samples = {0.01: rng.standard_normal(50) * 1e-3,  # mean indistinguishable from 0
               0.1: 1e-2 + 1e-4 * rng.standard_normal(50),
               0.2: 4e-2 + 1e-4 * rng.standard_normal(50),
               0.3: 9e-2 + 1e-4 * rng.standard_normal(50)}
    fit = fit_power_law(samples, "y")
    assert fit.used.tolist() == [False, True, True, True]
    assert fit.slope == pytest.approx(2.0, abs=0.01)


def test_a_fit_needs_three_points():
    samples = {0.1: np.full(20, 1e-2) + 1e-5 * np.arange(20), 0.2: 4e-2 + 1e-5 * np.arange(20)}
    fit = fit_power_law(samples, "y")
    assert fit.used.all() and np.isnan(fit.slope) and fit.slope_text() == "-"
    samples[0.3] = 9e-2 + 1e-5 * np.arange(20)
    assert fit_power_law(samples, "y").slope == pytest.approx(2.0, abs=0.01)


def test_a_bending_curve_reports_both_slopes_instead_of_one():
    rng = np.random.default_rng(2)
    epsilons = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3]
    # y = eps^2 + 10 eps^4: slope 2 at the small end, about 2.5 over 0.1-0.3.
    samples = {e: (e ** 2 + 10 * e ** 4) * (1 + 0.05 * rng.standard_normal(200))
               for e in epsilons}
    fit = fit_power_law(samples, "y")
    assert fit.curved
    assert list(fit.lower.epsilons) == [0.01, 0.02, 0.05]
    assert list(fit.upper.epsilons) == [0.1, 0.2, 0.3]
    assert fit.lower.slope == pytest.approx(2.0, abs=0.1) and fit.upper.slope > 2.3
    assert fit.slope_text().startswith(f"curved: {fit.lower.text()} at ε 0.01-0.05, "
                                       f"{fit.upper.text()} at ε 0.1-0.3")
    straight = fit_power_law({e: e ** 2 * (1 + 0.05 * rng.standard_normal(200))
                              for e in epsilons}, "y")
    assert not straight.curved and straight.slope_text().count("[") == 1


def test_paired_gap_uses_the_same_runs_of_both_algorithms():
    rows = []
    for e in (0.05, 0.1, 0.2):
        for run in range(30):
            common = 0.5 * np.sin(run)  # the noise's own effect, shared by both
            rows.append(dict(algorithm="mpc", epsilon=e, run=run, status="ok",
                             cost_ratio=1 + e * common))
            rows.append(dict(algorithm="tlqr", epsilon=e, run=run, status="ok",
                             cost_ratio=1 + e * common + 2 * e ** 3))
    fits = {f.label: f for f in scaling_fits(pd.DataFrame(rows), {"tlqr": "T-LQR",
                                                                   "mpc": "MPC"})}
    gap = fits["T-LQR − MPC"]
    assert gap.slope == pytest.approx(3.0, abs=1e-9)  # the shared part cancels exactly
    assert gap.slope_low == pytest.approx(3.0, abs=1e-9)
