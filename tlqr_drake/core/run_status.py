"""Whether a finished run is ``ok`` or ``diverged``, and why.

A run can finish without an exception and still have gone wrong: its cost
overflowed, it cost many times its nominal, or its robots left the region the
scenario plans in. Such runs are stored ``diverged`` with the reason, so a
table of ``ok`` runs never averages them in silently.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from tlqr_drake.core.scenario import Scenario

OK = "ok"
DIVERGED = "diverged"


def judge_run(metrics: Mapping[str, Any], scenario: Scenario) -> tuple[str, str | None]:
    """(status, reason): ``ok`` and None, or ``diverged`` and one line saying why.

    Diverged when J or J/Jbar is not finite, when J/Jbar exceeds the
    scenario's ``divergence_ratio``, or when a state left the state box by
    more than ``state_bound_margin`` of its width (``state_bound_excess``).
    """
    J, ratio = _number(metrics.get("J")), _number(metrics.get("cost_ratio"))
    if not (math.isfinite(J) and math.isfinite(ratio)):
        return DIVERGED, f"cost not finite (J = {J:g}, J/Jbar = {ratio:g})"
    if ratio > scenario.divergence_ratio:
        return DIVERGED, (f"J/Jbar = {ratio:.4g} exceeds divergence_ratio = "
                          f"{scenario.divergence_ratio:g}")
    excess = _number(metrics.get("state_bound_excess", 0.0))
    if not excess <= scenario.state_bound_margin:
        return DIVERGED, (f"a state left the state bounds by {excess:.3g} of the box width "
                          f"(state_bound_margin = {scenario.state_bound_margin:g})")
    return OK, None


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan
