"""How the excess cost grows with eps: power-law slopes on log-log axes, with CIs.

The supplement predicts E[J]/Jbar - 1 = O(eps^2) for any smooth tracking law,
and conjectures that a suitably designed linear feedback (T-PFC) is within
O(eps^4) of the optimal stochastic policy, as MPC (the deterministic optimal
law) is. Here the slope b of log y = a + b log eps is fitted by least squares
over the swept eps up to a cap, for y the mean excess cost J/Jbar - 1 of an
algorithm and for the mean paired difference of J/Jbar to MPC (run k of
every algorithm saw the same noise). Its 95% interval comes from a bootstrap
that resamples the runs of each eps cell (run indices jointly for a paired
difference). Only eps whose mean is significantly positive (interval above
zero) enter a fit: a logarithm needs a positive mean; a fit needs at least
MIN_FIT_POINTS of them (two points always lie on a line).

One power law is a claim: where the lower and the upper eps of a fit give
slopes whose intervals exclude each other, the log-log curve bends and the
fit reports that curvature (both slopes) instead of one exponent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from tlqr_drake.analysis.aggregate import by_run, estimate, paired
from tlqr_drake.analysis.cells import canonical_values
from tlqr_drake.analysis.markdown import to_markdown
from tlqr_drake.core.algorithms import REFERENCE_ALGORITHM, tracking_only_algorithms

REFERENCE = REFERENCE_ALGORITHM
#: eps above this stay out of the fits (the expansions are about eps -> 0).
MAX_FIT_EPSILON = 0.3
#: The small-noise end, where the expansions' leading order should show.
SMALL_NOISE_EPSILON = 0.05
BOOTSTRAP_RESAMPLES = 2000
#: Points a fit needs, and points before its two halves are compared.
MIN_FIT_POINTS = 3
MIN_CURVATURE_POINTS = 5


@dataclass(frozen=True)
class Slope:
    """A log-log slope over some eps, with its 95% bootstrap interval."""

    epsilons: np.ndarray
    slope: float
    low: float
    high: float

    def text(self) -> str:
        return f"{self.slope:.2f} [{self.low:.2f}, {self.high:.2f}]"


@dataclass(frozen=True)
class PowerLaw:
    """y(eps) ~ exp(intercept) eps^slope over the points used, with per-eps CIs.

    Attributes:
        label: what y is (``T-LQR``, ``T-PFC - MPC``, ...).
        epsilons, means, ci_low, ci_high: every swept eps up to the cap.
        used: which of them entered the fit (mean significantly > 0).
        slope, slope_low, slope_high: the fitted exponent and its 95% bootstrap interval.
        lower, upper: the slopes over the lower and the upper used eps (None
            with fewer than MIN_CURVATURE_POINTS used).
    """

    label: str
    epsilons: np.ndarray
    means: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    used: np.ndarray
    slope: float
    slope_low: float
    slope_high: float
    intercept: float
    lower: Slope | None = None
    upper: Slope | None = None

    @property
    def curved(self) -> bool:
        """The two halves' slope intervals exclude each other: no single power law."""
        return (self.lower is not None and self.upper is not None
                and (self.lower.high < self.upper.low or self.upper.high < self.lower.low))

    def slope_text(self) -> str:
        """The slope with its interval, both halves' slopes if the curve bends, or '-'."""
        if np.isnan(self.slope):
            return "-"
        if self.curved:
            return (f"curved: {self.lower.text()} at ε {_range(self.lower.epsilons)}, "
                    f"{self.upper.text()} at ε {_range(self.upper.epsilons)}")
        return f"{self.slope:.2f} [{self.slope_low:.2f}, {self.slope_high:.2f}]"


def _range(epsilons: np.ndarray) -> str:
    return f"{epsilons.min():g}-{epsilons.max():g}"


def _fit(log_eps: np.ndarray, log_y: np.ndarray) -> tuple[float, float]:
    slope, intercept = np.polyfit(log_eps, log_y, 1)
    return float(slope), float(intercept)


