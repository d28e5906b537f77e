"""Which runs belong to one cell: grid-value keys and the default cell.

Two definitions live here and nowhere else: when two epsilons (or
thresholds) are the same grid value, and which (J_thresh, H_c) cell is "the
default" that tables and figures show (the scenario's own, as the sweep's
manifest recorded them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import pandas as pd

from tlqr_drake.montecarlo.grid import KEY_SCALE, canonical, value_key


def same_value(a: float, b: float) -> bool:
    """Whether two epsilons (or thresholds) are the same grid value.

    The store keys runs by the value in millionths, so that is what equal
    means here too: 0.30000000000000004 and 0.3 are one cell.
    """
    return value_key(a) == value_key(b)


def value_keys(column: pd.Series) -> pd.Series:
    """``value_key`` of every entry of a column (vectorized)."""
    return (column.astype("float64") * KEY_SCALE).round().astype("int64")


def value_mask(column: pd.Series, value: float) -> pd.Series:
    """Rows of ``column`` that are the grid value ``value``."""
    return value_keys(column) == value_key(value)


def canonical_values(column: pd.Series) -> pd.Series:
    """Each entry as the grid value its key stands for (0.30000000000000004 -> 0.3)."""
    return value_keys(column) / KEY_SCALE


def nearest_value(values: Iterable[float], target: float,
                  tolerance: float = float("inf")) -> float | None:
    """The value closest to ``target`` within ``tolerance``; None if there is none."""
    candidates = sorted({canonical(v) for v in values})
    best = min(candidates, key=lambda v: abs(v - target), default=None)
    return best if best is not None and abs(best - target) <= tolerance else None


@dataclass(frozen=True)
class DefaultCell:
    """The scenario's own J_thresh and H_c."""

    threshold: float
    control_horizon: int

    @classmethod
    def of(cls, manifest: Mapping[str, Any]) -> "DefaultCell":
        """The default cell a sweep's manifest recorded."""
        return cls(float(manifest["default_threshold"]), int(manifest["default_control_horizon"]))

    def matches(self, threshold: float, control_horizon: int) -> bool:
        return same_value(threshold, self.threshold) and int(control_horizon) == self.control_horizon

    def mask(self, frame: pd.DataFrame) -> pd.Series:
        """Rows of ``frame`` (runs, or a summary frame) in the default cell."""
        return value_mask(frame["threshold"], self.threshold) & (
            frame["control_horizon"].astype("int64") == self.control_horizon)
