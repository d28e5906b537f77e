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

from tlqr_drake.core.seeds import check_seed
from tlqr_drake.core.size_limits import LimitExceeded

#: Epsilons, thresholds are keyed in millionths so that 0.1 typed twice (or
#: computed as 3 * 0.1 / 3) is the same grid point.
KEY_SCALE = 1_000_000
#: Largest grid value: its key must fit SQLite's 64-bit INTEGER with room to spare.
MAX_GRID_VALUE = 1e9


def value_key(value: float) -> int:
    """Integer key of a grid value (epsilon or threshold), in millionths.

    Raises:
        ValueError: the value is not finite or beyond +-MAX_GRID_VALUE.
    """
    value = float(value)
    if not abs(value) <= MAX_GRID_VALUE:
        raise ValueError(f"grid value {value:g} is outside [-{MAX_GRID_VALUE:g}, "
                         f"{MAX_GRID_VALUE:g}]")
    return int(round(value * KEY_SCALE))


def canonical(value: float) -> float:
    """The grid value its key stands for (0.30000000000000004 -> 0.3)."""
    return value_key(value) / KEY_SCALE


def run_seed(base_seed: int, epsilon: float, run: int) -> int:
    """Seed of run ``run`` at noise level ``epsilon``, a uint32.

    Uses numpy's SeedSequence, whose output for distinct entropy tuples is
    statistically independent, so neighbouring runs or epsilons are not
    correlated the way base_seed + run would be.

    Args:
        base_seed: the sweep's ``--seed``, in [0, MAX_SEED] (``core/seeds.py``).
        epsilon: noise level (only its key, in millionths, matters).
        run: run index, >= 0.

    Returns:
        An int in [0, MAX_SEED], what ``simulate`` feeds Drake's RandomGenerator.
    """
    check_seed(base_seed, "base seed")
    if run < 0:
        raise ValueError(f"run: must be >= 0 (got {run})")
    sequence = np.random.SeedSequence([int(base_seed), value_key(epsilon), int(run)])
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


@dataclass(frozen=True, order=True)
class RunSpec:
    """One cell of the grid: everything a worker needs besides the scenario.

    ``threshold``, ``control_horizon``, ``trigger`` and ``trigger_scope`` are the
    effective values (the scenario's unless a ``--thresholds`` /
    ``--control-horizons`` / ``--triggers`` study overrides them), so a default
    sweep and a study that includes the defaults share runs.
    """

    algorithm: str
    epsilon: float
    run: int
    seed: int
    threshold: float
    control_horizon: int
    trigger: str = "spliced"
    trigger_scope: str = "team"

    @property
    def key(self) -> tuple[str, int, int, int, int, str, str]:
        """Identity inside one scenario (the store adds the scenario hash)."""
        return (self.algorithm, value_key(self.epsilon), self.run,
                value_key(self.threshold), int(self.control_horizon), self.trigger,
                self.trigger_scope)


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
    max_runs: int | None = None,
    triggers: Sequence[str] = ("spliced",),
    default_trigger: str | None = None,
    trigger_scope: str = "team",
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
        max_runs: refuse (before building anything) a grid with more runs.
        triggers: trigger rules (registry names); an axis like ``thresholds``,
            which the algorithms that use a threshold also use.
        default_trigger: the rule of algorithms that ignore it (default: the
            first of ``triggers``).
        trigger_scope: ``team`` or ``agent``, for every run of this grid.

    Raises:
        LimitExceeded: the grid has more than ``max_runs`` runs.
        ValueError: runs < 1, or a seed or grid value out of range.
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1 (got {runs})")
    check_seed(base_seed, "base seed")
    threshold_values = _unique(canonical(t) for t in thresholds)
    control_horizon_values = _unique(int(h) for h in control_horizons)
    blind_threshold = [canonical(threshold_values[0] if default_threshold is None
                                 else default_threshold)]
    blind_control_horizon = [int(control_horizon_values[0] if default_control_horizon is None else default_control_horizon)]
    trigger_values = _unique(triggers)
    blind_trigger = [trigger_values[0] if default_trigger is None else default_trigger]
    settings = [
        (algorithm, threshold, control_horizon, trigger)
        for algorithm in _unique(algorithms)
        for trigger in (trigger_values if uses_threshold(algorithm) else blind_trigger)
        for threshold in (threshold_values if uses_threshold(algorithm) else blind_threshold)
        for control_horizon in (control_horizon_values if uses_control_horizon(algorithm) else blind_control_horizon)
    ]
    epsilon_values = _unique(canonical(e) for e in epsilons)
    if max_runs is not None:
        total = len(epsilon_values) * runs * len(settings)
        if total > max_runs:
            raise LimitExceeded(
                f"grid: {len(epsilon_values)} epsilon(s) x {runs} run(s) x {len(settings)} "
                f"setting(s) = {total} runs exceeds the limit {max_runs} "
                f"(raise it with --limit runs=N)")
    specs = []
    for epsilon in epsilon_values:
        for run in range(runs):
            seed = run_seed(base_seed, epsilon, run)
            specs.extend(RunSpec(algorithm, epsilon, run, seed, threshold, control_horizon,
                                 trigger, trigger_scope)
                         for algorithm, threshold, control_horizon, trigger in settings)
    return specs


