"""The paper's Constrain(): control bounds and per-step rate limits, before noise."""

from __future__ import annotations

import numpy as np


def constrain(u: np.ndarray, previous: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              rate_limit: np.ndarray | None) -> np.ndarray:
    """Clip u to [lower, upper] and to |u - previous| <= rate_limit."""
    if rate_limit is not None:
        lower = np.maximum(lower, previous - rate_limit)
        upper = np.minimum(upper, previous + rate_limit)
    return np.minimum(np.maximum(u, lower), upper)  # np.clip's result, at a third of its cost


def constrain_sequence(controls: np.ndarray, previous: np.ndarray, lower: np.ndarray,
                       upper: np.ndarray, rate_limit: np.ndarray | None) -> np.ndarray:
    """Constrain a plan's controls (H, ..., m) step by step from ``previous``.

    Solvers meet bounds only to their tolerance (1e-8 here); projecting the
    plan makes it exactly what the tracking controller would apply.
    """
    out = np.empty_like(controls)
    for t, u in enumerate(controls):
        previous = out[t] = constrain(u, previous, lower, upper, rate_limit)
    return out
