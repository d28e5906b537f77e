"""Error bars of an interval about a point drawn inside or beside it."""

from __future__ import annotations

import numpy as np


def interval_bars(center, low, high) -> list[np.ndarray]:
    """matplotlib's ``yerr`` ([below, above]) of the interval [low, high] about center.

    A studentized bootstrap interval of a skewed sample can leave out its own
    mean, and an interval of identical runs differs from its mean by rounding:
    the side that lies beyond the point is drawn as zero, not refused.
    """
    center, low, high = (np.asarray(v, dtype=float) for v in (center, low, high))
    return [np.maximum(center - low, 0.0), np.maximum(high - center, 0.0)]
