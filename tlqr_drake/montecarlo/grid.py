"""The Monte Carlo grid: which runs a sweep contains and the seed of each.

A run's seed depends only on (base seed, epsilon, run index). Not on the
algorithm, so run k at a given epsilon draws the same actuator noise for every
algorithm (common random numbers, paired comparisons); not on the worker count
or the order of execution, so widening a sweep later leaves every finished run
valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np

#: Epsilons, thresholds are keyed in millionths so that 0.1 typed twice (or
#: computed as 3 * 0.1 / 3) is the same grid point.
KEY_SCALE = 1_000_000


def value_key(value: float) -> int:
    """Integer key of a grid value (epsilon or threshold), in millionths."""
    return int(round(float(value) * KEY_SCALE))


def canonical(value: float) -> float:
    """The grid value its key stands for (0.30000000000000004 -> 0.3)."""
    return value_key(value) / KEY_SCALE


def run_seed(base_seed: int, epsilon: float, run: int) -> int:
    """Seed of run ``run`` at noise level ``epsilon``, a uint32.

    Uses numpy's SeedSequence, whose output for distinct entropy tuples is
    statistically independent, so neighbouring runs or epsilons are not
    correlated the way base_seed + run would be.

    Args:
        base_seed: the sweep's ``--seed``, >= 0.
        epsilon: noise level (only its key, in millionths, matters).
        run: run index, >= 0.

    Returns:
        An int in [0, 2**32 - 1], what ``simulate`` feeds Drake's RandomGenerator.
    """
    if base_seed < 0 or run < 0:
        raise ValueError(f"base seed and run must be >= 0 (got {base_seed}, {run})")
    sequence = np.random.SeedSequence([int(base_seed), value_key(epsilon), int(run)])
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


@dataclass(frozen=True, order=True)
class RunSpec:
    """One cell of the grid: everything a worker needs besides the scenario.

    ``threshold`` and ``control_horizon`` are the effective values (the scenario's
    J_thresh and H_c unless a ``--thresholds`` / ``--control-horizons`` study overrides
    them), so a default sweep and a study that includes the defaults share runs.
    """

    algorithm: str
    epsilon: float
    run: int
    seed: int
    threshold: float
    control_horizon: int

    @property
    def key(self) -> tuple[str, int, int, int, int]:
        """Identity inside one scenario (the store adds the scenario hash)."""
        return (self.algorithm, value_key(self.epsilon), self.run,
                value_key(self.threshold), int(self.control_horizon))


def build_grid(
    *,
    algorithms: Sequence[str],
    epsilons: Sequence[float],
    runs: int,
    base_seed: int,
    thresholds: Sequence[float],
    control_horizons: Sequence[int],
    default_threshold: float | None = None,
    default_control_horizon: int | None = None,
    uses_threshold: Callable[[str], bool] = lambda algorithm: True,
    uses_control_horizon: Callable[[str], bool] = lambda algorithm: True,
) -> list[RunSpec]:
    """Every run of a sweep, in a fixed order (epsilon, run, then the rest).

    Ordered by run index before algorithm so that a sweep interrupted midway has
    complete algorithm pairs for the runs it finished. An algorithm that ignores
    a knob (MPC has no trigger threshold) runs only at the knob's default, not
    once per value with identical results.

    Args:
        algorithms: algorithm names (registry keys).
        epsilons: noise levels, >= 0.
        runs: runs per cell, >= 1.
        base_seed: the sweep's seed, >= 0.
        thresholds: J_thresh values (relative, 0.02 = 2%).
        control_horizons: H_c values (steps).
        default_threshold: J_thresh of algorithms that ignore it (default: the
            first of ``thresholds``).
        default_control_horizon: H_c of algorithms that ignore it (default: the first
            of ``control_horizons``).
        uses_threshold: whether an algorithm's result depends on J_thresh.
        uses_control_horizon: whether an algorithm's result depends on H_c.
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1 (got {runs})")
    threshold_values = _unique(canonical(t) for t in thresholds)
    control_horizon_values = _unique(int(h) for h in control_horizons)
    blind_threshold = [canonical(threshold_values[0] if default_threshold is None
                                 else default_threshold)]
    blind_control_horizon = [int(control_horizon_values[0] if default_control_horizon is None else default_control_horizon)]
    settings = [
        (algorithm, threshold, control_horizon)
        for algorithm in _unique(algorithms)
        for threshold in (threshold_values if uses_threshold(algorithm) else blind_threshold)
        for control_horizon in (control_horizon_values if uses_control_horizon(algorithm) else blind_control_horizon)
    ]
    specs = []
    for epsilon in _unique(canonical(e) for e in epsilons):
        for run in range(runs):
            seed = run_seed(base_seed, epsilon, run)
            specs.extend(RunSpec(algorithm, epsilon, run, seed, threshold, control_horizon)
                         for algorithm, threshold, control_horizon in settings)
    return specs


def _unique(values: Iterable) -> list:
    seen: dict = {}
    for value in values:
        seen.setdefault(value, None)
    return list(seen)


def parse_float_list(text: str, *, option: str, minimum: float = 0.0) -> list[float]:
    """Parse ``start:stop:step`` (stop included) or ``a,b,c`` into floats.

    Args:
        text: the option's value.
        option: the option's name, for the error message.
        minimum: smallest allowed value.

    Raises:
        ValueError: with a message naming ``option`` and saying what is wrong.
    """
    text = text.strip()
    if not text:
        raise ValueError(f"{option}: empty value")
    if ":" in text:
        values = _parse_range(text, option)
    else:
        values = [_parse_number(part, option) for part in text.split(",")]
    for value in values:
        if value < minimum:
            raise ValueError(f"{option}: {value:g} is below the minimum {minimum:g}")
    values = [canonical(v) for v in values]
    if len(set(values)) != len(values):
        raise ValueError(f"{option}: repeated value in {text!r}")
    return values


def _parse_range(text: str, option: str) -> list[float]:
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(
            f"{option}: a range is start:stop:step (got {text!r})")
    start, stop, step = (_parse_number(p, option) for p in parts)
    if step <= 0:
        raise ValueError(f"{option}: step must be > 0 in {text!r}")
    if stop < start:
        raise ValueError(f"{option}: stop < start in {text!r}")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    return [start + i * step for i in range(count)]


def _parse_number(part: str, option: str) -> float:
    try:
        value = float(part)
    except ValueError:
        raise ValueError(f"{option}: {part.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{option}: {part.strip()!r} is not finite")
    return value


def parse_int_list(text: str, *, option: str, minimum: int = 1) -> list[int]:
    """Parse ``a,b,c`` into ints >= ``minimum`` (the ``--control-horizons`` option)."""
    values = []
    for part in text.split(","):
        try:
            value = int(part)
        except ValueError:
            raise ValueError(f"{option}: {part.strip()!r} is not an integer") from None
        if value < minimum:
            raise ValueError(f"{option}: {value} is below the minimum {minimum}")
        values.append(value)
    if len(set(values)) != len(values):
        raise ValueError(f"{option}: repeated value in {text!r}")
    return values
