"""Upper bounds on what one command may allocate: runs, steps, agents, YAML size.

Checked before anything is built, so a typo such as ``--epsilons 0:1:1e-9`` or
``horizon: 1000000`` is one error naming the field and the limit instead of
gigabytes of memory. The defaults are far above the paper's sizes; a larger
study raises one with ``--limit NAME=N`` (``SizeLimits.raised``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


class LimitExceeded(ValueError):
    """An input is larger than its size limit."""


@dataclass(frozen=True)
class SizeLimits:
    """The bounds, each raised on the command line by ``--limit NAME=N``.

    Attributes:
        runs: runs in one sweep (the whole grid).
        grid_values: values in one ``--epsilons`` / ``--thresholds`` list.
        horizon: T and H_c, in steps.
        agents: robots in one team.
        yaml_values: scalars in a scenario file, YAML aliases expanded.
        file_bytes: size of a scenario file.
    """

    runs: int = 1_000_000
    grid_values: int = 10_000
    horizon: int = 10_000
    agents: int = 64
    yaml_values: int = 100_000
    file_bytes: int = 1_000_000

    def raised(self, assignment: str) -> "SizeLimits":
        """A copy with one limit changed, from ``NAME=N`` (``grid-values=20000``)."""
        name, _, value = assignment.partition("=")
        key = name.strip().replace("-", "_")
        names = [f.name for f in dataclasses.fields(self)]
        if key not in names:
            raise ValueError(f"unknown limit {name.strip()!r}; limits: "
                             f"{', '.join(n.replace('_', '-') for n in names)}")
        try:
            number = int(value)
        except ValueError:
            raise ValueError(f"{name.strip()}={value!r}: the limit must be an integer") from None
        if number < 1:
            raise ValueError(f"{name.strip()}={number}: the limit must be >= 1")
        return dataclasses.replace(self, **{key: number})

    def check(self, name: str, field: str, value: int, unit: str = "") -> None:
        """Raise LimitExceeded naming ``field`` when ``value`` is above limit ``name``."""
        limit = getattr(self, name)
        if value > limit:
            raise LimitExceeded(
                f"{field}: {value}{unit} exceeds the limit {limit} "
                f"(raise it with --limit {name.replace('_', '-')}=N)")
