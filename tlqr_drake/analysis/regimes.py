"""The paper's low, medium and high noise regimes, measured from a sweep.

The paper names its regimes from figures; here they are boundaries in eps
read off the paired comparisons with MPC (run k of every algorithm saw the
same noise), each the largest eps up to which a criterion holds at every
swept eps (so a lucky cell past a failure does not extend a regime):

- low: T-LQR (no replanning) is MPC-equivalent within 1%: the paired 95%
  upper bound of J/Jbar(T-LQR) - J/Jbar(MPC) is <= 0.01;
- medium: T-LQR2 is MPC-equivalent within 2% by the same test;
- high: beyond the medium boundary.

A third boundary says where the linearized prediction (``core.predict``) of
T-LQR's mean J/Jbar first leaves the Monte Carlo mean's 95% interval.

Comparisons carry a tolerance of COMPARISON_TOLERANCE (relative): a
prediction of exactly 1.0 against an interval [1 - 3e-16, 1 - 1e-16] (eps = 0,
rounding) is inside. The paper's own words are levels, not boundaries: its
J_thresh x H_c figure calls eps = 0.1 "low noise" and eps = 0.7 "medium
noise" (PAPER_LEVELS); pages state them beside the measured regimes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pandas as pd

from tlqr_drake.analysis.aggregate import CellSummary
from tlqr_drake.analysis.markdown import to_markdown
from tlqr_drake.core.algorithms import REFERENCE_ALGORITHM, REGIME_REPLANNING, REGIME_TRACKING
from tlqr_drake.core.predict import predict
from tlqr_drake.core.scenario import Scenario
from tlqr_drake.diagrams.closed_loop import nominal_plan

LOW_TOLERANCE = 0.01
MEDIUM_TOLERANCE = 0.02
#: Relative slack of every comparison (rounding, not statistics).
COMPARISON_TOLERANCE = 1e-9
#: The noise levels the paper's figure captions name (car, J_thresh x H_c study).
PAPER_LEVELS = {"low": 0.1, "medium": 0.7}
REGIME_NAMES = ("low", "medium", "high")
#: The regimes are defined on these three (the paper's T-LQR, T-LQR2 and MPC).
TRACKING, REPLANNING, REFERENCE = REGIME_TRACKING, REGIME_REPLANNING, REFERENCE_ALGORITHM


@dataclass(frozen=True)
class RegimeRow:
    """The criteria at one eps: paired upper bounds and the prediction check."""

    epsilon: float
    tracking_upper: float
    replanning_upper: float
    monte_carlo_low: float
    monte_carlo_high: float
    predicted: float


@dataclass(frozen=True)
class Regimes:
    """Measured boundaries (None where the criterion fails at the smallest eps)."""

    low: float | None
    medium: float | None
    linearization: float | None
    rows: tuple[RegimeRow, ...]

    def regime_of(self, epsilon: float) -> str:
        """``low``, ``medium`` or ``high`` for a swept eps (by the boundaries)."""
        if self.low is not None and epsilon <= self.low:
            return "low"
        if self.medium is not None and epsilon <= self.medium:
            return "medium"
        return "high"

    def bands(self, largest: float) -> list[tuple[str, float, float]]:
        """(regime, from, to) spans over [0, largest] for shading.

        A boundary lies somewhere between the last swept eps of one regime
        and the first of the next: the span changes at their midpoint. A
        regime no swept eps falls in has no span.
        """
        epsilons = [r.epsilon for r in self.rows if r.epsilon <= largest] or [0.0]
        names = [self.regime_of(e) for e in epsilons]
        edges = [0.0] + [0.5 * (a + b) for a, b in zip(epsilons, epsilons[1:])] + [largest]
        spans: list[tuple[str, float, float]] = []
        for k, name in enumerate(names):
            if spans and spans[-1][0] == name:
                spans[-1] = (name, spans[-1][1], edges[k + 1])
            else:
                spans.append((name, edges[k], edges[k + 1]))
        return [span for span in spans if span[2] > span[1]]

    def markdown(self) -> str:
        """The per-eps criteria and the boundaries, as a Markdown table and a line."""
        frame = pd.DataFrame([{
            "ε": f"{r.epsilon:g}",
            "T-LQR − MPC, 95% upper": f"{r.tracking_upper:+.4f}",
            "T-LQR2 − MPC, 95% upper": f"{r.replanning_upper:+.4f}",
            "T-LQR J/Jbar, MC 95% CI": f"[{r.monte_carlo_low:.4f}, {r.monte_carlo_high:.4f}]",
            "predicted": f"{r.predicted:.4f}" if np.isfinite(r.predicted) else "-",
        } for r in self.rows])

        largest = self.rows[-1].epsilon
        noisy = [r.epsilon for r in self.rows if r.epsilon > 0]
        smallest = f" ({noisy[0]:g})" if noisy else ""

        def bound(value):
            if value is None or value == 0:
                # At eps = 0 every algorithm is the nominal: only noisy cells decide.
                return f"fails already at the smallest ε > 0 swept{smallest}"
            if value == largest:
                return f"holds at every ε swept (up to {value:g})"
            return f"ε ≤ {value:g}"

        paper = ", ".join(f"ε = {e:g} {name}" for name, e in PAPER_LEVELS.items())
        return (to_markdown(frame) + "\n\n"
                f"- low noise (T-LQR within {LOW_TOLERANCE:.0%} of MPC, no replanning): "
                f"{bound(self.low)}\n"
                f"- medium noise (T-LQR2 within {MEDIUM_TOLERANCE:.0%} of MPC): "
                f"{bound(self.medium)}\n"
                f"- the linearized prediction stays inside the Monte Carlo 95% interval: "
                f"{bound(self.linearization)}\n"
                f"- the paper's figure captions: {paper} noise (levels, not measured "
                f"boundaries)\n")


def _slack(*values: float) -> float:
    return COMPARISON_TOLERANCE * max(1.0, *(abs(v) for v in values))


def at_most(value: float, bound: float) -> bool:
    """value <= bound up to rounding (False for NaN)."""
    return bool(value <= bound + _slack(value, bound))


def inside_interval(value: float, low: float, high: float) -> bool:
    """low <= value <= high up to rounding (False for NaN)."""
    slack = _slack(value, low, high)
    return bool(low - slack <= value <= high + slack)


def _last_before_failure(epsilons: Sequence[float], holds: Sequence[bool]) -> float | None:
    boundary = None
    for epsilon, ok in zip(epsilons, holds):
        if not ok:
            break
        boundary = epsilon
    return boundary


def measure_regimes(summaries: Sequence[CellSummary],
                    scenario: Scenario | None = None) -> Regimes | None:
    """The boundaries from the default cells of a sweep; None without T-LQR, T-LQR2, MPC.

    Args:
        summaries: one (J_thresh, H_c) setting's cells.
        scenario: the sweep's scenario, for the prediction (skipped if None).
    """
    cells = {(c.algorithm, c.epsilon): c for c in summaries}
    epsilons = sorted({c.epsilon for c in summaries
                       if all((a, c.epsilon) in cells for a in (TRACKING, REPLANNING, REFERENCE))})
    if not epsilons:
        return None
    predicted = {e: float("nan") for e in epsilons}
    if scenario is not None:
        for p in predict(scenario, TRACKING, epsilons, nominal_plan(scenario)):
            predicted[p.epsilon] = p.expected_cost_ratio
    rows = []
    for e in epsilons:
        tracking, replanning = cells[(TRACKING, e)], cells[(REPLANNING, e)]
        mc = tracking.metrics["cost_ratio"]
        rows.append(RegimeRow(
            e, tracking.versus_reference["cost_ratio"].ci_high,
            replanning.versus_reference["cost_ratio"].ci_high,
            mc.ci_low, mc.ci_high, predicted[e]))
    inside = [inside_interval(r.predicted, r.monte_carlo_low, r.monte_carlo_high)
              for r in rows]
    return Regimes(
        low=_last_before_failure(epsilons, [at_most(r.tracking_upper, LOW_TOLERANCE)
                                            for r in rows]),
        medium=_last_before_failure(epsilons, [at_most(r.replanning_upper, MEDIUM_TOLERANCE)
                                               for r in rows]),
        linearization=(_last_before_failure(epsilons, inside) if scenario is not None
                       else None),
        rows=tuple(rows))