def fit_power_law(samples: Mapping[float, np.ndarray], label: str,
                  max_epsilon: float = MAX_FIT_EPSILON, seed: int = 0) -> PowerLaw | None:
    """Fit y ~ eps^b to per-eps samples of y (each an array over runs).

    Returns None where no eps is swept up to the cap; the slope is NaN where
    fewer than MIN_FIT_POINTS eps have a significantly positive mean.
    """
    epsilons = np.array(sorted(e for e in samples if 0 < e <= max_epsilon + 1e-12))
    if epsilons.size == 0:
        return None
    estimates = [estimate(samples[e]) for e in epsilons]
    means = np.array([s.mean for s in estimates])
    low = np.array([s.ci_low for s in estimates])
    high = np.array([s.ci_high for s in estimates])
    used = np.nan_to_num(low, nan=-1.0) > 0
    if used.sum() < MIN_FIT_POINTS:
        return PowerLaw(label, epsilons, means, low, high, used, np.nan, np.nan, np.nan, np.nan)
    x = np.log(epsilons[used])
    slope, intercept = _fit(x, np.log(means[used]))
    rng = np.random.default_rng(seed)
    arrays = [np.asarray(samples[e], dtype=float) for e in epsilons[used]]
    resampled = np.log(np.maximum(np.array([
        [a[rng.integers(0, a.size, a.size)].mean() for a in arrays]
        for _ in range(BOOTSTRAP_RESAMPLES)]), 1e-300))
    slope_low, slope_high = np.percentile(_slopes(x, resampled), [2.5, 97.5])
    lower = upper = None
    k = len(x)
    if k >= MIN_CURVATURE_POINTS:
        half = max(MIN_FIT_POINTS, (k + 1) // 2)
        lower, upper = (_slope(epsilons[used][part], x[part], np.log(means[used][part]),
                               resampled[:, part])
                        for part in (slice(0, half), slice(k - half, k)))
    return PowerLaw(label, epsilons, means, low, high, used, slope, float(slope_low),
                    float(slope_high), intercept, lower, upper)


def _slopes(x: np.ndarray, log_y: np.ndarray) -> np.ndarray:
    """Least-squares slopes of each row of log_y (resamples, points) against x."""
    centred = x - x.mean()
    return (log_y - log_y.mean(axis=1, keepdims=True)) @ centred / (centred @ centred)


def _slope(epsilons: np.ndarray, x: np.ndarray, log_y: np.ndarray,
           resampled: np.ndarray) -> Slope:
    low, high = np.percentile(_slopes(x, resampled), [2.5, 97.5])
    return Slope(epsilons, _fit(x, log_y)[0], float(low), float(high))


def scaling_fits(frame: pd.DataFrame, labels: Mapping[str, str],
                 algorithms: Sequence[str] | None = None,
                 max_epsilon: float = MAX_FIT_EPSILON) -> list[PowerLaw]:
    """Excess cost of each algorithm and paired gap to MPC of the others, as power laws.

    Args:
        frame: the runs of one (J_thresh, H_c) setting (as ``SweepData.default_frame``).
        labels: algorithm -> display name.
        algorithms: which to fit (default: the tracking-only algorithms and MPC).
    """
    if algorithms is None:
        algorithms = (*tracking_only_algorithms(), REFERENCE_ALGORITHM)
    frame = frame.assign(epsilon=canonical_values(frame["epsilon"]))
    present = [a for a in algorithms if a in set(frame["algorithm"])]
    cells = {(a, e): by_run(cell, "cost_ratio")
             for (a, e), cell in frame.groupby(["algorithm", "epsilon"])}
    epsilons = sorted({e for (_, e) in cells})
    fits = []
    for a in present:
        fit = fit_power_law({e: cells[(a, e)].to_numpy() - 1.0 for e in epsilons
                             if (a, e) in cells}, labels.get(a, a), max_epsilon)
        if fit is not None:
            fits.append(fit)
    if REFERENCE in present:
        for a in present:
            if a == REFERENCE:
                continue
            gaps = {e: paired(cells[(a, e)], cells[(REFERENCE, e)]).to_numpy()
                    for e in epsilons if (a, e) in cells and (REFERENCE, e) in cells}
            fit = fit_power_law(gaps, f"{labels.get(a, a)} − {labels.get(REFERENCE, REFERENCE)}",
                                max_epsilon)
            if fit is not None:
                fits.append(fit)
    return fits


def scaling_markdown(fits: Sequence[PowerLaw]) -> str:
    """One row per fit: its slope with the 95% interval and the eps it used."""
    rows = [{"quantity": f.label,
             "slope (95% bootstrap CI)": f.slope_text(),
             "ε fitted": ", ".join(f"{e:g}" for e in f.epsilons[f.used]) or "-",
             "mean at each ε": ", ".join(f"{m:.2e}" for m in f.means)} for f in fits]
    return to_markdown(pd.DataFrame(rows))
