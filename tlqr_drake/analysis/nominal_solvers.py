"""Which solver found each stored run's nominal: the configured one or a rung of the ladder."""

from __future__ import annotations

import collections
from typing import Any, Mapping, Sequence

#: What a run's ``nominal_solver`` metric starts with when the ladder found the nominal.
LADDER_PREFIX = "ladder: "


def nominal_solver_line(rows: Sequence[Mapping[str, Any]]) -> str:
    """One line naming the solver(s) that found the nominal plans of ``rows`` ('' if unknown).

    A nominal found by the ladder says so and how to skip the failing solve
    (name that solver in ``solvers.initial``).
    """
    found = collections.Counter(
        row["metrics"].get("nominal_solver") for row in rows
        if isinstance(row.get("metrics"), Mapping) and row["metrics"].get("nominal_solver"))
    if not found:
        return ""
    names = ", ".join(f"{name} ({n} run(s))" if len(found) > 1 else name
                      for name, n in found.most_common())
    line = f"nominal plan found by {names}"
    if any(name.startswith(LADDER_PREFIX) for name in found):
        line += ("; the configured solvers.initial failed: naming the ladder's solver "
                 "there skips the failing solve")
    return line
