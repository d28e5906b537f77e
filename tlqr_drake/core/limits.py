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

    The result is bit for bit that of ``constrain`` applied step after step,
    at the cost of a few array operations: every step is first constrained
    as if the step before were only clipped to the bounds (one vectorized
    ``constrain``); where that equals the clipped control, it is the answer
    as long as the step before is; only the steps where the rate limit moves
    a control, and the ones after them until the sequence meets its clipped
    values again, are constrained one at a time.
    """
    controls = np.asarray(controls, dtype=np.float64)
    clipped = constrain(controls, previous, lower, upper, None)
    if rate_limit is None or len(controls) == 0:
        return clipped
    before = np.concatenate([previous[None], clipped[:-1]])
    guessed = constrain(controls, before, lower, upper, rate_limit)
    moved = _differs(guessed, clipped).reshape(len(controls), -1).any(axis=1)
    out = clipped.copy()
    t = _next(moved, 0)
    while t is not None:
        out[t] = constrain(controls[t], out[t - 1] if t else previous, lower, upper,
                           rate_limit)
        if _differs(out[t], clipped[t]).any():
            t = t + 1 if t + 1 < len(controls) else None
        else:
            t = _next(moved, t + 1)
    return out


def _differs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where the floats a and b differ in any bit (a -0.0 differs from a 0.0)."""
    return a.view(np.int64) != b.view(np.int64)


def _next(moved: np.ndarray, start: int) -> int | None:
    """The first step from ``start`` whose clipped control the rate limit moves, or None."""
    later = np.flatnonzero(moved[start:])
    return start + int(later[0]) if len(later) else None
