"""The Monte Carlo grid: which runs a sweep contains and the seed of each.

A run's seed depends only on (base seed, epsilon, run index). Not on the
algorithm, so run k at a given epsilon draws the same actuator noise for every
algorithm (common random numbers, paired comparisons); not on the worker count
or the order of execution, so widening a sweep later leaves every finished run
valid.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Sequence

import numpy as np

from tlqr_drake.core.algorithms import get_algorithm
from tlqr_drake.core.fields import field_value, parse_path, plain, with_fields
from tlqr_drake.core.errors import ScenarioError
from tlqr_drake.core.nominal_reuse import check_independent_runs
from tlqr_drake.core.seeds import check_seed
from tlqr_drake.core.size_limits import LimitExceeded, SizeLimits

if TYPE_CHECKING:
    from tlqr_drake.core.scenario import Scenario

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
    """One cell of the grid: (scenario variant, algorithm, epsilon, run) and its seed.

    ``variant`` is the hash of the scenario variant the run simulates (the
    base scenario with the sweep's axis values written in); the worker gets
    its text beside the spec.
    """

    algorithm: str
    epsilon: float
    run: int
    seed: int
    variant: str

    @property
    def key(self) -> tuple[str, str, int, int]:
        """A run's identity in a store: (variant hash, algorithm, epsilon key, run)."""
        return (self.variant, self.algorithm, value_key(self.epsilon), self.run)


@dataclass(frozen=True)
class Axis:
    """A study axis: a scenario field (dotted path) and the values it takes."""

    path: str
    values: tuple[Any, ...]

    def as_dict(self) -> dict[str, Any]:
        return {"path": self.path, "values": [plain(v) for v in self.values]}


@dataclass(frozen=True)
class Variant:
    """A scenario variant of a sweep and the value of each axis in it."""

    scenario: Scenario
    values: Mapping[str, Any]

    @property
    def hash(self) -> str:
        return self.scenario.hash


@dataclass(frozen=True)
class Grid:
    """Every run of a sweep, in order, and the variants they simulate (by hash)."""

    specs: list[RunSpec]
    variants: Mapping[str, Variant]


def build_grid(
    scenario: Scenario,
    *,
    algorithms: Sequence[str],
    epsilons: Sequence[float],
    runs: int,
    base_seed: int,
    axes: Sequence[Axis] = (),
    max_runs: int | None = None,
    limits: SizeLimits | None = None,
) -> Grid:
    """Every run of a sweep, in a fixed order (epsilon, run, then the settings).

    A setting is an algorithm and a variant: the product of the axes' values
    written into the scenario. Every combination is validated before any run
    (one ScenarioError naming the field). An algorithm that ignores an axis
    (``Algorithm.ignores``, e.g. MPC and the trigger threshold) runs only at
    the scenario's own value of it, so its runs are shared, not repeated with
    identical results. Ordered by run index before the settings so that a
    sweep interrupted midway has complete algorithm pairs for the runs it
    finished.

    Args:
        scenario: the base scenario.
        algorithms: algorithm names (registry keys).
        epsilons: noise levels, >= 0.
        runs: runs per cell, >= 1.
        base_seed: the sweep's seed, >= 0.
        axes: the study's axes (none: the scenario alone).
        max_runs: refuse (before building any variant) a grid with more runs.
        limits: size limits each variant is checked against (None: none).

    Raises:
        LimitExceeded: the grid has more than ``max_runs`` runs.
        ScenarioError: an axis value the scenario's validation refuses, or chained
            runs (``conventions.nominal_reuse``), which a sweep cannot make.
        ValueError: runs < 1, a repeated axis, or a seed or epsilon out of range.
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1 (got {runs})")
    check_seed(base_seed, "base seed")
    paths = [axis.path for axis in axes]
    if len(set(paths)) != len(paths):
        raise ValueError(f"axes: a field is varied twice in {paths}")
    names = _unique(algorithms)
    entries = [get_algorithm(name) for name in names]
    epsilon_values = _unique(canonical(e) for e in epsilons)
    per_algorithm = [math.prod(len(a.values) for a in axes if not entry.ignores(a.path))
                     for entry in entries]
    if max_runs is not None:
        total = len(epsilon_values) * runs * sum(per_algorithm)
        if total > max_runs:
            raise LimitExceeded(
                f"grid: {len(epsilon_values)} epsilon(s) x {runs} run(s) x "
                f"{sum(per_algorithm)} setting(s) = {total} runs exceeds the limit "
                f"{max_runs} (raise it with --limit runs=N)")
    base_values = {axis.path: field_value(scenario, axis.path) for axis in axes}
    combinations = [dict(zip(paths, values))
                    for values in itertools.product(*(a.values for a in axes))]
    for combination in combinations:
        with_fields(scenario, combination, limits=limits)
    variants: dict[str, Variant] = {}
    settings: dict[tuple[str, str], None] = {}
    for name, entry in zip(names, entries):
        for combination in combinations:
            values = {path: base_values[path] if entry.ignores(path) else plain(value)
                      for path, value in combination.items()}
            variant = with_fields(scenario, values, limits=limits)
            check_independent_runs(variant)
            variants.setdefault(variant.hash, Variant(variant, values))
            settings.setdefault((name, variant.hash), None)
    specs = []
    for epsilon in epsilon_values:
        for run in range(runs):
            seed = run_seed(base_seed, epsilon, run)
            specs.extend(RunSpec(name, epsilon, run, seed, variant)
                         for name, variant in settings)
    return Grid(specs, variants)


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


def parse_axis(text: str, *, max_count: int | None = None) -> Axis:
    """``FIELD=V1,V2,...`` (``--vary``) as an Axis; values are JSON.

    Scalars are separated by commas (``trigger.threshold=0.01,0.02``,
    ``trigger.rule=initial,spliced``: a word that is not JSON is a name);
    list values are JSON lists separated by semicolons
    (``lqr.R=[1000,10000];[100,1000]``). Whether a value fits its field is
    the scenario's validation's to say (``build_grid``).

    Raises:
        ValueError: naming the field (LimitExceeded beyond ``max_count`` values).
    """
    path, equals, values_text = text.partition("=")
    path = path.strip()
    if not equals or not path:
        raise ValueError(f"expected FIELD=V1,V2,... (e.g. trigger.threshold=0.01,0.02), "
                         f"got {text!r}")
    try:
        parse_path(path)
    except ScenarioError as error:
        raise ValueError(str(error)) from None
    values_text = values_text.strip()
    if not values_text:
        raise ValueError(f"{path}: no values after '='")
    parts = values_text.split(";") if values_text.startswith("[") else values_text.split(",")
    _check_count(len(parts), path, max_count)
    values = tuple(_axis_value(part.strip(), path) for part in parts)
    shown = [json.dumps(v) for v in values]
    if len(set(shown)) != len(shown):
        raise ValueError(f"{path}: repeated value in {values_text!r}")
    return Axis(path, values)


def _axis_value(part: str, path: str) -> Any:
    if not part:
        raise ValueError(f"{path}: empty value")
    try:
        value = json.loads(part)
    except json.JSONDecodeError:
        if part.startswith("["):
            raise ValueError(f"{path}: {part!r} is not a JSON list (list values are "
                             f"separated by ';', e.g. [1,2];[3,4])") from None
        return part
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{path}: {part!r} is not finite")
    if isinstance(value, (dict, type(None))):
        raise ValueError(f"{path}: {part!r} is not a number, a name or a list")
    return value