def _unique(values: Iterable) -> list:
    seen: dict = {}
    for value in values:
        seen.setdefault(value, None)
    return list(seen)


def parse_float_list(text: str, *, option: str, minimum: float = 0.0,
                     maximum: float = MAX_GRID_VALUE,
                     max_count: int | None = None) -> list[float]:
    """Parse ``start:stop:step`` (stop included) or ``a,b,c`` into floats.

    A range's length is computed before any value is made, so a tiny step is
    one error, not gigabytes of floats.

    Args:
        text: the option's value.
        option: the option's name, for the error message.
        minimum: smallest allowed value.
        maximum: largest allowed value.
        max_count: most values allowed (the ``grid-values`` limit).

    Raises:
        ValueError: with a message naming ``option`` and saying what is wrong
            (LimitExceeded when there are more than ``max_count`` values).
    """
    text = text.strip()
    if not text:
        raise ValueError(f"{option}: empty value")
    if ":" in text:
        values = _parse_range(text, option, max_count)
    else:
        parts = text.split(",")
        _check_count(len(parts), option, max_count)
        values = [_parse_number(part, option) for part in parts]
    for value in values:
        if value < minimum:
            raise ValueError(f"{option}: {value:g} is below the minimum {minimum:g}")
        if value > maximum:
            raise ValueError(f"{option}: {value:g} is above the maximum {maximum:g}")
        scaled = value * KEY_SCALE     # a value the key would round (1e-7 to 0) is refused
        if abs(scaled - round(scaled)) > max(1e-6, abs(scaled) * 1e-12):
            raise ValueError(f"{option}: {value:.12g} is finer than the grid's resolution "
                             f"{1 / KEY_SCALE:g}")
    values = [canonical(v) for v in values]
    if len(set(values)) != len(values):
        raise ValueError(f"{option}: repeated value in {text!r}")
    return values


def _parse_range(text: str, option: str, max_count: int | None) -> list[float]:
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(
            f"{option}: a range is start:stop:step (got {text!r})")
    start, stop, step = (_parse_number(p, option) for p in parts)
    if step <= 0:
        raise ValueError(f"{option}: step must be > 0 in {text!r}")
    if step < 1 / KEY_SCALE:
        raise ValueError(f"{option}: step {step:g} is finer than the grid's resolution "
                         f"{1 / KEY_SCALE:g} in {text!r}")
    if stop < start:
        raise ValueError(f"{option}: stop < start in {text!r}")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    _check_count(count, option, max_count)
    return [start + i * step for i in range(count)]


def _check_count(count: int, option: str, max_count: int | None) -> None:
    if max_count is not None and count > max_count:
        raise LimitExceeded(f"{option}: {count} values exceeds the limit {max_count} "
                            f"(raise it with --limit grid-values=N)")


def _parse_number(part: str, option: str) -> float:
    try:
        value = float(part)
    except ValueError:
        raise ValueError(f"{option}: {part.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{option}: {part.strip()!r} is not finite")
    return value


def parse_int_list(text: str, *, option: str, minimum: int = 1,
                   maximum: int | None = None, max_count: int | None = None) -> list[int]:
    """Parse ``a,b,c`` into ints in [minimum, maximum] (``--control-horizons``)."""
    values = []
    parts = text.split(",")
    _check_count(len(parts), option, max_count)
    for part in parts:
        try:
            value = int(part)
        except ValueError:
            raise ValueError(f"{option}: {part.strip()!r} is not an integer") from None
        if value < minimum:
            raise ValueError(f"{option}: {value} is below the minimum {minimum}")
        if maximum is not None and value > maximum:
            raise LimitExceeded(f"{option}: {value} exceeds the limit {maximum} "
                                f"(raise it with --limit horizon=N)")
        values.append(value)
    if len(set(values)) != len(values):
        raise ValueError(f"{option}: repeated value in {text!r}")
    return values
